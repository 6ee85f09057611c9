"""Subcommands of the ``hp6glue`` command, one module each (see hp6glue.cli)."""

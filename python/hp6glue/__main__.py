"""``python -m hp6glue`` runs the hp6glue command."""

import sys

from .cli import main

sys.exit(main())

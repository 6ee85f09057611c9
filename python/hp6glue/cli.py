"""The ``hp6glue`` command: parses arguments, runs one subcommand, maps errors to exit codes.

Each subcommand lives in ``hp6glue.commands.<name>`` and provides ``register(subparsers)``, which adds
its parser and sets ``func`` (called with the parsed namespace, returning an exit code). Subcommand
modules are imported only when the parser is built, and heavy stages only inside ``func``.

Exit codes (README, "Exit codes"): 0 ok; 1 checks failed or not validated; 2 bad input (files, options, a cell the
INFORM writer cannot produce, a recording that cannot be registered to the CAD); 3 transfer failed; 130
interrupted (Ctrl-C); 141 output closed early (``| head``), quietly. User errors are one line on stderr, never a traceback (``-vv`` adds the
traceback for debugging). ``-q``/``-v`` are accepted before or after the subcommand.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from . import __version__
from .errors import Hp6glueError, InputError, TransferError, UnreachableError, ValidationError

EXIT_OK = 0
EXIT_CHECKS_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_TRANSFER_FAILED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a process ended by Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as for any tool whose reader went away (| head)

# Subcommand modules under hp6glue.commands, in the order --help lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "demo",
    "record",
    "run",
    "validate",
    "view",
    "inspect",
    "calibrate",
    "job",
    "transfer",
)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as exit code 2 and one line (argparse's own default is also 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hp6glue",
        description="One glue-bead demonstration plus the window's CAD -> a validated INFORM job for a "
        "Motoman HP6 on an NX100.",
        epilog="Run 'hp6glue COMMAND --help' for a command's options and examples.",
    )
    parser.add_argument("--version", action="version", version=f"hp6glue {__version__}")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument(
        "-v", "--verbose", action="count", default=0, help="more output (-vv: debug, tracebacks)"
    )
    verbosity.add_argument("-q", "--quiet", action="store_true", help="only errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"hp6glue.commands.{name}").register(sub)
    for p in subcommand_parsers(parser).values():
        _add_verbosity_after(p)
    return parser


def subcommand_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Every subcommand's parser, nested ones too, by its words: {"demo": ..., "calibrate pivot": ...}."""
    out: dict[str, argparse.ArgumentParser] = {}

    def walk(p: argparse.ArgumentParser, words: tuple[str, ...]) -> None:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                seen: set[int] = set()
                for word, child in action.choices.items():
                    if id(child) not in seen:  # aliases name the same parser
                        seen.add(id(child))
                        out[" ".join((*words, word))] = child
                        walk(child, (*words, word))

    walk(parser, ())
    return out


def _add_verbosity_after(p: argparse.ArgumentParser) -> None:
    """-v/-q after the subcommand too; kept apart (dest sub_*) and added to the top-level ones in main."""
    if any(a.dest == "sub_verbose" for a in p._actions):
        return
    g = p.add_argument_group("output")
    g.add_argument("-v", "--verbose", dest="sub_verbose", action="count", default=argparse.SUPPRESS,
                   help="more output (-vv: debug, tracebacks)")  # fmt: skip
    g.add_argument("-q", "--quiet", dest="sub_quiet", action="store_true", default=argparse.SUPPRESS,
                   help="only errors")  # fmt: skip


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s", stream=sys.stderr)
    for handler in logging.getLogger().handlers:
        handler.addFilter(_scrub_record)


def _scrub_record(record: logging.LogRecord) -> bool:
    """Logging filter: no secret (the FTP password) in any log line, at any level."""
    from .transfer.credentials import scrub

    record.msg, record.args = scrub(record.getMessage()), None
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, while it can still be handled
        return code
    except KeyboardInterrupt:
        print("hp6glue: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (| head): no traceback, and none either when Python flushes stdout at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.verbose += getattr(args, "sub_verbose", 0)
    args.quiet = args.quiet or getattr(args, "sub_quiet", False)
    if args.verbose and args.quiet:
        parser.error("-q/--quiet and -v/--verbose exclude each other")
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    _configure_logging(args.verbose, args.quiet)
    try:
        return int(args.func(args) or 0)
    except (InputError, FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as exc:
        return _fail(args, exc, EXIT_BAD_INPUT)
    except TransferError as exc:
        return _fail(args, exc, EXIT_TRANSFER_FAILED)
    except (ValidationError, UnreachableError) as exc:
        return _fail(args, exc, EXIT_CHECKS_FAILED)
    except Hp6glueError as exc:
        return _fail(args, exc, EXIT_BAD_INPUT)


def _fail(args: argparse.Namespace, exc: BaseException, code: int) -> int:
    from .transfer.credentials import scrub

    if args.verbose >= 2:
        import traceback

        sys.stderr.write(scrub("".join(traceback.format_exception(exc))))  # the causes' messages too
    if isinstance(exc, OSError) and exc.filename is not None:
        message = f"{exc.filename}: {exc.strerror or exc}"
    else:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    print(scrub(f"hp6glue {args.command}: error: {message}"), file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

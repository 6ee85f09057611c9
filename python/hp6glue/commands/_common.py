"""Helpers shared by the subcommands: output (--json), the controller option, exit codes."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..io import json_ready

EXAMPLES_FORMAT = argparse.RawDescriptionHelpFormatter


def print_json(data: Any) -> None:
    """One JSON document on stdout (what every --json prints): NaN/inf become null, never invalid JSON."""
    json.dump(json_ready(data), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def controller_name(text: str) -> str:
    """A controller profile name in any case -> its canonical name ("nx100" -> "NX100")."""
    from ..inform.profiles import PROFILES

    name = text.strip().upper()
    if name not in PROFILES:
        raise argparse.ArgumentTypeError(f"unknown controller {text!r} (known: {', '.join(PROFILES)})")
    return name


def add_controller_option(
    p: argparse.ArgumentParser | argparse._ArgumentGroup, help: str, default: str | None = None, *aliases: str
) -> None:
    """``--controller NAME`` (any case), the one name of that option in every subcommand.

    ``aliases`` are older spellings still accepted (not shown in --help).
    """
    from ..inform.profiles import PROFILES

    known = "/".join(PROFILES)
    p.add_argument("--controller", type=controller_name, default=default, metavar=known, help=help)
    for alias in aliases:
        p.add_argument(alias, dest="controller", type=controller_name, help=argparse.SUPPRESS)


def add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout (for scripts)")
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is shown only on a terminal anyway)"
    )


def progress_enabled(args: argparse.Namespace) -> bool:
    return sys.stderr.isatty() and not args.no_progress and not args.quiet and not args.json


def finish(args: argparse.Namespace, outcome: Any, lines: list[str]) -> int:
    """Print the outcome (JSON or human lines) and return 0 when it is SAFE (every check ran and passed),
    else 1 (UNSAFE or NOT VALIDATED)."""
    if args.json:
        print_json(outcome.summary())
    elif not args.quiet:
        for line in lines:
            print(line)
    return 0 if outcome.ok else 1


def check_lines(outcome: Any, limit: int | None = 12) -> list[str]:
    """One line per check, failures first, then the checks that did not run (with why), then the passed ones,
    with margins; every check when ``limit`` is None (no report was written to list the rest)."""
    out = []
    checks = outcome.report.sorted_checks()
    for c in checks[:limit]:
        where = f" at {c.where}" if c.where else ""
        if c.passed:
            out.append(f"  ok      {c.name:<26} {c.margin_text()}")
        elif c.failed:
            out.append(f"  FAIL    {c.name:<26} {c.margin_text()}{where}: {c.detail}")
        else:
            out.append(f"  NOT RUN {c.name:<26} {c.reason}")
    if limit is not None and len(checks) > limit:
        out.append(f"  ... {len(checks) - limit} more in the report")
    return out


def verdict_line(outcome: Any) -> str:
    """``SAFE: ...``, ``NOT VALIDATED: ...`` or ``UNSAFE: ...`` with the counts behind it."""
    checks = outcome.checks
    failed = sum(c.failed for c in checks)
    not_run = sum(not c.ran for c in checks)
    verdict = outcome.report.verdict
    if verdict == "UNSAFE":
        return f"UNSAFE: {failed} of {len(checks)} checks failed" + (
            f", {not_run} not run" if not_run else ""
        )
    if verdict == "NOT VALIDATED":
        if not checks:
            return "NOT VALIDATED: no check could run"
        return f"NOT VALIDATED: {not_run} of {len(checks)} checks could not run (the rest passed)"
    return f"SAFE: all {len(checks)} checks ran and passed"

"""``hp6glue demo [--out DIR]``: the whole pipeline on the bundled example, in seconds.

Simulates what a worker would record on the bundled example window (a pivot calibration of the gun's
tracker sensor and one LIBERTY recording of the bead), then runs the same pipeline as ``hp6glue run``:
job, report.html, view.html and summary.json (with fidelity scored against the simulator's ground truth).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ._common import EXAMPLES_FORMAT, add_output_options, progress_enabled
from .run import print_outcome


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole pipeline on the bundled example window (start here)",
        description="Run the whole pipeline on the bundled example: a simulated LIBERTY recording of a worker "
        "gluing the example rear side window, its DXF and glass mesh, and the example HP6 cell. Writes the job, "
        "report.html (checks, plots, 3D view), view.html and summary.json into DIR.",
        epilog="examples:\n  hp6glue demo                 # writes ./demo-out\n"
        "  hp6glue demo --out /tmp/demo --json",
        formatter_class=EXAMPLES_FORMAT,
    )
    p.add_argument(
        "--out", type=Path, default=Path("demo-out"), metavar="DIR", help="output folder (default ./demo-out)"
    )
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated demonstration (default 1)")
    add_output_options(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..pipeline import DEMO_STAGES, Progress, run_demo

    if args.out.exists() and not args.out.is_dir():
        from ..errors import InputError

        raise InputError("exists and is not a folder", path=args.out)
    progress = Progress(DEMO_STAGES, enabled=progress_enabled(args))
    try:
        outcome = run_demo(args.out, progress, seed=args.seed)
    finally:
        progress.close()
    return print_outcome(args, outcome)

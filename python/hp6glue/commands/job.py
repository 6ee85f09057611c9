"""``hp6glue job show JOB.JBI [--json]``: what an INFORM job contains (header, points, moves, speeds, I/O)."""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "job",
        help="inspect INFORM jobs (.JBI)",
        description="Inspect INFORM jobs (.JBI) written by hp6glue, a controller or another generator.",
    )
    sub = parser.add_subparsers(dest="job_command", metavar="ACTION", required=True)
    show = sub.add_parser(
        "show",
        help="header, point count, instruction summary, speeds and I/O of a job",
        description="Print a job's header, point count, instruction summary, speeds and I/O used.",
        epilog="Example: hp6glue job show GLUE.JBI --json",
    )
    show.add_argument("path", metavar="JOB.JBI", help="the job file")
    show.add_argument("--json", action="store_true", help="print JSON instead of text")
    show.set_defaults(func=_show)


def _fmt_list(values) -> str:
    return ", ".join(str(v) for v in values) if values else "-"


def _show(args: argparse.Namespace) -> int:
    from ..inform import parse_job
    from ..inform.summary import summarize_job

    summary = summarize_job(parse_job(args.path))
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    s = summary
    npos = ", ".join(f"{k} {n}" for k, n in s["npos"].items() if n) or "none"
    lines = [
        f"job {s['name']}",
        f"  date        {s['date'] or '-'}",
        f"  comment     {s['comment'] if s['comment'] is not None else '-'}",
        f"  attributes  {_fmt_list(s['attributes'])}",
        f"  groups      {'; '.join(','.join(g) for g in s['groups']) or '-'}",
        f"  positions   {s['point_count']} ({npos})",
        f"  postype     {_fmt_list(s['postypes'])}; tools {_fmt_list(s['tools'])}; "
        f"user frames {_fmt_list(s['users'])}",
        f"  rconf       {'; '.join(','.join(map(str, r)) for r in s['rconf']) or '-'}",
        f"  instructions {s['instruction_count']}: "
        + (", ".join(f"{k} {n}" for k, n in s["instructions"].items()) or "none"),
    ]
    for kind, sp in s["speeds"].items():
        unit = {"V": " (controller's V unit)", "VJ": " %", "VR": " deg/s", "VE": " %"}[kind]
        lines.append(f"  speed {kind:<5} {sp['min']:g}..{sp['max']:g}{unit} in {sp['count']} moves")
    if s["pl"]:
        lines.append(f"  PL          {_fmt_list(s['pl'])}")
    io = s["io"]
    lines.append(
        f"  I/O         DOUT {_fmt_list(io['dout'])}; PULSE {_fmt_list(io['pulse'])}; "
        f"WAIT IN {_fmt_list(io['wait_in'])}; WAIT OT {_fmt_list(io['wait_out'])}"
    )
    if s["calls"]:
        lines.append(f"  calls       {_fmt_list(s['calls'])}")
    print("\n".join(lines))
    return 0

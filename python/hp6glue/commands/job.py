"""``hp6glue job show JOB.JBI [--json]``: what an INFORM job contains (header, points, moves, speeds, I/O)."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "job",
        help="inspect INFORM jobs (.JBI)",
        description="Inspect INFORM jobs (.JBI) written by hp6glue, a controller or another generator.",
        epilog="examples:\n  hp6glue job show GLUE01.JBI\n  hp6glue job show GLUE01.JBI --controller nx100 --v-unit mm/s --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="job_command", metavar="ACTION", required=True)
    show = sub.add_parser(
        "show",
        help="header, point count, instruction summary, speeds and I/O of a job",
        description="Print a job's header, point count, instruction summary, speeds and I/O used.",
        epilog="examples:\n  hp6glue job show GLUE.JBI\n  hp6glue job show GLUE.JBI --json\n"
        "  hp6glue job show GLUE.JBI --controller NX100 --v-unit mm/s   # exit code 1 if a rule is broken",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    show.add_argument("path", metavar="JOB.JBI", help="the job file")
    show.add_argument("--json", action="store_true", help="print JSON instead of text")
    from ._common import add_controller_option

    add_controller_option(
        show, "also check the job against a controller's rules, any case (NX100, DX100, DX200, FS100, YRC1000); "
        "exit code 1 if one fails", None, "--check",
    )  # fmt: skip
    show.add_argument(
        "--v-unit",
        choices=("mm/s", "cm/min"),
        help="the controller's unit of V= (a file does not say; needed by --check for jobs with V=)",
    )
    show.set_defaults(func=_show)


def _fmt_list(values) -> str:
    return ", ".join(str(v) for v in values) if values else "-"


def _summary_lines(s: dict) -> list[str]:
    """The job summary (``summarize_job``) as the lines ``hp6glue job show`` prints, rules aside."""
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
    signals = "; ".join(f"{port}#({', '.join(n)})" for port, n in s["signals"].items())
    lines.append(f"  signals     {signals or '-'}")
    if s["labels"] or s["jumps"]:
        jumps = ", ".join(
            j["target"] + (f" IF {j['condition']}" if j["condition"] else "") for j in s["jumps"]
        )
        lines.append(f"  labels      {_fmt_list(s['labels'])}; jumps {jumps or '-'}")
    if s["conditions"]:
        lines.append(f"  conditions  {'; '.join(s['conditions'])}")
    if s["variables"]:
        lines.append(f"  variables   {_fmt_list(s['variables'])} (position variables set at run time)")
    if s["folder"] is not None or s["arg_info"] is not None:
        lines.append(
            f"  folder      {s['folder'] or '-'}; arguments {'//ARGINFO' if s['arg_info'] is not None else '-'}"
        )
    lines.append(f"  V= unit     {s['v_unit'] or 'not stated (--v-unit or the cell gives it)'}")
    return lines


def _show(args: argparse.Namespace) -> int:
    from ..inform import parse_job
    from ..inform.rules import check_job, summarize_violations
    from ..inform.summary import summarize_job

    job = parse_job(args.path)
    summary = summarize_job(job)
    failed = False
    violations = []
    if args.controller:
        from ..inform.profiles import resolve_options

        try:
            profile, opts = resolve_options(args.controller, {"v_unit": args.v_unit})
        except ValueError as exc:
            from ..errors import InputError

            raise InputError(str(exc), field="--controller") from None
        violations = check_job(job, profile, opts)
        failed = bool(violations)
        summary["rules"] = {
            "controller": profile.name,
            "passed": not violations,
            "violations": [{"rule": v.name, "message": v.message} for v in violations],
        }
    if args.json:
        from ._common import print_json

        print_json(summary)
        return 1 if failed else 0
    s = summary
    lines = _summary_lines(s)
    if "rules" in s:
        r = s["rules"]
        lines.append(
            f"  rules       {r['controller']}: "
            + ("all passed" if r["passed"] else f"{len(r['violations'])} broken")
        )
        lines += [f"    - {line}" for line in summarize_violations(violations)]
    if not args.quiet:
        print("\n".join(lines))
    return 1 if failed else 0

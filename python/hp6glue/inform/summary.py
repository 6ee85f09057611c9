"""A plain-data summary of a job (header, counts, speeds, I/O): what ``hp6glue job show`` prints."""

from __future__ import annotations

from collections import Counter
from typing import Any

from .model import Call, Comment, Dout, Job, Pulse, Verbatim, Wait

__all__ = ["summarize_job"]


def summarize_job(job: Job) -> dict[str, Any]:
    """Header, point counts, instruction counts, speed ranges and I/O of ``job`` as JSON-ready data.

    Speeds are the numbers of the file (``V=`` in the controller's unit, which a file does not state).
    """
    counts: Counter[str] = Counter()
    for ins in job.instructions:
        if isinstance(ins, Verbatim):
            counts[ins.text.split()[0] if ins.text.split() else "(blank)"] += 1
        elif isinstance(ins, Comment):
            counts["comment"] += 1
        else:
            counts[getattr(ins, "command", None) or type(ins).__name__.upper()] += 1
    plus = sum(1 for ins in job.instructions if getattr(ins, "plus", None) is not None)
    speeds: dict[str, dict[str, float | int]] = {}
    for move in job.moves():
        if move.speed is None:
            continue
        s = speeds.setdefault(move.speed.kind, {"min": move.speed.value, "max": move.speed.value, "count": 0})
        s["min"] = min(s["min"], move.speed.value)
        s["max"] = max(s["max"], move.speed.value)
        s["count"] += 1
    pls = sorted({m.pl for m in job.moves() if m.pl is not None})
    io = {
        "dout": sorted({i.signal for i in job.instructions if isinstance(i, Dout)}),
        "pulse": sorted({i.signal for i in job.instructions if isinstance(i, Pulse)}),
        "wait_in": sorted({i.signal for i in job.instructions if isinstance(i, Wait) and i.port == "IN"}),
        "wait_out": sorted({i.signal for i in job.instructions if isinstance(i, Wait) and i.port == "OT"}),
    }
    rconfs = sorted({p.rconf for p in job.positions if p.rconf is not None})
    return {
        "name": job.name,
        "date": None if job.date is None else job.date.strftime("%Y/%m/%d %H:%M"),
        "comment": job.comment,
        "attributes": list(job.attributes),
        "groups": [list(g) for g in job.groups],
        "extra_header": list(job.extra_header),
        "npos": dict(zip(("C", "BC", "EC", "P", "BP", "EX"), job.npos, strict=True)),
        "point_count": job.point_count,
        "postypes": list(job.postypes),
        "tools": list(job.tools),
        "users": list(job.users),
        "rconf": [list(r) for r in rconfs],
        "instruction_count": len(job.instructions),
        "instructions": dict(sorted(counts.items())),
        "multi_group_moves": plus,
        "speeds": speeds,
        "pl": pls,
        "io": io,
        "calls": list(dict.fromkeys(i.job for i in job.instructions if isinstance(i, Call))),
    }

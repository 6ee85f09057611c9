"""Writing a command's outputs: the job files of a program (or setting aside a job left from an earlier run),
``report.html`` and ``summary.json``, atomically, and the :class:`Outcome` that records them."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

from .errors import InputError, UnreachableError, ValidationError
from .fidelity import Fidelity
from .inform import save_program
from .io import atomic_write, check_input_file, json_ready
from .report import Check, ReportData, write_report

if TYPE_CHECKING:
    from .cell import Cell
    from .plan import RobotProgram
    from .skill import ToolPath

__all__ = ["Outcome", "require_file", "save_registration", "write_outputs", "write_program_job"]


@dataclass
class Outcome:
    """What a pipeline command produced: its checks, files and report data."""

    report: ReportData
    job: Path | None = None
    extra_jobs: list[Path] = field(default_factory=list)
    report_path: Path | None = None
    summary_path: Path | None = None
    fidelity: Fidelity | None = None
    facts: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.report.ok

    @property
    def checks(self) -> list[Check]:
        return self.report.checks

    def summary(self) -> dict[str, Any]:
        """The machine-readable summary (``summary.json``; ``--json`` prints the same)."""
        failed = [c.name for c in self.checks if c.failed]
        return {
            "ok": self.ok,
            "verdict": self.report.verdict,
            "job": str(self.job) if self.job else None,
            "jobs": [str(p) for p in ([self.job] if self.job else []) + self.extra_jobs],
            "report": str(self.report_path) if self.report_path else None,
            "checks": [c.to_json() for c in self.report.sorted_checks()],
            "failed": failed,
            "not_run": [c.name for c in self.checks if not c.ran],
            "fidelity": self.fidelity.to_json() if self.fidelity else None,
            "notes": list(self.report.notes),
            **{k: v for k, v in self.facts.items() if k not in ("ok", "job", "checks", "fidelity")},
        }


def write_outputs(
    outcome: Outcome, out_dir: Path, *, report_name: str = "report.html", view: bool = False
) -> Outcome:
    """Write report.html and summary.json into ``out_dir`` (atomically) and record their paths; with
    ``view`` also view.html (the 3D view alone)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    outcome.report_path = write_report(outcome.report, out_dir / report_name)
    outcome.summary_path = out_dir / "summary.json"
    with atomic_write(outcome.summary_path, "w", encoding="utf-8") as f:
        json.dump(json_ready(outcome.summary()), f, indent=2, allow_nan=False)
        f.write("\n")
    if view:
        write_report(outcome.report, out_dir / "view.html", view_only=True)
    return outcome


def write_program_job(program: RobotProgram, out_dir: Path, *, force: bool, notes: list[str]) -> list[Path]:
    """The program's job in ``out_dir`` (named after the cell's job): every file written, main job last, or
    none when the program fails a check and ``force`` is not given (or has no joint solutions at all).
    ``notes`` says why no job was written, or that it was written although checks failed; a job of that
    name left from an earlier run is renamed ``NAME.JBI.previous`` so that it cannot pass for this one."""
    name = program.cell.controller.job_name
    unwritable = None
    if program.passed or force:
        try:
            written = save_program(program, out_dir / f"{name}.JBI", force=force, name=name)
        except (UnreachableError, ValidationError) as exc:
            # Not even --force writes a job without joint solutions: the report and summary say why.
            unwritable = f"no job written although --force was given: {exc}"
        else:
            if not program.passed:
                notes.append(f"the job was written although {len(program.failures)} checks failed (--force)")
            return written
    notes.append(
        unwritable or "no job written: the program fails checks (see above); --force writes it anyway"
    )
    stale = out_dir / f"{name}.JBI"
    if stale.exists():
        aside = stale.with_name(stale.name + ".previous")
        os.replace(stale, aside)
        notes.append(f"an earlier {stale.name} in {out_dir} was renamed {aside.name}: it is not this program")
    return []


def save_registration(outcome: Outcome, tp: ToolPath, cell: Cell, out_dir: Path) -> Path:
    """An automatic registration saved as ``registration.json``, reusable as the calibration of later
    demonstrations in the same cell (``--calibration``); recorded in the outcome's facts."""
    saved = out_dir / "registration.json"
    out_dir.mkdir(parents=True, exist_ok=True)
    tp.registration.to_calibration(cell.tracker.T_marker_tip).save(saved)
    outcome.facts["registration_file"] = str(saved)
    return saved


@overload
def require_file(path: None, what: str) -> None: ...
@overload
def require_file(path: str | os.PathLike[str], what: str) -> Path: ...
def require_file(path: str | os.PathLike[str] | None, what: str) -> Path | None:
    """The path as a Path, or an InputError naming it when it is missing, not a regular file (a directory,
    FIFO, device, symlink loop) or over the size limit of its kind (hp6glue.io.check_input_file)."""
    if path is None:
        return None
    p = Path(path)
    kind = _FILE_KINDS.get(what, "mesh")
    try:
        check_input_file(p, kind)
    except InputError as exc:
        message = (
            f"{what} not found" if exc.message.startswith("does not exist") else f"{what}: {exc.message}"
        )
        raise InputError(message, path=exc.path) from None
    return p


# What each input of the pipeline is, for its size limit (hp6glue.io.MAX_BYTES).
_FILE_KINDS = {
    "job file": "job",
    "cell file": "cell",
    "recording": "recording",
    "DXF": "dxf",
    "glass mesh": "mesh",
    "calibration": "calibration",
}

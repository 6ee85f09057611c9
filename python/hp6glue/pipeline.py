"""Composes the stages for ``hp6glue demo``, ``run``, ``validate`` and ``view``; no stage logic of its own.

capture (Demonstration) -> calibrate -> cad (BeadPath) -> skill (ToolPath) -> plan (RobotProgram)
-> inform (job text) -> files; every stage's outputs are translated here into the report's plain data
(:class:`hp6glue.report.ReportData`) and the machine-readable ``summary.json``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .io import atomic_write
from .report import Check, ReportData, Scene, SceneMesh

log = logging.getLogger("hp6glue.pipeline")

ROBOT_COLOR = "#1f5fa8"  # Yaskawa blue
TOOL_COLOR = "#555a60"
MAX_SCENE_POSES = 400  # the slider's resolution; more poses only make the page heavier


# ---------------------------------------------------------------------------------------------- progress
class Progress:
    """Stage-by-stage progress on stderr (tqdm), silent when stderr is not a terminal or when quiet."""

    def __init__(self, stages: Sequence[str], enabled: bool | None = None) -> None:
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._bar = None
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=len(stages), unit="stage", leave=False, file=sys.stderr)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        log.info("%s", name)
        if self._bar is not None:
            self._bar.set_description(name)
        yield
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# ---------------------------------------------------------------------------------------------- 3D scene
def robot_meshes(robot: Any, color: str = ROBOT_COLOR) -> tuple[list[SceneMesh], list[int]]:
    """The robot's link meshes for the 3D view and, for each, the row of ``robot.link_poses`` it follows.

    Parameters
    ----------
    robot : hp6glue.Robot
        Its ``collision_geometry()`` gives each link's mesh file (or primitive), scale and origin.
    """
    import trimesh

    names = robot.link_names
    meshes, rows = [], []
    for g in robot.collision_geometry():
        kind = g["type"]
        if kind == "mesh":
            m = trimesh.load(g["mesh_path"], force="mesh")
            m.apply_scale(np.asarray(g["scale"], dtype=float))
        elif kind == "box":
            m = trimesh.creation.box(extents=np.asarray(g["size"], dtype=float))
        elif kind == "cylinder":
            r, h = float(g["size"][0]), float(g["size"][1])
            m = trimesh.creation.cylinder(radius=r, height=h, sections=24)
        elif kind == "sphere":
            m = trimesh.creation.icosphere(radius=float(g["size"][0]), subdivisions=2)
        else:
            continue
        meshes.append(
            SceneMesh(g["link"], m.vertices, m.faces, color, 1.0, np.asarray(g["origin"], dtype=float))
        )
        rows.append(names.index(g["link"]))
    return meshes, rows


def _subsample(n: int, limit: int = MAX_SCENE_POSES) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, limit)).round().astype(int)) if n else np.zeros(0, int)


def robot_scene(
    robot: Any,
    q: np.ndarray,
    T_world_base: np.ndarray,
    T_flange_tcp: np.ndarray | None = None,
    tool_mesh: SceneMesh | None = None,
    labels: Sequence[str] | None = None,
    static: Sequence[SceneMesh] = (),
    beads: Sequence[np.ndarray] = (),
    waypoint_frames: np.ndarray | None = None,
) -> Scene:
    """The 3D view of a robot posed at joint solutions ``q`` (K, dof) rad, with the static cell.

    ``tool_mesh`` (its ``T_world_mesh`` read as ``T_flange_mesh``) is attached to the flange frame.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    keep = _subsample(len(q))
    q = q[keep]
    labels = [labels[i] for i in keep] if labels is not None else [f"pose {i + 1}" for i in keep]
    T_world_base = np.asarray(T_world_base, dtype=float)
    links = T_world_base @ robot.link_poses(q)  # (K, L, 4, 4)
    flange = T_world_base @ robot.fk(q, "tool0")  # (K, 4, 4)
    tcp = flange @ (np.eye(4) if T_flange_tcp is None else np.asarray(T_flange_tcp, dtype=float))
    meshes, rows = robot_meshes(robot)
    poses = links[:, rows]
    if tool_mesh is not None:
        meshes.append(tool_mesh)
        poses = np.concatenate([poses, flange[:, None]], axis=1)
    # Joint origins for the stick-figure fallback and for framing the view.
    points = np.concatenate([links[:, :, :3, 3], tcp[:, None, :3, 3]], axis=1)
    return Scene(
        meshes=list(static),
        beads=list(beads),
        robot_points=points,
        tool_poses=tcp,
        waypoint_frames=np.zeros((0, 4, 4)) if waypoint_frames is None else waypoint_frames,
        pose_labels=labels,
        robot_meshes=meshes,
        link_poses=poses,
    )


# ---------------------------------------------------------------------------------------------- outputs
@dataclass
class Fidelity:
    """The program scored against the simulator's ground truth (mm, deg, %)."""

    position_max_mm: float
    orientation_rms_deg: float
    orientation_max_deg: float
    speed_rms_pct: float

    def to_json(self) -> dict[str, float]:
        return {k: _finite(v) for k, v in self.__dict__.items()}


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
        failed = [c.name for c in self.checks if not c.passed]
        return {
            "ok": self.ok,
            "job": str(self.job) if self.job else None,
            "jobs": [str(p) for p in ([self.job] if self.job else []) + self.extra_jobs],
            "report": str(self.report_path) if self.report_path else None,
            "checks": [c.to_json() for c in self.report.sorted_checks()],
            "failed": failed,
            "fidelity": self.fidelity.to_json() if self.fidelity else None,
            "notes": list(self.report.notes),
            **{k: v for k, v in self.facts.items() if k not in ("ok", "job", "checks", "fidelity")},
        }


def _finite(v: Any) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def write_outputs(outcome: Outcome, out_dir: Path, *, report_name: str = "report.html") -> Outcome:
    """Write report.html and summary.json into ``out_dir`` (atomically) and record their paths."""
    from .report import write_report

    out_dir.mkdir(parents=True, exist_ok=True)
    outcome.report_path = write_report(outcome.report, out_dir / report_name)
    outcome.summary_path = out_dir / "summary.json"
    with atomic_write(outcome.summary_path, "w", encoding="utf-8") as f:
        json.dump(outcome.summary(), f, indent=2)
        f.write("\n")
    return outcome


def require_file(path: str | os.PathLike[str] | None, what: str) -> Path | None:
    """The path as a Path, or an InputError naming it when it is missing or not a file."""
    if path is None:
        return None
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} not found", path=p)
    if not p.is_file():
        raise InputError(f"{what} is not a file", path=p)
    return p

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
        log.debug("stage: %s", name)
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


# ---------------------------------------------------------------------------------------------- validate
def _check_from_rule_group(rule: str, violations: list[Any], what: str) -> Check:
    if not violations:
        return Check(f"rule {rule}", True, math.nan, "", what)
    first = "; ".join(v.message for v in violations[:3])
    more = f" (+{len(violations) - 3} more)" if len(violations) > 3 else ""
    return Check(f"rule {rule}", False, -float(len(violations)), "violations", f"{first}{more}")


def job_fit_checks(job: Any, cell: Any) -> tuple[list[Check], list[str]]:
    """Does a parsed job fit this cell? Compares the job's header and tables with the cell configuration
    and runs the controller's INFORM rules (hp6glue.inform.rules); returns (checks, notes).

    Each check names in its detail why a foreign job does not fit (other robots or stations, other tool
    or user frames, another controller's RCONF, speeds outside the cell's range).
    """
    from .inform import rules as inform_rules
    from .inform.profiles import resolve_options

    ctl = cell.controller
    checks: list[Check] = []
    notes: list[str] = []
    profile, opts = resolve_options(
        ctl.type,
        {
            "v_unit": ctl.speed_unit,
            "rconf_length": ctl.rconf_length,
            "max_points": ctl.max_points_per_job,
            "linear_speed_range_mm_s": (ctl.v_min * 1e3, ctl.v_max * 1e3),
        },
    )
    by_rule: dict[str, list[Any]] = {}
    for v in inform_rules.check_job(job, profile, opts):
        by_rule.setdefault(v.name, []).append(v)
    # The rules that decide whether this controller accepts the job; the others are listed when broken.
    shown = ["name-length", "name-chars", "tool-range", "user-range", "rconf-length", "speed-v", "speed-vj",
             "references", "max-points"]  # fmt: skip
    for rule in dict.fromkeys(shown + sorted(by_rule)):
        checks.append(_check_from_rule_group(rule, by_rule.get(rule, []), inform_rules.RULES.get(rule, rule)))

    groups = [g for group in job.groups for g in group]
    foreign = [g for g in groups if g != "RB1"]
    n_robot_groups = sum(1 for group in job.groups if any(g.startswith("RB") for g in group))
    if foreign or n_robot_groups != 1:
        checks.append(
            Check("control groups", False, -float(len(foreign) or 1), "groups",
                  f"the job moves {', '.join(groups) or 'no named control group'}; this cell has one robot (RB1, the HP6) "
                  "and no base axis or station", "///GROUP")
        )  # fmt: skip
    else:
        checks.append(Check("control groups", True, math.nan, "", "the job moves RB1 only, the cell's HP6"))
    robot_positions = [p for p in job.positions if p.kind in ("C", "P")]
    tools = sorted({p.tool for p in robot_positions if p.tool is not None})
    bad_tools = [t for t in tools if t != cell.tool.number]
    checks.append(
        Check("tool number", not bad_tools, -float(len(bad_tools)) if bad_tools else math.nan, "",
              f"positions use TOOL {', '.join(map(str, tools)) or '(none)'}; the cell's glue gun is TOOL "
              f"{cell.tool.number}")
    )  # fmt: skip
    users = sorted({p.user for p in robot_positions if p.user is not None})
    bad_users = [u for u in users if u != cell.workpiece.user_frame]
    if users:
        checks.append(
            Check("user frame", not bad_users, -float(len(bad_users)) if bad_users else math.nan, "",
                  f"positions use USER {', '.join(map(str, users))}; the cell defines USER "
                  f"{cell.workpiece.user_frame} on the glass")
        )  # fmt: skip
    verbatim = [ins.text for ins in job.instructions if getattr(ins, "op", "") == "verbatim"]
    if verbatim:
        kinds = sorted({t.split()[0] for t in verbatim if t.split()})
        checks.append(
            Check("instructions understood", False, -float(len(verbatim)), "instructions",
                  f"{len(verbatim)} instruction(s) hp6glue does not model ({', '.join(kinds[:6])}): what they do "
                  "in this cell cannot be checked; review them on the pendant")
        )  # fmt: skip
    else:
        checks.append(
            Check("instructions understood", True, math.nan, "", "every instruction is one hp6glue models")
        )
    postypes = sorted({p.postype for p in robot_positions})
    if not robot_positions:
        notes.append("the job has no robot positions: only its instructions and header could be checked")
    if "PULSE" in postypes:
        notes.append(
            "PULSE positions: the HP6's pulse-per-degree ratios are not public and the cell gives none, so "
            "joint angles (limits, reach, collision) of these positions are not checked"
        )
    return checks, notes


def validate_job(
    job_path: str | os.PathLike[str],
    cell_path: str | os.PathLike[str] | None,
    out_dir: Path | None = None,
    progress: Progress | None = None,
) -> Outcome:
    """Parse an existing job (ours or anyone's), run every check against the cell, and report.

    Raises
    ------
    InputError
        The job or cell file is missing, unreadable or malformed (exit code 2).
    """
    from .cell import load_cell
    from .inform import parse_job

    path = require_file(job_path, "job file")
    if cell_path is not None:
        require_file(cell_path, "cell file")
    progress = progress or Progress(["cell", "job", "checks"], enabled=False)
    with progress.stage("cell"):
        cell = load_cell(cell_path)
    with progress.stage("job"):
        job = parse_job(path)
    with progress.stage("checks"):
        checks, notes = job_fit_checks(job, cell)
        checks.extend(_program_checks_for_job(job, cell, notes))
    moves = sum(1 for ins in job.instructions if getattr(ins, "op", "") == "move")
    facts = [
        ("job", f"{path} (//NAME {job.name})"),
        ("cell", str(cell.path or "bundled example cell")),
        ("positions", f"{job.point_count} ({', '.join(f'{k} {n}' for k, n in zip(('C', 'BC', 'EC', 'P', 'BP', 'EX'), job.npos, strict=True) if n)})"),
        ("moves", str(moves)),
        ("groups", " / ".join("+".join(g) for g in job.groups)),
    ]  # fmt: skip
    data = ReportData(f"Validation of {job.name}", checks, facts, notes, plots=[], generated=_now())
    outcome = Outcome(
        data, job=path, facts={"command": "validate", "cell": str(cell.path) if cell.path else None}
    )
    if out_dir is not None:
        write_outputs(outcome, out_dir)
    return outcome


def _program_checks_for_job(job: Any, cell: Any, notes: list[str]) -> list[Check]:
    """Checks of the job's motion in the cell (reach, joint limits, collision) where the stages allow."""
    checks: list[Check] = []
    rectan = [p for p in job.positions if p.kind in ("C", "P") and not p.is_pulse]
    if rectan:
        notes.append(
            f"{len(rectan)} RECTAN positions: reach, joint limits and clearance of each need the planner's "
            "checks (hp6glue.plan)"
        )
    return checks


def _now() -> str:
    import datetime as _dt

    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


# ---------------------------------------------------------------------------------------------- the cell
#: A pose that shows the robot clear of the table: arm up, gun pointing down (rad).
HOME_Q = np.radians([0.0, 0.0, 0.0, 0.0, -90.0, 0.0])
ENV_COLORS = {"table": "#8b6f47", "fixture": "#5f6b78"}


def _trimesh_to_scene(name: str, m: Any, color: str, opacity: float, T: np.ndarray) -> SceneMesh:
    return SceneMesh(name, np.asarray(m.vertices), np.asarray(m.faces), color, opacity, T)


def cell_meshes(cell: Any, glass_mesh: str | os.PathLike[str] | None = None) -> list[SceneMesh]:
    """The static cell for the 3D view: environment objects (table, fixture, ...) and the glass, in the world."""
    import trimesh

    out = []
    for obj in cell.environment:
        color = ENV_COLORS.get(obj.name, "#7d8a96")
        if obj.kind == "box":
            m = trimesh.creation.box(extents=np.asarray(obj.size, dtype=float))
        elif obj.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=obj.size[0], height=obj.size[1], sections=32)
        elif obj.kind == "sphere":
            m = trimesh.creation.icosphere(radius=obj.size[0], subdivisions=2)
        else:
            m = trimesh.load(obj.mesh, force="mesh")
            m.apply_scale(obj.mesh_unit_m)
        out.append(_trimesh_to_scene(obj.name, m, color, 1.0, obj.T_world_object))
    mesh_path = glass_mesh or cell.workpiece.mesh
    if mesh_path is not None:
        m = trimesh.load(mesh_path, force="mesh")
        m.apply_scale(cell.workpiece.mesh_unit_m)
        out.append(_trimesh_to_scene("glass", m, "#7fb2d9", 0.55, cell.workpiece.T_world_work))
    return out


def tool_mesh(cell: Any) -> SceneMesh | None:
    """The glue gun for the 3D view, in the flange frame (the cell's mesh, else the bundled gun)."""
    import trimesh

    if cell.tool.mesh is not None:
        m = trimesh.load(cell.tool.mesh, force="mesh")
        m.apply_scale(cell.tool.mesh_unit_m)
        return _trimesh_to_scene("glue gun", m, TOOL_COLOR, 1.0, np.eye(4))
    from .collision import Tool

    gun = Tool.glue_gun()
    parts = [trimesh.load(p, force="mesh") for p in (gun.body_mesh, gun.nozzle_mesh)]
    m = trimesh.util.concatenate(parts)
    m.apply_scale(gun.scale)
    return _trimesh_to_scene("glue gun", m, TOOL_COLOR, 1.0, gun.T_flange_tool)


def load_robot(cell: Any) -> Any:
    """The cell's robot (the bundled HP6 or a URDF), with the cell's joint limit overrides."""
    from .robot import Robot

    robot = Robot.hp6() if cell.robot.model == "motoman_hp6" else Robot.from_urdf(cell.robot.urdf)
    lim = cell.limits
    if lim.joint_min is not None or lim.joint_max is not None or lim.joint_speed is not None:
        robot.set_limits(lim.joint_min, lim.joint_max, lim.joint_speed)
    return robot


def cell_scene(
    cell: Any,
    q: np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    beads_work: Sequence[np.ndarray] = (),
    waypoints_work: np.ndarray | None = None,
    robot: Any = None,
    glass_mesh: str | os.PathLike[str] | None = None,
) -> Scene:
    """The cell's 3D view: robot at joint solutions ``q`` (K, 6) rad (default: a home pose), glass,
    environment, bead paths and waypoint tool frames (given in the work frame W)."""
    robot = robot or load_robot(cell)
    q = HOME_Q[None] if q is None or len(q) == 0 else np.asarray(q, dtype=float)
    T_FW = cell.workpiece.T_world_work
    beads = [(T_FW[:3, :3] @ np.asarray(b, dtype=float).T).T + T_FW[:3, 3] for b in beads_work]
    wps = None if waypoints_work is None else T_FW @ np.asarray(waypoints_work, dtype=float)
    return robot_scene(
        robot, q, cell.robot.T_world_base, cell.tool.T_flange_tcp, tool_mesh(cell), labels,
        cell_meshes(cell, glass_mesh), beads, wps,
    )  # fmt: skip


def view_cell(
    cell_path: str | os.PathLike[str] | None, out: Path, *, dxf: str | None = None, mesh: str | None = None
) -> Path:
    """Write the 3D view of a cell (robot at home, glass, bead path from the cell's CAD) to ``out``."""
    from .cad import read_bead_path
    from .cell import load_cell
    from .report import write_report

    if cell_path is not None:
        require_file(cell_path, "cell file")
    cell = load_cell(cell_path)
    dxf = dxf or cell.workpiece.dxf
    mesh = mesh or cell.workpiece.mesh
    beads = []
    notes = []
    if dxf is not None or mesh is not None:
        paths = read_bead_path(dxf=dxf, mesh=mesh, layer=cell.workpiece.bead_layer)
        beads = [p.points for p in paths]
    else:
        notes.append("the cell names no DXF or glass mesh: no bead path shown")
    scene = cell_scene(cell, labels=["home"], beads_work=beads, glass_mesh=mesh)
    return write_report(ReportData(f"Cell {cell.name}", notes=notes, scene=scene), out, view_only=True)

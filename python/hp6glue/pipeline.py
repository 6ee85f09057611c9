"""Composes the stages for ``hp6glue demo``, ``run``, ``validate`` and ``view``; no stage logic of its own.

capture (Demonstration) -> calibrate -> cad (BeadPath) -> skill (ToolPath) -> plan (RobotProgram)
-> inform (job text) -> files; every stage's outputs are translated here into the report's plain data
(:class:`hp6glue.report.ReportData`) and the machine-readable ``summary.json``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, UnreachableError, ValidationError
from .fidelity import Fidelity
from .io import atomic_write, check_input_file, json_ready
from .meshes import read_trimesh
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
        self.timings: dict[str, float] = {}  # wall time (s) per stage, for summary.json and benchmarks
        self._bar = None
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=len(stages), unit="stage", leave=False, file=sys.stderr)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        log.debug("stage: %s", name)
        if self._bar is not None:
            self._bar.set_description(name)
        t0 = time.perf_counter()
        yield
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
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
            m = read_trimesh(g["mesh_path"], np.asarray(g["scale"], dtype=float))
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
        json.dump(json_ready(outcome.summary()), f, indent=2, allow_nan=False)
        f.write("\n")
    return outcome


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


# ---------------------------------------------------------------------------------------------- validate
def validate_job(*args: Any, **kwargs: Any) -> Outcome:
    """:func:`hp6glue.validate.validate_job` (the validate stage lives in :mod:`hp6glue.validate`)."""
    from .validate import validate_job as _validate

    return _validate(*args, **kwargs)


def place_job_positions(job: Any, cell: Any, robot: Any, notes: list[str] | None = None) -> tuple | None:
    """The job's robot positions solved in the cell as ``(q (K, 6), found (K,), labels, T_base_tcp (K, 4, 4))``,
    None when none can be placed (:func:`hp6glue.validate.place_job_positions`, for callers of this form);
    ``notes`` gets a line when some cannot be placed."""
    from .validate import place_job_positions as place

    placed = place(job, cell, robot)
    if notes is not None and placed.unplaced:
        notes.append(f"{len(placed.unplaced)} position(s) of the job cannot be placed in this cell")
    if not placed.labels:
        return None
    return placed.q, placed.found, placed.labels, placed.T_base_tcp


def validation_plots_and_scene(
    cell: Any, robot: Any, q: np.ndarray, labels: Sequence[str], T_base_tcp: np.ndarray
) -> tuple[list, Scene | None]:
    """Joint plots and the 3D view of a job's solved positions ``q`` (K, 6) (file order), for the validate
    report; ``T_base_tcp`` (K, 4, 4) their TCP poses in the robot base."""
    from .report import joint_plots, singularity_plot

    if len(q) == 0:
        return [], None
    x = np.arange(len(q), dtype=float)
    lim = robot.limits
    plots = joint_plots(x, q, lim.lower, lim.upper, x_label="solved position (file order)")
    plots.append(
        singularity_plot(x, np.degrees(np.abs(q[:, 4])), math.degrees(cell.limits.singularity_margin),
                         "|B| wrist angle [deg]", "solved position (file order)", 1.0)
    )  # fmt: skip
    T_W_R = np.linalg.inv(cell.T_base_work)
    scene = cell_scene(cell, q, list(labels), waypoints_work=T_W_R @ T_base_tcp, robot=robot)
    return plots, scene


def now() -> str:
    """The report's time stamp (UTC, minutes)."""
    return _now()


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
            m = read_trimesh(obj.mesh, obj.mesh_unit_m)
        out.append(_trimesh_to_scene(obj.name, m, color, 1.0, obj.T_world_object))
    mesh_path = glass_mesh or cell.workpiece.mesh
    if mesh_path is not None:
        m = read_trimesh(mesh_path, cell.workpiece.mesh_unit_m)
        out.append(_trimesh_to_scene("glass", m, "#7fb2d9", 0.55, cell.workpiece.T_world_work))
    return out


def tool_mesh(cell: Any) -> SceneMesh | None:
    """The glue gun for the 3D view, in the flange frame (the cell's mesh, else the bundled gun)."""
    import trimesh

    if cell.tool.mesh is not None:
        m = read_trimesh(cell.tool.mesh, cell.tool.mesh_unit_m)
        return _trimesh_to_scene("glue gun", m, TOOL_COLOR, 1.0, np.eye(4))
    from .collision import Tool

    gun = Tool.glue_gun()
    parts = [read_trimesh(p, gun.scale) for p in (gun.body_mesh, gun.nozzle_mesh)]
    m = trimesh.util.concatenate(parts)
    return _trimesh_to_scene("glue gun", m, TOOL_COLOR, 1.0, gun.T_flange_tool)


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
    if robot is None:
        from .plan import robot_for_cell

        robot = robot_for_cell(cell)
    if q is None or len(q) == 0:  # no joint solution at all (an unreachable program): the home pose
        q, labels = HOME_Q[None], ["home"]
    q = np.asarray(q, dtype=float)
    T_FW = cell.workpiece.T_world_work
    beads = [(T_FW[:3, :3] @ np.asarray(b, dtype=float).T).T + T_FW[:3, 3] for b in beads_work]
    wps = None if waypoints_work is None else T_FW @ np.asarray(waypoints_work, dtype=float)
    return robot_scene(
        robot, q, cell.robot.T_world_base, cell.tool.T_flange_tcp, tool_mesh(cell), labels,
        cell_meshes(cell, glass_mesh), beads, wps,
    )  # fmt: skip


def view_cell(
    cell_path: str | os.PathLike[str] | None,
    out: Path,
    *,
    dxf: str | None = None,
    mesh: str | None = None,
    job: str | os.PathLike[str] | None = None,
) -> Path:
    """Write the 3D view of a cell to ``out``: the robot at home, or posed at a job's positions (those the
    cell can place: RECTAN in its user frame or the base frame), the glass and the bead path."""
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
        paths = read_bead_path(
            dxf=dxf, mesh=mesh, layer=cell.workpiece.bead_layer, mesh_units=cell.workpiece.mesh_unit_m
        )
        beads = [p.points for p in paths]
    else:
        notes.append("the cell names no DXF or glass mesh: no bead path shown")
    q, labels, title = None, ["home"], f"Cell {cell.name}"
    if job is not None:
        from .inform import parse_job
        from .plan import robot_for_cell
        from .validate import place_job_positions

        parsed = parse_job(require_file(job, "job file"))
        placed = place_job_positions(parsed, cell, robot_for_cell(cell), any_tool=True)
        title = f"Job {parsed.name} in cell {cell.name}"
        if placed.unplaced:
            notes.append(f"{len(placed.unplaced)} position(s) of the job cannot be placed in this cell")
        if not placed.found.any():
            notes.append(
                "no position of the job can be placed and reached in this cell: the robot is shown at home"
            )
        else:
            found = placed.found
            q, labels = placed.q[found], [lb for lb, ok in zip(placed.labels, found, strict=True) if ok]
            if not found.all():
                notes.append(f"{int((~found).sum())} position(s) unreachable with their RCONF are not shown")
    scene = cell_scene(cell, q, labels, beads_work=beads, glass_mesh=mesh)
    return write_report(ReportData(title, notes=notes, scene=scene), out, view_only=True)


# ---------------------------------------------------------------------------------------------- run
RUN_STAGES = ("cell", "recording", "CAD path", "skill transfer", "planning", "job", "report")
DEMO_STAGES = ("simulate inputs", *RUN_STAGES)


def _aggregate_checks(checks: Sequence[Any]) -> list[Check]:
    """One report check per check name: its worst instance (smallest margin), with pass counts."""
    out: list[Check] = []
    for name in dict.fromkeys(c.name for c in checks):
        cs = [c for c in checks if c.name == name]
        bad = [c for c in cs if not c.passed]
        worst = min(
            bad or cs, key=lambda c: (c.status != "failed", -math.inf if c.margin is None else c.margin)
        )
        count = f"{len(cs) - len(bad)}/{len(cs)} passed" if len(cs) > 1 else ""
        detail = "; ".join(x for x in (count, worst.detail) if x)
        out.append(dataclasses.replace(worst, detail=detail))
    return out


def _waypoint_of(where: str) -> float:
    import re

    m = re.search(r"(?:waypoint|segment) (\d+)", where)
    return float(m.group(1)) if m else math.nan


def _check_series(checks: Sequence[Any], names: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | None:
    pts = [(_waypoint_of(c.where), c.margin) for c in checks if c.name in names and c.margin is not None]
    pts = [(x, m) for x, m in pts if math.isfinite(x)]
    if not pts:
        return None
    a = np.asarray(sorted(pts), dtype=float)
    return a[:, 0], a[:, 1]


def demonstration_angles(demo: Any, tp: Any, cell: Any) -> list[tuple[np.ndarray, ...]]:
    """Raw demonstrated work/travel angles (rad) per bead, per sample, at the sample's arclength (m), for
    the report: composes the skill stage's registration, association and path-frame conventions.

    Returns
    -------
    list of (s (n,), work (n,), travel (n,), sample_index (n,)), one per demonstrated bead.
    """
    from . import frames, skill

    t = np.asarray(demo.t, dtype=float)
    q = np.asarray(demo.quaternion, dtype=float)
    good = np.isfinite(t) & np.isfinite(demo.position).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
    rows = np.flatnonzero(good)
    t, q = t[rows], q[rows]
    p_sensor = np.asarray(demo.position, dtype=float)[rows]
    R_src = frames.quat_to_matrix(q)
    p_src = p_sensor
    T_MT = cell.tracker.T_marker_tip
    if T_MT is not None:
        p_src = p_sensor + R_src @ T_MT[:3, 3]
        R_src = R_src @ T_MT[:3, :3]
    reg = tp.registration
    p_work = reg.tip_in_work(p_src, p_sensor)
    R_work = reg.T_work_source[:3, :3] @ R_src
    out = []
    dense = [dp for dp, _prof, _T in tp.profiles]
    paths = [dp.reversed() if info.reversed else dp for dp, info in zip(dense, tp.beads, strict=True)]
    for a in skill.associate(t, p_work, paths, min_speed=cell.process.min_bead_speed):
        dp = next(d for d, info in zip(dense, tp.beads, strict=True) if info.bead == a.bead)
        _, tt, nn = dp.at(a.s)
        R_P_T = np.swapaxes(skill.path_frames(tt, nn), 1, 2) @ R_work[a.sample_index]
        work, travel, _spin = skill.matrix_to_angles(R_P_T)
        out.append((a.s, work, travel, rows[a.sample_index]))
    return out


def build_report(
    title: str,
    cell: Any,
    demo: Any,
    beads: Sequence[Any],
    tp: Any,
    program: Any,
    fidelity: Any,
    facts: list,
    notes: list[str],
    robot: Any,
) -> ReportData:
    """Translate the stages' outputs into the report's plain data."""
    from .report import angle_plots, clearance_plot, joint_plots, singularity_plot, speed_plot
    from .report.model import Curve, Limit, Plot

    checks = _aggregate_checks(program.checks)
    raw = {}
    try:
        raw_list = demonstration_angles(demo, tp, cell)
    except Exception as exc:  # the plot is informative only; say why it is missing
        notes.append(f"raw demonstration angles not plotted: {exc}")
        raw_list = []
    if raw_list:
        raw = {
            "demonstration (raw)": tuple(np.concatenate([r[i] for r in raw_list]) for i in range(3)),
        }
    smooth = [(prof.s, prof.work, prof.travel, prof.speed) for _dp, prof, _T in tp.profiles]
    on_bead = np.array([k == "bead" for k in program.kind])
    s_prog = np.asarray(program.s, dtype=float)
    prog_angles = np.asarray(tp.angles, dtype=float)
    series = {
        **raw,
        "smoothed": tuple(np.concatenate([x[i] for x in smooth]) for i in range(3)) if smooth else None,
        "program": (s_prog[on_bead], prog_angles[on_bead, 0], prog_angles[on_bead, 1])
        if on_bead.any()
        else None,
    }
    plots = angle_plots(series)
    # Program speed: each MOVL's speed holds from its start waypoint to its end (a step profile).
    sp = np.asarray(program.speed, dtype=float)
    idx = np.flatnonzero(on_bead)
    step_s = np.repeat(s_prog[idx], 2)[1:-1] if len(idx) > 1 else s_prog[idx]
    step_v = np.repeat(sp[idx[1:]], 2) if len(idx) > 1 else sp[idx]
    plots.append(
        speed_plot(
            {
                "smoothed": (np.concatenate([x[0] for x in smooth]), np.concatenate([x[3] for x in smooth])) if smooth else None,
                "program": (step_s, step_v) if len(idx) > 1 else None,
            },
            v_max=cell.limits.max_tcp_speed,
        )
    )  # fmt: skip
    lim = robot.limits
    x_wp = np.arange(len(program.q), dtype=float)
    plots += joint_plots(x_wp, program.q, lim.lower, lim.upper, x_label="waypoint")
    clr = _check_series(program.checks, ("clearance", "collision"))
    plots.append(
        clearance_plot(None, None, None)
        if clr is None
        else Plot("Clearance beyond the required margin", "waypoint", "clearance margin [mm]",
                  [Curve("clearance margin", clr[0], clr[1] * 1e-3)], [Limit("required", 0.0, "lower")], y_scale=1e3)
    )  # fmt: skip
    B = np.degrees(np.abs(np.asarray(program.q, dtype=float)[:, 4])) if len(program.q) else None
    plots.append(
        singularity_plot(
            x_wp, B, math.degrees(cell.limits.singularity_margin), "|B| wrist angle [deg]", "waypoint", 1.0
        )
    )
    finite = np.isfinite(program.q).all(axis=1)
    labels = [tp.where(i) for i in range(len(program.q))]
    scene = cell_scene(
        cell, np.asarray(program.q)[finite], [lab for lab, ok in zip(labels, finite, strict=True) if ok],
        [b.points for b in beads], np.asarray(program.T_work_tcp)[finite], robot=robot,
    )  # fmt: skip
    notes = notes + list(tp.notes) + list(program.changes)
    failures = [c for c in program.checks if c.failed]
    return ReportData(title, checks, facts, notes, plots, scene, _now(), failures)


def _read_in_units(path: Path, override: str | None, expected: str | None) -> list:
    """The recording, its positions in ``override``, else checked against the cell's ``expected`` unit."""
    from .capture import read_recording

    if override is not None:
        return read_recording(path, units=override)
    demos = read_recording(path)
    if expected is None or demos[0].units == expected:
        return demos
    if demos[0].units_method == "declared":
        raise InputError(
            f"the recording declares its positions in {demos[0].units} ({demos[0].units_reason}) but the cell's "
            f"[tracker] units is {expected!r}: correct the cell, or pass --units to read it in another unit",
            path=path,
        )
    return read_recording(path, units=expected)


def _with_pivot_file(cell: Any) -> Any:
    """The cell with ``[tracker] pivot`` (a calibration JSON from ``calibrate pivot``) giving T_marker_tip."""
    import dataclasses

    from .calibrate import Calibration

    if cell.tracker.pivot is None:
        return cell
    T = Calibration.load(cell.tracker.pivot).T_marker_tip
    if T is None:
        raise InputError(
            "has no tip offset (T_marker_tip): run 'hp6glue calibrate pivot'", path=cell.tracker.pivot
        )
    return cell.replace(tracker=dataclasses.replace(cell.tracker, T_marker_tip=T))


def run_pipeline(
    recording: str | os.PathLike[str],
    cell_path: str | os.PathLike[str] | None,
    out_dir: Path,
    *,
    dxf: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    calibration: str | os.PathLike[str] | None = None,
    field_calibration: str | os.PathLike[str] | None = None,
    ground_truth: str | os.PathLike[str] | None = None,
    sensor: int | None = None,
    force: bool = False,
    progress: Progress | None = None,
    title: str | None = None,
    extra_facts: Sequence[tuple[str, str]] = (),
    units: str | None = None,
) -> Outcome:
    """The whole pipeline on a user's data: recording + CAD + cell -> job, report.html, summary.json.

    The job is written only when every check passes (or ``force``: then its comments list the failures).
    ``units`` (``run --units``) is the recording's position unit whatever the file or the cell say; else the
    cell's ``[tracker] units`` is the unit expected (a file that declares another one is refused); else the
    file's declaration, else the unit inferred from its ranges.
    """
    import dataclasses

    from . import inform, plan, skill
    from .cad import read_bead_path
    from .calibrate import Calibration
    from .cell import load_cell

    rec = require_file(recording, "recording")
    for p, what in (
        (cell_path, "cell file"),
        (dxf, "DXF"),
        (mesh, "glass mesh"),
        (calibration, "calibration"),
        (field_calibration, "tracker field calibration"),
    ):
        require_file(p, what)
    progress = progress or Progress(RUN_STAGES, enabled=False)
    notes: list[str] = []
    with progress.stage("cell"):
        cell = _with_pivot_file(load_cell(cell_path))  # before --calibration, which wins
        if field_calibration is not None:  # overrides the cell's [tracker] field_calibration
            cell = cell.replace(
                tracker=dataclasses.replace(cell.tracker, field_calibration=Path(field_calibration))
            )
        robot = plan.robot_for_cell(cell)
        cal = Calibration.load(calibration) if calibration is not None else None
        T_work_source = None
        if cal is not None:
            if cal.T_marker_tip is not None:
                cell = cell.replace(tracker=dataclasses.replace(cell.tracker, T_marker_tip=cal.T_marker_tip))
            T_work_source = cal.T_work_source
    with progress.stage("recording"):
        demos = _read_in_units(rec, units, cell.tracker.units)
        if sensor is not None:
            demos = [d for d in demos if d.sensor == sensor]
            if not demos:
                raise InputError(f"no sensor {sensor} in the recording", path=rec, field="--sensor")
        # The gun's sensor is the one that travels (a second sensor, if any, is a static reference).
        demo = max(demos, key=lambda d: float(np.nansum(np.linalg.norm(np.diff(d.position, axis=0), axis=1))))
        if len(demos) > 1:
            notes.append(f"sensor {demo.sensor} used (it moved the most of {len(demos)} sensors)")
        notes += [
            f"recording: {i.message} ({i.action})" for i in demo.issues if i.sensor in (None, demo.sensor)
        ]
        if demo.units_method != "declared":
            notes.append(f"recording units {demo.units}: {demo.units_reason}")
        prior = None
        if cell.tracker.field_calibration is not None:
            demo, T_work_source, prior = _apply_field_calibration(cell, demo, T_work_source, notes)
    with progress.stage("CAD path"):
        dxf = dxf or cell.workpiece.dxf
        mesh = mesh or cell.workpiece.mesh
        beads = read_bead_path(
            dxf=dxf, mesh=mesh, layer=cell.workpiece.bead_layer, mesh_units=cell.workpiece.mesh_unit_m
        )
    with progress.stage("skill transfer"):
        try:
            if prior is not None:
                # the registration refines the work piece's pose only within the field calibration's uncertainty
                tp = skill.transfer_skill(demo, beads, cell, None, registration_prior=prior)
            else:
                # the calibration itself (not only its pose): a saved registration carries its uncertainty along
                given = cal if cal is not None and cal.T_work_source is not None else T_work_source
                tp = skill.transfer_skill(demo, beads, cell, given)
        except ValidationError as exc:
            # The recording cannot be put on the CAD: bad input (exit 2), and the unit is the usual suspect.
            why = (
                "--units"
                if units
                else "the cell's [tracker] units"
                if cell.tracker.units
                else demo.units_reason
            )
            raise InputError(
                f"{exc} -- positions were read in {demo.units} ({why}); if that is not the recording's unit, "
                "set [tracker] units in the cell or pass --units",
                path=rec,
            ) from None
    with progress.stage("planning"):
        program = plan.plan_program(tp, cell, robot=robot)
    fidelity = None
    if ground_truth is not None:
        from . import frames
        from .capture.simulate import bead_line, load_ground_truth

        gt = load_ground_truth(ground_truth)
        R_true = frames.quat_to_matrix(gt.gun_quaternion)
        # Scored while the worker moves along the path (simulator phase 2), not in the start and end pauses.
        moving = np.asarray(gt.phase) == 2
        # speed: the worker's progress along the path (the hand's sideways wander is not laid by the robot)
        progress_speed = np.gradient(np.asarray(gt.s, dtype=float), np.asarray(gt.t, dtype=float))
        fidelity = plan.score_fidelity(program, gt.tip_position, R_true, progress_speed, moving,
                                       T_work_source_true=np.linalg.inv(gt.T_source_work), robot=robot,
                                       true_path_work=bead_line(gt))  # fmt: skip
    job_path, extra_jobs = None, []
    with progress.stage("job"):
        name = cell.controller.job_name
        unwritable = None
        if program.passed or force:
            # Files written, main job last (parts called from it when the program exceeds the controller's
            # points per job).
            try:
                written = inform.save_program(program, out_dir / f"{name}.JBI", force=force, name=name)
            except (UnreachableError, ValidationError) as exc:
                # Not even --force writes a job without joint solutions: the report and summary say why.
                unwritable = f"no job written although --force was given: {exc}"
            else:
                job_path, extra_jobs = written[-1], written[:-1]
                if not program.passed:
                    notes.append(
                        f"the job was written although {len(program.failures)} checks failed (--force)"
                    )
        if job_path is None:
            notes.append(
                unwritable or "no job written: the program fails checks (see above); --force writes it anyway"
            )
            stale = out_dir / f"{name}.JBI"
            if stale.exists():
                # A job left from an earlier run must not pass for this program's: set it aside.
                aside = stale.with_name(stale.name + ".previous")
                os.replace(stale, aside)
                notes.append(
                    f"an earlier {stale.name} in {out_dir} was renamed {aside.name}: it is not this program"
                )
    facts = [
        ("recording", f"{rec} ({demo.format}, sensor {demo.sensor}, {len(demo.t)} samples at {demo.rate_hz:g} Hz)"),
        ("cell", str(cell.path or "bundled example cell")),
        ("beads", ", ".join(f"{b.length * 1e3:.0f} mm" + (" closed" if b.closed else "") for b in beads)),
        ("waypoints", str(len(program))),
        ("registration", f"{tp.registration.method}, lateral residual {tp.registration.residual_xy_rms * 1e3:.2f} mm RMS"),
        ("registration uncertainty", tp.registration.describe()),
        ("job", str(job_path) if job_path else "not written"),
        *extra_facts,
    ]  # fmt: skip
    if fidelity is not None:
        facts.append(("fidelity (vs ground truth)",
                      f"position max {fidelity.position_max_mm:.3f} mm, orientation RMS {fidelity.orientation_rms_deg:.2f} deg "
                      f"/ max {fidelity.orientation_max_deg:.2f} deg (nozzle axis {fidelity.extra.get('axis_rms_deg', math.nan):.2f} "
                      f"/ {fidelity.extra.get('axis_max_deg', math.nan):.2f} deg), speed RMS {fidelity.speed_rms_pct:.2f} %, "
                      f"registration {fidelity.extra.get('registration_mm', math.nan):.2f} mm / "
                      f"{fidelity.extra.get('registration_deg', math.nan):.2f} deg"))  # fmt: skip
    with progress.stage("report"):
        data = build_report(title or f"Gluing job {cell.controller.job_name}", cell, demo, beads, tp, program,
                            fidelity, facts, notes, robot)  # fmt: skip
        if cell.tracker.field_calibration is not None:
            data.plots.extend(field_plots(cell.tracker.field_calibration))
        outcome = Outcome(data, job=job_path, extra_jobs=extra_jobs, fidelity=fidelity,
                          facts={"command": "run", "waypoints": len(program), "planning_timings_s": program.timings,
                                 "stage_timings_s": progress.timings,
                                 "registration": tp.registration.summary()})  # fmt: skip
        if tp.registration.method == "automatic":
            # reusable as the calibration of later demonstrations in the same cell (--calibration)
            saved = out_dir / "registration.json"
            out_dir.mkdir(parents=True, exist_ok=True)
            tp.registration.to_calibration(cell.tracker.T_marker_tip).save(saved)
            outcome.facts["registration_file"] = str(saved)
        write_outputs(outcome, out_dir)
        from .report import write_report

        write_report(data, out_dir / "view.html", view_only=True)
    return outcome


def _apply_field_calibration(
    cell: Any, demo: Any, T_work_source: Any, notes: list[str]
) -> tuple[Any, Any, Any]:
    """Every sample corrected by the cell's robot-measured field calibration, before anything else; its
    T_base_source gives T_work_source (unless a touch-up registration was given) and the registration's prior
    (None when a touch-up registration was given)."""
    from .calibrate.tracker import FieldCalibration, cell_fingerprint

    path = cell.tracker.field_calibration
    fcal = FieldCalibration.load(path)
    fp = fcal.cell.get("fingerprint")
    if fp is not None and fp != cell_fingerprint(cell):
        raise InputError(f"the field calibration was made in cell {fcal.cell.get('name')!r} with another robot, "
                         "tool or work piece pose: calibrate again in this cell", path=path)  # fmt: skip
    demo, outside = fcal.correct_demonstration(demo)
    notes.append(f"tracker field calibration {path.name}: every sample corrected; T_base_source +- "
                 f"{fcal.sigma_translation * 1e3:.2f} mm / {math.degrees(fcal.sigma_rotation):.3f} deg")  # fmt: skip
    if outside:
        notes.append(
            f"{outside} samples lay outside the calibrated volume: their correction is held at its edge"
        )
    if T_work_source is not None:
        return demo, T_work_source, None
    return demo, fcal.T_work_source(cell), fcal.registration_prior(cell)


def field_plots(path: str | os.PathLike[str]) -> list[Any]:
    """The tracker field before and after the field calibration: the held-out poses' position and orientation
    errors against the sensor's distance from the source."""
    from .calibrate.tracker import FieldCalibration
    from .report.model import Curve, Plot

    tab = FieldCalibration.load(path).report.get("held_out_table")
    if not tab:
        return []
    d = np.asarray(tab["distance_m"])
    cap = "held-out calibration poses (not used in the fit), robot pose against the tracker"
    return [
        Plot("Tracker field: position error before / after the calibration", "sensor distance from the source [mm]",
             "position error [mm]", [Curve("before", d, np.asarray(tab["before_mm"]) * 1e-3, "dotted"),
                                     Curve("after", d, np.asarray(tab["after_mm"]) * 1e-3)],
             x_scale=1e3, y_scale=1e3, caption=cap),
        Plot("Tracker field: orientation error before / after the calibration", "sensor distance from the source [mm]",
             "orientation error [deg]", [Curve("before", d, np.radians(tab["before_deg"]), "dotted"),
                                         Curve("after", d, np.radians(tab["after_deg"]))],
             x_scale=1e3, y_scale=180 / math.pi, caption=cap),
    ]  # fmt: skip


# ---------------------------------------------------------------------------------------------- demo
#: Where the demo's tracker source really stands, relative to the cell's nominal source pose: a few cm
#: and degrees off, as on a real bench, so the automatic registration has something to find.
DEMO_SOURCE_ERROR = ((0.02, -0.015, 0.01), (0.0, 0.0, 3.0))  # m, deg (rx, ry, rz)


def prepare_demo_inputs(in_dir: Path, seed: int = 1, field: bool = True) -> dict[str, Path]:
    """Simulate the bundled example's inputs into ``in_dir``: a pivot-calibration recording and its
    calibration, and a worker's LIBERTY recording on the example window (with the ground truth).

    With ``field`` the tracker has a static field distortion (hp6glue.sim.field) and white noise, and the robot
    measures it first: a simulated run of CALIB.JBI, solved into ``field_calibration``.

    Returns the files: ``pivot``, ``calibration``, ``recording``, ``truth`` (and ``field_calibration``).
    """
    from .cad import read_bead_path
    from .calibrate import Calibration, pivot_calibration
    from .capture import read_recording
    from .capture.simulate import TrackerModel, default_T_marker_tip, simulate_demonstration, simulate_pivot
    from .capture.writers import write_binary
    from .cell import load_cell, pose_matrix

    cell = load_cell(None)
    in_dir.mkdir(parents=True, exist_ok=True)
    # 1. Pivot calibration of the gun's tracker sensor, as a worker does before demonstrating.
    T_MT = default_T_marker_tip()
    pivot_file = in_dir / "pivot.bin"
    write_binary(pivot_file, simulate_pivot(T_MT, seed=seed))
    pivot_demo = read_recording(pivot_file)[0]
    res = pivot_calibration(pivot_demo.transforms()[pivot_demo.valid])
    # Pivoting finds the tip offset but cannot see the sensor's rotation on the gun: that comes from the
    # sensor bracket's drawing (a design value of the gun, like the TCP's rotation on the flange).
    cal = Calibration(
        T_marker_tip=res.T_marker_tip(R_marker_tip=T_MT[:3, :3]),
        pivot={"sensor": pivot_demo.sensor, **res.to_dict()},
        notes=["tip offset from pivot calibration; sensor rotation on the gun from the bracket's drawing"],
    )
    cal_file = in_dir / "calibration.json"
    cal.save(cal_file)
    # 2. The worker's demonstration on the example window, recorded by the tracker (binary stream).
    beads = read_bead_path(dxf=cell.workpiece.dxf, mesh=cell.workpiece.mesh, layer=cell.workpiece.bead_layer,
                           mesh_units=cell.workpiece.mesh_unit_m)  # fmt: skip
    bead = beads[0]
    (dx, dy, dz), rpy = DEMO_SOURCE_ERROR
    T_FS = cell.tracker.T_world_source @ pose_matrix([dx, dy, dz], np.radians(rpy))
    T_SW = np.linalg.inv(T_FS) @ cell.workpiece.T_world_work
    out = {"pivot": pivot_file, "calibration": cal_file}
    kwargs = {}
    if field:  # the robot measures the tracker first, in the same world (source pose and field)
        T_BS = np.linalg.inv(cell.robot.T_world_base) @ T_FS
        out["field_calibration"], kwargs["field"] = _demo_field_calibration(cell, in_dir, T_BS, seed)
        kwargs["tracker"] = TrackerModel.noise_only()
    sim = simulate_demonstration(bead.points, bead.normals, closed=bead.closed, seed=seed, T_source_work=T_SW,
                                 T_marker_tip=T_MT, **kwargs)  # fmt: skip
    files = sim.write(in_dir, formats=("bin",), stem="demonstration")
    return {**out, "recording": files["bin"], "truth": files["truth_json"]}


def _demo_field_calibration(
    cell: Any, in_dir: Path, T_base_source: np.ndarray, seed: int
) -> tuple[Path, Any]:
    """Plan CALIB.JBI, simulate its run through a random field (the sensor's mount a few mm / deg off its
    nominal) and solve it: (tracker-cal.json, the true field)."""
    from .calibrate.tracker import solve_tracker_field
    from .calibrate.tracker_plan import load_poses, plan_tracker_calibration
    from .capture import read_recording
    from .capture.writers import write_binary
    from .cell import pose_matrix
    from .sim.field import draw_field
    from .sim.robot_run import simulate_calibration_run

    r = plan_tracker_calibration(cell, in_dir / "calibration-run", seed=seed)
    poses = load_poses(r["poses"])
    rng = np.random.default_rng(90_000 + seed)
    T_fs = np.asarray(poses["T_flange_sensor_nominal"]) @ pose_matrix(
        rng.normal(0, 0.002, 3), np.radians(rng.normal(0, 1, 3))
    )
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]])
    f = draw_field(rng, (np.linalg.inv(T_base_source) @ T_bf @ T_fs)[:, :3, 3])
    rec, _truth = simulate_calibration_run(r["job"], cell, T_base_source=T_base_source, T_flange_sensor=T_fs,
                                           field=f, seed=seed)  # fmt: skip
    write_binary(in_dir / "calibration-run" / "calibration.bin", rec)
    demo = read_recording(in_dir / "calibration-run" / "calibration.bin")[0]
    path = in_dir / "tracker-cal.json"
    solve_tracker_field(demo, poses, cell).save(path)
    return path, f


def run_demo(out_dir: Path, progress: Progress | None = None, seed: int = 1) -> Outcome:
    """``hp6glue demo``: the whole pipeline on the bundled example (simulated inputs in ``out_dir/input``)."""
    progress = progress or Progress(DEMO_STAGES, enabled=False)
    with progress.stage("simulate inputs"):
        inputs = prepare_demo_inputs(out_dir / "input", seed=seed)
    fcal = inputs.get("field_calibration")
    outcome = run_pipeline(
        inputs["recording"], None, out_dir, calibration=inputs["calibration"], ground_truth=inputs["truth"],
        field_calibration=fcal, progress=progress, title="hp6glue demo: the example rear side window",
        extra_facts=[("inputs", f"simulated pivot calibration, {'robot-measured tracker field, ' if fcal else ''}"
                                f"demonstration in {out_dir / 'input'} (seed {seed})")],
    )  # fmt: skip
    if fcal is not None:  # the same demonstration without the field calibration, for comparison
        plain = run_pipeline(inputs["recording"], None, out_dir / "without-field-calibration",
                             calibration=inputs["calibration"], ground_truth=inputs["truth"],
                             title="hp6glue demo without the tracker field calibration")  # fmt: skip
        outcome.facts["fidelity_without_field_calibration"] = (
            plain.fidelity.to_json() if plain.fidelity else None
        )
        outcome.facts["field_calibration"] = str(fcal)
        outcome.facts["field_calibration_note"] = (
            "with the field calibration, registration_mm/deg compare T_work_source in the calibration's gauge (the "
            "tracker's mean error over the calibrated volume belongs to the source pose) with the physical source "
            "pose: a difference of the gauge, not an error of the gun's path")  # fmt: skip
    outcome.facts["command"] = "demo"
    outcome.facts["inputs"] = {k: str(v) for k, v in inputs.items()}
    write_outputs(outcome, out_dir)
    return outcome

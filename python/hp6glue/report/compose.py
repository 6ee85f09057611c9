"""The report's data gathered from every stage: checks aggregated per name, the angle, speed, joint, clearance
and singularity plots, the tracker-field plots and the 3D scene, as the report's plain
:class:`~hp6glue.report.model.ReportData` (rendering is :mod:`hp6glue.report.html`'s)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .cell_view import cell_scene
from .model import Check, Curve, Limit, Plot, ReportData, Scene
from .plots import angle_plots, clearance_plot, joint_plots, singularity_plot, speed_plot

if TYPE_CHECKING:
    from ..cad import BeadPath
    from ..capture import Demonstration
    from ..cell import Cell
    from ..fidelity import Fidelity
    from ..plan import RobotProgram
    from ..robot import Robot
    from ..skill import ToolPath

__all__ = ["build_report", "demonstration_angles", "field_plots", "now", "validation_plots_and_scene"]


def now() -> str:
    """The report's time stamp (UTC, minutes)."""
    import datetime as _dt

    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def _aggregate_checks(checks: Sequence[Check]) -> list[Check]:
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


def _check_series(checks: Sequence[Check], names: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | None:
    pts = [(_waypoint_of(c.where), c.margin) for c in checks if c.name in names and c.margin is not None]
    pts = [(x, m) for x, m in pts if math.isfinite(x)]
    if not pts:
        return None
    a = np.asarray(sorted(pts), dtype=float)
    return a[:, 0], a[:, 1]


def demonstration_angles(
    demo: Demonstration, tp: ToolPath, cell: Cell
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Raw demonstrated work/travel angles (rad) per bead, per sample, at the sample's arclength (m), for
    the report: composes the skill stage's registration, association and path-frame conventions.

    Returns
    -------
    list of (s (n,), work (n,), travel (n,), sample_index (n,)), one per demonstrated bead.
    """
    from .. import frames, skill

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


_Series = tuple[np.ndarray, np.ndarray, np.ndarray]


def _angle_series(
    demo: Demonstration, tp: ToolPath, cell: Cell, program: RobotProgram, notes: list[str]
) -> dict[str, _Series | None]:
    """Work and travel angles against arclength: raw demonstration, smoothed profile, program."""
    series: dict[str, _Series | None] = {}
    try:
        raw_list = demonstration_angles(demo, tp, cell)
    except Exception as exc:  # the plot is informative only; say why it is missing
        notes.append(f"raw demonstration angles not plotted: {exc}")
        raw_list = []
    if raw_list:
        c = [np.concatenate([r[i] for r in raw_list]) for i in range(3)]
        series["demonstration (raw)"] = (c[0], c[1], c[2])
    smooth = [(prof.s, prof.work, prof.travel) for _dp, prof, _T in tp.profiles]
    sm = [np.concatenate([x[i] for x in smooth]) for i in range(3)] if smooth else None
    series["smoothed"] = None if sm is None else (sm[0], sm[1], sm[2])
    on_bead = np.array([k == "bead" for k in program.kind])
    s_prog = np.asarray(program.s, dtype=float)
    prog_angles = np.asarray(tp.angles, dtype=float)
    series["program"] = (
        (s_prog[on_bead], prog_angles[on_bead, 0], prog_angles[on_bead, 1]) if on_bead.any() else None
    )
    return series


def build_report(
    title: str,
    cell: Cell,
    demo: Demonstration,
    beads: Sequence[BeadPath],
    tp: ToolPath,
    program: RobotProgram,
    fidelity: Fidelity | None,
    facts: list[tuple[str, str]],
    notes: list[str],
    robot: Robot,
) -> ReportData:
    """Translate the stages' outputs into the report's plain data."""
    checks = _aggregate_checks(program.checks)
    series = _angle_series(demo, tp, cell, program, notes)
    s_prog = np.asarray(program.s, dtype=float)
    on_bead = np.array([k == "bead" for k in program.kind])
    smooth = [(prof.s, prof.work, prof.travel, prof.speed) for _dp, prof, _T in tp.profiles]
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
    plots += joint_plots(x_wp, program.q, lim.lower.tolist(), lim.upper.tolist(), x_label="waypoint")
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
    shown = [labels[int(i)] for i in np.flatnonzero(finite)]
    scene = cell_scene(
        cell, np.asarray(program.q)[finite], shown,
        [b.points for b in beads], np.asarray(program.T_work_tcp)[finite], robot=robot,
    )  # fmt: skip
    notes = notes + list(tp.notes) + list(program.changes)
    failures = [c for c in program.checks if c.failed]
    return ReportData(title, checks, facts, notes, plots, scene, now(), failures)


def validation_plots_and_scene(
    cell: Cell, robot: Robot, q: np.ndarray, labels: Sequence[str], T_base_tcp: np.ndarray
) -> tuple[list, Scene | None]:
    """Joint plots and the 3D view of a job's solved positions ``q`` (K, 6) (file order), for the validate
    report; ``T_base_tcp`` (K, 4, 4) their TCP poses in the robot base."""
    if len(q) == 0:
        return [], None
    x = np.arange(len(q), dtype=float)
    lim = robot.limits
    plots = joint_plots(x, q, lim.lower.tolist(), lim.upper.tolist(), x_label="solved position (file order)")
    plots.append(
        singularity_plot(x, np.degrees(np.abs(q[:, 4])), math.degrees(cell.limits.singularity_margin),
                         "|B| wrist angle [deg]", "solved position (file order)", 1.0)
    )  # fmt: skip
    T_W_R = np.linalg.inv(cell.T_base_work)
    scene = cell_scene(cell, q, list(labels), waypoints_work=T_W_R @ T_base_tcp, robot=robot)
    return plots, scene


def field_plots(path: str | os.PathLike[str]) -> list[Plot]:
    """The tracker field before and after the field calibration: the held-out poses' position and orientation
    errors against the sensor's distance from the source."""
    from ..calibrate.tracker import FieldCalibration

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

"""``plan_program``: a tool path + the cell -> a checked :class:`~hp6glue.plan.model.RobotProgram`, in steps:
path IK of the waypoints (the free spin only where needed), the per-waypoint checks, the motions (speeds and
a dense MOVL interpolation solved again between the waypoints), collisions, the executed path against the
CAD path, and the registration's uncertainty."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..checks import Check
from ..collision import Scene
from ..motion import interpolate_movl, spin_about_tool_z
from ..robot import Robot
from .checks import (
    TINY,
    joint_limit_distance,
    joint_speed_margin_pct,
    joint_speed_ratio,
    margin_check,
    wrist_singularity_distance,
)
from .collision_checks import collision_checks
from .ik import IkResult, path_ik
from .model import MOVJ, MOVL, Motions, RobotProgram, where_segment
from .path_checks import path_checks
from .setup import build_scene, robot_for_cell

if TYPE_CHECKING:
    from ..cell import Adjustments, Cell
    from ..skill import Registration, ToolPath

__all__ = ["plan_program", "replan"]

Array = NDArray[np.float64]

#: Spin (rad) below which planning counts a waypoint's spin as the demonstrated one.
SPIN_UNCHANGED = 1e-9
#: Position step (m) at which MOVL segments are interpolated for the checks between waypoints.
INTERPOLATION_STEP = 0.002


@dataclass
class _Plan:
    """What the steps of :func:`plan_program` hand on: the inputs, the solutions so far and the records."""

    tp: ToolPath
    cell: Cell
    robot: Robot
    T_base: Array
    checks: list[Check] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def _motions(tp: ToolPath) -> tuple[str, ...]:
    """MOVJ to each approach point (free travel), MOVL everywhere else."""
    return tuple(MOVJ if k == "approach" else MOVL for k in tp.kind)


def _registration_check(reg: Registration) -> Check | None:
    """How far the registration's uncertainty could tilt the nozzle axis (``skill.Registration.flag_margin``),
    against its bound: an ill-conditioned registration fails here rather than passing silently (None: not
    assessed)."""
    u = getattr(reg, "axis_uncertainty", math.nan)
    if not math.isfinite(u):
        return None
    return margin_check("registration", math.degrees(reg.flag_margin), "deg", "program", reg.describe())


def _waypoint_ik(p: _Plan) -> tuple[IkResult, Array]:
    """Path IK of the waypoints: the demonstrated spin first; the free spin only where needed, within the
    configured range (what changed is recorded, and a spin an adjustment fixed fails)."""
    tp, lim = p.tp, p.cell.limits
    ik = path_ik(p.robot, p.T_base, p.cell, 0.0)
    spin_used = np.zeros(len(tp))
    if ik.ok.all() or lim.spin_range <= 0:
        return ik, spin_used
    ik2 = path_ik(p.robot, p.T_base, p.cell, lim.spin_range)
    if not (ik2.ok.sum() > ik.ok.sum() or (ik2.ok.all() and not ik.ok.all())):
        return ik, spin_used
    spin_used = np.where(np.isfinite(ik2.spin), ik2.spin, 0.0)
    changed = np.flatnonzero(np.abs(spin_used) > SPIN_UNCHANGED)
    if len(changed):
        p.changes.append(
            f"spin about the nozzle changed at {len(changed)} waypoint(s) "
            f"({tp.where(int(changed[0]))} .. {tp.where(int(changed[-1]))}), by up to "
            f"{np.rad2deg(np.abs(spin_used).max()):.1f} deg, to stay reachable: {ik2.message or 'ok'}"
        )
    for k in changed[~tp.spin_free[changed]]:
        p.checks.append(margin_check("spin_override", -abs(math.degrees(spin_used[k])), "deg", tp.where(int(k)),
                                     "the spin is fixed by an adjustment here but the path needs another"))  # fmt: skip
    return ik2, spin_used


def _waypoint_checks(p: _Plan, ik: IkResult) -> None:
    """Reach, joint limits and the wrist singularity at every waypoint."""
    tp, lim, robot = p.tp, p.cell.limits, p.robot
    q = ik.q
    jl = robot.limits
    dl, jj = joint_limit_distance(np.nan_to_num(q), jl.lower, jl.upper, lim.joint_limit_margin)
    sing = wrist_singularity_distance(np.nan_to_num(q[:, 4]), lim.singularity_margin)
    for k in range(len(tp)):
        where = tp.where(k)
        if not ik.ok[k]:
            why = ik.status[k] if k < len(ik.status) else "no solution"
            p.checks.append(
                Check.result("reach", False, where=where, detail=f"{why}; {ik.message}".strip("; "))
            )
            continue
        p.checks.append(Check.result("reach", True, where=where))
        p.checks.append(margin_check("joint_limits", math.degrees(dl[k]), "deg", where,
                                     f"joint {robot.joint_names[int(jj[k])]}"))  # fmt: skip
        p.checks.append(margin_check("singularity", math.degrees(sing[k]), "deg", where,
                                     f"B = {math.degrees(q[k, 4]):.1f} deg"))  # fmt: skip


def _configuration(p: _Plan, q: Array, good: NDArray[np.bool_]) -> NDArray[np.int8]:
    """The RCONF of every solution (-1 where unknown), and one configuration along the beads."""
    tp = p.tp
    rconf = np.full((len(tp), 6), -1, dtype=np.int8)
    if good.any() and hasattr(p.robot, "rconf"):
        rconf[good] = np.asarray(p.robot.rconf(q[good]), dtype=np.int8)
        bead_rows = [k for k in range(len(tp)) if good[k] and tp.kind[k] != "approach"]
        if bead_rows:
            flags = {tuple(rconf[k, :3].tolist()) for k in bead_rows}
            p.checks.append(Check.result("configuration", len(flags) == 1, where="program",
                                         detail=f"RCONF {sorted(flags)}"))  # fmt: skip
    return rconf


def _speed_checks(
    p: _Plan, motion: tuple[str, ...], speed: Array, T_cmd: Array, q: Array, good: NDArray[np.bool_]
) -> None:
    """Every MOVL's TCP speed against the controller's range, and the joint speeds and steps it needs."""
    tp, lim, cc = p.tp, p.cell.limits, p.cell.controller
    vel = p.robot.limits.velocity * lim.joint_speed_override
    for k in range(1, len(tp)):
        if motion[k] != MOVL:
            continue
        v = float(speed[k])
        where = where_segment(tp, k - 1)
        p.checks.append(margin_check("tcp_speed", min(v - cc.v_min, cc.v_max - v) * 1e3, "mm/s", where,
                                     f"V = {v * 1e3:.1f} mm/s"))  # fmt: skip
        if not (good[k] and good[k - 1]):
            continue
        dur = float(np.linalg.norm(T_cmd[k, :3, 3] - T_cmd[k - 1, :3, 3])) / max(v, TINY)
        dq = np.abs(q[k] - q[k - 1])
        # a short segment with a big rotation: the controller limits by the joint speed anyway,
        # but the demonstrated speed would not be met there
        ratio, j = joint_speed_ratio(dq, dur, vel)
        p.checks.append(margin_check("joint_speed", joint_speed_margin_pct(ratio), "%", where,
                                     f"joint {p.robot.joint_names[j]} at {math.degrees(dq[j] / max(dur, TINY)):.0f} deg/s"))  # fmt: skip
        p.checks.append(
            margin_check("joint_step", math.degrees(lim.max_joint_step - float(dq.max())), "deg", where)
        )


def _movl_runs(motion: tuple[str, ...]) -> list[tuple[int, int]]:
    """Every stretch (first, last waypoint) of consecutive MOVL moves."""
    runs, k, M = [], 0, len(motion)
    while k < M - 1:
        if motion[k + 1] == MOVL:
            a = k
            while k < M - 1 and motion[k + 1] == MOVL:
                k += 1
            runs.append((a, k))
        else:
            k += 1
    return runs


def _between_waypoints(
    p: _Plan, motion: tuple[str, ...], T_cmd: Array, q: Array, good: NDArray[np.bool_], step: float
) -> tuple[list[Array], list[NDArray[np.intp]]]:
    """Every MOVL stretch densely interpolated as the controller moves and solved again: reach, the wrist
    singularity and joint limits between the waypoints. Returns the solved states and their segments."""
    tp, lim, jl = p.tp, p.cell.limits, p.robot.limits
    dense_q, dense_seg = [], []
    for a, b in _movl_runs(motion):
        if not good[a : b + 1].all():
            continue
        Ti, seg = interpolate_movl(T_cmd[a : b + 1], step=step)
        seg = seg + a
        r = path_ik(p.robot, Ti, p.cell, 0.0, q_start=q[a])
        bad = np.flatnonzero(~r.ok)
        if len(bad):
            p.checks.append(Check.result("reach", False, where=where_segment(tp, int(seg[bad[0]])),
                                         detail=f"between the waypoints: {r.status[bad[0]]}; {r.message}".strip("; ")))  # fmt: skip
        okd = r.ok & np.isfinite(r.q).all(axis=1)
        sing = wrist_singularity_distance(r.q[:, 4], lim.singularity_margin)
        dl, _ = joint_limit_distance(np.nan_to_num(r.q), jl.lower, jl.upper, lim.joint_limit_margin)
        for kk in np.unique(seg):
            msk = (seg == kk) & okd
            if not msk.any():
                continue
            for name, m in (("singularity", float(sing[msk].min())), ("joint_limits", float(dl[msk].min()))):
                if m < 0:
                    p.checks.append(margin_check(name, math.degrees(m), "deg", where_segment(tp, int(kk)),
                                                 "between the waypoints"))  # fmt: skip
        dense_q.append(r.q[okd])
        dense_seg.append(seg[okd])
    return dense_q, dense_seg


def _timed(p: _Plan, name: str, t0: float) -> float:
    now = time.perf_counter()
    p.timings[name] = now - t0
    return now


def plan_program(
    tool_path: ToolPath,
    cell: Cell,
    *,
    robot: Robot | None = None,
    scene: Scene | None = None,
    check_collisions: bool = True,
    interpolation_step: float = INTERPOLATION_STEP,
) -> RobotProgram:
    """Tool path + cell -> a checked robot program.

    Parameters
    ----------
    tool_path : hp6glue.skill.ToolPath
    cell : hp6glue.cell.Cell
    robot : hp6glue.Robot, optional
        Default: :func:`~hp6glue.plan.setup.robot_for_cell`.
    scene : hp6glue.collision.Scene, optional
        Default: :func:`~hp6glue.plan.setup.build_scene` (reuse one across re-plans to save its build time).
    check_collisions : bool
        False skips the collision and clearance checks (recorded as not done).
    interpolation_step : float
        Position step (m) at which MOVL segments are interpolated for the checks between waypoints.

    Returns
    -------
    RobotProgram
        Always returned, also when checks fail (see ``program.passed`` / ``program.failures``).
    """
    t0 = time.perf_counter()
    tp = tool_path
    p = _Plan(tp, cell, robot or robot_for_cell(cell), cell.T_base_work @ tp.T_work_tcp)
    ik, spin_used = _waypoint_ik(p)
    T_cmd, q = spin_about_tool_z(p.T_base, spin_used), ik.q
    t = _timed(p, "path_ik", t0)
    _waypoint_checks(p, ik)
    good = ik.ok & np.isfinite(q).all(axis=1)
    rconf = _configuration(p, q, good)
    t = _timed(p, "waypoint_checks", t)
    motion = _motions(tp)
    speed = np.where(np.array([m == MOVL for m in motion]), tp.speed, np.nan)
    vj = np.where(np.array([m == MOVJ for m in motion]), cell.controller.vj_travel_pct, np.nan)
    _speed_checks(p, motion, speed, T_cmd, q, good)
    dense_q, dense_seg = _between_waypoints(p, motion, T_cmd, q, good, interpolation_step)
    t = _timed(p, "interpolation", t)
    if check_collisions:
        scene = scene if scene is not None else build_scene(cell, p.robot)[0]
        p.checks += collision_checks(scene, cell, tp, Motions(motion, q, good, dense_q, dense_seg))
    else:
        p.checks.append(
            Check.skipped("collision", "collision checks were switched off (check_collisions=False)")
        )
    t = _timed(p, "collision", t)
    if good.any():  # the TCP path as executed (FK of the joints, interpolated as MOVL) against the CAD path
        T_fk = np.full_like(T_cmd, np.nan)
        T_fk[good] = p.robot.fk(q[good]) @ cell.tool.T_flange_tcp
        p.checks += path_checks(tp, cell, T_fk, good, spin_used)
    _timed(p, "path_checks", t)
    reg_check = _registration_check(tp.registration)
    if reg_check is not None:
        p.checks.append(reg_check)
    _timed(p, "total", t0)
    return RobotProgram(
        q=q, T_base_tcp=T_cmd, T_work_tcp=np.linalg.inv(cell.T_base_work) @ T_cmd, motion=motion, speed=speed,
        vj_pct=vj, rconf=rconf, spin=spin_used, kind=tp.kind, bead=tp.bead, s=tp.s, events=tp.events,
        checks=tuple(p.checks), changes=tuple(p.changes), timings=p.timings, tool_path=tp, cell=cell,
    )  # fmt: skip


def replan(
    program_or_tool_path: RobotProgram | ToolPath,
    cell: Cell,
    adjustments: Adjustments | None = None,
    *,
    robot: Robot | None = None,
    scene: Scene | None = None,
    check_collisions: bool = True,
    interpolation_step: float = INTERPOLATION_STEP,
) -> RobotProgram:
    """Re-plan with other adjustments (the paper's simulate-and-adjust loop).

    Angle and speed adjustments act on the demonstrated profile, so they need the skill stage again:
    pass the demonstration through :func:`hp6glue.skill.transfer_skill` with ``cell.with_adjustments(...)``
    for those. This function re-plans an existing tool path with a cell whose limits or spin range changed.
    """
    tp = (
        program_or_tool_path.tool_path
        if isinstance(program_or_tool_path, RobotProgram)
        else program_or_tool_path
    )
    if adjustments is not None:
        cell = cell.with_adjustments(adjustments)
    return plan_program(tp, cell, robot=robot, scene=scene, check_collisions=check_collisions,
                        interpolation_step=interpolation_step)  # fmt: skip

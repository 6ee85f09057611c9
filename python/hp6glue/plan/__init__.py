"""Planning: a :class:`~hp6glue.skill.ToolPath` + the cell -> a validated :class:`RobotProgram`.

What it does (each result recorded as a :class:`Check` with its margin, per waypoint and per segment):

- path IK of every waypoint on one configuration (the kinematics stage's ``Robot.path_ik``), using the free
  spin about the round nozzle's axis within the configured range only when the demonstrated spin is not
  feasible, and reporting what it changed;
- the motions as the controller executes them: MOVL is linear in Cartesian space (position linear, the
  orientation slerped in proportion), so every MOVL segment is densely interpolated and solved again, to
  catch a singularity, a joint limit or a configuration change *between* waypoints, and to check collisions
  continuously (the collision stage's ``Scene.check_path``); MOVJ moves are joint-linear;
- joint speeds needed for the demonstrated TCP speeds against the (overridden) limits; singularity and
  joint-limit margins; clearance to the environment and the nozzle's stand-off over the glass; the TCP path
  (FK of the joint solutions, interpolated as MOVL) against the CAD path.

A program with a failing check is never written as a job unless forced (:func:`write_program`), and then
the job's comments list the failures. :func:`replan` re-plans a tool path with other adjustments.
:func:`score_fidelity` scores a program against a demonstration's ground truth.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from .checks import Check
from .errors import UnreachableError, ValidationError

__all__ = [
    "Check",
    "Fidelity",
    "RobotProgram",
    "build_scene",
    "interpolate_movl",
    "plan_program",
    "program_to_job",
    "replan",
    "robot_for_cell",
    "score_fidelity",
    "write_program",
]

Array = NDArray[np.float64]

MOVJ = "MOVJ"
MOVL = "MOVL"


@dataclass(frozen=True)
class RobotProgram:
    """Joint solutions and motions of one gluing program, with every check.

    Attributes
    ----------
    q : ndarray (M, 6)
        Joint solution per waypoint (rad); NaN where none was found.
    T_base_tcp : ndarray (M, 4, 4)
        Commanded TCP poses in the robot base frame (spin changes included).
    T_work_tcp : ndarray (M, 4, 4)
        The same in the work frame (what a USER-frame job holds).
    motion : tuple of str
        ``"MOVJ"`` or ``"MOVL"`` for the move arriving at each waypoint.
    speed : ndarray (M,)
        TCP speed (m/s) of each MOVL; NaN for MOVJ.
    vj_pct : ndarray (M,)
        Joint speed (% of maximum) of each MOVJ; NaN for MOVL.
    rconf : ndarray (M, 6) int
        NX100 configuration flags of each solution (-1 where unknown).
    spin : ndarray (M,)
        Spin about the nozzle axis added by planning (rad), 0 where the demonstration's was kept.
    kind, bead, s : per waypoint, from the tool path.
    events : tuple of GunEvent
    checks : tuple of Check
    changes : tuple of str
        What planning changed (spin about the nozzle) and why.
    timings : dict
        Seconds per planning step.
    tool_path : ToolPath
    cell : Cell
    """

    q: Array
    T_base_tcp: Array
    T_work_tcp: Array
    motion: tuple[str, ...]
    speed: Array
    vj_pct: Array
    rconf: NDArray[np.int8]
    spin: Array
    kind: tuple[str, ...]
    bead: NDArray[np.intp]
    s: Array
    events: tuple[Any, ...]
    checks: tuple[Check, ...]
    changes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    tool_path: Any = None
    cell: Any = None

    @property
    def passed(self) -> bool:
        """Whether every check ran and passed (a check that did not run is no pass)."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        """The checks that failed (those that did not run are :attr:`not_run`)."""
        return [c for c in self.checks if c.failed]

    @property
    def not_run(self) -> list[Check]:
        """The checks that could not run (e.g. collisions switched off)."""
        return [c for c in self.checks if not c.ran]

    def __len__(self) -> int:
        return len(self.motion)

    def summary(self) -> str:
        """One line per check name: how many passed, the smallest margin and where."""
        lines = []
        names = dict.fromkeys(c.name for c in self.checks)
        for n in names:
            cs = [c for c in self.checks if c.name == n]
            worst = min(cs, key=lambda c: (c.passed, -math.inf if c.margin is None else c.margin))
            bad = sum(not c.passed for c in cs)
            lines.append(
                f"{n}: {len(cs) - bad}/{len(cs)} ok, smallest margin {worst.margin_text()} at {worst.where}"
            )
        return "\n".join(lines)


# ---- the cell's robot and scene ---------------------------------------------------------------------


def robot_for_cell(cell: Any) -> Any:
    """The cell's robot (kinematics stage) with the cell's joint-limit and speed overrides applied."""
    from .robot import Robot

    robot = Robot.hp6() if cell.robot.model == "motoman_hp6" else Robot.from_urdf(cell.robot.urdf)
    lim = cell.limits
    if lim.joint_min is not None or lim.joint_max is not None or lim.joint_speed is not None:
        robot.set_limits(lower=lim.joint_min, upper=lim.joint_max, velocity=lim.joint_speed)
    return robot


def build_scene(cell: Any, robot: Any) -> tuple[Any, str, str]:
    """The collision stage's scene for the cell: robot, gun, glass and environment, in the base frame R.

    Returns
    -------
    (Scene, gun body name, nozzle body name)
    """
    from .collision import Scene, Tool

    scene = Scene(robot)
    tool = Tool.glue_gun()
    if cell.tool.mesh is not None:
        tool = dataclasses.replace(tool, body_mesh=cell.tool.mesh, scale=cell.tool.mesh_unit_m)
    body, nozzle = scene.attach_tool(tool)
    T_R_F = np.linalg.inv(cell.robot.T_world_base)
    lim = cell.limits
    env_names = []
    for obj in cell.environment:
        T = T_R_F @ obj.T_world_object
        if obj.kind == "box":
            scene.add_box(obj.name, obj.size, pose=T)
        elif obj.kind == "cylinder":
            scene.add_cylinder(obj.name, obj.size[0], obj.size[1], pose=T)
        elif obj.kind == "sphere":
            scene.add_sphere(obj.name, obj.size[0], pose=T)
        else:
            scene.add_mesh(obj.name, obj.mesh, pose=T, scale=obj.mesh_unit_m)
        env_names.append(obj.name)
    if cell.workpiece.mesh is not None:
        scene.add_mesh("glass", cell.workpiece.mesh, pose=cell.T_base_work, scale=cell.workpiece.mesh_unit_m)
        scene.set_clearance(nozzle, "glass", lim.nozzle_standoff)
        env_names.append("glass")
    return scene, body, nozzle


# ---- interpolation as the controller moves -------------------------------------------------------------


def interpolate_movl(
    T: Array, step: float = 0.001, angle_step: float = math.radians(0.5)
) -> tuple[Array, Array]:
    """Poses along consecutive MOVL segments, as the controller moves (position linear, orientation slerped
    in proportion to the travelled fraction).

    Parameters
    ----------
    T : ndarray (M, 4, 4)
        Waypoint poses.
    step, angle_step : float
        Largest position (m) and rotation (rad) step between interpolated poses.

    Returns
    -------
    (poses (Q, 4, 4), segment (Q,) int)
        The interpolated poses, waypoints included, and the segment ``k`` (from waypoint k to k + 1)
        of each pose (the last waypoint gets ``M - 2``).
    """
    T = np.asarray(T, dtype=np.float64)
    M = len(T)
    if M < 2:
        return T.copy(), np.zeros(len(T), dtype=np.intp)
    d = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    rots = Rotation.from_matrix(T[:, :3, :3])
    a = (rots[:-1].inv() * rots[1:]).magnitude()
    n = np.maximum(1, np.ceil(np.maximum(d / step, a / angle_step))).astype(int)
    seg = np.repeat(np.arange(M - 1), n)
    u = np.concatenate([np.arange(k) / k for k in n])
    seg = np.concatenate([seg, [M - 2]])
    u = np.concatenate([u, [1.0]])
    p = T[seg, :3, 3] * (1 - u[:, None]) + T[seg + 1, :3, 3] * u[:, None]
    # slerp per segment: R_k * exp(u * log(R_k^T R_k+1))
    rel = (rots[:-1].inv() * rots[1:]).as_rotvec()
    R = (rots[seg] * Rotation.from_rotvec(rel[seg] * u[:, None])).as_matrix()
    out = np.tile(np.eye(4), (len(u), 1, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = p
    return out, seg.astype(np.intp)


# ---- path IK --------------------------------------------------------------------------------------


@dataclass
class _IkResult:
    q: Array
    spin: Array
    ok: NDArray[np.bool_]
    status: list[str]
    first_failure: int
    message: str


def _spin_about_tool_z(T: Array, spin: Array) -> Array:
    c, s = np.cos(spin), np.sin(spin)
    Rz = np.zeros((len(spin), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    out = T.copy()
    out[:, :3, :3] = T[:, :3, :3] @ Rz
    return out


def _path_ik(
    robot: Any, T_base_tcp: Array, cell: Any, spin_range: float, q_start: Array | None = None
) -> _IkResult:
    """Path IK through the kinematics stage (one configuration, free spin within +- spin_range)."""
    from .robot import PATH_STATUS

    lim = cell.limits
    r = robot.path_ik(
        T_base_tcp,
        tool=cell.tool.T_flange_tcp,
        spin_range=(-spin_range, spin_range),
        spin_step=lim.spin_step,
        max_step=lim.max_joint_step,
        wrist_singularity=lim.singularity_margin,
        q_start=q_start,
    )
    q = np.asarray(r.q, dtype=np.float64)
    status = [PATH_STATUS[int(k)] for k in np.asarray(r.status)]
    ok = np.array([st == "ok" for st in status]) & np.isfinite(q).all(axis=1)
    first = -1 if r.first_failure is None else int(r.first_failure)
    return _IkResult(q, np.asarray(r.spin, dtype=np.float64), ok, status, first, str(r.message))


# ---- planning -------------------------------------------------------------------------------------


def _where_segment(tp: Any, k: int) -> str:
    a, b = k, k + 1
    if tp.kind[b] == "bead" and tp.kind[a] == "bead":
        return f"segment {a}-{b} (bead {int(tp.bead[b])}, s = {tp.s[a] * 1e3:.1f}-{tp.s[b] * 1e3:.1f} mm)"
    return f"segment {a}-{b} ({tp.kind[a]} -> {tp.kind[b]}, bead {int(tp.bead[b])})"


def _motions(tp: Any) -> tuple[str, ...]:
    """MOVJ to each approach point (free travel), MOVL everywhere else."""
    return tuple(MOVJ if k == "approach" else MOVL for k in tp.kind)


def _registration_check(reg: Any) -> Check | None:
    """How far the registration's uncertainty could tilt the nozzle axis (``skill.Registration``), against its
    bound: an ill-conditioned registration fails here rather than passing silently (None: not assessed)."""
    u = getattr(reg, "axis_uncertainty", math.nan)
    if not math.isfinite(u):
        return None
    margin = math.degrees(reg.axis_tol - u)
    return Check.result(
        "registration", margin >= 0, margin=margin, unit="deg", where="program", detail=reg.describe()
    )


def plan_program(
    tool_path: Any,
    cell: Any,
    *,
    robot: Any = None,
    scene: Any = None,
    check_collisions: bool = True,
    interpolation_step: float = 0.002,
) -> RobotProgram:
    """Tool path + cell -> a checked robot program.

    Parameters
    ----------
    tool_path : hp6glue.skill.ToolPath
    cell : hp6glue.cell.Cell
    robot : hp6glue.Robot, optional
        Default: :func:`robot_for_cell`.
    scene : hp6glue.collision.Scene, optional
        Default: :func:`build_scene` (reuse one across re-plans to save its build time).
    check_collisions : bool
        False skips the collision and clearance checks (recorded as not done).
    interpolation_step : float
        Position step (m) at which MOVL segments are interpolated for the checks between waypoints.

    Returns
    -------
    RobotProgram
        Always returned, also when checks fail (see ``program.passed`` / ``program.failures``).
    """
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    robot = robot or robot_for_cell(cell)
    lim = cell.limits
    tp = tool_path
    M = len(tp)
    T_R_W = cell.T_base_work
    T_base = T_R_W @ tp.T_work_tcp
    checks: list[Check] = []
    changes: list[str] = []

    # 1. waypoints: demonstrated spin first; the free spin only where needed, within the configured range
    ik = _path_ik(robot, T_base, cell, 0.0)
    spin_used = np.zeros(M)
    if not ik.ok.all() and lim.spin_range > 0:
        ik2 = _path_ik(robot, T_base, cell, lim.spin_range)
        if ik2.ok.sum() > ik.ok.sum() or (ik2.ok.all() and not ik.ok.all()):
            ik = ik2
            spin_used = np.where(np.isfinite(ik.spin), ik.spin, 0.0)
            changed = np.flatnonzero(np.abs(spin_used) > 1e-9)
            locked = changed[~tp.spin_free[changed]]
            if len(changed):
                changes.append(
                    f"spin about the nozzle changed at {len(changed)} waypoint(s) "
                    f"({tp.where(int(changed[0]))} .. {tp.where(int(changed[-1]))}), by up to "
                    f"{np.rad2deg(np.abs(spin_used).max()):.1f} deg, to stay reachable: {ik.message or 'ok'}"
                )
            for k in locked:
                checks.append(
                    Check.result(
                        "spin_override",
                        False,
                        margin=-abs(math.degrees(spin_used[k])),
                        unit="deg",
                        where=tp.where(int(k)),
                        detail="the spin is fixed by an adjustment here but the path needs another",
                    )
                )
    T_cmd = _spin_about_tool_z(T_base, spin_used)
    q = ik.q
    timings["path_ik"] = time.perf_counter() - t0

    # 2. per-waypoint checks
    t1 = time.perf_counter()
    jl = robot.limits
    lower, upper, vel = jl.lower, jl.upper, jl.velocity * lim.joint_speed_override
    for k in range(M):
        where = tp.where(k)
        if not ik.ok[k]:
            why = ik.status[k] if k < len(ik.status) else "no solution"
            checks.append(
                Check.result("reach", False, where=where, detail=f"{why}; {ik.message}".strip("; "))
            )
            continue
        checks.append(Check.result("reach", True, where=where))
        dl = np.minimum(q[k] - lower, upper - q[k])
        j = int(np.argmin(dl))
        m = math.degrees(dl[j] - lim.joint_limit_margin)
        checks.append(
            Check.result(
                "joint_limits",
                m >= 0,
                margin=m,
                unit="deg",
                where=where,
                detail=f"joint {robot.joint_names[j]}",
            )
        )
        # wrist singularity: B (joint 5) near 0
        b = abs(math.remainder(q[k, 4], 2 * math.pi))
        b = min(b, abs(math.pi - b))
        m = math.degrees(b - lim.singularity_margin)
        checks.append(
            Check.result(
                "singularity",
                m >= 0,
                margin=m,
                unit="deg",
                where=where,
                detail=f"B = {math.degrees(q[k, 4]):.1f} deg",
            )
        )

    rconf = np.full((M, 6), -1, dtype=np.int8)
    good = ik.ok & np.isfinite(q).all(axis=1)
    if good.any() and hasattr(robot, "rconf"):
        rconf[good] = np.asarray(robot.rconf(q[good]), dtype=np.int8)
        bead_rows = [k for k in range(M) if good[k] and tp.kind[k] != "approach"]
        if bead_rows:
            flags = {tuple(rconf[k, :3].tolist()) for k in bead_rows}
            checks.append(
                Check.result(
                    "configuration", len(flags) == 1, where="program", detail=f"RCONF {sorted(flags)}"
                )
            )
    timings["waypoint_checks"] = time.perf_counter() - t1

    # 3. motions: speeds, joint speeds, dense interpolation between waypoints
    t2 = time.perf_counter()
    motion = _motions(tp)
    speed = np.where(np.array([m == MOVL for m in motion]), tp.speed, np.nan)
    vj = np.where(np.array([m == MOVJ for m in motion]), cell.controller.vj_travel_pct, np.nan)
    cc = cell.controller
    for k in range(1, M):
        if motion[k] != MOVL:
            continue
        v = float(speed[k])
        where = _where_segment(tp, k - 1)
        mv = min(v - cc.v_min, cc.v_max - v) * 1e3
        checks.append(
            Check.result(
                "tcp_speed", mv >= 0, margin=mv, unit="mm/s", where=where, detail=f"V = {v * 1e3:.1f} mm/s"
            )
        )
        if good[k] and good[k - 1]:
            L = float(np.linalg.norm(T_cmd[k, :3, 3] - T_cmd[k - 1, :3, 3]))
            dur = L / max(v, 1e-9)
            dq = np.abs(q[k] - q[k - 1])
            # a short segment with a big rotation: the controller limits by the joint speed anyway,
            # but the demonstrated speed would not be met there
            ratio = dq / np.maximum(vel * max(dur, 1e-9), 1e-12)
            j = int(np.argmax(ratio))
            m = (1.0 - float(ratio[j])) * 100.0
            checks.append(
                Check.result(
                    "joint_speed",
                    m >= 0,
                    margin=m,
                    unit="%",
                    where=where,
                    detail=f"joint {robot.joint_names[j]} at {math.degrees(dq[j] / max(dur, 1e-9)):.0f} deg/s",
                )
            )
            step = float(dq.max())
            ms = math.degrees(lim.max_joint_step - step)
            checks.append(Check.result("joint_step", ms >= 0, margin=ms, unit="deg", where=where))

    # dense MOVL interpolation over every stretch of consecutive MOVL moves
    dense_q_parts, dense_seg_parts = [], []
    runs = []
    k = 0
    while k < M - 1:
        if motion[k + 1] == MOVL:
            a = k
            while k < M - 1 and motion[k + 1] == MOVL:
                k += 1
            runs.append((a, k))
        else:
            k += 1
    for a, b in runs:
        if not good[a : b + 1].all():
            continue
        Ti, seg = interpolate_movl(T_cmd[a : b + 1], step=interpolation_step)
        seg = seg + a
        r = _path_ik(robot, Ti, cell, 0.0, q_start=q[a])
        bad = np.flatnonzero(~r.ok)
        if len(bad):
            kk = int(seg[bad[0]])
            checks.append(
                Check.result(
                    "reach",
                    False,
                    where=_where_segment(tp, kk),
                    detail=f"between the waypoints: {r.status[bad[0]]}; {r.message}".strip("; "),
                )
            )
        qd = r.q
        okd = r.ok & np.isfinite(qd).all(axis=1)
        # between waypoints: singularity and limits of the interpolated solutions
        for kk in np.unique(seg):
            msk = (seg == kk) & okd
            if not msk.any():
                continue
            bb = np.abs(np.remainder(qd[msk, 4] + math.pi, 2 * math.pi) - math.pi)
            bb = np.minimum(bb, math.pi - bb)
            m = math.degrees(float(bb.min()) - lim.singularity_margin)
            if m < 0:
                checks.append(
                    Check.result(
                        "singularity",
                        False,
                        margin=m,
                        unit="deg",
                        where=_where_segment(tp, int(kk)),
                        detail="between the waypoints",
                    )
                )
            dl = np.minimum(qd[msk] - lower, upper - qd[msk]).min()
            m = math.degrees(float(dl) - lim.joint_limit_margin)
            if m < 0:
                checks.append(
                    Check.result(
                        "joint_limits",
                        False,
                        margin=m,
                        unit="deg",
                        where=_where_segment(tp, int(kk)),
                        detail="between the waypoints",
                    )
                )
        dense_q_parts.append(qd[okd])
        dense_seg_parts.append(seg[okd])
    timings["interpolation"] = time.perf_counter() - t2

    # 4. collisions and clearance, continuously along every motion
    t3 = time.perf_counter()
    if check_collisions:
        if scene is None:
            scene, _, _nozzle = build_scene(cell, robot)
        checks.extend(_collision_checks(scene, cell, tp, motion, q, good, dense_q_parts, dense_seg_parts))
    else:
        checks.append(
            Check.skipped("collision", "collision checks were switched off (check_collisions=False)")
        )
    timings["collision"] = time.perf_counter() - t3

    # 5. the TCP path as executed (FK of the joints, interpolated as MOVL) against the CAD path
    t4 = time.perf_counter()
    if good.any():
        T_fk = np.full_like(T_cmd, np.nan)
        T_fk[good] = robot.fk(q[good]) @ cell.tool.T_flange_tcp
        checks.extend(_path_checks(tp, cell, T_fk, good, spin_used))
    timings["path_checks"] = time.perf_counter() - t4
    reg_check = _registration_check(tp.registration)
    if reg_check is not None:
        checks.append(reg_check)
    timings["total"] = time.perf_counter() - t0

    T_work_cmd = np.linalg.inv(T_R_W) @ T_cmd
    return RobotProgram(
        q=q,
        T_base_tcp=T_cmd,
        T_work_tcp=T_work_cmd,
        motion=motion,
        speed=speed,
        vj_pct=vj,
        rconf=rconf,
        spin=spin_used,
        kind=tp.kind,
        bead=tp.bead,
        s=tp.s,
        events=tp.events,
        checks=tuple(checks),
        changes=tuple(changes),
        timings=timings,
        tool_path=tp,
        cell=cell,
    )


def _collision_checks(
    scene: Any,
    cell: Any,
    tp: Any,
    motion: Sequence[str],
    q: Array,
    good: NDArray[np.bool_],
    dense_q: list[Array],
    dense_seg: list[NDArray[np.intp]],
) -> list[Check]:
    """Contacts along every motion (continuous), clearance to the environment and nozzle stand-off at the
    waypoints, each with its margin."""
    out: list[Check] = []
    lim = cell.limits
    M = len(motion)
    names = scene.body_names
    clear_at = np.full(M, np.nan)
    nozzle = next((n for n in names if n.endswith("_nozzle")), None)
    has_glass = "glass" in names
    rows = np.flatnonzero(good)
    if len(rows):
        res = scene.check(q[rows])
        # clearance of the arm and the gun body to the environment; the nozzle works millimetres above the
        # glass (and so near whatever holds it) by design: its contacts are checked, its height is the
        # stand-off check
        off = [n for n in ("glass", nozzle) if n in names]
        for n in off:
            scene.set_enabled(n, False)
        try:
            dist = scene.distance(q[rows])
        finally:
            for n in off:
                scene.set_enabled(n, True)
        stand = scene.distance(q[rows], pair=(nozzle, "glass")) if (has_glass and nozzle) else None
        for r, k in enumerate(rows):
            where = tp.where(int(k))
            hit = bool(res.collision[r]) and not bool(res.clearance_violation[r])
            pair = res.pair[r]
            d = float(dist.distance[r])
            clear_at[k] = d
            near = dist.pair[r]
            if hit:
                out.append(
                    Check.result(
                        "collision",
                        False,
                        margin=-1e-3,
                        unit="mm",
                        where=where,
                        detail=f"contact: {pair[0]} - {pair[1]}",
                    )
                )
            else:
                m = (d - lim.clearance) * 1e3
                out.append(
                    Check.result(
                        "clearance",
                        m >= 0,
                        margin=m,
                        unit="mm",
                        where=where,
                        detail=f"nearest: {near[0]} - {near[1]} at {d * 1e3:.1f} mm" if near else "",
                    )
                )
            if stand is not None:
                ds = float(stand.distance[r])
                m = (ds - lim.nozzle_standoff) * 1e3
                out.append(
                    Check.result(
                        "nozzle_standoff",
                        m >= 0,
                        margin=m,
                        unit="mm",
                        where=where,
                        detail=f"nozzle - glass {ds * 1e3:.2f} mm",
                    )
                )
    # along MOVL stretches: the dense IK states joined continuously; plain contacts only (the stand-off is a
    # distance query, too slow for every state, and the path checks bound the nozzle's height instead)
    if has_glass and nozzle:
        scene.set_clearance(nozzle, "glass", 0.0)
    hit_segments: set[int] = set()
    try:
        for qd, seg in zip(dense_q, dense_seg, strict=True):
            if len(qd) < 2:
                continue
            r = scene.check_path(qd, max_step=1e-3, first_only=False)
            if not r.collision:
                continue
            reported: set[int] = set()
            for i in np.flatnonzero(r.segment_collision):
                kk = int(seg[i])
                if kk in reported:
                    continue
                reported.add(kk)
                hit_segments.add(kk)
                pair = r.segment_pair[i]
                out.append(
                    Check.result(
                        "collision",
                        False,
                        margin=-1e-3,
                        unit="mm",
                        where=_where_segment(tp, kk),
                        detail=f"contact along the move: {pair[0]} - {pair[1]}"
                        if pair
                        else "contact along the move",
                    )
                )
        # MOVJ moves: joint-linear between the two waypoints
        for k in range(1, M):
            if motion[k] == MOVJ and good[k] and good[k - 1]:
                r = scene.check_motion(q[k - 1 : k + 1], max_step=1e-3)
                if r.collision:
                    hit_segments.add(k - 1)
                    out.append(
                        Check.result(
                            "collision",
                            False,
                            margin=-1e-3,
                            unit="mm",
                            where=_where_segment(tp, k - 1),
                            detail=f"contact along the joint move: {r.pair[0]} - {r.pair[1]}"
                            if r.pair
                            else "",
                        )
                    )
    finally:
        if has_glass and nozzle:
            scene.set_clearance(nozzle, "glass", lim.nozzle_standoff)
    # one record per clear segment too; its margin is the smaller clearance at its two ends
    for k in range(M - 1):
        if k in hit_segments or not (good[k] and good[k + 1]):
            continue
        m = (
            float(np.nanmin(clear_at[k : k + 2])) * 1e3
            if np.isfinite(clear_at[k : k + 2]).any()
            else math.nan
        )
        out.append(
            Check.result(
                "collision",
                True,
                margin=m,
                unit="mm",
                where=_where_segment(tp, k),
                detail="no contact along the move",
            )
        )
    return out


def _path_checks(tp: Any, cell: Any, T_fk: Array, good: NDArray[np.bool_], spin_used: Array) -> list[Check]:
    """TCP path (FK, MOVL-interpolated) vs the CAD path; orientation vs the demonstrated profile."""
    out: list[Check] = []
    lim = cell.limits
    T_W_R = np.linalg.inv(cell.T_base_work)
    for info, (_dp, prof, T_dense) in zip(tp.beads, tp.profiles, strict=True):
        a, b = info.first, info.last
        if not good[a : b + 1].all():
            continue
        Tw = T_W_R @ T_fk[a : b + 1]
        # undo the planner's spin so the orientation compares with the demonstrated one
        Tw = _spin_about_tool_z(Tw, -spin_used[a : b + 1])
        Ti, seg = interpolate_movl(Tw, step=0.0005)
        target = T_dense[:, :3, 3]
        tree = cKDTree(target)
        # distance to the dense CAD polyline: nearest vertex, refined onto its two neighbouring segments
        dev = _polyline_distance(Ti[:, :3, 3], target, tree)
        # and the other way: every CAD point near the executed path (no shortcut skipping a corner)
        back = _polyline_distance(target, Ti[:, :3, 3], cKDTree(Ti[:, :3, 3]))
        kdev = [int(seg[i]) for i in range(len(seg))]
        for kk in range(b - a):
            m = np.asarray(kdev) == kk
            if not m.any():
                continue
            d = float(dev[m].max())
            margin = (lim.path_position_tol - d) * 1e3
            out.append(
                Check.result(
                    "path_position",
                    margin >= 0,
                    margin=margin,
                    unit="mm",
                    where=_where_segment(tp, a + kk),
                    detail=f"deviation {d * 1e3:.3f} mm",
                )
            )
        d = float(back.max())
        out.append(
            Check.result(
                "path_coverage",
                d <= lim.path_position_tol,
                margin=(lim.path_position_tol - d) * 1e3,
                unit="mm",
                where=f"bead {info.bead}",
                detail=f"farthest CAD point from the executed path {d * 1e3:.3f} mm",
            )
        )
        # orientation: interpolated vs the profile at the same arclength
        s_wp = tp.s[a : b + 1]
        u = _fraction_in_segment(Ti[:, :3, 3], Tw[:, :3, 3], seg)
        s_i = s_wp[seg] * (1 - u) + s_wp[seg + 1] * u
        R_prof = Slerp(prof.s, Rotation.from_matrix(T_dense[:, :3, :3]))(np.clip(s_i, prof.s[0], prof.s[-1]))
        err = (R_prof.inv() * Rotation.from_matrix(Ti[:, :3, :3])).magnitude()
        for kk in range(b - a):
            m = seg == kk
            if not m.any():
                continue
            e = float(err[m].max())
            margin = math.degrees(lim.path_angle_tol - e)
            out.append(
                Check.result(
                    "path_angle",
                    margin >= 0,
                    margin=margin,
                    unit="deg",
                    where=_where_segment(tp, a + kk),
                    detail=f"deviation {math.degrees(e):.3f} deg",
                )
            )
    return out


def _fraction_in_segment(p: Array, wp: Array, seg: NDArray[np.intp]) -> Array:
    a, b = wp[seg], wp[seg + 1]
    d = b - a
    L2 = np.sum(d * d, axis=1)
    return np.clip(np.where(L2 > 0, np.sum((p - a) * d, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0), 0.0, 1.0)


def _polyline_distance(p: Array, poly: Array, tree: cKDTree) -> Array:
    """Distance of points to a polyline (the segments next to the 4 nearest vertices: a closed bead's two
    ends meet at one place)."""
    _, ii = tree.query(p, k=min(4, len(poly)))
    ii = ii.reshape(len(p), -1)
    best = np.full(len(p), np.inf)
    for c in range(ii.shape[1]):
        best = np.minimum(best, _near_segments(p, poly, ii[:, c]))
    return best


def _near_segments(p: Array, poly: Array, i: NDArray[np.intp]) -> Array:
    best = np.linalg.norm(p - poly[i], axis=1)
    for j0 in (i - 1, i):
        j0 = np.clip(j0, 0, len(poly) - 2)
        a, b = poly[j0], poly[j0 + 1]
        d = b - a
        L2 = np.sum(d * d, axis=1)
        u = np.clip(np.where(L2 > 0, np.sum((p - a) * d, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + u[:, None] * d), axis=1))
    return best


def replan(program_or_tool_path: Any, cell: Any, adjustments: Any = None, **kwargs: Any) -> RobotProgram:
    """Re-plan with other adjustments (the paper's simulate-and-adjust loop).

    Angle and speed adjustments act on the demonstrated profile, so they need the skill stage again:
    pass the demonstration through :func:`hp6glue.skill.transfer_skill` with ``cell.with_adjustments(...)``
    for those. This function re-plans an existing tool path with a cell whose limits or spin range changed.
    """
    tp = getattr(program_or_tool_path, "tool_path", None) or program_or_tool_path
    if adjustments is not None:
        cell = cell.with_adjustments(adjustments)
    return plan_program(tp, cell, **kwargs)


# ---- the job ----------------------------------------------------------------------------------------


def program_to_job(
    program: RobotProgram, *, force: bool = False, name: str | None = None, date: Any = None
) -> Any:
    """The INFORM job (:mod:`hp6glue.inform` model) of a program.

    Positions are RECTAN in the cell's position type (USER: the work frame with the cell's user frame
    number, which must be taught on the controller as the glass frame; BASE/ROBOT: the controller's
    ROBOT frame, URDF ``base``) with the RCONF of each joint solution, or PULSE (the cell's pulse data). The gun is switched with ``DOUT`` at the tool path's
    events, with ``TIMER`` dwells for the on-lead and a positive off-lag.

    Raises
    ------
    ValidationError
        When a check failed or did not run and ``force`` is False (the error carries those checks).
    UnreachableError
        A waypoint has no joint solution at all (there is nothing to write, forced or not).
    """
    from . import inform

    fails = program.failures + program.not_run  # an unchecked program is not written unless forced
    if fails and not force:
        raise ValidationError(
            f"the program fails {len(fails)} check(s); first: {fails[0]} (use force to write it anyway)",
            fails,
        )
    if not np.isfinite(program.q).all():
        bad = int(np.flatnonzero(~np.isfinite(program.q).all(axis=1))[0])
        raise UnreachableError(f"no joint solution at {program.tool_path.where(bad)}: cannot write a job")
    cell = program.cell
    cc = cell.controller
    postype = cc.position_type
    if postype == "PULSE":
        pulses = cc.pulses()
        if pulses is None:
            raise ValidationError(
                "PULSE jobs need the controller's pulse data: set [controller] pulses_per_deg and zero_pulses "
                "(hp6glue calibrate pulses) or pulse_parameters, or use position_type USER, ROBOT or BASE"
            )
        positions = pulses.to_pulses(program.q)
    else:
        # ROBOT/BASE positions are in the controller's ROBOT frame (URDF `base`), not the foot R
        T_R_C = cell.robot.T_base_robot_frame
        T = program.T_work_tcp if postype == "USER" else np.linalg.inv(T_R_C) @ program.T_base_tcp
        positions = inform.poses_to_rectan(T)
    M = len(program)
    events = []
    for ev in program.events:
        # an event at waypoint k happens on arrival at k: before the move to k + 1
        before = ev.index + 1
        if ev.on:
            events.append(inform.IoEvent(before, inform.Dout(cell.io.gun_output, True)))
            if ev.wait > 0:
                events.append(inform.IoEvent(before, inform.Timer(round(ev.wait, 2))))
        else:
            if ev.wait > 0:
                events.append(inform.IoEvent(before, inform.Timer(round(ev.wait, 2))))
            events.append(inform.IoEvent(before, inform.Dout(cell.io.gun_output, False)))
    comment = "hp6glue glue bead"
    if fails:
        comment = "FORCED: FAILS CHECKS"
        for c in fails[:50]:
            events.insert(0, inform.IoEvent(0, inform.Comment(f"FAILED {c}"[:120])))
        if len(fails) > 50:
            events.insert(0, inform.IoEvent(0, inform.Comment(f"... and {len(fails) - 50} more failures")))
        events.insert(0, inform.IoEvent(0, inform.Comment("FORCED JOB: the program failed these checks")))
    # PL=0 (exact stop) where the gun switches and at the ends of every bead; blending inside beads
    stops = {0, M - 1} | {ev.index for ev in program.events}
    for info in program.tool_path.beads:
        stops |= {info.first, info.last}
    pl = [0 if (k != "bead" or i in stops) else cc.pl_bead for i, k in enumerate(program.kind)]
    return inform.job_from_program(
        name or cc.job_name,
        positions,
        postype=postype,
        rconf=None if postype == "PULSE" else program.rconf[:, :6],
        moves=list(program.motion),
        tcp_speed_m_s=np.where(np.isfinite(program.speed), program.speed, 0.0),
        joint_speed_pct=np.where(np.isfinite(program.vj_pct), program.vj_pct, 0.0),
        v_unit=cc.speed_unit,
        pl=pl,
        events=events,
        tool=cell.tool.number,
        user=cell.workpiece.user_frame if postype == "USER" else None,
        rconf_length=cc.rconf_length,
        comment=comment,
        date=date,
    )


def write_program(
    program: RobotProgram, path: str | Path, *, force: bool = False, name: str | None = None, date: Any = None
) -> Path:
    """Write a program as a .JBI job through the INFORM writer, atomically (split into parts called from a
    main job above the controller's maximum number of points; the parts are written next to it, first).

    A failing program is refused (:class:`~hp6glue.errors.ValidationError`) unless ``force``; a forced job's
    comments list every failure.

    Returns
    -------
    Path
        The main job (the parts, if any, are ``PATH.parent / <part name>.JBI``).
    """
    from . import inform

    job = program_to_job(program, force=force, name=name, date=date)
    cc = program.cell.controller
    files = inform.save_job(
        job,
        path,
        controller=cc.type if cc.type in ("NX100", "DX200") else "DX200",
        max_points=cc.max_points_per_job,
        v_unit=cc.speed_unit,
        rconf_length=cc.rconf_length,
    )
    return Path(files[-1])


# ---- fidelity against ground truth ----------------------------------------------------------------------


@dataclass(frozen=True)
class Fidelity:
    """How faithfully a program reproduces a demonstration (scored against the simulator's ground truth).

    Attributes
    ----------
    position_max_mm : float
        Largest distance of the executed TCP path (FK, MOVL-interpolated) from the CAD path (+ standoff).
    position_rms_mm : float
    orientation_rms_deg, orientation_max_deg : float
        Angle between the executed and the true gun orientation at the same arclength (planner's spin
        changes removed: the nozzle is round).
    axis_rms_deg, axis_max_deg : float
        Angle between the executed and the true nozzle axes only.
    speed_rms_pct : float
        RMS relative error of the commanded TCP speed against the true speed along the bead.
    speed_rms_interior_pct : float
        The same without the first and last 10 mm of each bead (where the worker accelerates from and
        decelerates to a stop, faster than MOVL segments at constant speeds can follow).
    registration_mm, registration_deg : float or NaN
        Error of the registration against the true ``T_work_source`` when given.
    """

    position_max_mm: float
    position_rms_mm: float
    orientation_rms_deg: float
    orientation_max_deg: float
    axis_rms_deg: float
    axis_max_deg: float
    speed_rms_pct: float
    speed_rms_interior_pct: float = math.nan
    registration_mm: float = math.nan
    registration_deg: float = math.nan

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def score_fidelity(
    program: RobotProgram,
    true_p_work: Array,
    true_R_work_tcp: Array,
    true_speed: Array,
    on_bead: NDArray[np.bool_],
    *,
    T_work_source_true: Array | None = None,
    robot: Any = None,
    true_path_work: tuple[Array, Array] | None = None,
) -> Fidelity:
    """Score a program against the demonstration's ground truth.

    Parameters
    ----------
    program : RobotProgram
    true_p_work : ndarray (N, 3)
        True tip positions in the work frame (m).
    true_R_work_tcp : ndarray (N, 3, 3)
        True gun orientations in the work frame.
    true_speed : ndarray (N,)
        True tip speed (m/s).
    on_bead : ndarray (N,) bool
        Samples laying the bead (the gun moving along the path).
    T_work_source_true : ndarray (4, 4), optional
        True registration, to score the program's.
    robot : optional
        The robot used (default: the cell's).
    true_path_work : (points (P, 3), normals (P, 3)), optional
        The bead line as the ground truth knows it (on the glass, m, unit surface normals): the position
        deviation is then measured from it, raised by the program's stand-off, rather than from the tool
        path's own dense target.
    """
    tp, cell = program.tool_path, program.cell
    if true_path_work is not None:
        pts, nrm = (np.asarray(x, dtype=np.float64) for x in true_path_work)
        nominal = pts + tp.standoff * nrm
        nominal_tree = cKDTree(nominal)
    robot = robot or robot_for_cell(cell)
    T_W_R = np.linalg.inv(cell.T_base_work)
    pos, ori, axis, spd, spd_in = [], [], [], [], []
    for info, (_dp, _prof, T_dense) in zip(tp.beads, tp.profiles, strict=True):
        a, b = info.first, info.last
        q = program.q[a : b + 1]
        Tw = T_W_R @ robot.fk(q) @ cell.tool.T_flange_tcp
        Tw = _spin_about_tool_z(Tw, -program.spin[a : b + 1])
        Ti, seg = interpolate_movl(Tw, step=0.0005)
        if true_path_work is None:
            pos.append(_polyline_distance(Ti[:, :3, 3], T_dense[:, :3, 3], cKDTree(T_dense[:, :3, 3])))
        else:
            pos.append(_polyline_distance(Ti[:, :3, 3], nominal, nominal_tree))
        # true samples of this bead: arclength by projection of their true positions onto the executed path
        m = np.asarray(on_bead, bool)
        pt = np.asarray(true_p_work)[m]
        tree = cKDTree(Ti[:, :3, 3])
        # nearest point of the executed path, but on a closed bead its start and end meet: among the nearby
        # candidates take the one whose place along the path fits the sample's place in time
        dd, jj = tree.query(pt, k=min(16, len(Ti)))
        dd, jj = dd.reshape(len(pt), -1), jj.reshape(len(pt), -1)
        late = (np.arange(len(pt)) >= len(pt) / 2)[:, None]
        fits = np.where(late, jj > 0.25 * len(Ti), jj < 0.75 * len(Ti))
        pick = np.argmax(fits, axis=1)  # nearest candidate in the right half (candidates sorted by distance)
        pick[~fits.any(axis=1)] = 0
        j = jj[np.arange(len(pt)), pick]
        near = np.linalg.norm(Ti[j, :3, 3] - pt, axis=1) < 0.02
        j = j[near]
        R_true = Rotation.from_matrix(np.asarray(true_R_work_tcp)[m][near])
        R_exec = Rotation.from_matrix(Ti[j, :3, :3])
        ori.append((R_exec.inv() * R_true).magnitude())
        z_true = R_true.as_matrix()[:, :, 2]
        z_exec = Ti[j, :3, 2]
        axis.append(np.arccos(np.clip(np.sum(z_true * z_exec, axis=1), -1.0, 1.0)))
        segj = np.clip(seg[j], 0, b - a - 1)
        v_cmd = program.speed[a + 1 : b + 1][segj]
        v_true = np.asarray(true_speed)[m][near]
        okv = v_true > 1e-6
        rel = (v_cmd[okv] - v_true[okv]) / v_true[okv]
        spd.append(rel)
        s_exec = tp.s[a : b + 1][segj][okv]
        inner = (s_exec > info.s_start + 0.01) & (s_exec < info.s_end - 0.01)
        spd_in.append(rel[inner])
    P, Oe, A, V, Vi = (np.concatenate(x) if x else np.array([np.nan]) for x in (pos, ori, axis, spd, spd_in))
    reg_mm = reg_deg = math.nan
    if T_work_source_true is not None:
        T_est = tp.registration.T_work_source
        reg_mm = float(np.linalg.norm(T_est[:3, 3] - T_work_source_true[:3, 3]) * 1e3)
        E = np.linalg.inv(T_work_source_true) @ T_est
        reg_deg = float(np.rad2deg(Rotation.from_matrix(E[:3, :3]).magnitude()))
    return Fidelity(
        position_max_mm=float(P.max() * 1e3),
        position_rms_mm=float(np.sqrt(np.mean(P**2)) * 1e3),
        orientation_rms_deg=float(np.rad2deg(np.sqrt(np.mean(Oe**2)))),
        orientation_max_deg=float(np.rad2deg(Oe.max())),
        axis_rms_deg=float(np.rad2deg(np.sqrt(np.mean(A**2)))),
        axis_max_deg=float(np.rad2deg(A.max())),
        speed_rms_pct=float(np.sqrt(np.mean(V**2)) * 100),
        speed_rms_interior_pct=float(np.sqrt(np.mean(Vi**2)) * 100),
        registration_mm=reg_mm,
        registration_deg=reg_deg,
    )

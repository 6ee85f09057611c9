"""Plan the robot's tracker calibration run: CALIB.JBI and poses.json.

The robot carries the sensor on its flange (``[tracker] calibration_mount_*`` in the cell, by default the
glue gun with the sensor where the worker's gun has it: ``T_flange_tcp @ inv(T_marker_tip)``) through N
poses over the glass: nozzle tips along the bead paths, up to 25 mm beside them and 5-70 mm above the glass,
with push and work angles and spins like a worker's, varied smoothly from pose to pose so consecutive joint
moves stay short. Each pose is reached by MOVJ and held still by a TIMER. The poses go through the ordinary
planning stage (reach, joint limits, singularity, collision, clearance) and the INFORM writer, so CALIB.JBI
is validated like any gluing job; ``poses.json`` records the planned flange poses, the joint solutions and
the hold schedule (move times estimated from the joint speeds).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import frames
from .._arrays import as_finite
from ..errors import InputError, ValidationError
from ..io import atomic_write
from .calibration import read_json_object
from .tracker import MAX_DISTANCE_M

__all__ = ["calibration_mount", "calibration_tool_path", "move_time", "plan_tracker_calibration"]

Array = NDArray[np.float64]

#: seconds a MOVJ needs beyond its joint-speed time (acceleration, settling before the TIMER starts) [U]
MOVE_OVERHEAD_S = 0.4


def calibration_mount(cell: Any) -> Array:
    """Nominal ``T_flange_sensor`` of the calibration run (see the module docstring)."""
    T = getattr(cell.tracker, "T_flange_sensor", None)
    if T is not None:
        return np.asarray(T, dtype=np.float64)
    if cell.tracker.T_marker_tip is None:
        raise InputError("the cell gives neither [tracker] calibration_mount_xyz_mm nor tip_offset_mm: "
                         "where is the sensor on the flange?", path=cell.path, field="tracker")  # fmt: skip
    return cell.tool.T_flange_tcp @ np.linalg.inv(cell.tracker.T_marker_tip)


def _poses_work(beads: list[Any], n: int, seed: int, tilt: Array | None = None) -> Array:
    """N TCP poses (N, 4, 4) in the work frame, ordered along the beads (see the module docstring);
    ``tilt`` (N,) scales each pose's angles (1: a worker's range)."""
    from ..skill import angles_to_matrix, dense_path, path_frames

    rng = np.random.default_rng(seed)
    paths = [dense_path(b, 0.002, bead=i) for i, b in enumerate(beads)]
    lengths = np.array([p.length for p in paths])
    u = (np.arange(n) + rng.uniform(0.1, 0.9, n)) / n * lengths.sum()
    k = np.arange(n)
    out = np.zeros((n, 4, 4))
    lat = 0.025 * np.sin(2 * np.pi * k / 4.3 + 0.5)
    hgt = 0.0375 + 0.0325 * np.sin(2 * np.pi * k / 7.7 + 1.0)
    travel = np.radians(10.0 + 20.0 * np.sin(2 * np.pi * k / 9.1))
    work = np.radians(15.0 * np.sin(2 * np.pi * k / 6.7 + 2.0))
    spin = np.radians(60.0 * np.sin(2 * np.pi * k / 15.3 + 0.3))
    scale = np.ones(n) if tilt is None else tilt
    R_pt = angles_to_matrix(work * scale, travel * scale, spin * scale)
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    for i in range(n):
        b = int(np.clip(np.searchsorted(ends, u[i], side="right") - 1, 0, len(paths) - 1))
        p = paths[b]
        s = u[i] - ends[b]
        j = int(np.clip(np.searchsorted(p.s, s), 0, len(p.s) - 1))
        R_wp = path_frames(p.tangents[j : j + 1], p.normals[j : j + 1])[0]
        side = np.cross(p.normals[j], p.tangents[j])
        out[i, :3, :3] = R_wp @ R_pt[i]
        out[i, :3, 3] = p.points[j] + lat[i] * side + hgt[i] * p.normals[j]
        out[i, 3, 3] = 1.0
    return out


def calibration_tool_path(T_work_tcp: Array, approach_speed: float) -> Any:
    """A :class:`~hp6glue.skill.ToolPath` of joint moves (kind ``approach``: MOVJ) through the poses."""
    from ..skill import Registration, ToolPath

    n = len(T_work_tcp)
    return ToolPath(
        T_work_tcp=T_work_tcp, speed=np.full(n, approach_speed), kind=("approach",) * n,
        bead=np.zeros(n, dtype=np.intp), s=np.full(n, np.nan), angles=np.zeros((n, 3)),
        spin_free=np.ones(n, bool), events=(), beads=(), profiles=(),
        registration=Registration(np.eye(4), "calibration"),
        notes=("tracker calibration poses",),
    )  # fmt: skip


def move_time(q: Array, velocity: Array, vj_pct: float) -> Array:
    """Estimated MOVJ times (N,) s into each pose from the previous one (the first: 0), joint-linear at
    ``vj_pct`` % of the joint speeds, plus :data:`MOVE_OVERHEAD_S`."""
    dq = np.abs(np.diff(q, axis=0))
    t = (dq / (velocity * vj_pct / 100.0)).max(axis=1) + MOVE_OVERHEAD_S
    return np.concatenate([[0.0], t])


def plan_tracker_calibration(
    cell: Any,
    out_dir: str | Path,
    *,
    n_poses: int = 120,
    hold_s: float = 2.0,
    seed: int = 0,
    name: str = "CALIB",
) -> dict[str, Any]:
    """Plan, check and write CALIB.JBI and poses.json into ``out_dir``.

    Returns
    -------
    dict
        ``job`` (path), ``poses`` (path), ``program`` (the RobotProgram), ``duration_s`` (estimated robot time).

    Raises
    ------
    ValidationError
        A check failed (the error carries the failing checks; nothing is written).
    """
    from .. import plan
    from ..cad import read_bead_path

    wp = cell.workpiece
    if wp.dxf is None:
        raise InputError("the cell names no bead DXF: the calibration poses follow the beads",
                         path=cell.path, field="workpiece.dxf")  # fmt: skip
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    T_fs = calibration_mount(cell)
    robot = plan.robot_for_cell(cell)
    # joint moves between held poses: a large joint step is no path discontinuity (collisions along each
    # joint move are still checked), so the gluing path's step limit is widened for this job
    cell = cell.replace(
        limits=dataclasses.replace(
            cell.limits, max_joint_step=max(cell.limits.max_joint_step, math.radians(150.0))
        )
    )
    tilt = np.ones(n_poses)
    for _round in range(5):  # poses that fail a check get half their angles, then are checked again
        tp = calibration_tool_path(_poses_work(list(beads), n_poses, seed, tilt), cell.process.approach_speed)
        program = plan.plan_program(tp, cell, robot=robot)
        bad = _failing_poses(program)
        if not bad:
            break
        tilt[sorted(bad)] *= 0.5
    if not program.passed:
        f = program.failures
        raise ValidationError(f"the calibration poses fail {len(f)} check(s); first: {f[0]}", f)
    files, doc = _write(cell, program, robot, T_fs, out_dir, name, hold_s)
    return {"job": files[-1], "poses": Path(out_dir) / "poses.json", "program": program,
            "duration_s": doc["duration_s"]}  # fmt: skip


def _write(cell: Any, program: Any, robot: Any, T_fs: Array, out_dir: str | Path, name: str, hold_s: float):
    """CALIB.JBI (MOVJ + TIMER per pose) through the INFORM writer, and poses.json: (files, poses document)."""
    from .. import inform
    from .tracker import cell_fingerprint

    wp = cell.workpiece
    n_poses = len(program)
    cc = cell.controller
    vel = robot.limits.velocity * cell.limits.joint_speed_override
    moves = move_time(program.q, vel, cc.vj_travel_pct)
    start = np.cumsum(moves) + np.arange(n_poses) * hold_s
    postype = cc.position_type if cc.position_type in ("USER", "BASE", "ROBOT") else "BASE"
    # BASE/ROBOT positions are in the controller's ROBOT frame (URDF `base`), not the robot's foot
    T_C_R = np.linalg.inv(cell.robot.T_base_robot_frame)
    T = program.T_work_tcp if postype == "USER" else T_C_R @ program.T_base_tcp
    events = [inform.IoEvent(k + 1, inform.Timer(round(hold_s, 2))) for k in range(n_poses)]
    job = inform.job_from_program(
        name, inform.poses_to_rectan(T), postype=postype, rconf=program.rconf[:, :6], moves="MOVJ",
        joint_speed_pct=cc.vj_travel_pct, v_unit=cc.speed_unit, pl=0, events=events, tool=cell.tool.number,
        user=wp.user_frame if postype == "USER" else None, rconf_length=cc.rconf_length,
        comment="hp6glue tracker calibration",
    )  # fmt: skip
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    T_bf = program.T_base_tcp @ np.linalg.inv(cell.tool.T_flange_tcp)
    doc = {
        "what": "hp6glue tracker calibration poses (metres, radians, seconds from the job's start)",
        "job": f"{name}.JBI",
        "cell": {"name": cell.name, "fingerprint": cell_fingerprint(cell)},
        "T_flange_sensor_nominal": T_fs.tolist(),
        "T_base_source_nominal": _nominal_source(cell),
        "hold_s": hold_s,
        "vj_pct": cc.vj_travel_pct,
        "duration_s": float(start[-1] + hold_s),
        "poses": [{"index": k, "T_base_flange": T_bf[k].tolist(), "q_rad": program.q[k].tolist(),
                   "move_s": float(moves[k]), "hold_start_s": float(start[k]), "hold_s": hold_s}
                  for k in range(n_poses)],
    }  # fmt: skip
    files = inform.save_job(job, out / f"{name}.JBI", controller=cc.type if cc.type in ("NX100", "DX200") else "DX200",
                            max_points=cc.max_points_per_job, v_unit=cc.speed_unit, rconf_length=cc.rconf_length)  # fmt: skip
    with atomic_write(out / "poses.json", "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
    return [Path(f) for f in files], doc


def _failing_poses(program: Any) -> set[int]:
    """Indices of the waypoints (both ends of a segment) that a failed check names."""
    import re

    out: set[int] = set()
    for c in program.failures:
        m = re.match(r"(waypoint|segment) (\d+)(?:-(\d+))?", c.where)
        if m:
            out.update(int(g) for g in m.groups()[1:] if g is not None)
    return out


def _nominal_source(cell: Any) -> list | None:
    T = cell.tracker.T_world_source
    return None if T is None else (np.linalg.inv(cell.robot.T_world_base) @ T).tolist()


#: The most poses a poses.json may list (a 10-minute run holds ~120-200): bounds the hold matching's work.
MAX_POSES = 2000
#: The longest hold a pose may ask for (s).
MAX_HOLD_S = 600.0


def load_poses(path: str | Path) -> dict[str, Any]:
    """Read poses.json: InputError naming the file (and the pose) on a missing file or bad content, a pose
    count outside 1-:data:`MAX_POSES`, a hold outside (0, :data:`MAX_HOLD_S`] s or a pose that is not a rigid
    transform."""
    p = Path(path)
    d = read_json_object(p)  # regular file, size limit, UTF-8, a JSON object
    try:
        poses = d["poses"]
        if not isinstance(poses, list) or not 1 <= len(poses) <= MAX_POSES:
            raise ValueError(f"poses: a list of 1 to {MAX_POSES} poses")
        for k, pose in enumerate(poses):
            if not isinstance(pose, dict):
                raise ValueError(f"pose {k}: not an object")
            T = as_finite(pose["T_base_flange"], (4, 4), f"pose {k}: T_base_flange", MAX_DISTANCE_M)
            frames.check_transform(T, f"pose {k}: T_base_flange")
            hold = float(as_finite(pose["hold_s"], (), f"pose {k}: hold_s"))
            if not (math.isfinite(hold) and 0.0 < hold <= MAX_HOLD_S):
                raise ValueError(f"pose {k}: hold_s must be in (0, {MAX_HOLD_S:g}] s, got {hold}")
        nominal = as_finite(d["T_flange_sensor_nominal"], (4, 4), "T_flange_sensor_nominal", MAX_DISTANCE_M)
        frames.check_transform(nominal, "T_flange_sensor_nominal")
        cell = d.get("cell", {})
        if not isinstance(cell, dict) or not all(
            isinstance(cell.get(k, ""), str) for k in ("name", "fingerprint")
        ):
            raise ValueError("cell: an object with text name and fingerprint")
    except (ValueError, KeyError, TypeError, OverflowError) as exc:
        why = f"no {exc} key" if isinstance(exc, KeyError) else str(exc)
        raise InputError(f"not a calibration poses file: {why}", path=p) from None
    return d

"""The recording a robot tracker-calibration run gives: CALIB.JBI executed, the sensor seen through a field.

:func:`simulate_calibration_run` reads the job (MOVJ to each taught position, TIMER holds), solves each
position with its RCONF, moves joint-linearly with a smooth profile at the job's VJ (the real controller's
times are unknown: the whole run is scaled by a random factor and each move gets a random settling time, so
the schedule in poses.json is only an estimate), and records the sensor on the flange through a
:class:`~hp6glue.sim.field.TrackerField` with white noise. :class:`Faults` injects what a real run can go
wrong with: a missed hold, an extra stop, a pose taken while moving, outlier samples, device-flagged
samples, a sensor out of range. The robot itself is modelled as exact (its own accuracy is not simulated).
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..capture.writers import TrackerFrames
from .field import TrackerField

if TYPE_CHECKING:
    from ..cell import Cell

__all__ = ["CalibrationTruth", "Faults", "simulate_calibration_run", "zero_mean_source"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Faults:
    """What goes wrong in a simulated calibration run (all off by default).

    Attributes
    ----------
    missed_hold : tuple of int
        Poses whose TIMER the robot skips (it passes through without stopping).
    extra_stop : tuple of int
        Poses after which the robot stops for ``extra_stop_s`` halfway through the next move.
    moving_pose : tuple of int
        Poses during whose hold the flange still creeps (``creep`` m over the hold).
    outlier_fraction : float
        Samples with a gross position (2-5 cm) and orientation (2-5 deg) error.
    flagged_fraction : float
        Samples the device flags (error byte ``'e'``) with a garbage value.
    range_m : float
        The sensor beyond this distance from the source is flagged out of range (``'u'``).
    """

    missed_hold: tuple[int, ...] = ()
    extra_stop: tuple[int, ...] = ()
    extra_stop_s: float = 2.5
    moving_pose: tuple[int, ...] = ()
    creep: float = 0.008
    outlier_fraction: float = 0.0
    flagged_fraction: float = 0.0
    range_m: float = float("inf")


@dataclass
class CalibrationTruth:
    """The ground truth of a simulated calibration run (per sample unless noted)."""

    t: Array
    T_base_flange: Array  #: (F, 4, 4)
    p_sensor_source: Array  #: (F, 3) true sensor position, source frame
    T_base_source: Array
    T_flange_sensor: Array
    field: TrackerField
    hold_windows: list[tuple[float, float]] = dc_field(default_factory=list)  #: per pose (start, end) s


def _job_sequence(job: Any, cell: Any, robot: Any) -> tuple[Array, list[tuple[str, float, int]]]:
    """The job's solved positions (K, 6) and its (op, value, position) sequence: ("move", VJ %, k) and
    ("timer", s, -1)."""
    from ..pipeline import place_job_positions

    placed = place_job_positions(job, cell, robot, [])
    if placed is None or not placed[1].all():
        raise ValueError("the calibration job has positions this cell cannot reach")
    q = placed[0]
    seq = []
    for ins in job.instructions:
        if getattr(ins, "op", "") == "move":
            vj = ins.speed.value if ins.speed is not None and ins.speed.kind == "VJ" else 10.0
            seq.append(("move", float(vj), ins.targets[0].index))
        elif getattr(ins, "op", "") == "timer":
            seq.append(("timer", float(ins.seconds), -1))
    return q, seq


def _timeline(q: Array, seq: list, velocity: Array, faults: Faults, rng: np.random.Generator) -> tuple:
    """Knots (time, q) of the joint motion with 'move'/'hold' kinds, and each pose's hold window."""
    scale = rng.uniform(0.85, 1.25)
    knots_t, knots_q, kinds = [0.0], [q[seq[0][2]] + np.radians([2.0, -2.0, 2.0, 0, 0, 0])], []
    holds: list[tuple[float, float]] = []
    pose = -1
    for op, val, k in seq:
        t0, q0 = knots_t[-1], knots_q[-1]
        if op == "move":
            pose += 1
            dur = float((np.abs(q[k] - q0) / (velocity * val / 100.0)).max()) * scale + rng.uniform(0.2, 0.5)
            if pose - 1 in faults.extra_stop:  # stop halfway, stay, go on
                qm = 0.5 * (q0 + q[k])
                knots_t += [t0 + dur / 2, t0 + dur / 2 + faults.extra_stop_s]
                knots_q += [qm, qm]
                kinds += ["move", "hold"]
                t0 = knots_t[-1]
            knots_t.append(t0 + dur)
            knots_q.append(q[k])
            kinds.append("move")
        else:
            if pose in faults.missed_hold:
                holds.append((t0, t0))
                continue
            knots_t.append(t0 + val)
            knots_q.append(q0)
            kinds.append("creep" if pose in faults.moving_pose else "hold")
            holds.append((t0, t0 + val))
    return np.array(knots_t), np.array(knots_q), kinds, holds


def _sample_q(t: Array, kt: Array, kq: Array) -> Array:
    """Joint positions at times t: a smooth (cosine) profile between consecutive knots."""
    i = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    u = np.clip((t - kt[i]) / np.maximum(kt[i + 1] - kt[i], 1e-9), 0.0, 1.0)
    s = 0.5 - 0.5 * np.cos(np.pi * u)
    return kq[i] + (kq[i + 1] - kq[i]) * s[:, None]


def simulate_calibration_run(
    job_path: str | Path,
    cell: Cell,
    *,
    T_base_source: Array,
    T_flange_sensor: Array,
    field: TrackerField,
    faults: Faults = Faults(),
    position_noise: float = 0.0001,
    orientation_noise: float = float(np.radians(0.03)),
    rate_hz: float = 240.0,
    seed: int = 0,
) -> tuple[TrackerFrames, CalibrationTruth]:
    """Execute CALIB.JBI in ``cell`` (true frames given) and record the flange's sensor.

    Returns
    -------
    (TrackerFrames, CalibrationTruth)
        The recording (station 1, source frame; write it with :mod:`hp6glue.capture.writers`) and the truth.
    """
    from ..inform import parse_job
    from ..plan import robot_for_cell

    rng = np.random.default_rng(seed)
    robot = robot_for_cell(cell)
    q, seq = _job_sequence(parse_job(job_path), cell, robot)
    vel = robot.limits.velocity * cell.limits.joint_speed_override
    kt, kq, kinds, holds = _timeline(q, seq, vel, faults, rng)
    t = np.arange(int((kt[-1] + 1.0) * rate_hz)) / rate_hz
    qs = _sample_q(t, kt, kq)
    T_bf = robot.fk(qs, "tool0")
    seg = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kinds) - 1)
    creep = np.array([k == "creep" for k in kinds])[seg]
    if creep.any():  # the flange keeps drifting along base x during these holds
        u = (t - kt[seg]) / np.maximum(kt[seg + 1] - kt[seg], 1e-9)
        T_bf[creep, 0, 3] += faults.creep * np.clip(u[creep], 0, 1)
    T_ss = np.linalg.inv(T_base_source) @ T_bf @ T_flange_sensor
    p_true = T_ss[:, :3, 3]
    p, qm = field.apply(p_true, frames.matrix_to_quat(T_ss[:, :3, :3]))
    n = len(t)
    p = p + rng.normal(0.0, position_noise, (n, 3))
    qm = frames.quat_multiply(frames.rotvec_to_quat(rng.normal(0.0, orientation_noise, (n, 3))), qm)
    err = np.zeros(n, dtype=np.uint8)
    out = rng.random(n) < faults.outlier_fraction
    if out.any():
        d = rng.normal(size=(int(out.sum()), 3))
        p[out] += d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.02, 0.05, (int(out.sum()), 1))
        w = rng.normal(size=(int(out.sum()), 3))
        w *= np.radians(rng.uniform(2, 5, (len(w), 1))) / np.linalg.norm(w, axis=1, keepdims=True)
        qm[out] = frames.quat_multiply(frames.rotvec_to_quat(w), qm[out])
    flag = rng.random(n) < faults.flagged_fraction
    p[flag] += rng.uniform(-0.3, 0.3, (int(flag.sum()), 3))
    err[flag] = ord("e")
    err[np.linalg.norm(p_true, axis=1) > faults.range_m] = ord("u")
    rec = TrackerFrames(frame=np.arange(n, dtype=np.int64), sensors=(1,), position=p[None],
                        quaternion=frames.quat_continuous(qm)[None], error_code=err[None],
                        repeat=np.zeros(n, dtype=np.int64), rate_hz=float(rate_hz))  # fmt: skip
    truth = CalibrationTruth(t, T_bf, p_true, np.asarray(T_base_source, float), np.asarray(T_flange_sensor, float),
                             field, holds)  # fmt: skip
    return rec, truth


def zero_mean_source(T_base_source: Array, field: TrackerField, p_true: Array) -> Array:
    """The true source pose in the calibration's gauge: the one in which the field's position and orientation
    errors average to zero over the true sensor positions ``p_true`` (N, 3) of the poses used.

    A constant position error is indistinguishable from a shifted source and a constant orientation error
    from a rotated one, for any measurement through the tracker; this is the pose a calibration can find."""
    w_bar = frames.quat_to_rotvec(frames.quat_average(frames.rotvec_to_quat(field.rotation_error(p_true))))
    R = T_base_source[:3, :3] @ frames.rotvec_to_matrix(-w_bar)
    b = p_true @ T_base_source[:3, :3].T + T_base_source[:3, 3]
    p_m = p_true + field.position_error(p_true)
    return frames.make_transform(R, b.mean(0) - R @ p_m.mean(0))


def random_calibration_world(
    cell: Any, poses: dict[str, Any], seed: int = 0
) -> tuple[Array, Array, TrackerField]:
    """True ``T_base_source`` (the cell's nominal source 2 cm / 3 deg off), ``T_flange_sensor`` (the
    nominal mount 3 mm / 2 deg off) and a field drawn over the planned sensor positions."""
    from ..cell import pose_matrix
    from .field import draw_field

    rng = np.random.default_rng(50_000 + seed)
    T_nom = poses.get("T_base_source_nominal")
    T_bs0 = np.eye(4) if T_nom is None else np.asarray(T_nom, float)
    T_bs = T_bs0 @ pose_matrix(rng.normal(0, 0.02, 3), np.radians(rng.normal(0, 3, 3)))
    T_fs = np.asarray(poses["T_flange_sensor_nominal"], float) @ pose_matrix(
        rng.normal(0, 0.003, 3), np.radians(rng.normal(0, 2, 3))
    )
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]], float)
    vol = (np.linalg.inv(T_bs) @ T_bf @ T_fs)[:, :3, 3]
    return T_bs, T_fs, draw_field(rng, vol)


def simulated_world_run(
    job_path: str | Path, cell: Any, *, seed: int = 0, faults: Faults = Faults()
) -> tuple:
    """A random calibration world (:func:`random_calibration_world`, from the job's poses.json next to it)
    and the run of CALIB.JBI in it: (TrackerFrames, CalibrationTruth)."""
    from ..calibrate.tracker_plan import load_poses

    poses = load_poses(Path(job_path).parent / "poses.json")
    T_bs, T_fs, f = random_calibration_world(cell, poses, seed)
    return simulate_calibration_run(job_path, cell, T_base_source=T_bs, T_flange_sensor=T_fs, field=f,
                                    faults=faults, seed=seed)  # fmt: skip

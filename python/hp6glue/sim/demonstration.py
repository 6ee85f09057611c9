"""Demonstration simulator: a worker applying a bead along a path, seen by a LIBERTY tracker.

:func:`simulate_demonstration` composes the steps: the gun's true motion (:mod:`hp6glue.sim.worker`), the
sensor's true pose through the marker-tip transform, what the tracker reports (:mod:`hp6glue.sim.tracker`: z
error growing with source-sensor distance, x/y bias, noise and slow orientation drift, an optional static
field, dropouts, repeated rows, hemisphere flips, out-of-map codes), into a :class:`SimulatedRecording`
(:mod:`hp6glue.sim.recording`: written in the real formats plus the ground truth). Everything is seeded and
deterministic. This module keeps every public name of those modules.

Angles follow docs/conventions.md: ``R_W_T = R_W_P @ Ry(travel) @ Rx(work) @ Rz(spin)`` with
``R_W_P = [t, (-n) x t, -n]``. The marker pose is ``T_S_M = T_S_W @ T_W_T @ inv(T_M_T)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import frames
from ..capture.writers import TrackerFrames
from .field import TrackerField
from .recording import FORMATS, GroundTruth, SimulatedRecording, bead_line, load_ground_truth
from .tracker import TrackerModel, tracker_readings
from .worker import (  # noqa: F401  (the phases and the models are re-exported: callers import them here)
    PHASE_LEAD_IN,
    PHASE_LEAD_OUT,
    PHASE_PAUSE_END,
    PHASE_PAUSE_START,
    PHASE_TRAVEL,
    SkillModel,
    _rot,
    gun_motion,
)

__all__ = [
    "FORMATS",
    "GroundTruth",
    "SimulatedRecording",
    "SkillModel",
    "TrackerModel",
    "default_T_marker_tip",
    "default_T_source_work",
    "bead_line",
    "load_ground_truth",
    "rounded_rectangle",
    "simulate_demonstration",
    "simulate_pivot",
]


def default_T_source_work() -> NDArray[np.float64]:
    """The source 0.5 m from the glass: work origin at (0.45, 0.05, 0.20) m in the source frame (+z down),
    work z (bead side, up) along source -z, rotated 10 deg about the vertical."""
    R = frames.polhemus_to_matrix([10.0, 0.0, 180.0])
    return frames.make_transform(R, [0.45, 0.05, 0.20])


def default_T_marker_tip() -> NDArray[np.float64]:
    """A sensor on the gun body: tip 160 mm ahead of it, off-axis, tool axis not aligned with the sensor."""
    return frames.make_transform(frames.polhemus_to_matrix([30.0, -20.0, 90.0]), [0.02, -0.01, 0.16])


def rounded_rectangle(
    width: float = 0.4,
    height: float = 0.25,
    radius: float = 0.04,
    *,
    spacing: float = 0.002,
    sag: float = 0.01,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A closed rounded rectangle on a gently curved (cylindrical) surface, for tests and examples.

    Parameters
    ----------
    width, height, radius : float
        Rectangle size and corner radius, m (centred on the origin, in the x-y plane).
    spacing : float
        Point spacing along the path, m.
    sag : float
        Surface height drop at ``x = +-width/2`` (the surface is ``z = -sag * (2x/width)**2``), m.

    Returns
    -------
    points : (N, 3) m, counter-clockwise seen from +z, not repeating the first point
    normals : (N, 3) unit surface normals (+z side)
    """
    a, b, r = width / 2 - radius, height / 2 - radius, radius
    perim = 4 * a + 4 * b + 2 * np.pi * r
    s = np.arange(0.0, perim, spacing)
    segs = [2 * b, np.pi * r / 2, 2 * a, np.pi * r / 2, 2 * b, np.pi * r / 2, 2 * a, np.pi * r / 2]
    edges = np.concatenate([[0], np.cumsum(segs)])
    k = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, 7)
    u = s - edges[k]
    x = np.empty_like(s)
    y = np.empty_like(s)
    centres = [(a, b), (-a, b), (-a, -b), (a, -b)]
    for seg in range(8):
        m = k == seg
        if seg % 2 == 0:  # straight: right side going up, top going left, left going down, bottom going right
            side = seg // 2
            if side == 0:
                x[m], y[m] = a + r, -b + u[m]
            elif side == 1:
                x[m], y[m] = a - u[m], b + r
            elif side == 2:
                x[m], y[m] = -a - r, b - u[m]
            else:
                x[m], y[m] = -a + u[m], -b - r
        else:
            c = centres[seg // 2]
            ang = (seg // 2) * np.pi / 2 + u[m] / r
            x[m], y[m] = c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)
    z = -sag * (2 * x / width) ** 2
    dzdx = -sag * 8 * x / width**2
    n = np.column_stack([-dzdx, np.zeros_like(x), np.ones_like(x)])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.column_stack([x, y, z]), n


def simulate_demonstration(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    closed: bool,
    skill: SkillModel | None = None,
    tracker: TrackerModel | None = None,
    T_source_work: ArrayLike | None = None,
    T_marker_tip: ArrayLike | None = None,
    rate_hz: float = 240.0,
    seed: int = 0,
    T_source_reference: ArrayLike | None = None,
    host_time_start: float = 1.7e9,
    field: TrackerField | None = None,
) -> SimulatedRecording:
    """Simulate a worker applying a bead along a path, recorded by a LIBERTY tracker.

    Parameters
    ----------
    points : (N, 3) m
        Bead path in the work frame (any polyline; for a closed one the first point is not repeated).
    normals : (N, 3)
        Surface normals at the points (bead side).
    closed : bool
        Whether the path closes on itself.
    skill : SkillModel, optional
    tracker : TrackerModel, optional
    T_source_work : (4, 4), optional
        Work frame in the tracker source frame (default :func:`default_T_source_work`).
    T_marker_tip : (4, 4), optional
        Nozzle tip in the marker frame (default :func:`default_T_marker_tip`).
    rate_hz : float
        Tracker rate per sensor.
    seed : int
    T_source_reference : (4, 4), optional
        Pose of a second, static sensor (station 2) in the source frame, recorded with the same errors.
    field : hp6glue.sim.field.TrackerField, optional
        Static position-dependent distortion added on top of ``tracker``'s errors (use a tracker without its
        own z error and slow drift, e.g. :meth:`TrackerModel.noise_only`, for a field-only world).

    Returns
    -------
    SimulatedRecording
    """
    P = np.asarray(points, dtype=np.float64)
    Nrm = np.asarray(normals, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2 or Nrm.shape != P.shape:
        raise ValueError(f"points and normals must be (N, 3) with N >= 2, got {P.shape} and {Nrm.shape}")
    if not (np.isfinite(P).all() and np.isfinite(Nrm).all()):
        raise ValueError("points/normals: not finite")
    sk, tr = skill or SkillModel(), tracker or TrackerModel()
    T_SW = np.asarray(default_T_source_work() if T_source_work is None else T_source_work, dtype=np.float64)
    T_MT = np.asarray(default_T_marker_tip() if T_marker_tip is None else T_marker_tip, dtype=np.float64)
    rng = np.random.default_rng(seed)
    gun = gun_motion(P, Nrm, closed, sk, rate_hz, rng)
    # marker poses in the source frame (and the static reference sensor's, when there is one)
    T_SM = frames.compose(T_SW, gun.T_work_tip, frames.invert(T_MT))
    true_p, true_q = [T_SM[:, :3, 3]], [frames.matrix_to_quat(T_SM[:, :3, :3])]
    sensors: tuple[int, ...] = (1,)
    if T_source_reference is not None:
        T_ref = np.asarray(T_source_reference, dtype=np.float64)
        true_p.append(np.repeat(T_ref[None, :3, 3], len(gun.t), 0))
        true_q.append(np.repeat(frames.matrix_to_quat(T_ref[:3, :3])[None], len(gun.t), 0))
        sensors = (1, 2)
    tp, tq = np.stack(true_p), np.stack(true_q)
    rep, mirrored = tracker_readings(tp, tq, sensors, tr, rng, rate_hz=rate_hz, field=field,
                                     host_time_start=host_time_start, seed=seed)  # fmt: skip
    return SimulatedRecording(
        rate_hz=float(rate_hz), t=gun.t, tip_position=gun.tip, path_position=gun.path_position,
        gun_quaternion=frames.matrix_to_quat(gun.R_work_tip), tcp_speed=gun.speed, s=gun.s,
        bead_on=(gun.phase == PHASE_PAUSE_START) | (gun.phase == PHASE_TRAVEL), phase=gun.phase,
        travel_angle=gun.travel, work_angle=gun.work, spin=gun.spin, marker_position=tp, marker_quaternion=tq,
        reported=rep, mirrored=mirrored, T_source_work=T_SW, T_marker_tip=T_MT, skill=sk, tracker=tr,
        field=field, sensors=sensors, seed=int(seed), path_length=gun.length, closed=bool(closed),
    )  # fmt: skip


def simulate_pivot(
    T_marker_tip: ArrayLike | None = None,
    pivot_in_source: ArrayLike = (0.5, 0.0, 0.3),
    *,
    n: int = 1200,
    max_tilt: float = float(np.radians(35.0)),
    orientation_noise: float = float(np.radians(0.5)),
    position_noise: float = 0.0003,
    outlier_fraction: float = 0.0,
    rate_hz: float = 240.0,
    seed: int = 0,
) -> TrackerFrames:
    """A pivot-calibration recording: the gun rocked about its fixed nozzle tip.

    The gun tilts up to ``max_tilt`` from the vertical in all directions and spins about it; the tracker
    adds orientation and position noise, and ``outlier_fraction`` of the samples get a gross error
    (2-5 cm). Returns the reported frames (station 1) for the writers or for
    :func:`hp6glue.calibrate.pivot_calibration` directly.
    """
    T_MT = np.asarray(default_T_marker_tip() if T_marker_tip is None else T_marker_tip, dtype=np.float64)
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    T = t[-1] if n > 1 else 1.0
    phi = 2 * np.pi * 3 * t / T
    tilt = max_tilt * (0.3 + 0.7 * np.abs(np.sin(np.pi * 2 * t / T)))
    spin = np.radians(40.0) * np.sin(2 * np.pi * t / T)
    rv_tilt = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n)]) * tilt[:, None]
    R_ST = frames.rotvec_to_matrix(rv_tilt) @ _rot("z", spin) @ frames.polhemus_to_matrix([0.0, 0.0, 180.0])
    T_ST = np.zeros((n, 4, 4))
    T_ST[:, :3, :3] = R_ST
    T_ST[:, :3, 3] = np.asarray(pivot_in_source, dtype=np.float64)
    T_ST[:, 3, 3] = 1
    T_SM = frames.compose(T_ST, frames.invert(T_MT))
    p = T_SM[:, :3, 3] + rng.normal(0, position_noise, (n, 3))
    q = frames.quat_multiply(
        frames.rotvec_to_quat(rng.normal(0, orientation_noise, (n, 3))),
        frames.matrix_to_quat(T_SM[:, :3, :3]),
    )
    out = rng.random(n) < outlier_fraction
    if out.any():
        dirs = rng.normal(size=(int(out.sum()), 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        p[out] += dirs * rng.uniform(0.02, 0.05, (int(out.sum()), 1))
    return TrackerFrames(
        frame=np.arange(n, dtype=np.int64),
        sensors=(1,),
        position=p[None],
        quaternion=q[None],
        error_code=np.zeros((1, n), dtype=np.uint8),
        repeat=np.zeros(n, dtype=np.int64),
        rate_hz=float(rate_hz),
    )

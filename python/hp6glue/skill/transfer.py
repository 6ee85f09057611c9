"""Skill transfer composed: :func:`transfer_skill` runs registration, association, the tracker-error
corrections, the profiles and the waypoint reduction, bead by bead, into a :class:`ToolPath`.

The steps hand plain data to each other: the demonstration's arrays (:func:`_demo_arrays`), a
:class:`Registration` (:func:`register`), the samples in the work frame with their bead associations
(:class:`WorkSamples`, :func:`work_samples`), per bead the dense targets (:class:`DenseBead`,
:func:`dense_bead`) and the waypoints cut from them (:class:`BeadWaypoints`, :func:`bead_waypoints`), and the
concatenation (:func:`tool_path`). Nothing here opens a file: the caller loads the calibration.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..errors import InputError, ValidationError
from .angles import angles_to_matrix, matrix_to_angles, path_frames
from .association import associate, bead_span_from_trigger
from .corrections import _remove_path_offset, _remove_tilt_error
from .model import (
    KIND_APPROACH,
    KIND_BEAD,
    KIND_RETRACT,
    Array,
    BeadAssociation,
    BeadInfo,
    DensePath,
    GunEvent,
    PathProfile,
    Registration,
    ToolPath,
)
from .paths import dense_path
from .profile import apply_adjustments, orientation_profile, speed_profile
from .registration import _bias_for_calibration, _score_registration, register_demonstration
from .uncertainty import _reused_uncertainty
from .waypoints import _segment_speed, fit_waypoint_orientations, reduce_waypoints

if TYPE_CHECKING:
    from ..cad import BeadPath
    from ..calibrate import Calibration
    from ..capture import Demonstration
    from ..cell import Cell, IoConfig, LimitsConfig, ProcessConfig

#: the waypoints are cut within this fraction of the cell's path position and angle tolerances, so the
#: written program keeps a margin to the bounds the checks apply
TOLERANCE_MARGIN = 0.9
#: the waypoints' MOVL stays within this of the demonstrated orientation (rad), or within the cell's angle
#: tolerance times the margin when that is tighter: a fidelity budget, not the check's bound. At the check's
#: 0.9 deg the slerps between waypoints added 0.4 deg RMS to the orientation in quadrature (benchmarks/
#: fidelity_budget.py on the shared worlds), more than the pipeline's whole 0.3 deg share; at 0.5 deg 0.2 deg,
#: for ~15 % more waypoints
WAYPOINT_ANGLE_TOL = math.radians(0.5)
#: a closed bead's demonstration may overlap its start by this fraction of its length before it is trimmed
CLOSED_OVERLAP = 1.05


def _demo_arrays(
    demonstration: Demonstration, T_marker_tip: Array | None
) -> tuple[Array, Array, Array, Array]:
    """Time, tip position, tip orientation and sensor position (for the distance-dependent error), cleaned."""
    t = np.asarray(demonstration.t, dtype=np.float64)
    p = np.asarray(demonstration.position, dtype=np.float64)
    q = np.asarray(demonstration.quaternion, dtype=np.float64)
    if t.ndim != 1 or p.shape != (len(t), 3) or q.shape != (len(t), 4):
        raise InputError(
            f"demonstration: expected t (N,), position (N, 3), quaternion (N, 4); got {t.shape}, {p.shape}, {q.shape}",
            field="demonstration",
        )
    good = np.isfinite(t) & np.isfinite(p).all(axis=1) & np.isfinite(q).all(axis=1)
    good &= np.linalg.norm(q, axis=1) > 0.5
    flags = getattr(demonstration, "flags", None)
    if flags is not None and np.shape(flags) == t.shape:
        # out of the tracker's map or a device error: the pose is not trusted
        good &= (np.asarray(flags).astype(np.int64) & (4 | 8)) == 0
    t, p, q = t[good], p[good], q[good]
    order = np.argsort(t, kind="stable")
    t, p, q = t[order], p[order], q[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, p, q = t[keep], p[keep], q[keep]
    if len(t) < 20:
        raise InputError(f"demonstration: only {len(t)} usable samples", field="demonstration")
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    sensor = p.copy()
    if T_marker_tip is not None:
        p = p + R @ T_marker_tip[:3, 3]
        R = R @ T_marker_tip[:3, :3]
    return t, p, R, sensor


def _calibration_T(calibration: Calibration | Array | None) -> Array:
    """The calibration's ``T_work_source`` (4, 4), checked."""
    if calibration is None:
        raise ValueError("no calibration")
    T = getattr(calibration, "T_work_source", calibration)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(
            f"calibration: expected a 4x4 T_work_source, got shape {T.shape}", field="calibration"
        )
    return T


def register(
    t: Array,
    p_src: Array,
    p_sensor: Array,
    paths: Sequence[DensePath],
    cell: Cell,
    calibration: Calibration | Array | None,
    registration_prior: tuple[Array, Array] | None,
    notes: list[str],
) -> Registration:
    """Step 1: the registration, from the calibration's ``T_work_source`` when it has one (only the z-bias model
    fitted, its saved uncertainty kept), otherwise automatic (:func:`register_demonstration`), started from the
    cell's nominal source pose or within ``registration_prior``. Appends what it found to ``notes``."""
    proc = cell.process
    if calibration is not None and getattr(calibration, "T_work_source", calibration) is not None:
        reg = _bias_for_calibration(
            _calibration_T(calibration), p_src, paths, proc.demo_standoff,
            bias_powers=cell.registration.z_bias_powers, p_sensor=p_sensor,
        )  # fmt: skip
        reg = _reused_uncertainty(reg, getattr(calibration, "registration", None), proc.registration_axis_tol)
        return _score_registration(reg, p_src, paths, 0.015, 0.010, 0.8, check=True, p_sensor=p_sensor)
    init = None
    T_F_S = cell.tracker.T_world_source
    if T_F_S is not None:
        init = np.linalg.inv(cell.workpiece.T_world_work) @ T_F_S
    prior_T, prior_C = (None, None) if registration_prior is None else registration_prior
    reg = register_demonstration(
        t,
        p_src,
        paths,
        T_work_source_init=init if prior_T is None else prior_T,
        standoff=proc.demo_standoff,
        p_sensor=p_sensor,
        prior_T_work_source=prior_T,
        prior_covariance=prior_C,
        axis_tol=proc.registration_axis_tol,
        z_weight=cell.registration.z_weight,  # the cell's z-error model options
        bias_powers=cell.registration.z_bias_powers,
        bias_saturation=cell.registration.z_bias_saturation,
    )
    notes.append(
        f"automatic registration: lateral residual {reg.residual_xy_rms * 1e3:.2f} mm RMS, "
        f"z residual {reg.residual_z_rms * 1e3:.1f} mm RMS after the z-bias model, "
        f"coverage {reg.coverage * 100:.0f} %"
    )
    notes.append(reg.describe())
    return reg


@dataclass(frozen=True)
class WorkSamples:
    """The demonstration in the work frame, after registration and the tracker-error corrections.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times (s).
    p_work : ndarray (N, 3)
        Tip positions (m, work frame).
    R_work : ndarray (N, 3, 3)
        Tip orientations in the work frame.
    assocs : tuple of BeadAssociation
        The demonstrated beads, in the order they were demonstrated.
    """

    t: Array
    p_work: Array
    R_work: Array
    assocs: tuple[BeadAssociation, ...]


def work_samples(
    demonstration: Demonstration,
    t: Array,
    p_src: Array,
    R_src: Array,
    p_sensor: Array,
    reg: Registration,
    paths: Sequence[DensePath],
    cell: Cell,
    notes: list[str],
) -> WorkSamples:
    """Steps 2 and the corrections: the samples into the work frame, associated with the beads; the tracker's
    offset along the path and its tilt removed when the cell asks; bead start and end from the gun's trigger
    when it was recorded."""
    proc, io = cell.process, cell.io
    p_work = reg.tip_in_work(p_src, p_sensor)
    R_work = reg.T_work_source[:3, :3] @ R_src
    assocs = associate(t, p_work, paths, min_speed=proc.min_bead_speed)
    if not assocs:
        raise ValidationError("no bead was demonstrated: the gun never moved along a bead path")
    if proc.estimate_path_offset:
        p_work, assocs = _remove_path_offset(t, p_work, assocs, paths, proc, notes)
    if proc.estimate_tilt_error:
        # the z-error model's own terms are fitted with the tilt: its misfit is not the tracker's tilt
        zb = reg.z_basis(p_sensor)
        z_terms = zb if zb.shape[1] else None
        p_work, R_work, assocs = _remove_tilt_error(
            t, p_work, R_work, reg.tip_in_work(p_sensor, p_sensor), assocs, paths, proc, notes, z_terms
        )
    # the worker's trigger, when recorded, says where the glue ran (after any re-association above)
    if getattr(demonstration, "trigger", None) is not None:
        assocs = bead_span_from_trigger(assocs, t, demonstration.trigger_events(), io.on_lead, io.off_lag)
        notes.append("bead start and end from the gun's trigger (with [io] on_lead_ms / off_lag_ms)")
        if not assocs:
            raise ValidationError(
                "no bead: the gun's trigger was never pressed while it moved along a bead path"
            )
    return WorkSamples(t, p_work, R_work, tuple(assocs))


@dataclass(frozen=True)
class DenseBead:
    """One bead's dense targets: the demonstrated profile (adjusted, speed clipped) on a fine arclength grid and
    the TCP poses it gives.

    Attributes
    ----------
    assoc : BeadAssociation
        The bead's association (untrimmed).
    path : DensePath
        The bead's dense path, reversed when demonstrated reversed.
    s_start, s_end : float
        The arclength range laid (m, unwrapped), trimmed to the path.
    profile : PathProfile
        The adjusted profile on the grid ``profile.s`` (K,), the speed clipped to the cell's limits.
    spin_free : ndarray (K,) bool
        Where planning may change the spin.
    bounds : list of float
        Arclengths where adjustments start or end (waypoints are kept there).
    P : ndarray (K, 3)
        TCP positions (m, work frame): the path raised by the stand-off.
    R : ndarray (K, 3, 3)
        TCP orientations in the work frame.
    T : ndarray (K, 4, 4)
        The same as poses.
    tangents, normals : ndarray (K, 3)
        The path's at the grid points.
    """

    assoc: BeadAssociation
    path: DensePath
    s_start: float
    s_end: float
    profile: PathProfile
    spin_free: NDArray[np.bool_]
    bounds: list[float]
    P: Array
    R: Array
    T: Array
    tangents: Array
    normals: Array


def _laid_range(a: BeadAssociation, dp: DensePath, notes: list[str]) -> tuple[float, float]:
    """The arclength range (m, unwrapped) the robot lays: an overlap of a closed bead's start trimmed to
    :data:`CLOSED_OVERLAP`, an open bead's range kept on the path."""
    s0, s1 = a.s_start, a.s_end
    if dp.closed and s1 - s0 > dp.length * CLOSED_OVERLAP:
        s1 = s0 + dp.length * CLOSED_OVERLAP
        notes.append(f"bead {a.bead}: the demonstration overlaps its start by more than 5 %; trimmed")
    if not dp.closed:
        s0, s1 = max(0.0, s0), min(dp.length, s1)
    return s0, s1


def _within(a: BeadAssociation, s0: float, s1: float) -> BeadAssociation:
    """The association's samples within the arclength range [s0, s1], which becomes its start and end."""
    sel = (a.s >= s0) & (a.s <= s1)
    return BeadAssociation(
        a.bead,
        a.reversed,
        a.sample_index[sel],
        a.s[sel],
        a.t_start,
        a.t_end,
        s0,
        s1,
        a.pauses,
        None if a.s_raw is None else a.s_raw[sel],
    )


def dense_bead(
    a: BeadAssociation,
    paths: Sequence[DensePath],
    samples: WorkSamples,
    cell: Cell,
    dense_step: float,
    notes: list[str],
) -> DenseBead:
    """Step 3 for one bead: the demonstrated orientation and speed profiles on a grid of ``dense_step``, the
    cell's adjustments applied, the speed clipped to the cell's limits, and the dense TCP poses."""
    proc, lim = cell.process, cell.limits
    dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
    if a.reversed:
        notes.append(f"bead {a.bead}: demonstrated against the CAD direction; the robot follows the worker")
    s0, s1 = _laid_range(a, dp, notes)
    n = max(2, math.ceil((s1 - s0) / dense_step) + 1)
    grid = np.linspace(s0, s1, n)
    a_sel = _within(a, s0, s1)
    work, travel, spin = orientation_profile(
        samples.R_work[a_sel.sample_index], a_sel, dp, grid, proc.orientation_smoothing_length / 2
    )
    speed = speed_profile(samples.t, a_sel, grid, proc.smoothing_length / 2, rate_window=0.06)
    prof = PathProfile(grid, work, travel, spin, speed)
    prof, free, bounds = apply_adjustments(prof, a.bead, cell.adjustments, dp.length, dp.closed)
    v = np.clip(prof.speed, proc.min_bead_speed, lim.max_tcp_speed)
    if np.any(prof.speed > lim.max_tcp_speed):
        notes.append(
            f"bead {a.bead}: demonstrated speed up to {prof.speed.max() * 1e3:.0f} mm/s clipped to "
            f"{lim.max_tcp_speed * 1e3:.0f} mm/s"
        )
    pts, tt, nn = dp.at(grid)
    P = pts + proc.standoff * nn
    R = path_frames(tt, nn) @ angles_to_matrix(prof.work, prof.travel, prof.spin)
    T_dense = np.tile(np.eye(4), (n, 1, 1))
    T_dense[:, :3, :3] = R
    T_dense[:, :3, 3] = P
    clipped = PathProfile(grid, prof.work, prof.travel, prof.spin, v)
    return DenseBead(a, dp, s0, s1, clipped, free, bounds, P, R, T_dense, tt, nn)


@dataclass(frozen=True)
class BeadWaypoints:
    """One bead's waypoints: approach, the kept dense points, retract (W = M + 2 rows).

    Attributes
    ----------
    T : ndarray (W, 4, 4)
        TCP poses (work frame).
    speed : ndarray (W,)
        Speed (m/s) of the move arriving at each.
    kind : list of str
    s : ndarray (W,)
        Arclength (m, unwrapped); NaN for approach and retract.
    angles : ndarray (W, 3)
        (work, travel, spin) (rad) as written, relative to the path frame.
    spin_free : ndarray (W,) bool
    on, off : int
        Indices (into these rows) of the waypoints where the gun switches on and off.
    """

    T: Array
    speed: Array
    kind: list[str]
    s: Array
    angles: Array
    spin_free: NDArray[np.bool_]
    on: int
    off: int


def _gun_switch_points(grid: Array, v: Array, io: IoConfig) -> tuple[int, int]:
    """Dense indices where the gun switches on and off, at exact times along the profile (a negative on-lead
    or off-lag moves the switch into the bead)."""
    dts = np.diff(grid) / (0.5 * (v[1:] + v[:-1]))
    time = np.concatenate([[0.0], np.cumsum(dts)])
    on_k = 0
    if io.on_lead < 0:
        on_k = int(np.searchsorted(time, -io.on_lead))
    off_k = len(grid) - 1
    if io.off_lag < 0:
        off_k = int(np.searchsorted(time, time[-1] + io.off_lag))
    return on_k, off_k


def bead_waypoints(
    bead: DenseBead, io: IoConfig, lim: LimitsConfig, proc: ProcessConfig, speed_tol: float
) -> BeadWaypoints:
    """Steps 4 and 5 for one bead: the fewest dense points within the tolerances (kept where the gun switches
    and adjustments begin or end), their orientations fitted when the cell asks, time-preserving segment
    speeds, and the approach and retract along the tool axis."""
    grid, v = bead.profile.s, bead.profile.speed
    on_k, off_k = _gun_switch_points(grid, v, io)
    must = [int(np.argmin(np.abs(grid - b))) for b in bead.bounds]
    must += [k for k, moved in ((on_k, io.on_lead < 0), (off_k, io.off_lag < 0)) if moved]
    P, R = bead.P, bead.R
    ang_tol = min(lim.path_angle_tol * TOLERANCE_MARGIN, WAYPOINT_ANGLE_TOL)
    keep = reduce_waypoints(
        P,
        R,
        v,
        pos_tol=lim.path_position_tol * TOLERANCE_MARGIN,
        ang_tol=ang_tol,
        speed_tol=speed_tol,
        must_keep=must,
    )
    # segment speeds: time-preserving constant speed over each kept segment
    seg_v = [_segment_speed(P, v, int(i), int(j)) for i, j in itertools.pairwise(keep)]
    T_bead = bead.T[keep].copy()
    if proc.fit_waypoint_orientations:
        T_bead[:, :3, :3] = fit_waypoint_orientations(P, R, keep, ang_tol)
    # approach and retract: back along the first and last waypoints' tool axis (tool z into the glass)
    T_app, T_ret = T_bead[0].copy(), T_bead[-1].copy()
    T_app[:3, 3] -= proc.approach_height * T_app[:3, 2]
    T_ret[:3, 3] -= proc.approach_height * T_ret[:3, 2]
    wp_T = np.concatenate([T_app[None], T_bead, T_ret[None]])
    wp_v = np.concatenate([[proc.approach_speed], [proc.approach_speed], seg_v, [proc.approach_speed]])
    # the angles of the waypoints as written (after the orientation fit), relative to the path frame
    R_P_W = np.swapaxes(path_frames(bead.tangents[keep], bead.normals[keep]), 1, 2)
    wp_ang = np.stack(matrix_to_angles(R_P_W @ wp_T[1:-1, :3, :3]), axis=1)
    free = bead.spin_free[keep]
    return BeadWaypoints(
        T=wp_T,
        speed=wp_v,
        kind=[KIND_APPROACH] + [KIND_BEAD] * len(keep) + [KIND_RETRACT],
        s=np.concatenate([[np.nan], grid[keep], [np.nan]]),
        angles=np.concatenate([wp_ang[:1], wp_ang, wp_ang[-1:]]),
        spin_free=np.concatenate([free[:1], free, free[-1:]]),
        on=1 + int(np.searchsorted(keep, on_k)),
        off=1 + int(np.searchsorted(keep, off_k)),
    )


def tool_path(
    dense: Sequence[DenseBead],
    waypoints: Sequence[BeadWaypoints],
    reg: Registration,
    cell: Cell,
    notes: list[str],
) -> ToolPath:
    """The beads' waypoints one after the other, with the gun events and each bead's place in the path."""
    io = cell.io
    events: list[GunEvent] = []
    infos: list[BeadInfo] = []
    start = 0
    for d, w in zip(dense, waypoints, strict=True):
        a = d.assoc
        events.append(GunEvent(start + w.on, True, max(io.on_lead, 0.0)))
        events.append(GunEvent(start + w.off, False, max(io.off_lag, 0.0)))
        first, last = start + 1, start + len(w.speed) - 2
        infos.append(
            BeadInfo(a.bead, first, last, d.s_start, d.s_end, a.t_start, a.t_end, a.reversed, a.pauses)
        )
        start += len(w.speed)
    return ToolPath(
        T_work_tcp=np.concatenate([w.T for w in waypoints]),
        speed=np.concatenate([w.speed for w in waypoints]),
        kind=tuple(k for w in waypoints for k in w.kind),
        bead=np.concatenate(
            [np.full(len(w.speed), d.assoc.bead) for d, w in zip(dense, waypoints, strict=True)]
        ).astype(np.intp),
        s=np.concatenate([w.s for w in waypoints]),
        angles=np.concatenate([w.angles for w in waypoints]),
        spin_free=np.concatenate([w.spin_free for w in waypoints]),
        events=tuple(events),
        beads=tuple(infos),
        profiles=tuple((d.path, d.profile, d.T) for d in dense),
        registration=reg,
        notes=tuple(notes),
        standoff=cell.process.standoff,
    )


def transfer_skill(
    demonstration: Demonstration,
    bead_paths: Sequence[BeadPath],
    cell: Cell,
    calibration: Calibration | Array | None = None,
    *,
    speed_tol: float = 0.02,
    dense_step: float = 0.0005,
    registration_prior: tuple[Array, Array] | None = None,
) -> ToolPath:
    """Demonstration + CAD bead paths + cell -> :class:`ToolPath` (poses in the work frame).

    Parameters
    ----------
    demonstration : hp6glue.capture.Demonstration
        ``t (N,)`` s, ``position (N, 3)`` m and ``quaternion (N, 4)`` (w first) in the source frame; tip
        poses, or marker poses when the cell gives ``tracker.tip_offset_mm``.
    bead_paths : sequence of hp6glue.cad.BeadPath
        In the work frame.
    cell : hp6glue.cell.Cell
    calibration : hp6glue.calibrate.Calibration, ndarray (4, 4) or None
        A calibration (its ``T_marker_tip`` and ``T_work_source`` when set, a saved registration's
        uncertainty) or ``T_work_source`` itself; automatic registration without a ``T_work_source``. The
        caller loads it (e.g. the one the cell's ``[tracker] calibration`` names): skill opens no files.
    speed_tol : float
        Relative tolerance of a MOVL segment's constant speed against the demonstrated profile.
    dense_step : float
        Arclength step (m) of the dense target profile.
    registration_prior : (T_work_source (4, 4), covariance (6, 6)), optional
        What a tracker field calibration knows of the source pose (:func:`register_demonstration`'s
        ``prior_T_work_source`` and ``prior_covariance``): the automatic registration only refines within it.

    Raises
    ------
    ValidationError
        The demonstration does not follow the path, or no bead was demonstrated.
    """
    if not bead_paths:
        raise InputError("no bead path given", field="bead_paths")
    T_M_T = getattr(calibration, "T_marker_tip", None)
    if T_M_T is None:
        T_M_T = cell.tracker.T_marker_tip
    t, p_src, R_src, p_sensor = _demo_arrays(demonstration, T_M_T)
    paths = [dense_path(bp, dense_step, bead=i) for i, bp in enumerate(bead_paths)]
    notes: list[str] = []
    reg = register(t, p_src, p_sensor, paths, cell, calibration, registration_prior, notes)
    samples = work_samples(demonstration, t, p_src, R_src, p_sensor, reg, paths, cell, notes)
    dense, waypoints = [], []
    for a in samples.assocs:
        dense.append(dense_bead(a, paths, samples, cell, dense_step, notes))
        waypoints.append(bead_waypoints(dense[-1], cell.io, cell.limits, cell.process, speed_tol))
        if a.pauses:
            notes.append(f"bead {a.bead}: {len(a.pauses)} pause(s) inside the bead were not reproduced")
    return tool_path(dense, waypoints, reg, cell, notes)

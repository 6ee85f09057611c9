"""Skill transfer composed: :func:`transfer_skill` runs registration, association, the tracker-error
corrections, the profiles and the waypoint reduction, bead by bead, into a :class:`ToolPath`."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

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
    GunEvent,
    PathProfile,
    ToolPath,
)
from .paths import dense_path
from .profile import apply_adjustments, orientation_profile, speed_profile
from .registration import _bias_for_calibration, _score_registration, register_demonstration
from .uncertainty import _reused_uncertainty
from .waypoints import _segment_speed, fit_waypoint_orientations, reduce_waypoints


def _demo_arrays(demonstration: Any, T_marker_tip: Array | None) -> tuple[Array, Array, Array, Array]:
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


def _calibration_T(calibration: Any) -> Array:
    if calibration is None:
        raise ValueError("no calibration")
    T = getattr(calibration, "T_work_source", calibration)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(
            f"calibration: expected a 4x4 T_work_source, got shape {T.shape}", field="calibration"
        )
    return T


def transfer_skill(
    demonstration: Any,
    bead_paths: Sequence[Any],
    cell: Any,
    calibration: Any = None,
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
    calibration : optional
        ``T_work_source`` (4x4) or an object with that attribute; automatic registration otherwise.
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
    if calibration is None and cell.tracker.calibration is not None:
        from ..calibrate import Calibration

        calibration = Calibration.load(cell.tracker.calibration)
    T_M_T = getattr(calibration, "T_marker_tip", None)
    if T_M_T is None:
        T_M_T = cell.tracker.T_marker_tip
    t, p_src, R_src, p_sensor = _demo_arrays(demonstration, T_M_T)
    paths = [dense_path(bp, dense_step, bead=i) for i, bp in enumerate(bead_paths)]
    lim, proc, io = cell.limits, cell.process, cell.io
    notes: list[str] = []

    if calibration is not None and getattr(calibration, "T_work_source", calibration) is not None:
        reg = _bias_for_calibration(
            _calibration_T(calibration), p_src, paths, proc.demo_standoff,
            bias_powers=cell.registration.z_bias_powers, p_sensor=p_sensor,
        )  # fmt: skip
        reg = _reused_uncertainty(reg, getattr(calibration, "registration", None), proc.registration_axis_tol)
        reg = _score_registration(reg, p_src, paths, 0.015, 0.010, 0.8, check=True, p_sensor=p_sensor)
    else:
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
    poses: list[Array] = []
    speeds: list[Array] = []
    kinds: list[str] = []
    beads_idx: list[NDArray[np.intp]] = []
    s_list: list[Array] = []
    ang_list: list[Array] = []
    free_list: list[NDArray[np.bool_]] = []
    events: list[GunEvent] = []
    infos: list[BeadInfo] = []
    profiles = []
    for a in assocs:
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        if a.reversed:
            notes.append(
                f"bead {a.bead}: demonstrated against the CAD direction; the robot follows the worker"
            )
        s0, s1 = a.s_start, a.s_end
        if dp.closed and s1 - s0 > dp.length * 1.05:
            s1 = s0 + dp.length * 1.05
            notes.append(f"bead {a.bead}: the demonstration overlaps its start by more than 5 %; trimmed")
        if not dp.closed:
            s0, s1 = max(0.0, s0), min(dp.length, s1)
        n = max(2, math.ceil((s1 - s0) / dense_step) + 1)
        grid = np.linspace(s0, s1, n)
        sel = (a.s >= s0) & (a.s <= s1)
        a_sel = BeadAssociation(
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
        sigma = proc.smoothing_length / 2
        work, travel, spin = orientation_profile(
            R_work[a_sel.sample_index], a_sel, dp, grid, proc.orientation_smoothing_length / 2
        )
        speed = speed_profile(t, a_sel, grid, sigma, rate_window=0.06)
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
        profiles.append((dp, PathProfile(grid, prof.work, prof.travel, prof.spin, v), T_dense))

        # gun events at exact times along the profile: time from the start at each dense point
        dts = np.diff(grid) / (0.5 * (v[1:] + v[:-1]))
        time = np.concatenate([[0.0], np.cumsum(dts)])
        must = [int(np.argmin(np.abs(grid - b))) for b in bounds]
        on_k = 0
        if io.on_lead < 0:
            on_k = int(np.searchsorted(time, -io.on_lead))
            must.append(on_k)
        off_k = n - 1
        if io.off_lag < 0:
            off_k = int(np.searchsorted(time, time[-1] + io.off_lag))
            must.append(off_k)
        keep = reduce_waypoints(
            P,
            R,
            v,
            pos_tol=lim.path_position_tol * 0.9,
            ang_tol=lim.path_angle_tol * 0.9,
            speed_tol=speed_tol,
            must_keep=must,
        )
        base = sum(len(x) for x in speeds) + 1  # +1: the approach waypoint
        # segment speeds: time-preserving constant speed over each kept segment
        seg_v = [_segment_speed(P, v, int(i), int(j)) for i, j in itertools.pairwise(keep)]
        T_bead = T_dense[keep].copy()
        if proc.fit_waypoint_orientations:
            T_bead[:, :3, :3] = fit_waypoint_orientations(P, R, keep, lim.path_angle_tol * 0.9)
        # approach and retract: back along the first and last waypoints' tool axis (tool z into the glass)
        T_app, T_ret = T_bead[0].copy(), T_bead[-1].copy()
        T_app[:3, 3] -= proc.approach_height * T_app[:3, 2]
        T_ret[:3, 3] -= proc.approach_height * T_ret[:3, 2]
        wp_T = np.concatenate([T_app[None], T_bead, T_ret[None]])
        wp_v = np.concatenate([[proc.approach_speed], [proc.approach_speed], seg_v, [proc.approach_speed]])
        wp_kind = [KIND_APPROACH] + [KIND_BEAD] * len(keep) + [KIND_RETRACT]
        wp_s = np.concatenate([[np.nan], grid[keep], [np.nan]])
        # the angles of the waypoints as written (after the orientation fit), relative to the path frame
        wp_ang = np.stack(
            matrix_to_angles(np.swapaxes(path_frames(tt[keep], nn[keep]), 1, 2) @ wp_T[1:-1, :3, :3]), axis=1
        )
        wp_ang = np.concatenate([wp_ang[:1], wp_ang, wp_ang[-1:]])
        wp_free = np.concatenate([free[keep][:1], free[keep], free[keep][-1:]])
        first, last = base, base + len(keep) - 1
        on_wp = first + int(np.searchsorted(keep, on_k))
        off_wp = first + int(np.searchsorted(keep, off_k))
        events.append(GunEvent(on_wp, True, max(io.on_lead, 0.0)))
        events.append(GunEvent(off_wp, False, max(io.off_lag, 0.0)))
        poses.append(wp_T)
        speeds.append(wp_v)
        kinds.extend(wp_kind)
        beads_idx.append(np.full(len(wp_v), a.bead))
        s_list.append(wp_s)
        ang_list.append(wp_ang)
        free_list.append(wp_free)
        infos.append(BeadInfo(a.bead, first, last, s0, s1, a.t_start, a.t_end, a.reversed, a.pauses))
        if a.pauses:
            notes.append(f"bead {a.bead}: {len(a.pauses)} pause(s) inside the bead were not reproduced")
    return ToolPath(
        T_work_tcp=np.concatenate(poses),
        speed=np.concatenate(speeds),
        kind=tuple(kinds),
        bead=np.concatenate(beads_idx).astype(np.intp),
        s=np.concatenate(s_list),
        angles=np.concatenate(ang_list),
        spin_free=np.concatenate(free_list),
        events=tuple(events),
        beads=tuple(infos),
        profiles=tuple(profiles),
        registration=reg,
        notes=tuple(notes),
        standoff=proc.standoff,
    )

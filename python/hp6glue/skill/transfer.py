"""Skill transfer composed: :func:`transfer_skill` runs registration, association, the tracker-error
corrections, the profiles and the waypoint reduction, bead by bead, into a :class:`ToolPath`.

The steps hand plain data to each other: the demonstration's arrays (:func:`_demo_arrays`), a
:class:`Registration` (:func:`register`), the samples in the work frame with their bead associations
(:class:`WorkSamples`, :func:`work_samples`), per bead the dense targets and the waypoints cut from them
(:mod:`.beads`), and the concatenation (:func:`tool_path`). Nothing here opens a file: the caller loads the
calibration.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .. import frames
from ..errors import InputError, ValidationError
from .association import associate, bead_span_from_trigger
from .beads import BeadWaypoints, DenseBead, bead_waypoints, dense_bead
from .corrections import _remove_path_offset, _remove_tilt_error
from .model import (
    Array,
    BeadInfo,
    DensePath,
    GunEvent,
    Registration,
    ToolPath,
    WorkSamples,
)
from .paths import dense_path
from .registration import _bias_for_calibration, _score_registration, register_demonstration
from .uncertainty import _reused_uncertainty

if TYPE_CHECKING:
    from ..cad import BeadPath
    from ..calibrate import Calibration
    from ..capture import Demonstration
    from ..cell import Cell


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
    R = frames.quat_to_matrix(q)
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
    field_corrected: bool = False,
) -> WorkSamples:
    """Steps 2 and the corrections: the samples into the work frame, associated with the beads; the tracker's
    offset along the path (unless a field calibration already corrected the samples) and its tilt removed when
    the cell asks; bead start and end from the gun's trigger when it was recorded."""
    proc, io = cell.process, cell.io
    p_work = reg.tip_in_work(p_src, p_sensor)
    R_work = reg.T_work_source[:3, :3] @ R_src
    assocs = associate(t, p_work, paths, min_speed=proc.min_bead_speed)
    if not assocs:
        raise ValidationError("no bead was demonstrated: the gun never moved along a bead path")
    if proc.estimate_path_offset and field_corrected:
        # what is left after the field's correction is the hand's own sideways wander, which the estimate would
        # read as an offset: on the shared worlds it cost 0.2-0.4 deg of rotation and 0.3-0.6 % of speed
        notes.append("offset along the path not estimated: the field calibration corrected the samples")
    elif proc.estimate_path_offset:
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
    field_corrected: bool | None = None,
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
    field_corrected : bool, optional
        The samples were corrected by a tracker field calibration (default: when ``registration_prior`` is
        given): the path offset estimate is then skipped.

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
    corrected = registration_prior is not None if field_corrected is None else field_corrected
    samples = work_samples(demonstration, t, p_src, R_src, p_sensor, reg, paths, cell, notes, corrected)
    dense, waypoints = [], []
    for a in samples.assocs:
        dense.append(dense_bead(a, paths, samples, cell, dense_step, notes))
        waypoints.append(bead_waypoints(dense[-1], cell.io, cell.limits, cell.process, speed_tol))
        if a.pauses:
            notes.append(f"bead {a.bead}: {len(a.pauses)} pause(s) inside the bead were not reproduced")
    return tool_path(dense, waypoints, reg, cell, notes)

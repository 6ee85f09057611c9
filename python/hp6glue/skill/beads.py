"""One bead's targets: the demonstrated profile on a dense arclength grid and the TCP poses it gives
(:func:`dense_bead`, step 3), then the fewest waypoints within the tolerances with their speeds, gun-switch
points, approach and retract (:func:`bead_waypoints`, steps 4 and 5)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .angles import angles_to_matrix, matrix_to_angles, path_frames
from .model import (
    KIND_APPROACH,
    KIND_BEAD,
    KIND_RETRACT,
    Array,
    BeadAssociation,
    DensePath,
    PathProfile,
    ToolPath,
    WorkSamples,
)
from .profile import apply_adjustments, orientation_profile, speed_profile
from .waypoints import _segment_speed, fit_waypoint_orientations, reduce_waypoints

if TYPE_CHECKING:
    from collections.abc import Sequence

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


def bead_ends(tp: ToolPath, along_path_sigma: float, basis: str, from_trigger: bool) -> list[dict[str, Any]]:
    """Each bead's start and end for summary.json: arclength on the CAD path (mm, in the direction laid),
    the work-frame points, how they were found, and their uncertainty along the path (mm, 1 sigma:
    ``along_path_sigma`` m, as ``basis`` explains). Position along the path comes from where the tracker put
    the tip at those instants, so the tracker's own error along the path moves it."""
    out = []
    for info, (dp, _prof, _T) in zip(tp.beads, tp.profiles, strict=True):
        pts = dp.at(np.array([info.s_start, info.s_end]))[0]
        out.append({
            "bead": int(info.bead),
            "from": "trigger" if from_trigger else "motion",
            "s_start_mm": info.s_start * 1e3,
            "s_end_mm": info.s_end * 1e3,
            "start_work_mm": (pts[0] * 1e3).tolist(),
            "end_work_mm": (pts[1] * 1e3).tolist(),
            "t_start_s": info.t_start,
            "t_end_s": info.t_end,
            "along_path_uncertainty_mm": along_path_sigma * 1e3,
            "uncertainty_basis": basis,
        })  # fmt: skip
    return out


def along_path_sigma(tp: ToolPath, lever: float, field_held_out: dict[str, Any] | None) -> tuple[float, str]:
    """The uncertainty (m, 1 sigma) of a bead start or end along the path, and what it rests on.

    With a tracker field calibration (``field_held_out``: its report's ``held_out_after``) the samples were
    corrected: what is left is the calibration's held-out error, the orientation's through the sensor's
    ``lever`` (m) to the tip. Without one, the tracker's error along the path at an instant is not observable
    (on a straight stretch it moves the tip along the path, which the CAD path cannot tell from the hand's
    progress): the registration's lateral residual, the same error seen across the path, stands for it."""
    if field_held_out is not None:
        p = float(field_held_out["position_rms_mm"]) * 1e-3
        r = math.radians(float(field_held_out["rotation_rms_deg"])) * lever
        return math.hypot(p, r), "tracker field calibration: its held-out error at the tip (RMS)"
    sigma = float(tp.registration.residual_xy_rms)
    return sigma, (
        "no tracker field calibration: the tracker's error along the path is not observable; the "
        "registration's lateral residual RMS stands for it"
    )

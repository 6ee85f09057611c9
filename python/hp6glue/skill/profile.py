"""The demonstrated skill as functions of path progress: the gun's (work, travel, spin) and the speed along the
path on a uniform arclength grid, smoothed with zero phase, and the cell's adjustments applied to them."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d

from .angles import matrix_to_angles, path_frames
from .association import _robust_rate
from .model import Array, BeadAssociation, DensePath, PathProfile

if TYPE_CHECKING:
    from ..cell import Adjustments


def _bin_mean(s_samples: Array, values: Array, grid: Array, use_median: bool = False) -> Array:
    """Average of the samples falling in each grid cell (centred on grid points); empty cells interpolated."""
    h = grid[1] - grid[0] if len(grid) > 1 else 1.0
    k = np.clip(np.round((s_samples - grid[0]) / h).astype(int), 0, len(grid) - 1)
    out = np.full(len(grid), np.nan)
    if use_median:
        order = np.argsort(k, kind="stable")
        ks, vs = k[order], values[order]
        uniq, first = np.unique(ks, return_index=True)
        bounds = np.append(first, len(ks))
        for j, u in enumerate(uniq):
            out[u] = np.median(vs[bounds[j] : bounds[j + 1]])
    else:
        cnt = np.bincount(k, minlength=len(grid))
        tot = np.bincount(k, weights=values, minlength=len(grid))
        with np.errstate(invalid="ignore"):
            out = tot / cnt
    good = np.isfinite(out)
    if not good.any():
        return np.zeros(len(grid))
    return np.interp(grid, grid[good], out[good])


def orientation_profile(
    R_work_tcp: Array, assoc: BeadAssociation, path: DensePath, grid: Array, sigma: float
) -> tuple[Array, Array, Array]:
    """Demonstrated (work, travel, spin) on ``grid`` (unwrapped arclength), zero-phase Gaussian smoothed.

    Parameters
    ----------
    R_work_tcp : ndarray (M, 3, 3)
        Gun orientation of the bead samples in the work frame.
    assoc : BeadAssociation
    path : DensePath
        Already reversed when ``assoc.reversed``.
    grid : ndarray (K,)
        Uniform arclength grid.
    sigma : float
        Smoothing standard deviation along the path (m).
    """
    _, tt, nn = path.at(assoc.s)
    R_P_T = np.swapaxes(path_frames(tt, nn), 1, 2) @ R_work_tcp
    work, travel, spin = matrix_to_angles(R_P_T)
    spin = np.unwrap(spin)
    h = grid[1] - grid[0] if len(grid) > 1 else 1.0
    sig = max(sigma / h, 1e-6)
    out = []
    for a in (work, travel, spin):
        g = _bin_mean(assoc.s, a, grid)
        out.append(gaussian_filter1d(g, sig, mode="nearest") if sigma > 0 else g)
    return out[0], out[1], out[2]


def speed_profile(
    t: Array,
    assoc: BeadAssociation,
    grid: Array,
    sigma: float,
    rate_window: float = 0.06,
    p_work: Array | None = None,
    time_scale: float = 0.15,
) -> Array:
    """Demonstrated speed (m/s) on ``grid``: a robust local-line derivative, the median per arclength cell,
    then a zero-phase Gaussian along the path.

    With ``p_work`` (the tip positions, (N, 3)), the speed is that of the tip itself (the bead is laid at the
    tip's speed, including the hand's small lateral motion); otherwise the rate of the arclength.
    The smoothing width along the path is ``speed * time_scale``, at most ``sigma``.
    """
    ts = t[assoc.sample_index]
    if p_work is not None:
        # the derivative of the whole recording, then the bead's samples: at the bead's start and end the
        # window stays centred (a one-sided fit would extrapolate the acceleration)
        i0, i1 = int(assoc.sample_index[0]), int(assoc.sample_index[-1])
        window = np.searchsorted(t, [t[i0] - 2 * rate_window, t[i1] + 2 * rate_window])
        lo, hi = int(window[0]), int(min(window[1] + 1, len(t)))
        vel = np.stack([_robust_rate(t[lo:hi], p_work[lo:hi, k], rate_window) for k in range(3)], axis=1)
        v = np.linalg.norm(vel, axis=1)[assoc.sample_index - lo]
    else:
        v = _robust_rate(ts, assoc.s if assoc.s_raw is None else assoc.s_raw, rate_window)
    g = _bin_mean(assoc.s, v, grid, use_median=True)
    h = float(grid[1] - grid[0]) if len(grid) > 1 else 1.0
    if sigma <= 0:
        return g
    # Smooth over a fixed *time* (the hand's dynamics), i.e. a width along the path proportional to the speed:
    # slow stretches (the start ramp, tight corners) keep their detail. Blend of a few Gaussian widths.
    widths = np.geomspace(min(h, sigma), sigma, 5)
    # At the bead's ends the worker accelerates from and decelerates to a stop: padded by point reflection
    # (linear extrapolation), the smoothing keeps that ramp instead of pulling the end toward its neighbours.
    pad = min(len(g) - 1, math.ceil(4 * sigma / h))
    gp = np.concatenate([2 * g[0] - g[pad:0:-1], g, 2 * g[-1] - g[-2 : -pad - 2 : -1]]) if pad > 0 else g
    sm = np.stack([gaussian_filter1d(gp, w / h, mode="nearest")[pad : pad + len(g)] for w in widths])
    want = np.clip(sm[0] * time_scale, widths[0], widths[-1])
    k = np.clip(np.searchsorted(widths, want) - 1, 0, len(widths) - 2)
    u = (np.log(want) - np.log(widths[k])) / (np.log(widths[k + 1]) - np.log(widths[k]))
    cols = np.arange(len(g))
    return sm[k, cols] * (1 - u) + sm[k + 1, cols] * u


def apply_adjustments(
    profile: PathProfile, bead: int, adjustments: Adjustments, length: float, closed: bool
) -> tuple[PathProfile, NDArray[np.bool_], list[float]]:
    """Apply a cell's :class:`~hp6glue.cell.Adjustments` to a bead's profile.

    Returns
    -------
    (PathProfile, spin_free (K,) bool, boundaries)
        The adjusted profile, where the spin stays free, and the arclengths where adjustments start or
        end (waypoints are kept there).
    """
    work = profile.work + adjustments.work_offset
    travel = profile.travel + adjustments.travel_offset
    spin = profile.spin.copy()
    speed = profile.speed * adjustments.speed_scale
    free = np.ones(len(profile.s), bool)
    bounds: list[float] = []
    s_rel = profile.s - (np.floor(profile.s[0] / length) * length if closed else 0.0)
    for r in adjustments.ranges:
        if r.bead is not None and r.bead != bead:
            continue
        m = (s_rel >= r.s_from) & (s_rel <= r.s_to)
        if closed:
            s_mod = np.mod(profile.s, length)
            m = (s_mod >= r.s_from) & (s_mod <= r.s_to)
        if not m.any():
            continue
        work[m] += r.work_offset
        travel[m] += r.travel_offset
        speed[m] *= r.speed_scale
        if r.spin is not None:
            spin[m] = r.spin
            free[m] = False
        edges = np.flatnonzero(np.diff(m.astype(int)) != 0)
        bounds.extend(float(profile.s[e]) for e in edges)
    return PathProfile(profile.s, work, travel, spin, speed), free, bounds

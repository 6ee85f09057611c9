"""Waypoints: the fewest dense points whose MOVL segments stay within the position, angle and speed
tolerances (:func:`reduce_waypoints`), and the waypoint orientations that bring the MOVL slerp closest to the
profile (:func:`fit_waypoint_orientations`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .. import frames, motion
from .model import Array

_ENDS = np.array([0.0, 1.0])  # a segment keyed at its two ends, read at travelled fractions


def _slerp_error(R: Array, i: int, j: int, u: Array) -> Array:
    """Angle (rad) between the MOVL from dense orientation R[i] to R[j] at the travelled fractions ``u`` and
    R[i+1 : j] (the motion model of :mod:`hp6glue.motion`)."""
    return motion.relative_angle(motion.slerp_along(_ENDS, R[[i, j]], u), R[i + 1 : j])


def _segment_ok(
    P: Array, R: Array, V: Array, i: int, j: int, pos_tol: float, ang_tol: float, speed_tol: float
) -> bool:
    """Whether the MOVL from dense point i to j stays within the tolerances at every dense point between."""
    if j <= i + 1:
        return True
    a, b = P[i], P[j]
    q = P[i + 1 : j]
    u = motion.segment_fraction(q, np.broadcast_to(a, q.shape), np.broadcast_to(b, q.shape))
    dev = np.linalg.norm(q - (a + u[:, None] * (b - a)), axis=1)
    if dev.max() > pos_tol:
        return False
    # MOVL interpolates the orientation in proportion to the travelled fraction
    if _slerp_error(R, i, j, u).max() > ang_tol:
        return False
    seg_v = _segment_speed(P, V, i, j)
    return bool(np.max(np.abs(V[i : j + 1] - seg_v)) <= speed_tol * seg_v)


def _segment_speed(P: Array, V: Array, i: int, j: int) -> float:
    """The constant speed that takes the same time as the profile over dense points i..j."""
    ds = np.linalg.norm(np.diff(P[i : j + 1], axis=0), axis=1)
    vm = 0.5 * (V[i:j] + V[i + 1 : j + 1])
    time = float(np.sum(ds / np.maximum(vm, 1e-9)))
    return float(ds.sum() / time) if time > 0 else float(V[i])


def reduce_waypoints(
    P: Array,
    R_work_tcp: Array,
    V: Array,
    *,
    pos_tol: float,
    ang_tol: float,
    speed_tol: float = 0.03,
    must_keep: Sequence[int] = (),
) -> NDArray[np.intp]:
    """The fewest dense-point indices whose MOVL segments stay within the tolerances.

    Greedy farthest reach (exponential then binary search) from each kept point: optimal when a segment
    that fits implies its sub-segments fit, which holds for the chord, slerp and speed criteria up to
    rounding.

    Parameters
    ----------
    P : ndarray (K, 3)
        Dense target TCP positions (m).
    R_work_tcp : ndarray (K, 3, 3)
        Dense target orientations.
    V : ndarray (K,)
        Dense target speeds (m/s).
    pos_tol, ang_tol : float
        Position (m) and angle (rad) tolerances.
    speed_tol : float
        Relative speed tolerance of a segment's constant speed against the profile.
    must_keep : sequence of int
        Dense indices that must be waypoints (gun events, adjustment boundaries).

    Returns
    -------
    ndarray (M,) int, increasing, starting at 0 and ending at K - 1.
    """
    K = len(P)
    R = np.asarray(R_work_tcp, dtype=np.float64)
    keep = sorted({int(k) for k in must_keep if 0 < k < K - 1})
    stops = [*keep, K - 1]
    out = [0]
    i = 0
    guess = 1
    for stop in stops:
        while i < stop:
            # gallop from the previous segment's length (neighbouring segments are alike)
            step = max(1, guess)
            good = i + 1
            if not _segment_ok(P, R, V, i, min(i + step, stop), pos_tol, ang_tol, speed_tol):
                step = max(1, step // 4)
            while True:
                j = min(i + step, stop)
                if _segment_ok(P, R, V, i, j, pos_tol, ang_tol, speed_tol):
                    good = j
                    if j == stop:
                        break
                    step *= 2
                else:
                    break
            if good < stop:
                lo, hi = good, min(i + step, stop)  # lo fits, hi does not
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if _segment_ok(P, R, V, i, mid, pos_tol, ang_tol, speed_tol):
                        lo = mid
                    else:
                        hi = mid
                good = lo
            out.append(good)
            guess = good - i
            i = good
    return np.array(out, dtype=np.intp)


def _chord_fractions(P: Array, keep: NDArray[np.intp]) -> tuple[NDArray[np.intp], Array]:
    """Segment and travelled fraction of every dense point on the MOVL chords between kept points:
    (K,) segment index k (from ``keep[k]`` to ``keep[k + 1]``) and (K,) fraction in [0, 1]."""
    K = len(P)
    seg = np.clip(np.searchsorted(keep, np.arange(K), side="right") - 1, 0, len(keep) - 2)
    u = motion.segment_fraction(P, P[keep[seg]], P[keep[seg + 1]])
    u[keep[-1]] = 1.0  # the last kept point ends the last segment
    return seg.astype(np.intp), u


def _movl_deviation(R_dense: Array, R_wp: Array, seg: NDArray[np.intp], u: Array) -> Array:
    """Rotation vectors (K, 3) of ``R_dense @ inv(slerp of R_wp)``: what the MOVL misses at each dense point
    (in the work frame); ``R_dense`` (K, 3, 3), waypoint orientations ``R_wp`` (M, 3, 3)."""
    interp = motion.slerp_along(np.arange(len(R_wp), dtype=np.float64), R_wp, seg + u)
    return frames.matrix_to_rotvec(R_dense @ np.swapaxes(interp, 1, 2))


def fit_waypoint_orientations(
    P: Array, R_work_tcp: Array, keep: Sequence[int] | NDArray[np.intp], ang_tol: float, iterations: int = 2
) -> Array:
    """Waypoint orientations that bring the MOVL slerp closest (least squares) to the dense profile.

    The kept points' own orientations make the slerp a chord of the profile: its error has one sign along a
    segment and reaches the tolerance at the bulge. Letting each waypoint's orientation move (positions stay
    on the CAD path) so that the error alternates halves it for the same points. The fit is linear in the
    small corrections (a tridiagonal system per component), refined ``iterations`` times; corrections are
    scaled back until no dense point is farther than ``ang_tol`` from the MOVL, so the result is never worse
    than the chord by the criterion the waypoints were chosen with.

    Parameters
    ----------
    P, R_work_tcp : ndarray (K, 3) and (K, 3, 3)
        The dense targets, as for :func:`reduce_waypoints`.
    keep : sequence of int (M,)
        Kept dense indices, increasing, from 0 to K - 1 (:func:`reduce_waypoints`).
    ang_tol : float
        Largest allowed angle (rad) between the MOVL and the profile.
    iterations : int
        Linearised least-squares passes (the first is exact for small corrections; the second refines).

    Returns
    -------
    ndarray (M, 3, 3)
        Waypoint orientations.
    """
    from scipy.linalg import solveh_banded

    kept = np.asarray(keep, dtype=np.intp)
    R_dense = np.asarray(R_work_tcp, dtype=np.float64)
    R_chord = R_dense[kept]
    M = len(kept)
    if M < 2:
        return R_chord
    seg, u = _chord_fractions(np.asarray(P, dtype=np.float64), kept)
    w0, w1 = 1.0 - u, u
    # normal equations of sum_m |e_m - w0 d_seg - w1 d_seg+1|^2 (banded, upper form), a tiny ridge for
    # waypoints that no dense point constrains
    diag = np.bincount(seg, w0 * w0, M) + np.bincount(seg + 1, w1 * w1, M) + 1e-9
    off = np.bincount(seg, w0 * w1, M - 1)
    ab = np.zeros((2, M))
    ab[0, 1:] = off
    ab[1] = diag
    R_wp = R_chord
    for _ in range(iterations):
        e = _movl_deviation(R_dense, R_wp, seg, u)
        rhs = np.zeros((M, 3))
        for c in range(3):
            rhs[:, c] = np.bincount(seg, w0 * e[:, c], M) + np.bincount(seg + 1, w1 * e[:, c], M)
        delta = solveh_banded(ab, rhs)
        R_wp = frames.rotvec_to_matrix(delta) @ R_wp
    # keep within the tolerance: scale the total correction back if needed
    total = frames.matrix_to_rotvec(R_wp @ np.swapaxes(R_chord, 1, 2))
    for scale in (1.0, 0.5, 0.25, 0.0):
        cand = frames.rotvec_to_matrix(total * scale) @ R_chord
        if np.linalg.norm(_movl_deviation(R_dense, cand, seg, u), axis=1).max() <= ang_tol:
            return cand
    return R_chord

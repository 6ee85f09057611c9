"""The MOVL motion model: how the controller moves between two poses (position linear, orientation slerped in
proportion to the travelled fraction), on :mod:`hp6glue.frames` (the C++ core).

One model for every stage that needs it: the planner interpolates and re-solves MOVL segments with it,
compares the executed orientation with the demonstrated profile, and the fidelity score and ``validate``
measure along the same motions. ``T_a_b`` poses are (N, 4, 4) in m; angles in rad.

- :func:`interpolate_movl`: poses along consecutive MOVL segments at a position / angle step;
- :func:`slerp_along`: orientations keyed at increasing stations (an arclength), read at other stations;
- :func:`segment_fraction`: where points project onto segments (0 at the start, 1 at the end, clipped);
- :func:`relative_angle`: angle of the rotation between two orientations, row by row;
- :func:`spin_about_tool_z`: poses turned about their own z axis (the round nozzle's free spin).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import frames

__all__ = [
    "DEFAULT_ANGLE_STEP",
    "interpolate_movl",
    "relative_angle",
    "segment_fraction",
    "slerp_along",
    "spin_about_tool_z",
]

Array = NDArray[np.float64]

#: Largest rotation between two interpolated poses unless told (rad).
DEFAULT_ANGLE_STEP = math.radians(0.5)


def _relative_rotvec(R0: Array, R1: Array) -> Array:
    """Rotation vectors of ``R0^T R1`` row by row: (N, 3, 3) x2 -> (N, 3) rad."""
    return np.asarray(frames.matrix_to_rotvec(np.swapaxes(R0, 1, 2) @ R1)).reshape(-1, 3)


def relative_angle(R0: ArrayLike, R1: ArrayLike) -> Array:
    """Angle (rad, in [0, pi]) of the rotation from ``R0`` to ``R1``, row by row: (N, 3, 3) x2 -> (N,)."""
    a = np.asarray(R0, dtype=np.float64).reshape(-1, 3, 3)
    b = np.asarray(R1, dtype=np.float64).reshape(-1, 3, 3)
    return np.linalg.norm(_relative_rotvec(a, b), axis=1)


def _slerp_rows(R0: Array, rel: Array, u: Array) -> Array:
    """``R0 @ exp(u * rel)`` row by row: the slerp of R0 towards ``R0 exp(rel)`` at fraction ``u``."""
    return R0 @ np.asarray(frames.rotvec_to_matrix(rel * u[:, None])).reshape(-1, 3, 3)


def interpolate_movl(
    T: ArrayLike, step: float = 0.001, angle_step: float = DEFAULT_ANGLE_STEP
) -> tuple[Array, NDArray[np.intp]]:
    """Poses along consecutive MOVL segments, as the controller moves (position linear, orientation slerped
    in proportion to the travelled fraction).

    Parameters
    ----------
    T : array_like (M, 4, 4)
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
    R = T[:, :3, :3]
    rel = _relative_rotvec(R[:-1], R[1:])
    a = np.linalg.norm(rel, axis=1)
    n = np.maximum(1, np.ceil(np.maximum(d / step, a / angle_step))).astype(int)
    seg = np.concatenate([np.repeat(np.arange(M - 1), n), [M - 2]])
    u = np.concatenate([np.concatenate([np.arange(k) / k for k in n]), [1.0]])
    out = np.tile(np.eye(4), (len(u), 1, 1))
    out[:, :3, :3] = _slerp_rows(R[seg], rel[seg], u)
    out[:, :3, 3] = T[seg, :3, 3] * (1 - u[:, None]) + T[seg + 1, :3, 3] * u[:, None]
    return out, seg.astype(np.intp)


def slerp_along(stations: ArrayLike, R: ArrayLike, at: ArrayLike) -> Array:
    """Orientations keyed at increasing ``stations`` (K,) (e.g. arclength, m), slerped between neighbouring
    keys at ``at`` (N,) (clipped to the keyed range): (K, 3, 3) -> (N, 3, 3)."""
    s = np.asarray(stations, dtype=np.float64)
    Rk = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    x = np.clip(np.asarray(at, dtype=np.float64), s[0], s[-1])
    if len(s) < 2:
        return np.repeat(Rk[:1], len(x), axis=0)
    i = np.clip(np.searchsorted(s, x, side="right") - 1, 0, len(s) - 2)
    u = (x - s[i]) / (s[i + 1] - s[i])
    rel = _relative_rotvec(Rk[:-1], Rk[1:])
    return _slerp_rows(Rk[i], rel[i], u)


def segment_fraction(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> Array:
    """Where points ``p`` (N, 3) project onto the segments ``a`` -> ``b`` (N, 3) each: the fraction along
    the segment, clipped to [0, 1] (0 for a segment of no length)."""
    p, a, b = (np.asarray(x, dtype=np.float64) for x in (p, a, b))
    d = b - a
    L2 = np.sum(d * d, axis=1)
    return np.clip(np.where(L2 > 0, np.sum((p - a) * d, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0), 0.0, 1.0)


def spin_about_tool_z(T: ArrayLike, spin: ArrayLike) -> Array:
    """Poses ``T`` (N, 4, 4) turned by ``spin`` (N,) rad about their own z axis (``T @ Rz(spin)``)."""
    T = np.asarray(T, dtype=np.float64)
    spin = np.asarray(spin, dtype=np.float64).reshape(-1)
    rv = np.zeros((len(spin), 3))
    rv[:, 2] = spin
    out = T.copy()
    out[:, :3, :3] = T[:, :3, :3] @ np.asarray(frames.rotvec_to_matrix(rv)).reshape(-1, 3, 3)
    return out

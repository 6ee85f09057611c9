"""The CAD bead paths densely sampled (:func:`dense_path`) and where work-frame points lie relative to them
(nearest bead, arclength, lateral and height offsets)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .model import Array, DensePath

if TYPE_CHECKING:
    from ..cad import BeadPath


def dense_path(bead_path: BeadPath, step: float = 0.001, bead: int | None = None) -> DensePath:
    """Resample a :class:`hp6glue.cad.BeadPath` (or any object with ``points``, ``tangents``, ``normals``,
    optional ``s`` and ``closed``) at ``step`` metres, keeping its own vertices so the polyline is exact.

    Parameters
    ----------
    bead_path : BeadPath-like
    step : float
        Largest arclength step (m).
    bead : int, optional
        Index to record (default: ``bead_path.bead`` or 0).
    """
    P = np.ascontiguousarray(bead_path.points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise InputError(
            f"bead path: expected at least 2 points of shape (N, 3), got {P.shape}", field="points"
        )
    T = np.ascontiguousarray(bead_path.tangents, dtype=np.float64)
    N = np.ascontiguousarray(bead_path.normals, dtype=np.float64)
    closed = bool(getattr(bead_path, "closed", False))
    if closed and np.linalg.norm(P[-1] - P[0]) > 1e-9:
        P, T, N = np.vstack([P, P[:1]]), np.vstack([T, T[:1]]), np.vstack([N, N[:1]])
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    P, T, N = P[keep], T[keep], N[keep]
    s0 = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    length = float(s0[-1])
    n_sub = np.maximum(1, np.ceil(np.diff(s0) / step).astype(int))
    idx = np.repeat(np.arange(len(s0) - 1), n_sub)
    frac = np.concatenate([np.arange(k) / k for k in n_sub])
    s = np.concatenate([s0[idx] + frac * np.diff(s0)[idx], [length]])
    i = np.concatenate([idx, [len(s0) - 2]])
    u = np.concatenate([frac, [1.0]])[:, None]
    pts = P[i] * (1 - u) + P[i + 1] * u
    tan = T[i] * (1 - u) + T[i + 1] * u
    nor = N[i] * (1 - u) + N[i + 1] * u
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    nor /= np.linalg.norm(nor, axis=1, keepdims=True)
    b = int(getattr(bead_path, "bead_index", getattr(bead_path, "bead", 0)) if bead is None else bead)
    return DensePath(b, s, pts, tan, nor, length, closed)


def _lateral(paths: Sequence[DensePath], p_work: Array) -> tuple[Array, Array, Array, Array]:
    """Nearest bead, arclength, lateral (across, in the surface) and height offsets of work-frame points.

    The nearest point is searched in the work x/y (the tracker's height is the least trusted coordinate).
    """
    offs = np.cumsum([0] + [len(dp.s) for dp in paths])
    allp = np.vstack([dp.points for dp in paths])
    tree = cKDTree(allp[:, :2])
    _, k = tree.query(p_work[:, :2])
    bead = np.searchsorted(offs, k, side="right") - 1
    s = np.empty(len(k))
    lat = np.empty(len(k))
    hgt = np.empty(len(k))
    for b, dp in enumerate(paths):
        m = bead == b
        if not m.any():
            continue
        kk = k[m] - offs[b]
        d = p_work[m] - dp.points[kk]
        along = np.sum(d * dp.tangents[kk], axis=1)
        sb = dp.s[kk] + along
        sb = np.mod(sb, dp.length) if dp.closed else np.clip(sb, 0.0, dp.length)
        c, tt, nn = dp.at(sb)
        d = p_work[m] - c
        side = np.cross(nn, tt)
        s[m] = sb
        lat[m] = np.sum(d * side, axis=1)
        hgt[m] = np.sum(d * nn, axis=1)
    return bead, s, lat, hgt


def _nearest_normals(paths: Sequence[DensePath], p_work: Array) -> tuple[Array, Array]:
    """Nearest dense path point of any bead to each position (N, 3): (distances (N,), normals (N, 3))."""
    pts = np.concatenate([dp.points for dp in paths])
    nrm = np.concatenate([dp.normals for dp in paths])
    d, j = cKDTree(pts).query(p_work)
    return d, nrm[j]


def _path_cloud(paths: Sequence[DensePath], step: float, standoff: float = 0.0) -> tuple[Array, Array]:
    pts, tans = [], []
    for dp in paths:
        k = max(1, round(step / max(np.median(np.diff(dp.s)), 1e-6)))
        pts.append(dp.points[::k] + standoff * dp.normals[::k])
        tans.append(dp.tangents[::k])
    return np.vstack(pts), np.vstack(tans)

"""The BeadPath data object: one glue bead as a 3D polyline on the glass, in the work frame W (metres).

A BeadPath is what the CAD stage hands to the skill and planning stages: positions exact from CAD,
with the unit tangent (direction of travel), the unit surface normal (out of the glass, on the bead
side), the arclength and the curvature at every point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import Array

__all__ = ["BeadPath", "arclength", "polyline_curvature", "polyline_tangents"]


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def arclength(points: Array, closed: bool) -> tuple[Array, float]:
    """Cumulative arclength ``s`` (N,) from the first point and the total length (closing chord included
    when ``closed``)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    total = s[-1] + (float(np.linalg.norm(points[0] - points[-1])) if closed else 0.0)
    return s, float(total)


def _neighbours(points: Array, closed: bool) -> tuple[Array, Array]:
    """Chords ``a = P_i - P_{i-1}`` and ``b = P_{i+1} - P_i`` at every point (ends of an open path padded by
    repeating the neighbouring chord)."""
    d = np.diff(points, axis=0)
    if closed:
        close = points[:1] - points[-1:]
        a = np.concatenate((close, d))
        b = np.concatenate((d, close))
    else:
        a = np.concatenate((d[:1], d))
        b = np.concatenate((d, d[-1:]))
    return a, b


def polyline_tangents(points: ArrayLike, closed: bool) -> Array:
    """Unit tangents of a densely sampled smooth curve, exact for points on a circle.

    The tangent at ``P_i`` of the circle through ``P_{i-1}, P_i, P_{i+1}`` is proportional to
    ``(|b|/|a|) a + (|a|/|b|) b`` with ``a = P_i - P_{i-1}``, ``b = P_{i+1} - P_i``. The ends of an open path
    use the same circle: the end tangent is the neighbour's reflected across the chord.

    Parameters
    ----------
    points : array_like, shape (N, 3)
    closed : bool

    Returns
    -------
    ndarray, shape (N, 3)
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] < 2:
        return np.zeros_like(p)
    a, b = _neighbours(p, closed)
    la = np.linalg.norm(a, axis=1, keepdims=True)
    lb = np.linalg.norm(b, axis=1, keepdims=True)
    la = np.where(la > 0, la, 1.0)
    lb = np.where(lb > 0, lb, 1.0)
    t = _unit(a * (lb / la) + b * (la / lb))
    if not closed and p.shape[0] >= 3:
        # On a circle the chord bisects the end tangents: reflect the neighbour's tangent across the chord.
        for end, nb, c in ((0, 1, _unit(p[1] - p[0])), (-1, -2, _unit(p[-1] - p[-2]))):
            t[end] = _unit(2.0 * np.dot(c, t[nb]) * c - t[nb])
    elif not closed:
        t[:] = _unit(p[1] - p[0])
    return t


def polyline_curvature(points: ArrayLike, closed: bool) -> Array:
    """Curvature (1/m) at every point: that of the circle through the point and its two neighbours
    (Menger curvature ``2 |a x b| / (|a| |b| |a + b|)``); the ends of an open path copy their neighbour."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] < 3:
        return np.zeros(p.shape[0])
    a, b = _neighbours(p, closed)
    den = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) * np.linalg.norm(a + b, axis=1)
    k = 2.0 * np.linalg.norm(np.cross(a, b), axis=1) / np.where(den > 0, den, np.inf)
    if not closed:
        k[0], k[-1] = k[1], k[-2]
    return k


@dataclass(frozen=True, eq=False)
class BeadPath:
    """One glue bead on the glass, in the work frame W (metres).

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        Positions on the glass surface (m). A closed path does not repeat its first point: the bead
        runs from ``points[-1]`` back to ``points[0]`` to close.
    tangents : ndarray, shape (N, 3)
        Unit tangents, direction of travel, perpendicular to ``normals``.
    normals : ndarray, shape (N, 3)
        Unit surface normals pointing out of the glass on the bead side.
    s : ndarray, shape (N,)
        Arclength from ``points[0]`` (m), increasing.
    curvature : ndarray, shape (N,)
        Curvature of the path in space (1/m).
    bead_index : int
        Index of this bead among the beads read from one file (0-based, in bead order).
    closed : bool
        Whether the bead is a closed loop.
    segment_index : ndarray of int, shape (N,), optional
        For each point, the index of the source contour segment it lies on (``-1`` when unknown).
    source : object, optional
        The exact 2D contour the path came from (:class:`hp6glue.cad.contour.Contour`, with arcs as arcs),
        or ``None`` for a path extracted from a mesh.
    meta : dict
        Provenance: file names, layer, units, options used.
    """

    points: Array
    tangents: Array
    normals: Array
    s: Array
    curvature: Array
    bead_index: int = 0
    closed: bool = True
    segment_index: NDArray[np.int64] | None = None
    source: Any = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.points, dtype=np.float64)
        n = p.shape[0]
        if p.ndim != 2 or p.shape[1] != 3 or n < 2:
            raise ValueError(f"BeadPath.points: expected shape (N >= 2, 3), got {p.shape}")
        for name in ("points", "tangents", "normals"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (n, 3):
                raise ValueError(f"BeadPath.{name}: expected shape ({n}, 3), got {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(
                    f"BeadPath.{name}: not finite at index {int(np.flatnonzero(~np.isfinite(arr).all(1))[0])}"
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("s", "curvature"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (n,):
                raise ValueError(f"BeadPath.{name}: expected shape ({n},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.segment_index is not None:
            seg = np.ascontiguousarray(self.segment_index, dtype=np.int64)
            if seg.shape != (n,):
                raise ValueError(f"BeadPath.segment_index: expected shape ({n},), got {seg.shape}")
            seg.setflags(write=False)
            object.__setattr__(self, "segment_index", seg)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "bead_index", int(self.bead_index))

    # ---- construction -------------------------------------------------------------------------------

    @classmethod
    def from_points(
        cls,
        points: ArrayLike,
        normals: ArrayLike,
        *,
        closed: bool,
        bead_index: int = 0,
        segment_index: ArrayLike | None = None,
        source: Any = None,
        meta: dict | None = None,
    ) -> BeadPath:
        """Build a BeadPath from surface points and normals; tangents, arclength and curvature follow.

        Parameters
        ----------
        points : array_like, shape (N, 3)
            Ordered points on the surface (m); a closed path without a repeated first point.
        normals : array_like, shape (N, 3)
            Surface normals on the bead side (normalised here).
        closed : bool
        """
        p = np.asarray(points, dtype=np.float64)
        n = _unit(np.asarray(normals, dtype=np.float64))
        if closed and p.shape[0] > 2 and np.linalg.norm(p[0] - p[-1]) < 1e-12:
            p, n = p[:-1], n[:-1]
            if segment_index is not None:
                segment_index = np.asarray(segment_index)[:-1]
        t = polyline_tangents(p, closed)
        # The tool frame wants t perpendicular to n: remove the (small) normal component of the chord-based
        # tangent, which comes from the mesh facets.
        t = _unit(t - np.sum(t * n, axis=1, keepdims=True) * n)
        s, _ = arclength(p, closed)
        k = polyline_curvature(p, closed)
        return cls(
            points=p,
            tangents=t,
            normals=n,
            s=s,
            curvature=k,
            bead_index=bead_index,
            closed=closed,
            segment_index=None if segment_index is None else np.asarray(segment_index),
            source=source,
            meta=dict(meta or {}),
        )

    # ---- properties ---------------------------------------------------------------------------------

    @property
    def length(self) -> float:
        """Length of the bead (m), including the closing segment of a closed path."""
        return float(self.s[-1] + (np.linalg.norm(self.points[0] - self.points[-1]) if self.closed else 0.0))

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def __repr__(self) -> str:
        kind = "closed" if self.closed else "open"
        return (
            f"BeadPath(bead_index={self.bead_index}, {kind}, {len(self)} points, length={self.length:.4f} m)"
        )

    def reversed(self) -> BeadPath:
        """The same bead travelled the other way, starting at the same point."""
        order = (
            np.concatenate(([0], np.arange(len(self) - 1, 0, -1)))
            if self.closed
            else np.arange(len(self))[::-1]
        )
        seg = None if self.segment_index is None else self.segment_index[order]
        return BeadPath.from_points(
            self.points[order],
            self.normals[order],
            closed=self.closed,
            bead_index=self.bead_index,
            segment_index=seg,
            source=self.source,
            meta=self.meta,
        )

    # ---- resampling ---------------------------------------------------------------------------------

    def _hermite(self, s_new: Array) -> tuple[Array, Array, Array]:
        """Positions, tangents and normals at arclengths ``s_new`` by cubic Hermite interpolation (C1, exact at
        the samples; the tangents' chord scaling makes circles accurate to O(h^4))."""
        p, t, n, s = self.points, self.tangents, self.normals, self.s
        if self.closed:
            p = np.vstack((p, p[:1]))
            t = np.vstack((t, t[:1]))
            n = np.vstack((n, n[:1]))
            s = np.append(s, self.length)
        i = np.clip(np.searchsorted(s, s_new, side="right") - 1, 0, len(s) - 2)
        h = (s[i + 1] - s[i])[:, None]
        u = np.where(h[:, 0] > 0, (s_new - s[i]) / np.where(h[:, 0] > 0, h[:, 0], 1.0), 0.0)[:, None]
        # Hermite tangents scaled by the chord length, not the arclength step, for the chord-parametrised curve.
        chord = np.linalg.norm(p[i + 1] - p[i], axis=1, keepdims=True)
        m0, m1 = t[i] * chord, t[i + 1] * chord
        u2, u3 = u * u, u * u * u
        pos = (
            (2 * u3 - 3 * u2 + 1) * p[i]
            + (u3 - 2 * u2 + u) * m0
            + (-2 * u3 + 3 * u2) * p[i + 1]
            + (u3 - u2) * m1
        )
        der = (
            (6 * u2 - 6 * u) * p[i]
            + (3 * u2 - 4 * u + 1) * m0
            + (-6 * u2 + 6 * u) * p[i + 1]
            + (3 * u2 - 2 * u) * m1
        )
        nrm = _unit((1 - u) * n[i] + u * n[i + 1])
        return pos, _unit(der), nrm

    def resample(
        self, step: float | None = None, *, chord_tol: float | None = None, max_step: float = 0.01
    ) -> BeadPath:
        """Resample along the arclength.

        Parameters
        ----------
        step : float, optional
            Uniform spacing (m); the spacing used is ``length / ceil(length / step)``, so it never exceeds ``step``.
        chord_tol : float, optional
            Instead of ``step``: the largest distance (m) between the curve and its chords. The spacing follows the
            curvature, ``h = sqrt(8 chord_tol / curvature)``, capped at ``max_step``.
        max_step : float
            Largest spacing with ``chord_tol`` (m).

        Returns
        -------
        BeadPath
            Points interpolated by cubic Hermite between the current samples (so the current sampling should
            already be within the wanted tolerance of the surface); ``segment_index`` and ``source`` are kept.
        """
        if (step is None) == (chord_tol is None):
            raise ValueError("resample: give exactly one of step or chord_tol")
        total = self.length
        if step is not None:
            if not step > 0:
                raise ValueError(f"resample: step must be > 0, got {step}")
            count = max(int(np.ceil(total / step - 1e-9)), 2)
            s_new = np.linspace(0.0, total, count + 1)
        else:
            assert chord_tol is not None  # exactly one of step and chord_tol (checked above)
            if not chord_tol > 0 or not max_step > 0:
                raise ValueError(f"resample: chord_tol and max_step must be > 0, got {chord_tol}, {max_step}")
            s_ext = np.append(self.s, total) if self.closed else self.s
            k = np.append(self.curvature, self.curvature[0]) if self.closed else self.curvature
            h = np.minimum(np.sqrt(8.0 * chord_tol / np.maximum(k, 1e-12)), max_step)
            density = np.concatenate(([0.0], np.cumsum(np.diff(s_ext) * 0.5 * (1 / h[1:] + 1 / h[:-1]))))
            count = max(int(np.ceil(density[-1])), 2)
            s_new = np.interp(np.linspace(0.0, density[-1], count + 1), density, s_ext)
        if self.closed:
            s_new = s_new[:-1]
        pos, _, nrm = self._hermite(s_new)
        seg = None
        if self.segment_index is not None:
            idx = np.clip(np.searchsorted(self.s, s_new, side="right") - 1, 0, len(self) - 1)
            seg = self.segment_index[idx]
        return BeadPath.from_points(
            pos,
            nrm,
            closed=self.closed,
            bead_index=self.bead_index,
            segment_index=seg,
            source=self.source,
            meta=self.meta,
        )

    def locate(self, query: ArrayLike) -> tuple[Array, Array, NDArray[np.int64]]:
        """Nearest places on the path (as a polyline) to query points, e.g. tracked tip positions.

        Parameters
        ----------
        query : array_like, shape (K, 3)
            Points in W (m).

        Returns
        -------
        s : ndarray, shape (K,)
            Arclength of the nearest place (m), in ``[0, length)`` for a closed path.
        distance : ndarray, shape (K,)
            Distance to it (m).
        index : ndarray of int, shape (K,)
            The sample starting the chord it lies on.
        """
        from scipy.spatial import cKDTree

        q = np.asarray(query, dtype=np.float64).reshape(-1, 3)
        p, n = self.points, len(self)
        _, i = cKDTree(p).query(q)
        best_d = np.full(q.shape[0], np.inf)
        best_s = np.zeros(q.shape[0])
        best_i = np.zeros(q.shape[0], dtype=np.int64)
        # The nearest place is on one of the two chords at the nearest sample.
        for a in (i - 1, i):
            if self.closed:
                a = a % n
                b = (a + 1) % n
                valid = np.ones(q.shape[0], dtype=bool)
            else:
                valid = (a >= 0) & (a + 1 < n)
                a = np.clip(a, 0, n - 2)
                b = a + 1
            ab = p[b] - p[a]
            L2 = np.einsum("ij,ij->i", ab, ab)
            t = np.clip(np.einsum("ij,ij->i", q - p[a], ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
            d = np.linalg.norm(q - (p[a] + t[:, None] * ab), axis=1)
            better = valid & (d < best_d)
            best_d = np.where(better, d, best_d)
            best_s = np.where(better, self.s[a] + t * np.sqrt(L2), best_s)
            best_i = np.where(better, a, best_i)
        if self.closed:
            best_s = np.mod(best_s, self.length)
        return best_s, best_d, best_i

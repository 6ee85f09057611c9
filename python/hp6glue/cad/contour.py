"""Exact 2D contours (lines and circular arcs as bulge polylines) in the DXF plane of the work frame W:
direction and start point, inward offset, flattening, self-intersection (chaining entities into contours:
:mod:`hp6glue.cad.chain`).

A segment from vertex ``v_i`` to ``v_{i+1}`` carries a bulge ``b_i = tan(theta_i / 4)``, ``theta_i`` the signed
sweep of the arc (counter-clockwise > 0); ``b_i = 0`` is a straight line. This is the DXF LWPOLYLINE form:
reversal, offset and splitting keep arcs exact. Coordinates here are metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .._arrays import Array
from ..errors import InputError

__all__ = ["Contour", "PieceSet", "polyline_self_intersections"]


def _cross2(a: ArrayLike, b: ArrayLike) -> Array:
    """z component of the cross product of 2D vectors (broadcasting)."""
    a, b = np.asarray(a), np.asarray(b)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _fmt_mm(p: ArrayLike) -> str:
    q = np.asarray(p, dtype=np.float64) * 1000.0
    return "(" + ", ".join(f"{v:.3f}" for v in q) + ") mm"


class PieceSet:
    """The drawing's entities as bulge polylines (metres) before chaining, stored flat for speed.

    Piece ``i`` has the vertices ``vertices[start[i] : start[i] + count[i]]``; ``bulges[k]`` belongs to the
    segment from vertex ``k`` to ``k + 1`` of the same piece (and, for a closed piece, its last vertex's bulge
    closes it). ``where[i]`` names the source entity (type and handle) for messages.
    """

    def __init__(self) -> None:
        self._xy: list[float] = []
        self._b: list[float] = []
        self._count: list[int] = []
        self._closed: list[bool] = []
        self.where: list[str] = []
        self._frozen = False

    def add_segment(self, x0: float, y0: float, x1: float, y1: float, bulge: float, where: str) -> None:
        """One line (bulge 0) or arc from (x0, y0) to (x1, y1)."""
        self._xy += (x0, y0, x1, y1)
        self._b += (bulge, 0.0)
        self._count.append(2)
        self._closed.append(False)
        self.where.append(where)

    def add(self, xy: Array, bulges: Array | None, closed: bool, where: str) -> None:
        """A polyline piece: ``xy`` (K, 2); ``bulges`` (K,) (the last one used only when closed)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        b = np.zeros(xy.shape[0]) if bulges is None else np.asarray(bulges, dtype=np.float64).reshape(-1)
        if b.shape[0] == xy.shape[0] - 1:
            b = np.append(b, 0.0)
        self._xy += xy.ravel().tolist()
        self._b += b.tolist()
        self._count.append(xy.shape[0])
        self._closed.append(bool(closed))
        self.where.append(where)

    def freeze(self) -> None:
        self.vertices = np.array(self._xy, dtype=np.float64).reshape(-1, 2)
        self.bulges = np.array(self._b, dtype=np.float64)
        self.count = np.array(self._count, dtype=np.int64)
        self.start = np.concatenate(([0], np.cumsum(self.count)[:-1])).astype(np.int64)
        self.closed = np.array(self._closed, dtype=bool)
        self._frozen = True

    def __len__(self) -> int:
        return len(self._count)

    def piece(self, i: int) -> tuple[Array, Array, bool]:
        """Vertices, bulges (per segment) and closed flag of piece ``i``."""
        if not self._frozen:
            self.freeze()
        s, c = int(self.start[i]), int(self.count[i])
        v = self.vertices[s : s + c]
        b = self.bulges[s : s + c] if self.closed[i] else self.bulges[s : s + c - 1]
        return v, b, bool(self.closed[i])


@dataclass(frozen=True, eq=False)
class Contour:
    """A chained 2D contour of lines and arcs (metres).

    Attributes
    ----------
    vertices : ndarray, shape (M, 2)
        Segment end points; a closed contour does not repeat its first vertex.
    bulges : ndarray, shape (M,) when closed, (M - 1,) when open
        ``tan(sweep / 4)`` of each segment; 0 for a straight line.
    closed : bool
    sources : tuple of str
        The entities chained into this contour.
    """

    vertices: Array
    bulges: Array
    closed: bool
    sources: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(self.bulges, dtype=np.float64).reshape(-1)
        want = v.shape[0] if self.closed else v.shape[0] - 1
        if b.shape[0] != want:
            raise ValueError(f"Contour: {v.shape[0]} vertices need {want} bulges, got {b.shape[0]}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "bulges", b)

    # ---- segments ------------------------------------------------------------------------------------

    @property
    def n_segments(self) -> int:
        return int(self.bulges.shape[0])

    def segment_ends(self) -> tuple[Array, Array]:
        """Start and end points of every segment, each (S, 2)."""
        v = self.vertices
        end = np.roll(v, -1, axis=0) if self.closed else v[1:]
        return v[: self.n_segments], end

    def arc_data(self) -> tuple[Array, Array, Array, Array]:
        """Per segment: sweep ``theta`` (rad, signed), radius (inf for lines), centre (S, 2), start angle (rad).

        Lines have ``theta = 0``, centre NaN.
        """
        a, b = self.segment_ends()
        bulge = self.bulges
        theta = 4.0 * np.arctan(bulge)
        chord = b - a
        c = np.linalg.norm(chord, axis=1)
        is_arc = np.abs(bulge) > 1e-12
        # Centre: mid-chord plus the left normal scaled by (1 - b^2) / (4 b) * chord length.
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(is_arc, (1.0 - bulge**2) / (4.0 * bulge), np.nan)
            radius = np.where(is_arc, c * (1.0 + bulge**2) / (4.0 * np.abs(bulge)), np.inf)
        left = np.stack((-chord[:, 1], chord[:, 0]), axis=1)
        centre = 0.5 * (a + b) + k[:, None] * left
        start_angle = np.arctan2(a[:, 1] - centre[:, 1], a[:, 0] - centre[:, 0])
        return theta, radius, centre, start_angle

    def segment_lengths(self) -> Array:
        a, b = self.segment_ends()
        theta, radius, _, _ = self.arc_data()
        chord = np.linalg.norm(b - a, axis=1)
        return np.where(
            np.abs(self.bulges) > 1e-12, np.abs(theta) * np.where(np.isfinite(radius), radius, 0.0), chord
        )

    @property
    def length(self) -> float:
        """Exact length (m): chords for lines, ``r |theta|`` for arcs."""
        return float(self.segment_lengths().sum())

    def signed_area(self) -> float:
        """Enclosed area (m^2), > 0 for counter-clockwise; exact with arcs. Only meaningful when closed."""
        a, b = self.segment_ends()
        poly = 0.5 * np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
        theta, radius, _, _ = self.arc_data()
        r = np.where(np.isfinite(radius), radius, 0.0)
        # Circular segment between chord and arc, signed with the sweep.
        seg = 0.5 * r**2 * (theta - np.sin(theta))
        return float(poly + seg.sum())

    # ---- evaluation ----------------------------------------------------------------------------------

    def evaluate(self, g: ArrayLike) -> Array:
        """Points at parameters ``g`` = segment index + fraction along it (by arclength), shape (K, 2).

        ``g`` in ``[0, n_segments]``; integer values are the vertices.
        """
        g = np.asarray(g, dtype=np.float64)
        ns = self.n_segments
        i = np.clip(np.floor(g).astype(np.int64), 0, ns - 1)
        t = (g - i)[:, None]
        a, b = self.segment_ends()
        theta, radius, centre, a0 = self.arc_data()
        line = a[i] + t * (b[i] - a[i])
        ang = a0[i] + t[:, 0] * theta[i]
        r = np.where(np.isfinite(radius[i]), radius[i], 0.0)
        arc = centre[i] + r[:, None] * np.stack((np.cos(ang), np.sin(ang)), axis=1)
        is_arc = (np.abs(self.bulges[i]) > 1e-12)[:, None]
        out = np.where(is_arc, arc, line)
        # Exact end points (no round-off drift) at integer parameters.
        whole = np.abs(g - np.round(g)) < 1e-15
        if whole.any():
            vi = np.round(g[whole]).astype(np.int64) % self.vertices.shape[0]
            out[whole] = self.vertices[vi]
        return out

    def tangent(self, g: ArrayLike) -> Array:
        """Unit tangents (K, 2) in the direction of the contour at parameters ``g``."""
        g = np.asarray(g, dtype=np.float64)
        i = np.clip(np.floor(g).astype(np.int64), 0, self.n_segments - 1)
        t = g - i
        a, b = self.segment_ends()
        theta, _, _, a0 = self.arc_data()
        chord = b[i] - a[i]
        line = chord / np.linalg.norm(chord, axis=1, keepdims=True)
        ang = a0[i] + t * theta[i]
        arc = np.sign(theta[i])[:, None] * np.stack((-np.sin(ang), np.cos(ang)), axis=1)
        return np.where((np.abs(self.bulges[i]) > 1e-12)[:, None], arc, line)

    def flatten_parameters(self, chord_tol: float) -> Array:
        """Parameters of a polyline through the contour within ``chord_tol`` (m) of it: the vertices plus enough
        points on every arc that its sagitta stays below the tolerance. Ends with ``n_segments`` for an open
        contour (the last vertex); a closed one stops before returning to 0."""
        theta, radius, _, _ = self.arc_data()
        with np.errstate(invalid="ignore"):
            half = np.arccos(
                np.clip(1.0 - chord_tol / np.where(np.isfinite(radius), radius, np.inf), -1.0, 1.0)
            )
        max_sweep = np.where(half > 0, 2.0 * half, np.pi)
        n = np.where(np.abs(self.bulges) > 1e-12, np.ceil(np.abs(theta) / max_sweep - 1e-12), 1).astype(
            np.int64
        )
        n = np.maximum(n, 1)
        seg = np.repeat(np.arange(self.n_segments), n)
        start = np.concatenate(([0], np.cumsum(n)[:-1]))
        k = np.arange(seg.shape[0]) - np.repeat(start, n)
        g = seg + k / n[seg]
        if not self.closed:
            g = np.append(g, float(self.n_segments))
        return g

    def flatten(self, chord_tol: float = 5e-5) -> Array:
        """Polyline vertices (P, 2) within ``chord_tol`` (m) of the contour (see :meth:`flatten_parameters`)."""
        return self.evaluate(self.flatten_parameters(chord_tol))

    def nearest(self, p: ArrayLike) -> tuple[float, float]:
        """Parameter ``g`` of the point of the contour nearest to ``p`` (2,), and the distance (m)."""
        p = np.asarray(p, dtype=np.float64)
        a, b = self.segment_ends()
        theta, _, centre, a0 = self.arc_data()
        ab = b - a
        denom = np.einsum("ij,ij->i", ab, ab)
        t_line = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
        phi = np.arctan2(p[1] - centre[:, 1], p[0] - centre[:, 0])
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.mod((phi - a0) * np.sign(theta), 2 * np.pi) / np.abs(theta)
        is_arc = np.abs(self.bulges) > 1e-12
        # Outside the sweep: the nearer end point.
        da = np.linalg.norm(p - a, axis=1)
        db = np.linalg.norm(p - b, axis=1)
        t_arc = np.where(rel <= 1.0, rel, np.where(da <= db, 0.0, 1.0))
        t = np.where(is_arc, np.nan_to_num(t_arc), t_line)
        g = np.arange(self.n_segments) + t
        pts = self.evaluate(g)
        d = np.linalg.norm(pts - p, axis=1)
        k = int(np.argmin(d))
        return float(g[k]), float(d[k])

    # ---- editing -------------------------------------------------------------------------------------

    def reversed(self) -> Contour:
        v = self.vertices[::-1]
        if self.closed:
            b = -np.roll(self.bulges[::-1], -1)
            # Keep the same start vertex: rotate so that the old first vertex is first again.
            v = np.roll(v, 1, axis=0)
            b = np.roll(b, 1)
        else:
            b = -self.bulges[::-1]
        return Contour(v, b, self.closed, self.sources)

    def split_at(self, g: float) -> Contour:
        """Insert a vertex at parameter ``g`` (unless it is one already); returns the new contour."""
        i = int(np.clip(np.floor(g), 0, self.n_segments - 1))
        t = g - i
        if t < 1e-9 or t > 1 - 1e-9:
            return self
        p = self.evaluate(np.array([g]))[0]
        theta = 4.0 * np.arctan(self.bulges[i])
        b1, b2 = np.tan(t * theta / 4.0), np.tan((1.0 - t) * theta / 4.0)
        v = np.insert(self.vertices, i + 1, p, axis=0)
        b = np.concatenate((self.bulges[:i], [b1, b2], self.bulges[i + 1 :]))
        return Contour(v, b, self.closed, self.sources)

    def start_at(self, g: float) -> Contour:
        """A closed contour re-started at parameter ``g`` (exactly on the contour, arcs split exactly)."""
        if not self.closed:
            raise ValueError("start_at: only a closed contour can be re-started")
        c = self.split_at(g)
        frac = g - np.floor(g)
        i = (int(np.floor(g)) + (1 if frac > 1e-9 else 0)) % c.vertices.shape[0]
        return Contour(np.roll(c.vertices, -i, axis=0), np.roll(c.bulges, -i), True, c.sources)

    # ---- offset --------------------------------------------------------------------------------------

    def offset_inward(self, distance: float, *, chord_tol: float = 5e-5, where: str = "") -> Contour:
        """The closed contour moved ``distance`` (m) toward its inside, lines and arcs kept exact.

        Tangent joints stay joints; convex sharp corners are trimmed at the intersection of the offset
        neighbours; reflex sharp corners get a round join of radius ``distance``. Raises InputError when the
        offset self-intersects (a fillet or neck smaller than the offset), naming the place.
        """
        if not self.closed:
            raise InputError(f"an inward offset needs a closed contour; this one is open{where}")
        ccw = self.signed_area() > 0
        seg = _OffsetSegments.of(self if ccw else self.reversed(), float(distance), chord_tol, where)
        starts, ends, joins = seg.trim_corners(chord_tol)
        verts, bulges = seg.assemble(starts, ends, joins)
        out = Contour(np.array(verts), np.array(bulges), True, self.sources)
        hits = polyline_self_intersections(out.flatten(chord_tol), closed=True)
        if hits.shape[0]:
            raise InputError(
                f"{seg.what} self-intersects near {_fmt_mm(hits[0])}"
                f"{f' (and {hits.shape[0] - 1} more places)' if hits.shape[0] > 1 else ''}: "
                f"the contour has a neck or feature narrower than twice the offset{where}"
            )
        return out if ccw else out.reversed()


@dataclass
class _OffsetSegments:
    """The segments of a counter-clockwise contour and their offsets by ``d`` toward the inside (the steps of
    :meth:`Contour.offset_inward`): ends ``a``, ``b`` (S, 2), arc sweeps, centres and radii, chord directions
    ``u`` and lengths, the offset radii and ends ``oa``, ``ob``, and the tangents at both ends."""

    d: float
    where: str
    a: Array
    b: Array
    theta: Array
    centre: Array
    is_arc: NDArray[np.bool_]
    u: Array
    clen: Array
    new_r: Array
    oa: Array
    ob: Array
    t_start: Array
    t_end: Array

    @property
    def what(self) -> str:
        return f"inward offset of {self.d * 1e3:.3f} mm"

    @classmethod
    def of(cls, base: Contour, d: float, chord_tol: float, where: str) -> _OffsetSegments:
        """Step 1: every segment moved by ``d``: lines along their left normal, arcs to a new radius."""
        a, b = base.segment_ends()
        theta, radius, centre, _ = base.arc_data()
        is_arc = np.abs(base.bulges) > 1e-12
        chord = b - a
        clen = np.linalg.norm(chord, axis=1)
        u = chord / np.where(clen > 0, clen, 1.0)[:, None]
        left = np.stack((-u[:, 1], u[:, 0]), axis=1)
        # Arc radius after the offset: CCW arcs curve toward the inside (shrink), CW arcs away (grow).
        new_r = np.where(is_arc, radius - np.sign(theta) * d, np.inf)
        bad = is_arc & (new_r <= chord_tol)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"inward offset of {d * 1e3:.3f} mm self-intersects at the arc from {_fmt_mm(a[k])} to "
                f"{_fmt_mm(b[k])}: its radius {radius[k] * 1e3:.3f} mm is not larger than the offset{where}"
            )
        with np.errstate(invalid="ignore"):
            scale = np.where(is_arc, new_r / radius, 1.0)[:, None]
        oa = np.where(is_arc[:, None], centre + (a - centre) * scale, a + d * left)
        ob = np.where(is_arc[:, None], centre + (b - centre) * scale, b + d * left)
        t_start = _seg_tangent(a, centre, theta, is_arc, u, at_start=True)
        t_end = _seg_tangent(b, centre, theta, is_arc, u, at_start=False)
        return cls(d, where, a, b, theta, centre, is_arc, u, clen, new_r, oa, ob, t_start, t_end)

    def trim_corners(self, chord_tol: float) -> tuple[Array, Array, dict[int, tuple[Array, float]]]:
        """Step 2: where neighbouring offsets no longer meet: trim both at their intersection at a convex
        corner; a round join (its start and bulge, by segment) at a reflex one. Returns starts, ends, joins."""
        starts, ends = self.oa.copy(), self.ob.copy()
        joins: dict[int, tuple[Array, float]] = {}
        S = self.a.shape[0]
        for i in range(S):
            j = (i + 1) % S
            if np.linalg.norm(ends[i] - starts[j]) <= max(chord_tol * 1e-3, 1e-12):
                continue
            turn = np.arctan2(_cross2(self.t_end[i], self.t_start[j]), np.dot(self.t_end[i], self.t_start[j]))
            if turn <= 0:  # reflex corner: round join around the corner, clockwise
                joins[i] = (ends[i], float(np.tan(turn / 4.0)))
                continue
            # Convex corner (left turn): the offset neighbours overlap; trim both at their intersection.
            c, r = self.centre, self.new_r
            x = _intersect(self.oa[i], self.ob[i], self.is_arc[i], c[i], r[i],
                           self.oa[j], self.ob[j], self.is_arc[j], c[j], r[j], self.b[i])  # fmt: skip
            if x is None:
                raise InputError(
                    f"{self.what} self-intersects at the corner {_fmt_mm(self.b[i])}{self.where}"
                )
            ends[i] = x
            starts[j] = x
        return starts, ends, joins

    def assemble(
        self, starts: Array, ends: Array, joins: dict[int, tuple[Array, float]]
    ) -> tuple[list[Array], list[float]]:
        """Step 3: the offset contour's vertices and bulges, refusing a segment the corners ate."""
        verts: list[Array] = []
        bulges: list[float] = []
        a, b, theta = self.a, self.b, self.theta
        for i in range(a.shape[0]):
            verts.append(starts[i])
            if self.is_arc[i]:
                c = self.centre[i]
                a0 = np.arctan2(starts[i][1] - c[1], starts[i][0] - c[0])
                a1 = np.arctan2(ends[i][1] - c[1], ends[i][0] - c[0])
                sweep = np.mod((a1 - a0) * np.sign(theta[i]), 2 * np.pi) * np.sign(theta[i])
                if abs(abs(theta[i]) - 2 * np.pi) < 1e-9 and abs(sweep) < 1e-9:
                    sweep = theta[i]
                # A trimmed arc whose sweep flipped around has been eaten by the corner: self-intersection.
                if abs(sweep) > abs(theta[i]) + 1e-9:
                    raise InputError(
                        f"{self.what} self-intersects at the arc from {_fmt_mm(a[i])} to {_fmt_mm(b[i])}{self.where}"
                    )
                bulges.append(float(np.tan(sweep / 4.0)))
            else:
                if np.dot(ends[i] - starts[i], self.u[i]) <= 0.0 and self.clen[i] > 0:
                    raise InputError(
                        f"{self.what} self-intersects at the line from {_fmt_mm(a[i])} to {_fmt_mm(b[i])}: it "
                        f"is shorter than the offset corners need{self.where}"
                    )
                bulges.append(0.0)
            if i in joins:
                # The round join runs from this segment's end to the next one's start.
                verts.append(joins[i][0])
                bulges.append(joins[i][1])
        return verts, bulges


def _seg_tangent(
    p: Array, centre: Array, theta: Array, is_arc: NDArray[np.bool_], u: Array, *, at_start: bool
) -> Array:
    """Unit tangents (S, 2) of the segments at their start (or end) points ``p``."""
    rad = p - centre
    perp = np.stack((-rad[:, 1], rad[:, 0]), axis=1) * np.sign(theta)[:, None]
    n = np.linalg.norm(perp, axis=1, keepdims=True)
    arc_t = perp / np.where(n > 0, n, 1.0)
    return np.where(is_arc[:, None], np.nan_to_num(arc_t), u)


def _intersect(a0, a1, arc_a, ca, ra, b0, b1, arc_b, cb, rb, near) -> Array | None:
    """Intersection nearest ``near`` of two segments' carrier lines/circles (2D), or None."""
    cands: list[Array] = []
    if not arc_a and not arc_b:
        da, db = a1 - a0, b1 - b0
        den = _cross2(da, db)
        if abs(den) < 1e-15:
            return None
        t = _cross2(b0 - a0, db) / den
        return a0 + t * da
    if arc_a and arc_b:
        d = cb - ca
        L = np.linalg.norm(d)
        if L < 1e-15 or L > ra + rb or L < abs(ra - rb):
            return None
        x = (L * L + ra * ra - rb * rb) / (2 * L)
        h = np.sqrt(max(ra * ra - x * x, 0.0))
        m = ca + x * d / L
        perp = np.array([-d[1], d[0]]) / L
        cands = [m + h * perp, m - h * perp]
    else:
        (p0, p1), (c, r) = ((a0, a1), (cb, rb)) if not arc_a else ((b0, b1), (ca, ra))
        dv = p1 - p0
        dd = np.dot(dv, dv)
        if dd < 1e-30:
            return None
        f = p0 - c
        bq = 2 * np.dot(f, dv)
        cq = np.dot(f, f) - r * r
        disc = bq * bq - 4 * dd * cq
        if disc < 0:
            return None
        sq = np.sqrt(disc)
        cands = [p0 + ((-bq + sq) / (2 * dd)) * dv, p0 + ((-bq - sq) / (2 * dd)) * dv]
    return min(cands, key=lambda q: float(np.linalg.norm(q - near)))


def polyline_self_intersections(points: ArrayLike, *, closed: bool, max_report: int = 20) -> Array:
    """Points where a 2D polyline crosses itself (non-neighbouring segments), shape (K, 2), K <= ``max_report``.

    Candidate segment pairs come from a k-d tree of midpoints (segments are first split to a bounded length,
    so this stays O(N log N)); the crossing test is vectorised.
    """
    p = np.asarray(points, dtype=np.float64)
    if closed:
        p = np.vstack((p, p[:1]))
    seg_len = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if p.shape[0] < 4:
        return np.zeros((0, 2))
    cap = max(float(np.median(seg_len)) * 4.0, float(seg_len.sum()) / 5000.0)
    n_sub = np.maximum(np.ceil(seg_len / cap), 1).astype(np.int64)
    if (n_sub > 1).any():
        idx = np.repeat(np.arange(len(seg_len)), n_sub)
        start = np.concatenate(([0], np.cumsum(n_sub)[:-1]))
        frac = (np.arange(idx.shape[0]) - np.repeat(start, n_sub)) / n_sub[idx]
        p = np.vstack((p[idx] + frac[:, None] * (p[idx + 1] - p[idx]), p[-1:]))
        seg_len = np.linalg.norm(np.diff(p, axis=0), axis=1)
    a, b = p[:-1], p[1:]
    nseg = a.shape[0]
    mid = 0.5 * (a + b)
    pairs = cKDTree(mid).query_pairs(r=float(seg_len.max()) * 1.0000001, output_type="ndarray")
    if pairs.shape[0] == 0:
        return np.zeros((0, 2))
    i, j = pairs[:, 0], pairs[:, 1]
    adjacent = (np.abs(i - j) == 1) | (closed & (np.abs(i - j) == nseg - 1))
    i, j = i[~adjacent], j[~adjacent]

    def orient(p0, p1, q):
        return np.sign(_cross2(p1 - p0, q - p0))

    o1 = orient(a[i], b[i], a[j])
    o2 = orient(a[i], b[i], b[j])
    o3 = orient(a[j], b[j], a[i])
    o4 = orient(a[j], b[j], b[i])
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    if not cross.any():
        return np.zeros((0, 2))
    i, j = i[cross], j[cross]
    da, db = b[i] - a[i], b[j] - a[j]
    t = _cross2(a[j] - a[i], db) / _cross2(da, db)
    hits = a[i] + t[:, None] * da
    return hits[:max_report]

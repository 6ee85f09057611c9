"""Chaining: the pieces of a DXF layer (lines, arcs, polylines in any order and direction) joined end to end
into ordered :class:`~hp6glue.cad.contour.Contour` s, in steps: the pieces closed on their own, the matching
of ends (mutual nearest neighbours within the gap tolerance; a branch is refused), the walk along the
matches, and the joined contour. Every free end is reported as a :class:`Gap`. Coordinates are metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from .._arrays import Array
from ..errors import InputError
from .contour import Contour, PieceSet, _fmt_mm

__all__ = ["ChainResult", "Gap", "chain_pieces"]


@dataclass(frozen=True)
class Gap:
    """A gap between two free ends of chained entities larger than the gap tolerance (metres)."""

    a: Array
    b: Array
    distance: float

    def __str__(self) -> str:
        return f"gap of {self.distance * 1e3:.3f} mm between {_fmt_mm(self.a)} and {_fmt_mm(self.b)}"


@dataclass(frozen=True)
class ChainResult:
    """The contours found and every gap larger than the tolerance (between free ends)."""

    contours: list[Contour]
    gaps: list[Gap]
    open_ends: Array


def chain_pieces(pieces: PieceSet, gap_tol: float) -> ChainResult:
    """Chain pieces end to end into ordered contours.

    Ends closer than ``gap_tol`` (m) join (at their midpoint); order and direction in the file do not matter.
    Closed pieces are contours of their own. Every free end is reported with the nearest other free end as a
    :class:`Gap`. Three or more ends meeting at one place (a branch) raise InputError naming the place.
    """
    pieces.freeze()
    contours, is_open = _closed_contours(pieces, gap_tol)
    opens = np.flatnonzero(is_open)
    if opens.shape[0] == 0:
        return ChainResult(contours, [], np.zeros((0, 2)))
    V, start, count = pieces.vertices, pieces.start, pieces.count
    ends = np.empty((2 * opens.shape[0], 2))
    ends[0::2] = V[start[opens]]
    ends[1::2] = V[start[opens] + count[opens] - 1]
    partner = _match_ends(pieces, opens, ends, gap_tol)
    free = np.flatnonzero(partner < 0)
    for order, flips, closed in _walk_chains(partner, free):
        ids = opens[np.asarray(order, dtype=np.int64)]
        contours.append(_joined_contour(pieces, ids, np.asarray(flips, dtype=bool), closed))
    return ChainResult(contours, _gaps(ends, free), ends[free])


def _closed_contours(pieces: PieceSet, gap_tol: float) -> tuple[list[Contour], NDArray[np.bool_]]:
    """Step 1: the pieces that are contours on their own (closed, or open with ends that meet), and which
    pieces are left open (P,) bool."""
    V, start, count = pieces.vertices, pieces.start, pieces.count
    first, last = V[start], V[start + count - 1]
    # Chord length of each piece (a lower bound of its length) to tell small pieces from loops.
    seg = np.linalg.norm(np.diff(V, axis=0), axis=1)
    chord_sum = np.zeros(len(pieces))
    multi = count > 2
    if multi.any():
        cs = np.concatenate(([0.0], np.cumsum(seg)))
        chord_sum = cs[start + count - 1] - cs[start]
    self_closed = (
        ~pieces.closed
        & multi
        & (chord_sum > 10 * gap_tol)
        & (np.linalg.norm(last - first, axis=1) <= gap_tol)
    )
    contours: list[Contour] = []
    for i in np.flatnonzero(pieces.closed | self_closed).tolist():
        v, b, closed = pieces.piece(i)
        if not closed:
            # An open entity whose ends meet (e.g. an unflagged closed polyline) is a closed contour.
            v = v[:-1].copy()
            v[0] = 0.5 * (first[i] + last[i])
        contours.append(Contour(v, b, True, (pieces.where[i],)))
    return contours, ~(pieces.closed | self_closed)


def _match_ends(pieces: PieceSet, opens: NDArray[np.int64], ends: Array, gap_tol: float) -> NDArray[np.int64]:
    """Step 2: the end each end of an open piece joins (index into ``ends``: 2 per piece), -1 for a free end.

    Each end joins the nearest end of another entity when that one's nearest is it too (mutual nearest
    neighbours) and they are within the tolerance: entities shorter than the tolerance still chain.
    """
    n = ends.shape[0]
    partner = np.full(n, -1, dtype=np.int64)
    if n < 4:
        return partner
    dist, nn = cKDTree(ends).query(ends, k=min(4, n))
    own = np.arange(n)[:, None] // 2
    dist = np.where(nn // 2 == own, np.inf, dist)
    order = np.argsort(dist, axis=1, kind="stable")
    d1 = np.take_along_axis(dist, order[:, :1], axis=1)[:, 0]
    n1 = np.take_along_axis(nn, order[:, :1], axis=1)[:, 0]
    d2 = np.take_along_axis(dist, order[:, 1:2], axis=1)[:, 0]
    # A branch: a third end about as close as the partner (three or more ends meeting at one place).
    branch = (d1 <= gap_tol) & (d2 <= gap_tol) & (d2 <= np.maximum(4.0 * d1, 1e-9))
    if branch.any():
        b = int(np.flatnonzero(branch)[0])
        near = np.flatnonzero(np.linalg.norm(ends - ends[b], axis=1) <= max(4.0 * d2[b], 1e-9))
        names = sorted({pieces.where[int(opens[int(e) // 2])] for e in near})
        raise InputError(
            f"{near.shape[0]} entity ends meet at {_fmt_mm(ends[b])} (a branch): the bead cannot be chained "
            f"unambiguously; entities {', '.join(names)}"
        )
    ok = (d1 <= gap_tol) & (n1[n1] == np.arange(n))
    partner[ok] = n1[ok]
    return partner


def _gaps(ends: Array, free: NDArray[np.int64]) -> list[Gap]:
    """Every free end with the nearest other free end, each pair once."""
    gaps: list[Gap] = []
    if free.shape[0] < 2:
        return gaps
    dist, nn = cKDTree(ends[free]).query(ends[free], k=2)
    seen: set[tuple[int, int]] = set()
    for a_i, (d_ab, b_i) in enumerate(zip(dist[:, 1].tolist(), nn[:, 1].tolist(), strict=True)):
        key = (min(a_i, b_i), max(a_i, b_i))
        if key not in seen:
            seen.add(key)
            gaps.append(Gap(ends[free[a_i]].copy(), ends[free[b_i]].copy(), float(d_ab)))
    return gaps


def _walk_chains(
    partner: NDArray[np.int64], free: NDArray[np.int64]
) -> list[tuple[list[int], list[bool], bool]]:
    """Step 3: follow the joined ends into chains: per chain the open pieces in order, whether each is
    entered at its last end (reversed), and whether the chain closes. Open chains start at a free end."""
    P = partner.shape[0] // 2
    visited = [False] * P
    partner_l = partner.tolist()

    def walk(first_piece: int, enter_end: int) -> tuple[list[int], list[bool], bool]:
        order, flips = [], []
        piece, end = first_piece, enter_end
        while True:
            visited[piece] = True
            order.append(piece)
            flips.append(end == 1)
            nxt = partner_l[2 * piece + (1 - end)]
            if nxt < 0:
                return order, flips, False
            piece, end = nxt // 2, nxt % 2
            if piece == first_piece:
                return order, flips, True
            if visited[piece]:  # pragma: no cover - cannot happen with mutual-nearest matching
                return order, flips, False

    chains = [walk(e // 2, e % 2) for e in free.tolist() if not visited[e // 2]]
    for piece in range(P):
        if not visited[piece]:
            chains.append(walk(piece, 0))
    return chains


def _joined_contour(
    pieces: PieceSet, ids: NDArray[np.int64], flip: NDArray[np.bool_], closed: bool
) -> Contour:
    """Step 4: one contour from the pieces ``ids`` in order (``flip``: reversed, bulges negated), each joint
    at the mean of the two ends that met (they differ by less than the gap tolerance)."""
    V, B, start, count = pieces.vertices, pieces.bulges, pieces.start, pieces.count
    cnt = count[ids] - 1  # segments (and vertices without the last) each piece contributes
    k = np.arange(int(cnt.sum())) - np.repeat(np.concatenate(([0], np.cumsum(cnt)[:-1])), cnt)
    f = np.repeat(flip, cnt)
    s0 = np.repeat(start[ids], cnt)
    c0 = np.repeat(count[ids], cnt)
    vidx = np.where(f, s0 + c0 - 1 - k, s0 + k)
    bidx = np.where(f, vidx - 1, vidx)
    v = V[vidx]
    b = np.where(f, -B[bidx], B[bidx])
    first, last = V[start[ids]], V[start[ids] + count[ids] - 1]
    heads = np.where(flip[:, None], last, first)
    tails = np.where(flip[:, None], first, last)
    if not closed:
        v = np.vstack((v, tails[-1:]))
    at = np.concatenate(([0], np.cumsum(cnt)[:-1]))
    if closed:
        v[at] = 0.5 * (np.roll(tails, 1, axis=0) + heads)
    else:
        v[at[1:]] = 0.5 * (tails[:-1] + heads[1:])
    return Contour(v, b, closed, tuple(pieces.where[i] for i in ids.tolist()))

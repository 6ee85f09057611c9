"""Bead path from the glass mesh alone (no DXF): the outer boundary of the glass's bead-side surface,
moved inward along the surface by the edge offset.

The bead-side surface is the set of faces joined across edges flatter than the crease angle that faces the
bead side most (largest area projected on the view direction); its outer boundary is the boundary loop
enclosing the largest area. Each boundary vertex moves in the tangent plane along the bisector of its two
chords by ``offset / cos(turn / 2)`` (a mitre: the offset vertex is the offset from both chords, so sharp
corners stay sharp and exact), and is put back onto the surface by a closest-point query.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from .._arrays import Array
from ..errors import InputError
from .beadpath import BeadPath
from .contour import polyline_self_intersections
from .project import GlassMesh

__all__ = ["bead_from_mesh", "outer_boundary", "top_surface_faces"]


# A rim whose chords turn by less than this everywhere is a smooth curve (interpolated by Hermite).
SMOOTH_TURN_DEG = 15.0


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def top_surface_faces(glass: GlassMesh, up: ArrayLike) -> NDArray[np.int64]:
    """Indices of the faces of the smooth surface patch facing ``up`` (3,) the most."""
    m = glass.mesh
    crease = np.arccos(glass.cos_crease)
    # Near-180 deg "angles" are flat neighbours wound the other way (an inconsistently wound export).
    flat = (m.face_adjacency_angles < crease) | (m.face_adjacency_angles > np.pi - crease)
    comps = trimesh.graph.connected_components(
        m.face_adjacency[flat], nodes=np.arange(len(m.faces)), min_len=1
    )
    facing = np.clip(m.face_normals @ np.asarray(up, dtype=np.float64), 0.0, None) * m.area_faces
    score = [float(facing[c].sum()) for c in comps]
    return np.sort(np.asarray(comps[int(np.argmax(score))], dtype=np.int64))


def outer_boundary(glass: GlassMesh, faces: ArrayLike, up: ArrayLike) -> NDArray[np.int64]:
    """Vertex indices of the outer boundary loop of ``faces``, counter-clockwise seen from ``up``."""
    m = glass.mesh
    up = np.asarray(up, dtype=np.float64)
    tri = m.faces[np.asarray(faces)]
    # Orient the patch's winding toward up, so that its boundary runs counter-clockwise seen from up.
    flip = (m.face_normals[np.asarray(faces)] @ up) < 0
    tri = np.where(flip[:, None], tri[:, [0, 2, 1]], tri)
    directed = np.vstack((tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]))
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.ravel()] == 1]
    if boundary.shape[0] < 3:
        raise InputError("the glass's bead-side surface has no boundary (closed surface?)", path=glass.name)
    nxt = dict(zip(boundary[:, 0].tolist(), boundary[:, 1].tolist(), strict=False))
    if len(nxt) != boundary.shape[0]:
        raise InputError("the glass's bead-side surface has a non-manifold boundary vertex", path=glass.name)
    loops: list[list[int]] = []
    seen: set[int] = set()
    for v0 in nxt:
        if v0 in seen:
            continue
        loop, v = [], v0
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt.get(v, -1)
            if v < 0:
                raise InputError("the glass's bead-side boundary is not a closed loop", path=glass.name)
        loops.append(loop)
    # Outer loop: the largest area seen from up (holes run the other way and are smaller).
    e1 = _unit(np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0]))
    e2 = np.cross(up, e1)

    def area(loop: list[int]) -> float:
        p = m.vertices[loop]
        x, y = p @ e1, p @ e2
        return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

    return np.asarray(max(loops, key=area), dtype=np.int64)


def bead_from_mesh(
    glass: GlassMesh,
    edge_offset: float,
    *,
    view_direction: ArrayLike = (0.0, 0.0, -1.0),
    direction: str = "ccw",
    start: str | Sequence[float] = "min_y",
    chord_tol: float = 5e-5,
) -> list[BeadPath]:
    """The bead ``edge_offset`` (m) inside the outer edge of the glass's bead-side surface, along the surface.

    Parameters are those of :func:`hp6glue.cad.read_bead_path` (``view_direction`` is its
    ``project_direction``); ``start='marker'`` needs a DXF and is refused here.
    """
    up = -_unit(np.asarray(view_direction, dtype=np.float64))
    d = float(edge_offset)
    if not d > 0:
        raise InputError(f"edge_offset must be > 0, got {edge_offset}", field="edge_offset")
    faces = top_surface_faces(glass, up)
    loop = outer_boundary(glass, faces, up)
    p = glass.mesh.vertices[loop]
    q, turn = _mitre_offset(glass, p, _rim_normals(glass, faces, loop, up), d)
    _refuse_self_intersection(glass, p, q, up, d)
    q, nq, _ = glass.closest(q, up)
    dense = _densify(q, nq, turn, chord_tol)
    # Back onto the surface (the chords cut under a curved glass).
    q, nq, _ = glass.closest(dense, up)
    if direction == "cw":
        q, nq = q[::-1], nq[::-1]
    elif direction not in ("ccw", "file"):
        raise InputError(f"direction must be 'ccw', 'cw' or 'file', got {direction!r}", field="direction")
    k = _start_index(q, start)
    q, nq = np.roll(q, -k, axis=0), np.roll(nq, -k, axis=0)
    return [
        BeadPath.from_points(
            q, nq, closed=True, bead_index=0, meta={"mesh": glass.name, "edge_offset_m": d, "source": "mesh"}
        )
    ]


def _rim_normals(glass: GlassMesh, faces: NDArray[np.int64], loop: NDArray[np.int64], up: Array) -> Array:
    """Surface normals (N, 3) at the rim vertices ``loop`` from the patch's faces only (angle-weighted), not
    the rim's side faces; on the side of ``up``."""
    m = glass.mesh
    tri = m.faces[faces]
    fn = m.face_normals[faces] * np.where(m.face_normals[faces] @ up < 0, -1.0, 1.0)[:, None]
    acc = np.zeros((len(m.vertices), 3))
    np.add.at(acc, tri.ravel(), (m.face_angles[faces][..., None] * fn[:, None, :]).reshape(-1, 3))
    return _unit(acc[loop])


def _mitre_offset(glass: GlassMesh, p: Array, n: Array, d: float) -> tuple[Array, Array]:
    """The rim ``p`` (N, 3) moved ``d`` inward in the surface (normals ``n``): along the bisector of the rim's
    chords by d / cos(half the turn), so each offset vertex is d from both chords (exact at sharp corners; on
    a finely sampled curve the same as the normal offset). Returns the points and the turn (rad) at each."""
    u_in = _unit(p - np.roll(p, 1, axis=0))
    u_out = _unit(np.roll(p, -1, axis=0) - p)
    u_in = _unit(u_in - np.sum(u_in * n, axis=1, keepdims=True) * n)
    u_out = _unit(u_out - np.sum(u_out * n, axis=1, keepdims=True) * n)
    bis = _unit(u_in + u_out)
    cos_half = np.sum(bis * u_out, axis=1)
    turn = 2.0 * np.arccos(np.clip(cos_half, -1.0, 1.0))
    if (cos_half < 0.2).any():
        k = int(np.argmin(cos_half))
        raise InputError(
            f"the glass edge turns by {np.degrees(turn[k]):.1f} deg at "
            f"({', '.join(f'{v * 1e3:.3f}' for v in p[k])}) mm: too sharp to offset",
            path=glass.name,
            field="edge_offset",
        )
    return p + (d / cos_half)[:, None] * np.cross(n, bis), turn


def _refuse_self_intersection(glass: GlassMesh, p: Array, q: Array, up: Array, d: float) -> None:
    """A fillet smaller than the offset turns the offset chords backwards; a neck narrower than twice the
    offset makes the offset cross itself: either is an InputError naming the place."""
    back = (
        np.sum(np.diff(np.vstack((q, q[:1])), axis=0) * np.diff(np.vstack((p, p[:1])), axis=0), axis=1) <= 0
    )
    e1 = _unit(np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0]))
    e2 = np.cross(up, e1)
    hits = polyline_self_intersections(np.column_stack((q @ e1, q @ e2)), closed=True)
    if back.any() or hits.shape[0]:
        at = q[int(np.flatnonzero(back)[0])] if back.any() else hits[0, 0] * e1 + hits[0, 1] * e2
        raise InputError(
            f"inward offset of {d * 1e3:.3f} mm from the glass edge self-intersects near "
            f"({', '.join(f'{v * 1e3:.3f}' for v in at)}) mm: the edge has a fillet or neck smaller than the offset",
            path=glass.name,
            field="edge_offset",
        )


def _densify(q: Array, nq: Array, turn: Array, chord_tol: float) -> Array:
    """Points between the offset vertices ``q``: a smooth edge is interpolated (Hermite, exact for circles to
    O(h^4)) within the chord tolerance; an edge with sharp corners gets straight chords split to 5 mm."""
    if np.degrees(turn.max()) < SMOOTH_TURN_DEG:
        bead = BeadPath.from_points(q, nq, closed=True)
        return bead.resample(chord_tol=chord_tol, max_step=0.01).points
    nxt = np.roll(q, -1, axis=0)
    count = np.maximum(np.ceil(np.linalg.norm(nxt - q, axis=1) / 0.005).astype(np.int64), 1)
    frac = np.arange(int(count.sum())) - np.repeat(np.concatenate(([0], np.cumsum(count)[:-1])), count)
    frac = frac / np.repeat(count, count)
    return np.repeat(q, count, axis=0) + frac[:, None] * (
        np.repeat(nxt, count, axis=0) - np.repeat(q, count, axis=0)
    )


def _start_index(points: Array, start: str | Sequence[float]) -> int:
    if isinstance(start, str):
        if start == "file":
            return 0
        if start == "marker":
            raise InputError("start='marker' needs a DXF with a marker layer", field="start")
        if start not in ("min_x", "max_x", "min_y", "max_y"):
            raise InputError(f"unknown start rule {start!r}", field="start")
        axis = 0 if start.endswith("x") else 1
        key = (1.0 if start.startswith("min") else -1.0) * points[:, axis]
        cand = np.flatnonzero(key <= key.min() + 1e-6)
        return int(cand[np.argmin(points[cand, 1 - axis])])
    s = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
    return int(np.argmin(np.linalg.norm(points[:, :2] - s, axis=1)))

"""The CAD stage's entry point: DXF bead contours (or the glass mesh alone) -> list of BeadPath in W.

Steps: read the layer (:mod:`.dxf`), chain entities into contours and report gaps (:mod:`.contour`),
optionally offset the glass edge inward, choose direction and start, flatten within the chord tolerance,
project onto the glass mesh (:mod:`.project`) refining until the 3D polyline is within the tolerance too.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from typing import Literal, TypedDict, Unpack

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from .._arrays import Array
from ..errors import InputError
from .beadpath import BeadPath
from .chain import ChainResult, chain_pieces
from .contour import Contour, polyline_self_intersections
from .dxf import DxfLayer, read_dxf_layer
from .project import GlassMesh, ProjectionMiss

__all__ = ["START_RULES", "contours_from_dxf", "project_contour", "read_bead_path"]

log = logging.getLogger(__name__)

START_RULES = ("min_x", "max_x", "min_y", "max_y", "file")


def _fmt_mm(p: ArrayLike) -> str:
    q = np.asarray(p, dtype=np.float64) * 1000.0
    return "(" + ", ".join(f"{v:.3f}" for v in q) + ") mm"


def _rule_point(contour: Contour, rule: str) -> Array:
    """The contour point extreme by ``rule`` (ties within 1 um broken by the other axis, smaller first).

    Exact: the candidates are the vertices and, on every arc that sweeps over it, the arc's extreme point.
    """
    axis = 0 if rule.endswith("x") else 1
    sgn = 1.0 if rule.startswith("min") else -1.0
    theta, _, _, a0 = contour.arc_data()
    # Angle of the outward radius at which an arc reaches its extreme along -sgn * axis.
    phi = {(0, 1.0): np.pi, (0, -1.0): 0.0, (1, 1.0): -np.pi / 2, (1, -1.0): np.pi / 2}[(axis, sgn)]
    is_arc = np.abs(contour.bulges) > 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.mod((phi - a0) * np.sign(theta), 2 * np.pi) / np.abs(theta)
    on = is_arc & (rel <= 1.0)
    g = np.concatenate((np.arange(contour.vertices.shape[0], dtype=np.float64), np.flatnonzero(on) + rel[on]))
    pts = contour.evaluate(np.minimum(g, contour.n_segments))
    key = sgn * pts[:, axis]
    cand = np.flatnonzero(key <= key.min() + 1e-6)
    return pts[cand[int(np.argmin(pts[cand, 1 - axis]))]]


def _choose_start(
    contour: Contour,
    start: str | Sequence[float],
    markers: Array,
    marker_max_distance: float,
    chord_tol: float,
    where: str,
) -> Array | None:
    """The 2D point the bead should start at (None: keep the file's start)."""
    if isinstance(start, str):
        if start == "file":
            return None
        if start == "marker":
            if markers.shape[0] == 0:
                raise InputError(f"start='marker' but the marker layer holds no POINT{where}", field="start")
            dist = np.array([contour.nearest(m)[1] for m in markers])
            k = int(np.argmin(dist))
            if dist[k] > marker_max_distance:
                raise InputError(
                    f"the nearest start marker {_fmt_mm(markers[k])} is {dist[k] * 1e3:.3f} mm from the contour "
                    f"(more than marker_max_distance={marker_max_distance * 1e3:.3f} mm){where}",
                    field="start",
                )
            return markers[k]
        if start not in START_RULES:
            raise InputError(
                f"unknown start {start!r}: use a rule {', '.join(START_RULES)}, 'marker', or a point (x, y) in m",
                field="start",
            )
        return _rule_point(contour, start)
    p = np.asarray(start, dtype=np.float64).reshape(-1)
    if p.shape[0] < 2 or not np.isfinite(p[:2]).all():
        raise InputError(f"start point must be (x, y) in metres, got {start!r}", field="start")
    return p[:2]


def _chained(
    src: DxfLayer, gap_tol: float, need_closed: bool, edge_offset: float | None, where: str
) -> ChainResult:
    """The layer's pieces chained into contours; every gap is logged, and refused (with every gap and its
    place) when closed contours are needed."""
    chain = chain_pieces(src.pieces, gap_tol)
    open_count = sum(not c.closed for c in chain.contours)
    for g in chain.gaps:
        log.warning("%s: %s%s", src.path, g, where)
    if open_count and need_closed:
        listed = "; ".join(str(g) for g in chain.gaps) or "; ".join(
            f"free end at {_fmt_mm(p)}" for p in chain.open_ends
        )
        why = "an edge offset" if edge_offset is not None else "require_closed=True"
        raise InputError(
            f"{open_count} contour(s) are open but {why} needs closed ones (gap tolerance "
            f"{gap_tol * 1e3:.3f} mm): {listed}",
            path=src.path,
            field="layer",
        )
    return chain


def _refuse_crossing(c: Contour, chord_tol: float, path: str) -> None:
    """A contour that crosses itself has no inside and no direction: InputError naming the place."""
    crossings = polyline_self_intersections(c.flatten(chord_tol), closed=c.closed)
    if crossings.shape[0]:
        raise InputError(
            f"a contour crosses itself at {_fmt_mm(crossings[0])}"
            f"{f' (and {crossings.shape[0] - 1} more places)' if crossings.shape[0] > 1 else ''}: its inside "
            f"and direction are undefined",
            path=path,
            field="layer",
        )


def _started_at(c: Contour, p: Array) -> Contour:
    """A closed contour restarted at its point nearest ``p``; an open one reversed when its far end is nearer."""
    if c.closed:
        g, _ = c.nearest(p)
        return c.start_at(g)
    ends = c.vertices[[0, -1]]
    return c.reversed() if np.linalg.norm(ends[1] - p) < np.linalg.norm(ends[0] - p) else c


def contours_from_dxf(
    dxf: str | os.PathLike[str],
    layer: str | list[str] = "BEAD",
    *,
    units: str | float | None = None,
    gap_tol: float = 1e-4,
    require_closed: bool = True,
    edge_offset: float | None = None,
    direction: str = "ccw",
    start: str | Sequence[float] = "min_y",
    start_layer: str = "BEAD_START",
    marker_max_distance: float = 0.02,
    chord_tol: float = 5e-5,
    view_direction: ArrayLike = (0.0, 0.0, -1.0),
) -> tuple[list[Contour], dict]:
    """Read, chain, offset, orient and start the bead contours of one DXF layer (2D, metres).

    See :func:`read_bead_path` for the options. Returns the contours in bead order and provenance meta.
    """
    src = read_dxf_layer(dxf, layer, units=units, chord_tol=chord_tol, marker_layer=start_layer)
    where = f" (layer {src.layer} of {src.path})"
    chain = _chained(src, gap_tol, require_closed or edge_offset is not None, edge_offset, where)
    if direction not in ("ccw", "cw", "file"):
        raise InputError(f"direction must be 'ccw', 'cw' or 'file', got {direction!r}", field="direction")
    # CCW as seen from the bead side, looking along the projection direction.
    seen_sign = 1.0 if np.asarray(view_direction, dtype=np.float64)[2] <= 0 else -1.0
    out: list[Contour] = []
    for c in chain.contours:
        _refuse_crossing(c, chord_tol, src.path)
        if edge_offset is not None:
            c = c.offset_inward(edge_offset, chord_tol=chord_tol, where=where)
        if c.closed and direction != "file":
            want = 1.0 if direction == "ccw" else -1.0
            if np.sign(c.signed_area()) * seen_sign != want:
                c = c.reversed()
        p = _choose_start(c, start, src.markers, marker_max_distance, chord_tol, where)
        if p is not None:
            c = _started_at(c, p)
        out.append(c)
    # Bead order: by start point, x then y (rounded to 1 um so round-off does not reorder).
    out.sort(key=lambda c: (round(float(c.vertices[0, 0]), 6), round(float(c.vertices[0, 1]), 6)))
    meta = {
        "dxf": src.path,
        "layer": src.layer,
        "units": src.unit_source,
        "unit_factor_m": src.unit_factor,
        "gaps": [str(g) for g in chain.gaps],
        "edge_offset_m": edge_offset,
        "direction": direction,
        "start": start if isinstance(start, str) else list(np.asarray(start, dtype=float)[:2]),
    }
    return out, meta


def project_contour(
    contour: Contour,
    glass: GlassMesh | None,
    *,
    chord_tol: float = 5e-5,
    max_step: float = 0.02,
    direction: ArrayLike = (0.0, 0.0, -1.0),
    bead_index: int = 0,
    meta: dict | None = None,
    max_rounds: int = 12,
    surface_offset: float | None = None,
) -> BeadPath:
    """Sample a 2D contour within ``chord_tol`` and put it on the glass (or on z = 0 without a mesh).

    Samples start at the contour's flattening (arcs within the tolerance, lines split to ``max_step``); then
    every chord whose midpoint on the surface is farther than ``chord_tol`` from the chord's midpoint is split,
    until none is (the surface's curvature bends straight DXF lines).

    ``surface_offset`` (m): the contour is the glass edge offset by this much in the plane; each sample is
    moved outward in the plane so that its distance from the edge *along the surface* is the offset (the plan
    distance shrinks by the surface's slope across the strip, measured at the strip's middle). The points then
    leave ``source`` (the plane offset) by up to ``offset * (1 - cos(slope))``.
    """
    d = np.asarray(direction, dtype=np.float64)
    put = _Projection(contour, glass, d / np.linalg.norm(d), bead_index, surface_offset)
    g = _initial_parameters(contour, chord_tol, max_step)
    pts, nrm = put(g)
    if glass is not None:
        g, pts, nrm = _refine_chords(put, g, pts, nrm, chord_tol, max_rounds)
    seg_index = np.floor(g).astype(np.int64).clip(0, contour.n_segments - 1)
    return BeadPath.from_points(
        pts,
        nrm,
        closed=contour.closed,
        bead_index=bead_index,
        segment_index=seg_index,
        source=contour,
        meta=dict(meta or {}),
    )


def _initial_parameters(contour: Contour, chord_tol: float, max_step: float) -> Array:
    """Contour parameters of the first samples: the flattening (arcs within ``chord_tol``), long spans split
    to ``max_step`` (m) so the first projection already follows the surface."""
    g = contour.flatten_parameters(chord_tol)
    lengths = contour.segment_lengths()
    nxt = np.append(g[1:], float(contour.n_segments)) if contour.closed else g[1:]
    seg = np.floor(g[: nxt.shape[0]]).astype(np.int64).clip(0, contour.n_segments - 1)
    span_len = (nxt - g[: nxt.shape[0]]) * lengths[seg]
    extra = np.maximum(np.ceil(span_len / max_step).astype(np.int64) - 1, 0)
    if extra.any():
        rep = np.repeat(np.arange(extra.shape[0]), extra)
        k = np.arange(rep.shape[0]) - np.repeat(np.concatenate(([0], np.cumsum(extra)[:-1])), extra) + 1
        add = g[rep] + (nxt[rep] - g[rep]) * k / (extra[rep] + 1)
        g = np.sort(np.concatenate((g, add)))
    return g


class _Projection:
    """Contour parameters -> points (N, 3) and normals on the glass (projected along ``d``), or on z = 0
    without a mesh; a miss of the mesh is a :class:`ProjectionMiss` naming the stretches."""

    def __init__(
        self,
        contour: Contour,
        glass: GlassMesh | None,
        d: Array,
        bead_index: int,
        surface_offset: float | None,
    ) -> None:
        self.contour, self.glass, self.d, self.bead_index = contour, glass, d, bead_index
        self.surface_offset = surface_offset if glass is not None and contour.closed else None
        self.inward_sign = 1.0 if contour.signed_area() > 0 else -1.0

    def __call__(self, params: Array) -> tuple[Array, Array]:
        xy = self.contour.evaluate(params)
        if self.surface_offset is not None:
            xy = self.along_surface(params, xy, self.surface_offset)
        d = self.d
        if self.glass is None:
            return np.column_stack((xy, np.zeros(xy.shape[0]))), np.broadcast_to(-d, (xy.shape[0], 3)).copy()
        pts, nrm, faces = self.glass.project(xy, d)
        miss = faces < 0
        if miss.any():
            idx = np.flatnonzero(miss)
            runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
            spans = [f"{_fmt_mm(xy[r[0]])} .. {_fmt_mm(xy[r[-1]])}" for r in runs[:5]]
            more = f" and {len(runs) - 5} more stretches" if len(runs) > 5 else ""
            raise ProjectionMiss(
                f"the bead path misses the glass mesh {self.glass.name} when projected along ({', '.join(f'{v:.4f}' for v in d)}): "
                f"{idx.shape[0]} of {xy.shape[0]} points, at {'; '.join(spans)}{more}"
                f" (bead {self.bead_index}). Check the DXF and mesh units and that both are in the work frame",
                xy[miss],
            )
        return pts, nrm

    def along_surface(self, params: Array, xy: Array, offset: float) -> Array:
        """Plan points moved outward so that the strip to the edge is ``offset`` wide on the glass."""
        assert self.glass is not None
        t2 = self.contour.tangent(params)
        m = self.inward_sign * np.stack((-t2[:, 1], t2[:, 0]), axis=1)
        m3 = np.column_stack((m, np.zeros(m.shape[0])))
        plan = np.full(xy.shape[0], offset)
        for _ in range(3):
            _, n_mid, faces = self.glass.project(xy - (offset - 0.5 * plan)[:, None] * m, self.d)
            if (faces < 0).any():
                break  # the strip leaves the mesh: keep the plane offset there; the projection reports it
            alpha = -np.sum(n_mid * m3, axis=1) / np.sum(n_mid * self.d, axis=1)
            stretch = np.linalg.norm(m3 + alpha[:, None] * self.d, axis=1)
            plan = offset / stretch
        return xy - (offset - plan)[:, None] * m


def _refine_chords(
    put: _Projection, g: Array, pts: Array, nrm: Array, chord_tol: float, max_rounds: int
) -> tuple[Array, Array, Array]:
    """Split every chord whose midpoint on the surface is farther than ``chord_tol`` from the chord's
    midpoint, until none is (at most ``max_rounds`` rounds): parameters, points and normals."""
    total = float(put.contour.n_segments)
    # unchecked[i]: the chord from sample i to the next has not been verified yet; only those are re-projected.
    unchecked = np.ones(g.shape[0], dtype=bool)
    if not put.contour.closed:
        unchecked[-1] = False
    for _ in range(max_rounds):
        idx = np.flatnonzero(unchecked)
        if idx.shape[0] == 0:
            break
        nxt_i = (idx + 1) % g.shape[0]
        g_next = np.where(nxt_i == 0, total, g[nxt_i])
        mids = 0.5 * (g[idx] + g_next)
        mp, mn = put(mids)
        dev = np.linalg.norm(mp - 0.5 * (pts[idx] + pts[nxt_i]), axis=1)
        bad = dev > chord_tol
        unchecked[idx[~bad]] = False
        if not bad.any():
            break
        g = np.concatenate((g, mids[bad]))
        order = np.argsort(g, kind="stable")
        g = g[order]
        pts = np.vstack((pts, mp[bad]))[order]
        nrm = np.vstack((nrm, mn[bad]))[order]
        unchecked = np.concatenate((unchecked, np.ones(int(bad.sum()), dtype=bool)))[order]
    return g, pts, nrm


class BeadOptions(TypedDict, total=False):
    """The keyword options of :func:`read_bead_path` (its docstring says what each means)."""

    units: str | float
    mesh_units: str | float
    T_work_mesh: ArrayLike
    gap_tol: float
    require_closed: bool
    edge_offset: float
    offset_along: Literal["surface", "plane"]
    direction: Literal["ccw", "cw", "file"]
    start: str | Sequence[float]
    start_layer: str
    marker_max_distance: float
    chord_tol: float
    max_step: float
    project_direction: ArrayLike
    crease_angle_deg: float


def read_bead_path(
    dxf: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | GlassMesh | trimesh.Trimesh | None = None,
    layer: str | list[str] = "BEAD",
    **options: Unpack[BeadOptions],
) -> list[BeadPath]:
    """Bead paths in the work frame W from a DXF layer projected onto the glass mesh, or from the mesh alone.

    Parameters
    ----------
    dxf : path-like, optional
        The drawing. Without it the bead follows the glass mesh's outer top edge, ``edge_offset`` inside.
    mesh : path-like, GlassMesh or trimesh.Trimesh, optional
        The glass (STL, OBJ, PLY, glTF...) in W. Without it the path lies in the DXF plane z = 0 with normals
        against ``project_direction``.
    layer : str or list of str
        DXF layer(s) of the bead contours (or of the glass edge with ``edge_offset``). Default "BEAD".
    **options
        units : str or float -- drawing unit, overriding ``$INSUNITS`` (a unitless drawing needs it).
        mesh_units : str or float -- unit of the mesh file (default "m").
        T_work_mesh : (4, 4) -- pose of the mesh file's frame in W (default identity).
        gap_tol : float -- ends closer than this (m) join (default 1e-4 = 0.1 mm); larger gaps are reported.
        require_closed : bool -- every contour must be closed (default True); else open beads are allowed.
        edge_offset : float -- the layer holds the glass edge: offset it inward by this (m). Required without a
            DXF (the mesh-only path offsets along the surface).
        offset_along : "surface" | "plane" -- with a DXF and a mesh, the edge offset is measured along the glass
            surface (default; the plane offset is widened by the surface's slope) or in the DXF plane (exact
            arcs). Without a mesh it is in the plane.
        direction : "ccw" | "cw" | "file" -- travel direction of closed beads as seen from the bead side
            (default "ccw").
        start : "min_y" | "max_y" | "min_x" | "max_x" | "marker" | "file" | (x, y) -- where closed beads start
            (and which end open ones start from): the extreme point by a rule (default "min_y", ties to the
            smaller other coordinate), the nearest start marker, the file's order, or the point nearest (x, y) m.
        start_layer : str -- layer of start markers (POINTs), default "BEAD_START".
        marker_max_distance : float -- a marker must be this close to its contour (m, default 0.02).
        chord_tol : float -- flattening and 3D chord tolerance (m, default 5e-5 = 0.05 mm).
        max_step : float -- longest sample spacing before refinement (m, default 0.02).
        project_direction : (3,) -- direction from the bead side into the glass (default (0, 0, -1)).
        crease_angle_deg : float -- faces meeting at more than this do not share normals (default 30).

    Returns
    -------
    list of BeadPath
        One per contour (bead), in bead order (by start point x, then y).

    Raises
    ------
    InputError
        Unreadable file, missing or empty layer (the message lists the layers), open contours where closed ones
        are required (with every gap and its place), an offset that self-intersects, a projection that misses
        the mesh (with the places).
    """
    chord_tol, direction = _check_options(options)
    glass = _glass(mesh, options)
    if dxf is None:
        return _bead_from_mesh_only(glass, direction, chord_tol, options)
    contours, meta = _dxf_contours(dxf, layer, chord_tol, direction, options)
    meta["mesh"] = None if glass is None else glass.name
    surface_offset = _surface_offset(options, glass, meta)
    return [
        project_contour(
            c,
            glass,
            chord_tol=chord_tol,
            max_step=float(options.get("max_step", 0.02)),
            direction=direction,
            bead_index=i,
            meta=meta,
            surface_offset=surface_offset,
        )
        for i, c in enumerate(contours)
    ]


_OPTIONS = {
    "units", "mesh_units", "T_work_mesh", "gap_tol", "require_closed", "edge_offset", "direction", "start",
    "start_layer", "marker_max_distance", "chord_tol", "max_step", "project_direction", "crease_angle_deg",
    "offset_along",
}  # fmt: skip


def _check_options(options: BeadOptions) -> tuple[float, Array]:
    """Refuse an unknown option; the chord tolerance (m) and the unit projection direction."""
    unknown = sorted(set(options) - _OPTIONS)
    if unknown:
        raise InputError(f"unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(_OPTIONS))}")
    chord_tol = float(options.get("chord_tol", 5e-5))
    if not chord_tol > 0:
        raise InputError(f"chord_tol must be > 0, got {chord_tol}", field="chord_tol")
    direction = np.asarray(options.get("project_direction", (0.0, 0.0, -1.0)), dtype=np.float64)
    if direction.shape != (3,) or not np.linalg.norm(direction) > 0:
        raise InputError(
            f"project_direction must be a non-zero 3-vector, got {direction}", field="project_direction"
        )
    return chord_tol, direction / np.linalg.norm(direction)


def _dxf_contours(
    dxf: str | os.PathLike[str],
    layer: str | list[str],
    chord_tol: float,
    direction: Array,
    options: BeadOptions,
) -> tuple[list[Contour], dict]:
    """:func:`contours_from_dxf` with read_bead_path's options (and their defaults)."""
    return contours_from_dxf(
        dxf,
        layer,
        units=options.get("units"),
        gap_tol=float(options.get("gap_tol", 1e-4)),
        require_closed=bool(options.get("require_closed", True)),
        edge_offset=options.get("edge_offset"),
        direction=options.get("direction", "ccw"),
        start=options.get("start", "min_y"),
        start_layer=options.get("start_layer", "BEAD_START"),
        marker_max_distance=float(options.get("marker_max_distance", 0.02)),
        chord_tol=chord_tol,
        view_direction=direction,
    )


def _glass(
    mesh: str | os.PathLike[str] | GlassMesh | trimesh.Trimesh | None, options: BeadOptions
) -> GlassMesh | None:
    """The glass as a GlassMesh (read from a file in ``mesh_units``, placed by ``T_work_mesh``), or None."""
    if mesh is None or isinstance(mesh, GlassMesh):
        return mesh
    crease = float(options.get("crease_angle_deg", 30.0))
    if isinstance(mesh, trimesh.Trimesh):
        return GlassMesh(mesh, crease_angle_deg=crease)
    units = options.get("mesh_units", "m")
    return GlassMesh.load(mesh, units=units, T_work_mesh=options.get("T_work_mesh"), crease_angle_deg=crease)


def _bead_from_mesh_only(
    glass: GlassMesh | None, direction: Array, chord_tol: float, options: BeadOptions
) -> list[BeadPath]:
    """Without a DXF: the bead ``edge_offset`` inside the mesh's outer top edge."""
    if glass is None:
        raise InputError("read_bead_path needs a DXF, a mesh, or both")
    from .mesh_path import bead_from_mesh

    if options.get("edge_offset") is None:
        raise InputError(
            "without a DXF the bead follows the mesh edge: give edge_offset (m)", field="edge_offset"
        )
    return bead_from_mesh(
        glass,
        float(options["edge_offset"]),
        view_direction=direction,
        direction=options.get("direction", "ccw"),
        start=options.get("start", "min_y"),
        chord_tol=chord_tol,
    )


def _surface_offset(options: BeadOptions, glass: GlassMesh | None, meta: dict) -> float | None:
    """The edge offset to measure along the glass surface (``offset_along="surface"`` with a mesh), else
    None; records in ``meta`` how the offset was measured."""
    along = options.get("offset_along", "surface")
    if along not in ("surface", "plane"):
        raise InputError(f"offset_along must be 'surface' or 'plane', got {along!r}", field="offset_along")
    edge_offset = options.get("edge_offset")
    if edge_offset is None:
        return None
    meta["offset_along"] = along if glass is not None else "plane"
    return float(edge_offset) if along == "surface" and glass is not None else None

"""DXF reading with ezdxf: the curve entities of one layer as metre-valued 2D pieces in the work frame W.

Supported: LINE, ARC, CIRCLE, LWPOLYLINE (bulges), POLYLINE (2D with bulges, 3D), SPLINE, ELLIPSE, and
INSERT / MINSERT (block references exploded with their transforms; entities on layer "0" inside a block
take the layer of the reference, as in CAD). Arcs stay exact (bulges); splines and ellipses are flattened by
ezdxf within the chord tolerance. Points (POINT, or the centre of a CIRCLE / the insertion point of an INSERT)
on a marker layer are read as start markers.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._arrays import Array
from ..errors import InputError
from ..io import check_input_file, raised_in
from .contour import PieceSet

__all__ = ["UNIT_NAMES", "DxfLayer", "read_dxf_layer", "unit_factor"]

log = logging.getLogger(__name__)

# DXF $INSUNITS codes -> metres (the codes of the DXF reference).
_INSUNITS_M = {
    1: 0.0254,  # inches
    2: 0.3048,  # feet
    3: 1609.344,  # miles
    4: 1e-3,  # millimetres
    5: 1e-2,  # centimetres
    6: 1.0,  # metres
    7: 1e3,  # kilometres
    8: 2.54e-8,  # microinches
    9: 2.54e-5,  # mils
    10: 0.9144,  # yards
    13: 1e-6,  # micrometres
    14: 0.1,  # decimetres
}
# POLYLINE vertex flag of spline-frame control points (not on the curve).
_SPLINE_FRAME = 16
UNIT_NAMES = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "dm": 0.1, "um": 1e-6, "in": 0.0254, "ft": 0.3048}

# Bounds of what one entity may hold (docs/robustness.md): a coordinate within 1 km of the origin (m, after
# the unit), a spline or ellipse flattened to at most 200,000 points, a spline of at most 100,000 control
# points whose knots are finite, non-decreasing and resolvable in double precision (ezdxf's flattening
# loops forever on knots closer than the float spacing, and recurses without end on NaN points).
MAX_COORDINATE_M = 1000.0
MAX_CURVE_POINTS = 200_000
MAX_CONTROL_POINTS = 100_000
#: Entities of a drawing once its block references are exploded.
MAX_ENTITIES = 1_000_000


def _ezdxf_errors() -> tuple[type[BaseException], ...]:
    """What ezdxf raises on a malformed drawing or entity (seen in the fuzz campaign, tests/fuzz/)."""
    import ezdxf

    return (
        ezdxf.DXFError,  # DXFStructureError, DXFTypeError, DXFValueError, DXFKeyError, ...
        KeyError,
        IndexError,
        StopIteration,
        OverflowError,
        RecursionError,
        ValueError,
        TypeError,
        AttributeError,
        ZeroDivisionError,
        EOFError,
        AssertionError,  # ezdxf asserts on a layout name of the wrong type (layouts.py, __contains__)
    )


class _CheckedPieces:
    """Forwards an entity's pieces to a PieceSet after checking their numbers (finite, within bounds)."""

    def __init__(self, out: PieceSet, path: str) -> None:
        self.out, self.path = out, path

    def _check(self, where: str, *arrays: object) -> None:
        for a in arrays:
            v = np.asarray(a, dtype=np.float64)
            if not np.isfinite(v).all():
                raise InputError("a coordinate or bulge is not finite", path=self.path, field=where)
            if v.size and np.abs(v).max() > MAX_COORDINATE_M * 1e3:
                raise InputError(f"a value beyond {MAX_COORDINATE_M:g} km", path=self.path, field=where)

    def add_segment(self, x0: float, y0: float, x1: float, y1: float, bulge: float, where: str) -> None:
        self._check(where, [x0, y0, x1, y1], [bulge])
        if max(abs(x0), abs(y0), abs(x1), abs(y1)) > MAX_COORDINATE_M:
            raise InputError(f"more than {MAX_COORDINATE_M:g} m from the origin", path=self.path, field=where)
        self.out.add_segment(x0, y0, x1, y1, bulge, where)

    def add(self, xy: Array, bulges: Array | None, closed: bool, where: str) -> None:
        self._check(where, xy, [] if bulges is None else bulges)
        if np.size(xy) and np.abs(np.asarray(xy)).max() > MAX_COORDINATE_M:
            raise InputError(f"more than {MAX_COORDINATE_M:g} m from the origin", path=self.path, field=where)
        self.out.add(xy, bulges, closed, where)


def _flatten(points: object, where: str, path: str) -> list:
    """At most MAX_CURVE_POINTS points of a flattening generator."""
    pts = list(itertools.islice(points, MAX_CURVE_POINTS + 1))  # type: ignore[call-overload]
    if len(pts) > MAX_CURVE_POINTS:
        raise InputError(
            f"flattens to more than {MAX_CURVE_POINTS} points (chord tolerance too fine for its size?)",
            path=path,
            field=where,
        )
    return pts


def _check_spline(tool: object, scale: float, where: str, path: str) -> None:
    """Refuse a spline ezdxf's flattening cannot finish: see MAX_CONTROL_POINTS."""
    ctrl = np.asarray(tool.control_points, dtype=np.float64)  # type: ignore[attr-defined]
    knots = np.asarray(tool.knots(), dtype=np.float64)  # type: ignore[attr-defined]
    weights = np.asarray(tool.weights(), dtype=np.float64)  # type: ignore[attr-defined]
    if len(ctrl) > MAX_CONTROL_POINTS:
        raise InputError(f"more than {MAX_CONTROL_POINTS} control points", path=path, field=where)
    if not (np.isfinite(ctrl).all() and np.isfinite(knots).all() and np.isfinite(weights).all()):
        raise InputError("a control point, knot or weight is not finite", path=path, field=where)
    if ctrl.size and np.abs(ctrl).max() * scale > MAX_COORDINATE_M:
        raise InputError(f"more than {MAX_COORDINATE_M:g} m from the origin", path=path, field=where)
    if weights.size and not (weights > 0).all():
        raise InputError("a weight is not positive", path=path, field=where)
    if np.any(np.diff(knots) < 0):
        raise InputError("the knots decrease", path=path, field=where)
    u = np.unique(knots)
    if len(u) > 1 and np.any(np.diff(u) <= 1e-9 * max(1.0, float(np.abs(u).max()))):
        raise InputError("knots closer than double precision resolves", path=path, field=where)


def unit_factor(units: str | float | None, insunits: int, path: str) -> tuple[float, str]:
    """Metres per drawing unit and how it was decided.

    A declared ``units`` (name or factor) wins over ``$INSUNITS``; a unitless drawing without a declared unit
    is an error, since guessing mm against inches is a factor of 25.4 on the robot.
    """
    if units is not None:
        if isinstance(units, str):
            key = units.strip().lower()
            if key not in UNIT_NAMES:
                raise InputError(f"unknown unit {units!r}; use one of {', '.join(UNIT_NAMES)}", field="units")
            f, how = UNIT_NAMES[key], f"declared units={key}"
        else:
            f, how = float(units), f"declared factor {float(units)} m/unit"
            if not f > 0:
                raise InputError(f"unit factor must be > 0, got {units}", field="units")
        if insunits in _INSUNITS_M and not math.isclose(_INSUNITS_M[insunits], f):
            log.warning(
                "%s: $INSUNITS=%d (%g m) overridden by %s", path, insunits, _INSUNITS_M[insunits], how
            )
        return f, how
    if insunits in _INSUNITS_M:
        return _INSUNITS_M[insunits], f"$INSUNITS={insunits}"
    raise InputError(
        f"the drawing declares no length unit ($INSUNITS={insunits}); give units='mm' (or 'm', 'in', ...)",
        path=path,
        field="$INSUNITS",
    )


@dataclass
class DxfLayer:
    """What was read from one DXF for the bead layer (metres, W frame)."""

    path: str
    layer: str
    unit_factor: float
    unit_source: str
    pieces: PieceSet
    markers: Array
    layers: list[str]
    ignored: dict[str, int] = field(default_factory=dict)


def _planar(extrusion, what: str, path: str) -> float:
    """+1 or -1: the sign of the entity's OCS z axis, which must be parallel to W's z."""
    ez = extrusion
    n = math.sqrt(ez[0] ** 2 + ez[1] ** 2 + ez[2] ** 2)
    if n == 0 or abs(abs(ez[2] / n) - 1.0) > 1e-9:
        raise InputError(
            f"{what} lies in a plane tilted to the x-y plane (extrusion {tuple(round(v, 6) for v in ez)}); "
            "bead contours must be drawn in the x-y plane",
            path=path,
        )
    return 1.0 if ez[2] > 0 else -1.0


def _full_circle(cx: float, cy: float, r: float, sign: float) -> tuple[Array, Array]:
    v = np.array([[cx + r, cy], [cx - r, cy]])
    return v, np.array([sign, sign])


def _entity_pieces(e, scale: float, tol_units: float, path: str, out: PieceSet, counts: Counter) -> None:
    """Append the pieces of one (already exploded) entity; counts ignored types."""
    kind = e.dxftype()
    handle = e.dxf.handle
    where = f"{kind} #{handle}" if handle else kind
    read = _READERS.get(kind)
    if read is None:
        counts[kind] += 1
        return
    read(_Entity(e, where, scale, tol_units, path), out, counts)


@dataclass(frozen=True)
class _Entity:
    """One entity being read: the ezdxf entity, its name for messages (``LINE #1F``), metres per drawing
    unit, the flattening tolerance in drawing units and the file."""

    e: Any
    where: str
    scale: float
    tol_units: float
    path: str


def _read_line(x: _Entity, out: PieceSet, counts: Counter) -> None:
    s, t = x.e.dxf.start, x.e.dxf.end
    if s[0] != t[0] or s[1] != t[1]:
        k = x.scale
        out.add_segment(s[0] * k, s[1] * k, t[0] * k, t[1] * k, 0.0, x.where)


def _read_arc(x: _Entity, out: PieceSet, counts: Counter) -> None:
    e, k = x.e, x.scale
    sign = _planar(e.dxf.extrusion, x.where, x.path)
    sweep = (e.dxf.end_angle - e.dxf.start_angle) % 360.0
    if sweep == 0.0:
        _read_circle(x, out, counts)
        return
    p0, p1 = e.start_point, e.end_point
    b = sign * math.tan(math.radians(sweep) / 4.0)
    out.add_segment(p0[0] * k, p0[1] * k, p1[0] * k, p1[1] * k, b, x.where)


def _read_circle(x: _Entity, out: PieceSet, counts: Counter) -> None:
    e, k = x.e, x.scale
    _planar(e.dxf.extrusion, x.where, x.path)
    c = e.ocs().to_wcs(e.dxf.center)
    v, b = _full_circle(c[0] * k, c[1] * k, e.dxf.radius * k, 1.0)
    out.add(v, b, True, x.where)


def _read_lwpolyline(x: _Entity, out: PieceSet, counts: Counter) -> None:
    e = x.e
    sign = _planar(e.dxf.extrusion, x.where, x.path)
    pts = np.array(e.get_points("xyb"), dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] < 2:
        return
    xy = pts[:, :2]
    if sign < 0 or e.dxf.elevation != 0:
        ocs = e.ocs()
        elev = e.dxf.elevation
        xy = np.array([tuple(ocs.to_wcs((px, py, elev)))[:2] for px, py in xy])
    _poly_piece(xy * x.scale, pts[:, 2] * sign, bool(e.closed), x.where, out)


def _read_polyline(x: _Entity, out: PieceSet, counts: Counter) -> None:
    e = x.e
    if not (e.is_2d_polyline or e.is_3d_polyline):
        counts["POLYLINE (mesh)"] += 1
        return
    verts = [v for v in e.vertices if not v.dxf.flags & _SPLINE_FRAME]
    if e.is_3d_polyline:
        xy = np.array([(v.dxf.location[0], v.dxf.location[1]) for v in verts], dtype=np.float64)
        if xy.shape[0] >= 2:
            _poly_piece(xy * x.scale, np.zeros(xy.shape[0]), bool(e.is_closed), x.where, out)
        return
    sign = _planar(e.dxf.extrusion, x.where, x.path)
    if len(verts) < 2:
        return
    ocs = e.ocs()
    loc = [ocs.to_wcs(v.dxf.location) if sign < 0 else v.dxf.location for v in verts]
    xy = np.array([(p[0], p[1]) for p in loc], dtype=np.float64)
    bul = np.array([v.dxf.bulge for v in verts], dtype=np.float64) * sign
    _poly_piece(xy * x.scale, bul, bool(e.is_closed), x.where, out)


def _read_spline(x: _Entity, out: PieceSet, counts: Counter) -> None:
    tool = x.e.construction_tool()
    _check_spline(tool, x.scale, x.where, x.path)
    _add_flattened(x, _flatten(tool.flattening(x.tol_units), x.where, x.path), bool(x.e.closed), out)


def _read_ellipse(x: _Entity, out: PieceSet, counts: Counter) -> None:
    e = x.e
    ratio = float(e.dxf.ratio)
    major = np.asarray(e.dxf.major_axis, dtype=np.float64)
    params = (float(e.dxf.start_param), float(e.dxf.end_param))
    if not (0 < ratio <= 1 and np.isfinite(major).all() and all(map(math.isfinite, params))):
        raise InputError("ratio outside (0, 1] or a non-finite axis", path=x.path, field=x.where)
    if float(np.linalg.norm(major)) * x.scale > MAX_COORDINATE_M:
        raise InputError(f"larger than {MAX_COORDINATE_M:g} m", path=x.path, field=x.where)
    pts = _flatten(e.flattening(x.tol_units), x.where, x.path)
    span = (e.dxf.end_param - e.dxf.start_param) % (2 * math.pi)
    _add_flattened(x, pts, span < 1e-12 or abs(span - 2 * math.pi) < 1e-12, out)


def _add_flattened(x: _Entity, pts: Any, closed: bool, out: PieceSet) -> None:
    """A flattened curve (spline, ellipse) as a polyline piece: closed when its ends meet, no repeated points."""
    xy = np.array([(p[0], p[1]) for p in pts], dtype=np.float64) * x.scale
    if xy.shape[0] < 2:
        return
    if np.linalg.norm(xy[-1] - xy[0]) <= 1e-9 * max(1.0, float(np.abs(xy).max())):
        closed = True
    if closed and np.linalg.norm(xy[-1] - xy[0]) <= 1e-12 + 1e-9 * float(np.abs(xy).max()):
        xy = xy[:-1]
    keep = np.concatenate(([True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 0))
    out.add(xy[keep], None, closed, x.where)


_READERS: dict[str, Callable[[_Entity, PieceSet, Counter], None]] = {
    "LINE": _read_line,
    "ARC": _read_arc,
    "CIRCLE": _read_circle,
    "LWPOLYLINE": _read_lwpolyline,
    "POLYLINE": _read_polyline,
    "SPLINE": _read_spline,
    "ELLIPSE": _read_ellipse,
}


def _poly_piece(xy: Array, bulges: Array, closed: bool, where: str, out: PieceSet) -> None:
    """A polyline piece; drops zero-length segments (repeated vertices)."""
    if closed and xy.shape[0] > 2 and np.linalg.norm(xy[-1] - xy[0]) == 0.0:
        xy, bulges = xy[:-1], bulges[:-1]
    nxt = np.roll(xy, -1, axis=0) if closed else xy[1:]
    seglen = np.linalg.norm(nxt - xy[: nxt.shape[0]], axis=1)
    keep_seg = seglen > 0
    if not keep_seg.all():
        # Drop the first vertex of each repeated pair: the second one carries the next segment's bulge.
        keep_v = np.ones(xy.shape[0], dtype=bool)
        keep_v[: keep_seg.shape[0]][~keep_seg] = False
        xy = xy[keep_v]
        bulges = bulges[keep_v]
    if xy.shape[0] < 2:
        return
    out.add(xy, bulges, closed, where)


def _walk(entities, parent_layer: str | None, depth: int = 0, budget: list[int] | None = None):
    """Yield (entity, effective layer), exploding block references recursively.

    At most MAX_ENTITIES entities in all: blocks inserting blocks multiply (ten inserts of ten inserts ...
    ten deep is 10^10 entities), and a MINSERT's rows times columns is the file's to choose.
    """
    budget = [MAX_ENTITIES] if budget is None else budget
    for e in entities:
        budget[0] -= 1
        if budget[0] < 0:
            raise InputError(f"more than {MAX_ENTITIES} entities once block references are exploded")
        layer = e.dxf.layer if e.dxf.hasattr("layer") else "0"
        if parent_layer is not None and layer == "0":
            layer = parent_layer
        if e.dxftype() == "INSERT":
            if depth > 32:
                raise InputError("block references nested more than 32 deep (recursive block?)")
            copies = int(e.dxf.get("row_count", 1) or 1) * int(e.dxf.get("column_count", 1) or 1)
            if copies > budget[0]:
                raise InputError(
                    f"INSERT #{e.dxf.handle}: {copies} copies, more than {MAX_ENTITIES} entities"
                )
            # The INSERT itself may be a start marker (a marker block): yield it, then its contents.
            yield e, layer
            for ins in e.multi_insert():
                yield from _walk(ins.virtual_entities(), layer, depth + 1, budget)
        else:
            yield e, layer


def _recover(path: str, first_error: Exception):
    """The drawing read by ezdxf's recover mode, or InputError when it cannot be repaired."""
    from ezdxf import recover

    try:
        doc, auditor = recover.readfile(path)
    except (OSError, *_ezdxf_errors()):  # ezdxf raises several types for files that are no DXF at all
        raise InputError(f"not a readable DXF file ({first_error})", path=path) from None
    if auditor.has_errors:
        first = auditor.errors[0].message if auditor.errors else "unknown"
        raise InputError(
            f"damaged DXF file: {len(auditor.errors)} unrecoverable error(s), first: {first}", path=path
        )
    log.warning("%s: malformed DXF (%s) read in ezdxf's recover mode", path, first_error)
    return doc


@dataclass(frozen=True)
class _Wanted:
    """What is read from the drawing: the bead layers and the marker layer (lower case), metres per drawing
    unit and the flattening tolerance in drawing units."""

    layers: set[str]
    marker: str | None
    scale: float
    tol_units: float


def _collect(
    doc: Any, want: _Wanted, path: str, pieces: PieceSet, at: list
) -> tuple[list[tuple[float, float]], Counter, Counter]:
    """Pieces of the wanted layers (into ``pieces``), markers, ignored and used counts; ``at[0]`` names the
    entity being read."""
    marker, scale = want.marker, want.scale
    checked = _CheckedPieces(pieces, path)
    markers: list[tuple[float, float]] = []
    counts: Counter = Counter()
    used: Counter = Counter()
    for e, lay in _walk(doc.modelspace(), None):
        key = lay.lower()
        used[lay] += 1
        kind = e.dxftype()
        at[0] = f"{kind} #{e.dxf.handle}"
        if marker is not None and key == marker:
            if kind == "POINT":
                p = e.dxf.location
            elif kind == "CIRCLE":
                p = e.ocs().to_wcs(e.dxf.center)
            elif kind == "INSERT":
                p = e.dxf.insert
                if e.dxf.hasattr("extrusion") and tuple(e.dxf.extrusion) != (0, 0, 1):
                    p = e.ocs().to_wcs(p)
            else:
                continue
            checked._check(at[0], [p[0] * scale, p[1] * scale])
            markers.append((p[0] * scale, p[1] * scale))
            continue
        if key not in want.layers or kind == "INSERT":
            continue
        _entity_pieces(e, scale, want.tol_units, path, checked, counts)  # type: ignore[arg-type]
    at[0] = "the drawing"
    return markers, counts, used


def _open_dxf(path: str) -> Any:
    """Step 1: the ezdxf document of a regular DXF file within the size limit (ezdxf's recover mode repairs
    what slightly malformed exporters write); InputError for anything else."""
    import ezdxf

    try:
        check_input_file(path, "dxf")  # a regular file within the size limit
    except InputError as exc:
        if exc.message.startswith("does not exist"):
            raise InputError("no such file", path=path) from None
        raise
    try:
        return ezdxf.readfile(path)
    except ezdxf.DXFStructureError as exc:
        # Some CAD exporters write slightly malformed files: let ezdxf's recover mode repair what it can.
        return _recover(path, exc)
    except (OSError, *_ezdxf_errors()) as exc:
        if not isinstance(exc, OSError) and not raised_in(exc, "ezdxf"):
            raise
        raise InputError(f"not a DXF file ({type(exc).__name__}: {exc})", path=path) from None


def _read_layers(
    doc: Any, want: _Wanted, path: str, pieces: PieceSet
) -> tuple[list, Counter, dict[str, int]]:
    """Step 2: the pieces of the wanted layers into ``pieces``; returns the markers, the ignored entity
    types and every layer's entity count (declared layers and layers used by entities). An error names the
    entity being read."""
    at: list[str] = ["the drawing"]  # the entity being read, for messages
    try:
        markers, counts, used = _collect(doc, want, path, pieces, at)
        declared = [lay.dxf.name for lay in doc.layers]
    except InputError as exc:
        if exc.path is not None:
            raise
        raise InputError(exc.message, path=path, field=exc.field or at[0]) from None
    except _ezdxf_errors() as exc:
        if not raised_in(exc, "ezdxf"):
            raise  # a programming error of ours: surface it
        raise InputError(f"cannot be read ({type(exc).__name__}: {exc})", path=path, field=at[0]) from None
    existing = sorted(set(declared) | set(used), key=str.lower)
    return markers, counts, {n: used.get(n, 0) for n in existing}


def _check_found(
    path: str, wanted: set[str], existing: dict[str, int], pieces: PieceSet, counts: Counter
) -> None:
    """Step 3: the layer exists and holds a curve (else InputError listing the drawing's layers)."""
    names = ", ".join(f"{n} ({c} entities)" for n, c in existing.items())
    if not any(n.lower() in wanted for n in existing):
        raise InputError(
            f"no layer {sorted(wanted)} in the drawing; its layers are: {names}", path=path, field="layer"
        )
    if not pieces:
        found = ", ".join(f"{k} x{v}" for k, v in counts.items()) or "nothing"
        raise InputError(
            f"layer {sorted(wanted)} holds no curve (LINE, ARC, CIRCLE, LWPOLYLINE, POLYLINE, SPLINE, ELLIPSE, "
            f"INSERT); found {found}. Layers: {names}",
            path=path,
            field="layer",
        )
    if counts:
        log.warning("%s: ignored on layer %s: %s", path, sorted(wanted), dict(counts))


def read_dxf_layer(
    path: str | os.PathLike[str],
    layer: str | list[str],
    *,
    units: str | float | None = None,
    chord_tol: float = 5e-5,
    marker_layer: str | None = None,
) -> DxfLayer:
    """Read the curves of ``layer`` (one name or several, case-insensitive) and the markers of ``marker_layer``.

    Parameters
    ----------
    path : path-like
        The DXF file.
    layer : str or list of str
        Layer(s) holding the bead (or glass edge) curves.
    units : str or float, optional
        Drawing unit ('mm', 'm', 'in', ...) or metres per unit; default from ``$INSUNITS``.
    chord_tol : float
        Flattening tolerance (m) for splines and ellipses.
    marker_layer : str, optional
        Layer of start markers (POINT entities, CIRCLE centres, INSERT insertion points).

    Returns
    -------
    DxfLayer
    """
    path = os.fspath(path)
    doc = _open_dxf(path)
    try:
        insunits = int(doc.header.get("$INSUNITS", 0) or 0)
    except (TypeError, ValueError, OverflowError):
        raise InputError("$INSUNITS is not an integer", path=path, field="$INSUNITS") from None
    scale, how = unit_factor(units, insunits, path)
    wanted = {layer.lower()} if isinstance(layer, str) else {x.lower() for x in layer}
    marker = marker_layer.lower() if marker_layer else None
    pieces = PieceSet()
    markers, counts, existing = _read_layers(
        doc, _Wanted(wanted, marker, scale, chord_tol / scale), path, pieces
    )
    _check_found(path, wanted, existing, pieces, counts)
    return DxfLayer(
        path=path,
        layer="/".join(sorted(wanted)),
        unit_factor=scale,
        unit_source=how,
        pieces=pieces,
        markers=np.array(markers, dtype=np.float64).reshape(-1, 2),
        layers=list(existing),
        ignored=dict(counts),
    )

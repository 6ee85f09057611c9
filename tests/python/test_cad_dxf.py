"""DXF reading, chaining, direction/start, offsets and errors, against analytic geometry.

Every drawing is written here with ezdxf (in millimetres unless stated) and read back through
hp6glue.cad; the answers are closed-form lengths, areas and points.
"""

from __future__ import annotations

import logging
import math
import random

import ezdxf
import numpy as np
import pytest

from hp6glue.cad import contours_from_dxf, read_bead_path
from hp6glue.errors import InputError

W, H, RF = 300.0, 200.0, 20.0  # filleted rectangle, mm
EXACT_LEN = (2 * (W + H) - 8 * RF + 2 * math.pi * RF) / 1000.0
EXACT_AREA = (W * H - (4 - math.pi) * RF**2) / 1e6


def _doc(insunits: int | None = 4):
    doc = ezdxf.new("R2010")
    if insunits is not None:
        doc.header["$INSUNITS"] = insunits
    doc.layers.add("BEAD")
    return doc


def _save(doc, tmp_path, name="d.dxf"):
    p = tmp_path / name
    doc.saveas(p)
    return p


def filleted_rectangle_entities(msp, layer="BEAD", x0=0.0, y0=0.0, order=None, flip=()):
    """Four LINEs and four ARCs of the rectangle [x0, x0+W] x [y0, y0+H] with corner radius RF.

    ``order`` permutes the entities; the indices in ``flip`` are drawn backwards (lines swapped, arcs as
    two-vertex LWPOLYLINEs with the negative bulge).
    """
    r = RF
    lines = [
        ((x0 + r, y0), (x0 + W - r, y0)),
        ((x0 + W, y0 + r), (x0 + W, y0 + H - r)),
        ((x0 + W - r, y0 + H), (x0 + r, y0 + H)),
        ((x0, y0 + H - r), (x0, y0 + r)),
    ]
    arcs = [
        ((x0 + W - r, y0 + r), 270, 360),
        ((x0 + W - r, y0 + H - r), 0, 90),
        ((x0 + r, y0 + H - r), 90, 180),
        ((x0 + r, y0 + r), 180, 270),
    ]
    ents = [("line", x) for x in lines] + [("arc", x) for x in arcs]
    idx = list(range(len(ents))) if order is None else order
    for k in idx:
        kind, data = ents[k]
        if kind == "line":
            a, b = data
            if k in flip:
                a, b = b, a
            msp.add_line(a, b, dxfattribs={"layer": layer})
        else:
            c, a0, a1 = data
            if k in flip:
                p0 = (c[0] + r * math.cos(math.radians(a1)), c[1] + r * math.sin(math.radians(a1)))
                p1 = (c[0] + r * math.cos(math.radians(a0)), c[1] + r * math.sin(math.radians(a0)))
                msp.add_lwpolyline([(*p0, -math.tan(math.radians(90) / 4)), (*p1, 0)], format="xyb",
                                   dxfattribs={"layer": layer})  # fmt: skip
            else:
                msp.add_arc(c, r, a0, a1, dxfattribs={"layer": layer})


def test_filleted_rectangle_has_its_analytic_length(tmp_path):
    doc = _doc()
    filleted_rectangle_entities(doc.modelspace())
    contours, meta = contours_from_dxf(_save(doc, tmp_path))
    assert len(contours) == 1 and contours[0].closed
    assert abs(contours[0].length - EXACT_LEN) < 1e-9
    assert abs(contours[0].signed_area() - EXACT_AREA) < 1e-12
    assert meta["unit_factor_m"] == 1e-3
    # Flattened and put on z = 0: the polyline's length converges to it with the chord tolerance.
    bead = read_bead_path(_save(doc, tmp_path), chord_tol=2e-8)[0]
    assert abs(bead.length - EXACT_LEN) < 1e-6
    assert np.allclose(bead.points[:, 2], 0.0) and np.allclose(bead.normals, [0, 0, 1])


def test_lwpolyline_with_bulges_is_the_same_rectangle(tmp_path):
    doc = _doc()
    r, b = RF, math.tan(math.pi / 8)
    pts = [
        (r, 0, 0),
        (W - r, 0, b),
        (W, r, 0),
        (W, H - r, b),
        (W - r, H, 0),
        (r, H, b),
        (0, H - r, 0),
        (0, r, b),
    ]
    doc.modelspace().add_lwpolyline(pts, format="xyb", close=True, dxfattribs={"layer": "BEAD"})
    c = contours_from_dxf(_save(doc, tmp_path))[0][0]
    assert abs(c.length - EXACT_LEN) < 1e-9
    assert np.count_nonzero(c.bulges) == 4  # the arcs stay arcs


def test_repeated_vertices_keep_their_bulges(tmp_path):
    doc = _doc()
    r, b = RF, math.tan(math.pi / 8)
    pts = [(r, 0, 0), (W - r, 0, 0), (W - r, 0, b), (W, r, 0), (W, H - r, b), (W - r, H, 0), (r, H, b),
           (r, H, b), (0, H - r, 0), (0, r, b), (r, 0, 0)]  # fmt: skip
    doc.modelspace().add_lwpolyline(pts, format="xyb", close=True, dxfattribs={"layer": "BEAD"})
    c = contours_from_dxf(_save(doc, tmp_path))[0][0]
    assert c.vertices.shape[0] == 8 and abs(c.length - EXACT_LEN) < 1e-9


def test_shuffled_and_reversed_entities_chain_into_the_same_contour(tmp_path):
    doc = _doc()
    filleted_rectangle_entities(doc.modelspace())
    ref = contours_from_dxf(_save(doc, tmp_path, "ref.dxf"))[0][0]
    rng = random.Random(7)
    for trial in range(4):
        order = list(range(8))
        rng.shuffle(order)
        flip = set(rng.sample(range(8), 4))
        doc = _doc()
        filleted_rectangle_entities(doc.modelspace(), order=order, flip=flip)
        c = contours_from_dxf(_save(doc, tmp_path, f"s{trial}.dxf"))[0][0]
        assert c.vertices.shape == ref.vertices.shape
        assert np.allclose(c.vertices, ref.vertices, atol=1e-12)
        assert np.allclose(c.bulges, ref.bulges, atol=1e-12)


def test_gap_is_reported_with_its_location(tmp_path, caplog):
    doc = _doc()
    msp = doc.modelspace()
    filleted_rectangle_entities(msp, order=[1, 2, 3, 4, 5, 6, 7])  # bottom line missing ...
    msp.add_line((RF, 0), (W - RF - 0.5, 0), dxfattribs={"layer": "BEAD"})  # ... drawn 0.5 mm short
    path = _save(doc, tmp_path)
    with pytest.raises(InputError) as exc:
        read_bead_path(path)
    msg = str(exc.value)
    assert "gap of 0.500 mm" in msg and "(279.500, 0.000) mm" in msg and "(280.000, 0.000) mm" in msg
    assert str(path) in msg
    # Allowed open: one open bead, the gap still reported (logged) with its place.
    with caplog.at_level(logging.WARNING):
        beads = read_bead_path(path, require_closed=False)
    assert len(beads) == 1 and not beads[0].closed
    assert "gap of 0.500 mm" in caplog.text
    # A gap below the tolerance is closed.
    assert read_bead_path(path, gap_tol=0.6e-3)[0].closed


def test_several_contours_are_several_beads_in_start_order(tmp_path):
    doc = _doc()
    filleted_rectangle_entities(doc.modelspace(), x0=500.0)
    filleted_rectangle_entities(doc.modelspace(), x0=0.0)
    doc.modelspace().add_circle((200, 600), 50, dxfattribs={"layer": "BEAD"})
    beads = read_bead_path(_save(doc, tmp_path))
    assert [b.bead_index for b in beads] == [0, 1, 2]
    assert [round(b.points[0, 0], 4) for b in beads] == [0.02, 0.2, 0.52]
    assert abs(beads[1].length - 2 * math.pi * 0.05) < 1e-4


def test_direction_and_start_come_from_configuration(tmp_path):
    doc = _doc()
    filleted_rectangle_entities(doc.modelspace(), order=[5, 2, 7, 0, 3, 6, 1, 4], flip={2, 5})
    doc.layers.add("BEAD_START")
    doc.modelspace().add_point((W + 1.0, H / 2 + 7.0), dxfattribs={"layer": "BEAD_START"})
    path = _save(doc, tmp_path)
    ccw = contours_from_dxf(path)[0][0]
    cw = contours_from_dxf(path, direction="cw")[0][0]
    assert ccw.signed_area() > 0 > cw.signed_area()
    # Default rule min_y: lowest point, ties to the smaller x: the start of the bottom line.
    assert np.allclose(ccw.vertices[0], [RF / 1000, 0.0])
    # Nearest to a point in the middle of an arc: the contour is split exactly on the arc.
    a = math.radians(30)
    target = np.array([W - RF + 2 * RF * math.cos(a), H - RF + 2 * RF * math.sin(a)]) / 1000
    c = contours_from_dxf(path, start=tuple(target))[0][0]
    on_arc = np.array([W - RF + RF * math.cos(a), H - RF + RF * math.sin(a)]) / 1000
    assert np.linalg.norm(c.vertices[0] - on_arc) < 1e-12
    assert abs(c.length - EXACT_LEN) < 1e-9
    # Marker: POINT on BEAD_START, 1 mm outside the right edge, 7 mm above its middle.
    m = contours_from_dxf(path, start="marker")[0][0]
    assert np.allclose(m.vertices[0], [W / 1000, (H / 2 + 7) / 1000])
    bead = read_bead_path(path, start="marker", direction="cw")[0]
    assert np.allclose(bead.points[0, :2], [W / 1000, (H / 2 + 7) / 1000])
    assert bead.tangents[0, 1] < -0.999  # clockwise: down the right edge
    with pytest.raises(InputError, match="marker_max_distance"):
        contours_from_dxf(path, start="marker", marker_max_distance=1e-4)


def test_every_entity_kind_and_block_references(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    blk = doc.blocks.new("RECT")
    filleted_rectangle_entities(blk, layer="0")  # layer 0 in a block takes the INSERT's layer
    msp.add_blockref(
        "RECT", (1000, 0), dxfattribs={"layer": "BEAD", "rotation": 30, "xscale": 2, "yscale": 2}
    )
    msp.add_circle((0, 2000), 40, dxfattribs={"layer": "BEAD"})
    # A mirrored reference (negative x scale): its arcs turn the other way, the contour is still exact.
    msp.add_blockref("RECT", (6000, 0), dxfattribs={"layer": "BEAD", "xscale": -1})
    msp.add_ellipse((500, 2000), major_axis=(60, 0), ratio=0.5, dxfattribs={"layer": "BEAD"})
    fit = [(2000 + 100 * math.cos(t), 100 * math.sin(t)) for t in np.linspace(0, 2 * math.pi, 40)[:-1]]
    sp = msp.add_spline(dxfattribs={"layer": "BEAD"})
    sp.apply_construction_tool(ezdxf.math.global_bspline_interpolation([*fit, fit[0]], degree=3))
    p2 = msp.add_polyline2d([(3000, 0), (3100, 0), (3100, 100)], dxfattribs={"layer": "BEAD"})
    p2.vertices[1].dxf.bulge = 1.0  # half circle from (3100, 0) to (3100, 100), counter-clockwise
    p2.close(True)
    msp.add_polyline3d([(4000, 0, 5), (4100, 0, 7), (4100, 100, 9)], close=True, dxfattribs={"layer": "BEAD"})
    msp.add_line((0, 0), (1, 1), dxfattribs={"layer": "OTHER"})
    cs = sorted(
        contours_from_dxf(_save(doc, tmp_path), chord_tol=1e-8)[0], key=lambda c: c.vertices[:, 0].min()
    )
    assert len(cs) == 7
    circle, ellipse, rect, spline, poly2d, poly3d, mirrored = cs
    assert abs(mirrored.length - EXACT_LEN) < 1e-9 and abs(mirrored.signed_area() - EXACT_AREA) < 1e-12
    assert np.allclose(mirrored.vertices[:, 0].max(), 6.0) and np.allclose(
        mirrored.vertices[:, 0].min(), 6.0 - W / 1000
    )
    assert abs(circle.length - 2 * math.pi * 0.04) < 1e-12
    h = ((60 - 30) / (60 + 30)) ** 2
    ramanujan = math.pi * (0.06 + 0.03) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))
    assert abs(ellipse.length - ramanujan) < 1e-7  # flattened by ezdxf within 1e-8 m
    assert abs(rect.length - 2 * EXACT_LEN) < 1e-9  # uniform scale 2
    # Rotation 30 deg about the insertion point: the corner (0, 0) of the block's rectangle maps to
    # (1000, 0); the first line's end (W - RF, 0) * 2 rotates by 30 deg.
    rot = np.array(
        [[math.cos(math.pi / 6), -math.sin(math.pi / 6)], [math.sin(math.pi / 6), math.cos(math.pi / 6)]]
    )
    expected = (np.array([1000, 0]) + rot @ (2 * np.array([W - RF, 0]))) / 1000
    assert np.min(np.linalg.norm(rect.vertices - expected, axis=1)) < 1e-12
    assert abs(spline.length - 2 * math.pi * 0.1) < 2e-4  # the interpolated spline is close to the circle
    assert abs(poly2d.length - (0.1 + math.pi * 0.05 + math.hypot(0.1, 0.1))) < 1e-12
    assert abs(poly3d.length - (0.1 + 0.1 + math.hypot(0.1, 0.1))) < 1e-12  # plan view of the 3D polyline


def test_nested_block_references_compose_their_transforms(tmp_path):
    doc = _doc()
    doc.layers.add("OTHER")
    inner = doc.blocks.new("RECT")
    filleted_rectangle_entities(inner, layer="0")
    inner.add_line((0, 0), (5, 5), dxfattribs={"layer": "OTHER"})  # its own layer: not part of the bead
    outer = doc.blocks.new("TWO")
    outer.add_blockref("RECT", (0, 0))
    outer.add_blockref("RECT", (0, 1000), dxfattribs={"rotation": 90})
    doc.modelspace().add_blockref(
        "TWO", (100, 200), dxfattribs={"layer": "BEAD", "xscale": 0.5, "yscale": 0.5}
    )
    cs = contours_from_dxf(_save(doc, tmp_path))[0]
    assert len(cs) == 2 and all(abs(c.length - EXACT_LEN / 2) < 1e-9 for c in cs)
    # First reference: the rectangle scaled by 0.5 at (100, 200); second: rotated 90 deg about (0, 1000) in TWO.
    lo = min(cs, key=lambda c: c.vertices[:, 1].min())
    assert np.allclose(lo.vertices.min(axis=0), [0.1, 0.2]) and np.allclose(
        lo.vertices.max(axis=0), [0.25, 0.3]
    )
    hi = max(cs, key=lambda c: c.vertices[:, 1].min())
    assert np.allclose(hi.vertices.min(axis=0), [0.1 - H / 2000, 0.7]) and np.allclose(
        hi.vertices.max(axis=0), [0.1, 0.85]
    )


def test_arc_with_a_downward_extrusion_is_mirrored(tmp_path):
    doc = _doc()
    # OCS with z = -Z: OCS x = -WCS x. A CCW arc in the OCS is clockwise seen from +Z.
    doc.modelspace().add_arc((100, 0), 50, 0, 90, dxfattribs={"layer": "BEAD", "extrusion": (0, 0, -1)})
    c = contours_from_dxf(_save(doc, tmp_path), require_closed=False)[0][0]
    assert abs(c.length - math.pi / 2 * 0.05) < 1e-12
    ends = {tuple(np.round(v * 1000, 9)) for v in c.vertices}
    assert ends == {(-150.0, 0.0), (-100.0, 50.0)}
    _, _, centre, _ = c.arc_data()
    assert np.allclose(centre[0], [-0.1, 0.0])


def test_units_from_insunits_or_declared(tmp_path):
    for code, factor in ((1, 0.0254), (5, 0.01), (6, 1.0)):
        doc = _doc(code)
        doc.modelspace().add_circle((0, 0), 10, dxfattribs={"layer": "BEAD"})
        c = contours_from_dxf(_save(doc, tmp_path, f"u{code}.dxf"))[0][0]
        assert abs(c.length - 2 * math.pi * 10 * factor) < 1e-12
    doc = _doc(0)
    doc.modelspace().add_circle((0, 0), 10, dxfattribs={"layer": "BEAD"})
    path = _save(doc, tmp_path, "unitless.dxf")
    with pytest.raises(InputError, match=r"\$INSUNITS"):
        contours_from_dxf(path)
    assert abs(contours_from_dxf(path, units="mm")[0][0].length - 2 * math.pi * 0.01) < 1e-12


def test_missing_layer_lists_the_layers(tmp_path):
    doc = _doc()
    doc.layers.add("GLASS_EDGE")
    doc.modelspace().add_circle((0, 0), 10, dxfattribs={"layer": "GLASS_EDGE"})
    with pytest.raises(InputError) as exc:
        read_bead_path(_save(doc, tmp_path), layer="BEED")
    msg = str(exc.value)
    assert "BEED".lower() in msg.lower() and "GLASS_EDGE (1 entities)" in msg and "BEAD (0 entities)" in msg


def test_empty_layer_fails_clearly(tmp_path):
    doc = _doc()
    doc.modelspace().add_text("bead here", dxfattribs={"layer": "BEAD"})
    with pytest.raises(InputError, match=r"holds no curve .*found TEXT x1"):
        read_bead_path(_save(doc, tmp_path))


def test_not_a_dxf_fails_clearly(tmp_path):
    for name, data in (
        ("a.dxf", b"\x00\x01binary\xff\xfe" * 50),
        ("b.dxf", b"hello world\n"),
        ("c.dxf", b""),
    ):
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(InputError, match="DXF") as exc:
            read_bead_path(p)
        assert str(p) in str(exc.value)
    with pytest.raises(InputError, match="no such file"):
        read_bead_path(tmp_path / "missing.dxf")


def test_malformed_dxf_is_read_in_recover_mode(tmp_path, caplog):
    doc = _doc()
    doc.modelspace().add_circle((0, 0), 10, dxfattribs={"layer": "BEAD"})
    good = _save(doc, tmp_path)
    bad = tmp_path / "no_eof.dxf"
    bad.write_text(good.read_text().replace("\n  0\nEOF\n", "\n"))
    with caplog.at_level(logging.WARNING):
        c = contours_from_dxf(bad)[0][0]
    assert abs(c.length - 2 * math.pi * 0.01) < 1e-12 and "recover mode" in caplog.text


def test_self_crossing_contour_fails_with_the_place(tmp_path):
    doc = _doc()
    doc.modelspace().add_lwpolyline(
        [(0, 0), (100, 100), (100, 0), (0, 100)], close=True, dxfattribs={"layer": "BEAD"}
    )
    with pytest.raises(InputError, match=r"crosses itself at \(50.000, 50.000\) mm"):
        read_bead_path(_save(doc, tmp_path))


def test_branching_entities_fail_with_the_place(tmp_path):
    doc = _doc()
    msp = doc.modelspace()
    for end in ((100, 0), (0, 100), (-100, 0)):
        msp.add_line((0, 0), end, dxfattribs={"layer": "BEAD"})
    with pytest.raises(InputError, match=r"3 entity ends meet at \(0.000, 0.000\) mm"):
        read_bead_path(_save(doc, tmp_path), require_closed=False)


# ---- inward offset of the glass edge ---------------------------------------------------------------


def test_offset_of_a_filleted_rectangle_is_the_smaller_filleted_rectangle(tmp_path):
    doc = _doc()
    filleted_rectangle_entities(doc.modelspace(), order=[3, 1, 6, 0, 2, 7, 5, 4], flip={1, 6})
    d = 12.0
    for direction in ("ccw", "cw"):
        c = contours_from_dxf(_save(doc, tmp_path), edge_offset=d / 1000, direction=direction)[0][0]
        exact = (2 * (W - 2 * d + H - 2 * d) - 8 * (RF - d) + 2 * math.pi * (RF - d)) / 1000
        assert abs(c.length - exact) < 1e-9
        assert (
            abs(abs(c.signed_area()) - ((W - 2 * d) * (H - 2 * d) - (4 - math.pi) * (RF - d) ** 2) / 1e6)
            < 1e-12
        )
        assert np.all(c.vertices >= d / 1000 - 1e-12) and np.all(c.vertices[:, 0] <= (W - d) / 1000 + 1e-12)


def test_offset_of_sharp_convex_and_reflex_corners(tmp_path):
    doc = _doc()
    L = [(0, 0), (200, 0), (200, 100), (100, 100), (100, 200), (0, 200)]
    doc.modelspace().add_lwpolyline(L, close=True, dxfattribs={"layer": "BEAD"})
    c = contours_from_dxf(_save(doc, tmp_path), edge_offset=0.01)[0][0]
    # Convex corners trimmed, the reflex corner (100, 100) gets a quarter arc of radius 10 mm.
    assert abs(c.length - (0.70 + math.pi * 0.01 / 2)) < 1e-12
    theta, radius, centre, _ = c.arc_data()
    arcs = np.flatnonzero(c.bulges != 0)
    assert (
        arcs.shape[0] == 1
        and abs(radius[arcs[0]] - 0.01) < 1e-12
        and np.allclose(centre[arcs[0]], [0.1, 0.1])
    )
    assert abs(theta[arcs[0]] + math.pi / 2) < 1e-12  # clockwise join


def test_self_intersecting_offset_fails_with_the_place(tmp_path):
    # Two squares joined by a bar 16 mm wide: the bar cannot take a 12 mm offset from both sides.
    doc = _doc()
    neck = [(0, 0), (50, 0), (50, 42), (100, 42), (100, 0), (150, 0), (150, 100), (100, 100), (100, 58), (50, 58),
            (50, 100), (0, 100)]  # fmt: skip
    doc.modelspace().add_lwpolyline(neck, close=True, dxfattribs={"layer": "BEAD"})
    with pytest.raises(InputError, match=r"offset of 12.000 mm self-intersects"):
        read_bead_path(_save(doc, tmp_path), edge_offset=0.012)
    # A fillet of 5 mm under a 12 mm offset.
    doc = _doc()
    r, b = 5.0, math.tan(math.pi / 8)
    pts = [
        (r, 0, 0),
        (W - r, 0, b),
        (W, r, 0),
        (W, H - r, b),
        (W - r, H, 0),
        (r, H, b),
        (0, H - r, 0),
        (0, r, b),
    ]
    doc.modelspace().add_lwpolyline(pts, format="xyb", close=True, dxfattribs={"layer": "BEAD"})
    with pytest.raises(InputError, match=r"self-intersects at the arc .* radius 5.000 mm"):
        read_bead_path(_save(doc, tmp_path, "f.dxf"), edge_offset=0.012)


def test_offset_of_an_open_contour_is_refused(tmp_path):
    doc = _doc()
    doc.modelspace().add_line((0, 0), (100, 0), dxfattribs={"layer": "BEAD"})
    with pytest.raises(InputError, match="open but an edge offset needs closed"):
        read_bead_path(_save(doc, tmp_path), edge_offset=0.01, require_closed=False)


def test_unknown_option_is_refused():
    with pytest.raises(InputError, match="unknown option"):
        read_bead_path("x.dxf", chordtol=1e-5)

"""Property tests of the CAD stage (hypothesis): rigid motions, file order, entity direction and splitting
do not change the chained contour; inward offsets keep their distance; resampling stays on a circle."""

from __future__ import annotations

import math

import ezdxf
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hp6glue.cad import BeadPath, contours_from_dxf
from hp6glue.cad.chain import chain_pieces
from hp6glue.cad.contour import PieceSet


def rounded_rectangle_pieces(w, h, r, angle, tx, ty, splits, rng):
    """Segments (p0, p1, bulge) of a rounded rectangle moved by a rigid motion, each cut into ``splits`` parts."""
    c, s = math.cos(angle), math.sin(angle)

    def T(p):
        return (c * p[0] - s * p[1] + tx, s * p[0] + c * p[1] + ty)

    corners = [((w - r, r), -90.0), ((w - r, h - r), 0.0), ((r, h - r), 90.0), ((r, r), 180.0)]
    out = []
    for k, (cc, a0) in enumerate(corners):
        n = splits[k % len(splits)]
        for i in range(n):
            a = math.radians(a0 + 90.0 * i / n)
            b = math.radians(a0 + 90.0 * (i + 1) / n)
            p0 = (cc[0] + r * math.cos(a), cc[1] + r * math.sin(a))
            p1 = (cc[0] + r * math.cos(b), cc[1] + r * math.sin(b))
            out.append((T(p0), T(p1), math.tan(math.radians(90.0 / n) / 4)))
        nxt = corners[(k + 1) % 4][0]
        q0 = (cc[0] + r * math.cos(math.radians(a0 + 90)), cc[1] + r * math.sin(math.radians(a0 + 90)))
        q1 = (nxt[0] + r * math.cos(math.radians(a0 + 90)), nxt[1] + r * math.sin(math.radians(a0 + 90)))
        m = splits[(k + 1) % len(splits)]
        for i in range(m):
            a = (q0[0] + (q1[0] - q0[0]) * i / m, q0[1] + (q1[1] - q0[1]) * i / m)
            b = (q0[0] + (q1[0] - q0[0]) * (i + 1) / m, q0[1] + (q1[1] - q0[1]) * (i + 1) / m)
            out.append((T(a), T(b), 0.0))
    rng.shuffle(out)
    return out


shape = st.tuples(
    st.floats(0.1, 1.0),  # w
    st.floats(0.1, 1.0),  # h
    st.floats(0.005, 0.04),  # r
    st.floats(-math.pi, math.pi),  # rotation
    st.floats(-2.0, 2.0),
    st.floats(-2.0, 2.0),  # translation
    st.lists(st.integers(1, 5), min_size=1, max_size=4),  # splits
    st.integers(0, 2**31 - 1),  # shuffle / reversal seed
)


@settings(max_examples=40, deadline=None)
@given(shape)
def test_chaining_is_invariant_to_motion_order_direction_and_splitting(params):
    w, h, r, angle, tx, ty, splits, seed = params
    rng = np.random.default_rng(seed)
    segs = rounded_rectangle_pieces(w, h, r, angle, tx, ty, splits, rng)
    ps = PieceSet()
    for p0, p1, b in segs:
        if rng.random() < 0.5:
            p0, p1, b = p1, p0, -b
        ps.add_segment(*p0, *p1, b, "seg")
    res = chain_pieces(ps, 1e-7)
    assert len(res.contours) == 1 and res.contours[0].closed and not res.gaps
    c = res.contours[0]
    exact_len = 2 * (w + h) - 8 * r + 2 * math.pi * r
    exact_area = w * h - (4 - math.pi) * r * r
    assert abs(c.length - exact_len) < 1e-9
    assert abs(abs(c.signed_area()) - exact_area) < 1e-9


@settings(max_examples=15, deadline=None)
@given(shape, st.floats(0.001, 0.004))
def test_offset_keeps_its_distance_through_a_dxf(tmp_path_factory, params, d):
    w, h, r, angle, tx, ty, splits, seed = params
    rng = np.random.default_rng(seed)
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 6
    doc.layers.add("EDGE")
    msp = doc.modelspace()
    for p0, p1, b in rounded_rectangle_pieces(w, h, r, angle, tx, ty, splits, rng):
        if b == 0.0:
            msp.add_line(p0, p1, dxfattribs={"layer": "EDGE"})
        else:
            msp.add_lwpolyline([(*p0, b), (*p1, 0.0)], format="xyb", dxfattribs={"layer": "EDGE"})
    path = tmp_path_factory.mktemp("off") / "e.dxf"
    doc.saveas(path)
    edge = contours_from_dxf(path, "EDGE")[0][0]
    inner = contours_from_dxf(path, "EDGE", edge_offset=d)[0][0]
    exact = 2 * (w - 2 * d + h - 2 * d) - 8 * (r - d) + 2 * math.pi * (r - d)
    assert abs(inner.length - exact) < 1e-9
    dist = np.array([edge.nearest(p)[1] for p in inner.flatten(1e-5)[::7]])
    assert np.abs(dist - d).max() < 1e-9
    # The default rule starts at the lowest point.
    pts = inner.flatten(1e-6)
    assert inner.vertices[0, 1] <= pts[:, 1].min() + 1e-6


@settings(max_examples=30, deadline=None)
@given(st.floats(0.02, 0.5), st.integers(40, 400), st.floats(0.0005, 0.01))
def test_resampling_a_circle_keeps_it_and_its_length(r, n, step):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = np.column_stack((r * np.cos(t), r * np.sin(t), np.zeros(n)))
    b = BeadPath.from_points(p, np.tile([0.0, 0.0, 1.0], (n, 1)), closed=True)
    u = b.resample(step=step)
    # Hermite between circle samples stays on the circle to O(h^4), so the length converges to 2 pi r.
    h = 2 * math.pi * r / n
    radial = np.abs(np.linalg.norm(u.points[:, :2], axis=1) - r).max()
    assert radial < 0.02 * h**4 / r**3 + 1e-12
    # Its length is that of the chords of a circle through its points' angles (to the radial error).
    phi = np.unwrap(np.arctan2(u.points[:, 1], u.points[:, 0]))
    dphi = np.diff(np.append(phi, phi[0] + 2 * np.pi))
    assert np.all(dphi > 0)
    assert abs(u.length - np.sum(2 * r * np.sin(dphi / 2))) <= 2 * len(u) * radial + 1e-12
    assert np.allclose(np.linalg.norm(u.tangents, axis=1), 1.0)

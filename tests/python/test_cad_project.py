"""Projection onto curved glass (analytic cylinder), normals, misses, the mesh-only bead path, and BeadPath.

The cylinder mesh is fine enough (chord error < 0.1 um) that its facets stand for the analytic surface.
"""

from __future__ import annotations

import math

import ezdxf
import numpy as np
import pytest
import trimesh

from hp6glue.cad import BeadPath, GlassMesh, ProjectionMiss, example_window, read_bead_path
from hp6glue.errors import InputError

RC = 0.5  # cylinder radius (m), axis parallel to x at (y, z) = (0, RC): concave toward +z


def cylinder_mesh(half_angle=0.45, n_angle=720, x=(-0.3, 0.3), n_x=6) -> trimesh.Trimesh:
    phi = np.linspace(-half_angle, half_angle, n_angle + 1)
    xs = np.linspace(x[0], x[1], n_x + 1)
    X, P = np.meshgrid(xs, phi, indexing="ij")
    verts = np.column_stack((X.ravel(), RC * np.sin(P.ravel()), RC - RC * np.cos(P.ravel())))
    idx = np.arange(verts.shape[0]).reshape(n_x + 1, n_angle + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.vstack((np.column_stack((a, b, c)), np.column_stack((a, c, d))))
    return trimesh.Trimesh(verts, faces, process=False)


def rectangle_dxf(tmp_path, w, h, r, name="r.dxf"):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 6  # metres
    doc.layers.add("BEAD")
    b = math.tan(math.pi / 8)
    x0, y0 = -w / 2, -h / 2
    pts = [
        (x0 + r, y0, 0), (x0 + w - r, y0, b), (x0 + w, y0 + r, 0), (x0 + w, y0 + h - r, b),
        (x0 + w - r, y0 + h, 0), (x0 + r, y0 + h, b), (x0, y0 + h - r, 0), (x0, y0 + r, b),
    ]  # fmt: skip
    doc.modelspace().add_lwpolyline(pts, format="xyb", close=True, dxfattribs={"layer": "BEAD"})
    p = tmp_path / name
    doc.saveas(p)
    return p


def test_projection_onto_a_cylinder_is_on_the_surface_with_its_normals(tmp_path):
    glass = GlassMesh(cylinder_mesh())
    bead = read_bead_path(rectangle_dxf(tmp_path, 0.5, 0.3, 0.03), glass)[0]
    p = bead.points
    rho = np.hypot(p[:, 1], RC - p[:, 2])
    assert np.abs(rho - RC).max() < 1e-6
    true_n = np.column_stack((np.zeros(len(p)), -p[:, 1], RC - p[:, 2])) / rho[:, None]
    ang = np.degrees(np.arccos(np.clip(np.sum(true_n * bead.normals, axis=1), -1.0, 1.0)))
    assert ang.max() < 0.1
    # The plan view is the DXF's: projection along -z keeps x and y.
    c = bead.source
    _, dist = zip(*(c.nearest(q) for q in p[::25, :2]), strict=True)
    assert max(dist) < 1e-12
    # Tangents are unit, perpendicular to the normals, and follow the point order.
    assert np.allclose(np.linalg.norm(bead.tangents, axis=1), 1.0)
    assert np.abs(np.sum(bead.tangents * bead.normals, axis=1)).max() < 1e-12
    chords = np.diff(p, axis=0)
    assert np.all(np.sum(chords * bead.tangents[:-1], axis=1) > 0)
    # Within the chord tolerance in 3D: midpoints of the chords re-projected stay within 0.05 mm.
    mids, _, _ = glass.project(0.5 * (p[:-1, :2] + p[1:, :2]))
    sag = np.linalg.norm(mids - 0.5 * (p[:-1] + p[1:]), axis=1)
    assert sag.max() < 6e-5


def test_projection_along_a_tilted_direction_lands_on_the_line(tmp_path):
    glass = GlassMesh(cylinder_mesh())
    d = np.array([0.2, 0.1, -1.0])
    d /= np.linalg.norm(d)
    bead = read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), glass, project_direction=d)[0]
    p = bead.points
    # Each point is on the cylinder and on the line through its plan point (p - t d with z = 0).
    assert np.abs(np.hypot(p[:, 1], RC - p[:, 2]) - RC).max() < 1e-6
    base = p - (p[:, 2] / d[2])[:, None] * d
    c = bead.source
    assert max(c.nearest(q)[1] for q in base[::20, :2]) < 1e-9
    assert np.all(bead.normals @ d < 0)  # toward the bead side, against the projection


def test_projection_miss_names_the_places(tmp_path):
    glass = cylinder_mesh(x=(-0.2, 0.2))  # a trimesh.Trimesh is accepted as it is
    with pytest.raises(ProjectionMiss) as exc:
        read_bead_path(rectangle_dxf(tmp_path, 0.5, 0.3, 0.03), glass)
    msg = str(exc.value)
    assert "misses the glass mesh" in msg and " mm .. (" in msg
    assert np.all(np.abs(exc.value.where[:, 0]) > 0.2 - 1e-9)
    assert isinstance(exc.value, InputError)


def test_a_thick_glass_is_hit_on_the_bead_side(tmp_path):
    top = cylinder_mesh()
    bottom = top.copy()
    bottom.vertices[:, 2] -= 0.005
    bottom.invert()
    glass = GlassMesh(trimesh.util.concatenate([bottom, top]))
    p = read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), glass)[0].points
    assert np.abs(np.hypot(p[:, 1], RC - p[:, 2]) - RC).max() < 1e-6
    # From below (bead side -z) the other face is hit and normals point down.
    b = read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), glass, project_direction=(0, 0, 1))[0]
    assert np.abs(np.hypot(b.points[:, 1], RC - b.points[:, 2] - 0.005) - RC).max() < 1e-6
    assert np.all(b.normals[:, 2] < 0)


def test_mesh_units_and_pose(tmp_path):
    mesh = cylinder_mesh()
    mesh.apply_scale(1000.0)
    mesh.vertices[:, 1] += 100.0  # mm, shifted 0.1 m in y
    path = tmp_path / "cyl_mm.stl"
    mesh.export(path)
    T = np.eye(4)
    T[1, 3] = -0.1
    bead = read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), path, mesh_units="mm", T_work_mesh=T)[0]
    p = bead.points
    assert np.abs(np.hypot(p[:, 1], RC - p[:, 2]) - RC).max() < 2e-6  # STL stores float32
    # Every usual mesh format reads the same glass (metres here).
    for ext in ("ply", "obj", "glb", "off"):
        f = tmp_path / f"cyl.{ext}"
        cylinder_mesh().export(f)
        b = read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), f)[0]
        assert np.abs(np.hypot(b.points[:, 1], RC - b.points[:, 2]) - RC).max() < 2e-6, ext
    with pytest.raises(InputError, match=r"not a readable mesh|no triangles"):
        bad = tmp_path / "bad.stl"
        bad.write_bytes(b"solid x\nfacet nonsense\n")
        read_bead_path(rectangle_dxf(tmp_path, 0.3, 0.2, 0.03), bad)


# ---- the bead from the mesh alone ------------------------------------------------------------------


def test_mesh_only_bead_on_a_plate_with_sharp_corners():
    plate = trimesh.creation.box(extents=(0.4, 0.3, 0.005))
    plate.apply_translation((0.0, 0.0, -0.0025))  # top face at z = 0
    bead = read_bead_path(mesh=plate, edge_offset=0.012)[0]
    assert (
        bead.closed
        and np.allclose(bead.points[:, 2], 0.0, atol=1e-12)
        and np.allclose(bead.normals, [0, 0, 1])
    )
    assert np.abs(np.abs(bead.points[:, :2]).max(axis=0) - [0.2 - 0.012, 0.15 - 0.012]).max() < 1e-12
    # Every point is on the rectangle 12 mm inside, which keeps its sharp corners.
    inside = np.minimum(0.188 - np.abs(bead.points[:, 0]), 0.138 - np.abs(bead.points[:, 1]))
    assert np.abs(inside).max() < 1e-12
    assert abs(bead.length - 2 * (0.376 + 0.276)) < 1e-12
    assert np.allclose(bead.points[0, :2], [-0.188, -0.138])  # min_y, ties to the smaller x


def test_mesh_only_needs_an_offset_and_something_to_read():
    with pytest.raises(InputError, match="edge_offset"):
        read_bead_path(mesh=example_window()["mesh"])
    with pytest.raises(InputError, match="needs a DXF, a mesh"):
        read_bead_path()


# ---- BeadPath --------------------------------------------------------------------------------------


def circle_path(r=0.1, n=400, closed=True) -> BeadPath:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) if closed else np.linspace(0, np.pi, n)
    p = np.column_stack((r * np.cos(t), r * np.sin(t), np.zeros(n)))
    return BeadPath.from_points(p, np.tile([0.0, 0.0, 1.0], (n, 1)), closed=closed)


def test_beadpath_of_a_circle():
    b = circle_path()
    assert b.closed and len(b) == 400
    exact_tangent = np.column_stack((-b.points[:, 1], b.points[:, 0], np.zeros(len(b)))) / 0.1
    assert np.abs(b.tangents - exact_tangent).max() < 1e-12
    assert np.allclose(b.curvature, 10.0, rtol=1e-12)
    chord_len = 400 * 2 * 0.1 * math.sin(math.pi / 400)
    assert abs(b.length - chord_len) < 1e-12 and b.s[0] == 0 and np.all(np.diff(b.s) > 0)
    o = circle_path(closed=False)
    exact_o = np.column_stack((-o.points[:, 1], o.points[:, 0], np.zeros(len(o)))) / 0.1
    assert np.abs(o.tangents - exact_o).max() < 1e-12  # also at the open ends
    with pytest.raises(ValueError):
        b.points[0, 0] = 1.0  # read-only


def test_beadpath_resampling():
    b = circle_path(n=200)
    u = b.resample(step=0.002)
    spacing = np.linalg.norm(np.diff(np.vstack((u.points, u.points[:1])), axis=0), axis=1)
    assert spacing.max() <= 0.002 and spacing.max() - spacing.min() < 1e-7
    assert np.abs(np.linalg.norm(u.points[:, :2], axis=1) - 0.1).max() < 1e-9  # Hermite on a circle
    c = b.resample(chord_tol=1e-5)
    seg = np.linalg.norm(np.diff(np.vstack((c.points, c.points[:1])), axis=0), axis=1)
    sagitta = 0.1 - np.sqrt(0.1**2 - (seg / 2) ** 2)
    assert sagitta.max() <= 1e-5 * 1.01 and sagitta.max() > 0.5e-5  # not needlessly dense
    r = b.reversed()
    assert np.allclose(r.points[0], b.points[0]) and np.allclose(r.tangents[0], -b.tangents[0])
    assert abs(r.length - b.length) < 1e-12
    with pytest.raises(ValueError):
        b.resample()


def test_locate_finds_arclength_and_distance():
    b = circle_path(r=0.1, n=2000)
    phi = np.array([0.0, 0.3, 2.0, 6.0])
    q = np.column_stack((0.102 * np.cos(phi), 0.102 * np.sin(phi), np.full(4, 0.001)))
    s, d, _ = b.locate(q)
    # The polyline's arclength at angle phi is r * phi to the chords' deficit (~4e-7 relative here).
    assert np.allclose(s, 0.1 * phi * b.length / (2 * np.pi * 0.1), atol=1e-9)
    assert np.allclose(d, math.hypot(0.002, 0.001), atol=1e-6)
    o = circle_path(closed=False)
    s, d, _ = o.locate([[0.2, -0.05, 0.0], [-0.2, -0.05, 0.0]])  # beyond the ends: clamped
    assert np.allclose(s, [0.0, o.length]) and np.all(d > 0.05)

"""Tests of hp6glue.collision: mesh formats and bad files, analytic and independently computed
distances, the HP6 against a table, thin obstacles between waypoints, the glue-gun tool."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from hp6glue import InputError, _core
from hp6glue.collision import Scene, Tool, load_mesh, translation

DAE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Y_UP</up_axis></asset>
  <library_geometries><geometry id="tet"><mesh>
    <source id="p"><float_array id="pa" count="12">0 0 0 100 0 0 0 100 0 0 0 100</float_array>
      <technique_common><accessor source="#pa" count="4" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
    <triangles count="4"><input semantic="VERTEX" source="#v" offset="0"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n">
    <matrix>1 0 0 10 0 1 0 0 0 0 1 0 0 0 0 1</matrix><instance_geometry url="#tet"/>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def pose(R=None, t=(0, 0, 0)):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


# ---- mesh files -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ext", "file_type"),
    [("stl", "stl"), ("stl", "stl_ascii"), ("obj", None), ("ply", None), ("glb", None), ("gltf", None)],
)
def test_mesh_formats_load_with_scale(tmp_path, ext, file_type):
    box = trimesh.creation.box(extents=(100.0, 200.0, 300.0))  # mm
    path = tmp_path / f"box.{ext}"
    box.export(path, file_type=file_type) if file_type else box.export(path)
    v, t = load_mesh(path, scale=0.001)
    np.testing.assert_allclose(v.min(axis=0), [-0.05, -0.1, -0.15], atol=1e-9)
    np.testing.assert_allclose(v.max(axis=0), [0.05, 0.1, 0.15], atol=1e-9)
    loaded = trimesh.Trimesh(v, t, process=True)
    assert loaded.is_watertight
    assert loaded.volume == pytest.approx(0.1 * 0.2 * 0.3, rel=1e-6)


def test_collada_unit_and_node_transform(tmp_path):
    path = tmp_path / "tet.dae"
    path.write_text(DAE)
    v, t = load_mesh(path)
    assert len(t) == 4
    # <unit meter="0.001"> and the node's 10 mm shift are applied; the Y_UP tag is not (URDF: as stored).
    np.testing.assert_allclose(np.sort(v, axis=0)[-1], [0.11, 0.1, 0.1], atol=1e-9)
    np.testing.assert_allclose(v.min(axis=0), [0.01, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize(
    ("name", "content", "what"),
    [
        ("missing.stl", None, "does not exist"),
        ("empty.stl", "", "empty"),
        ("readme.stl", "this is a note, not a mesh\n", ""),
        (
            "points.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
            "",
        ),
        ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", ""),
        ("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", ""),
    ],
)
def test_bad_mesh_files_fail_naming_the_file(tmp_path, name, content, what):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(InputError) as err:
        load_mesh(path)
    assert str(path) in str(err.value)
    assert what in str(err.value)
    scene = Scene()
    with pytest.raises(InputError, match=re.escape(name)):
        scene.add_mesh("glass", path)


# ---- distances -----------------------------------------------------------------------------------


def two_bodies(shape_a, shape_b):
    s = _core.CollisionScene()
    fa, fb = s.add_frame("a"), s.add_frame("b")
    s.add_body("A", fa, shape_a, np.eye(4))
    s.add_body("B", fb, shape_b, np.eye(4))
    return s


def test_primitive_distances_match_analytic_values():
    s = two_bodies(_core.Shape.box([0.4, 0.6, 0.2]), _core.Shape.sphere(0.05))
    # Sphere centres off a face, an edge and a corner of the box.
    centres = np.array([[0.0, 0.0, 0.3], [0.3, 0.4, 0.0], [0.3, 0.4, 0.2]])
    expect = [0.3 - 0.1 - 0.05, np.hypot(0.1, 0.1) - 0.05, np.linalg.norm([0.1, 0.1, 0.1]) - 0.05]
    poses = np.array([[np.eye(4), pose(t=c)] for c in centres])
    d = s.distance(poses)
    np.testing.assert_allclose(d["distance"], expect, atol=1e-6)
    # Witness on the sphere lies on the segment towards the box's nearest point.
    np.testing.assert_allclose(d["point_a"][0], [0, 0, 0.1], atol=1e-6)
    np.testing.assert_allclose(d["point_b"][0], [0, 0, 0.25], atol=1e-6)
    cyl = two_bodies(_core.Shape.cylinder(0.02, 0.1), _core.Shape.cylinder(0.03, 0.2))
    # Parallel axes 0.2 m apart: distance 0.2 - 0.05.
    d = cyl.distance(np.array([[np.eye(4), pose(t=(0.2, 0, 0.05))]]))
    assert d["distance"][0] == pytest.approx(0.15, abs=1e-6)


def convex_distance(va, vb):
    """Independent answer: min |A l - B m| over convex weights l, m (SLSQP on the hull vertices)."""
    na, nb = len(va), len(vb)

    def f(x):
        d = x[:na] @ va - x[na:] @ vb
        return d @ d

    def grad(x):
        d = x[:na] @ va - x[na:] @ vb
        return np.concatenate([2 * va @ d, -2 * vb @ d])

    cons = [
        {"type": "eq", "fun": lambda x: x[:na].sum() - 1, "jac": lambda x: np.r_[np.ones(na), np.zeros(nb)]},
        {"type": "eq", "fun": lambda x: x[na:].sum() - 1, "jac": lambda x: np.r_[np.zeros(na), np.ones(nb)]},
    ]
    x0 = np.r_[np.full(na, 1 / na), np.full(nb, 1 / nb)]
    r = minimize(
        f,
        x0,
        jac=grad,
        bounds=[(0, 1)] * (na + nb),
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-16, "maxiter": 500},
    )
    return np.sqrt(r.fun)


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
    st.lists(st.floats(0.05, 0.3), min_size=6, max_size=6),
    st.floats(0.35, 1.0),
)
def test_mesh_mesh_distance_matches_independent_convex_solver(angles, sizes, gap):
    a = trimesh.creation.box(extents=sizes[:3])
    b = trimesh.creation.icosahedron()
    b.apply_scale(sizes[3])
    Ra = Rotation.from_euler("xyz", angles[:3]).as_matrix()
    Rb = Rotation.from_euler("xyz", angles[3:]).as_matrix()
    Ta, Tb = pose(Ra, (0.1, -0.2, 0.3)), pose(Rb, (0.1 + gap, 0.1, 0.35))
    s = two_bodies(
        _core.Shape.mesh(a.vertices, a.faces.astype(np.int32), "a"),
        _core.Shape.mesh(b.vertices, b.faces.astype(np.int32), "b"),
    )
    d = s.distance(np.array([[Ta, Tb]]))
    va = trimesh.transform_points(a.vertices, Ta)
    vb = trimesh.transform_points(b.vertices, Tb)
    expect = convex_distance(va, vb)
    if expect < 1e-9:  # overlapping: reported as contact
        assert d["distance"][0] == 0.0
        return
    assert d["distance"][0] == pytest.approx(expect, abs=1e-6)
    # The witness points are on the bodies' surfaces and as far apart as the distance.
    assert np.linalg.norm(d["point_a"][0] - d["point_b"][0]) == pytest.approx(d["distance"][0], abs=1e-9)
    for v, faces, p in ((va, a.faces, d["point_a"]), (vb, b.faces, d["point_b"])):
        _, off, _ = trimesh.proximity.closest_point_naive(trimesh.Trimesh(v, faces), p)
        assert off[0] < 1e-9


def test_nozzle_clearance_is_a_distance_margin():
    s = _core.CollisionScene()
    f = s.add_frame("tool")
    glass = s.add_body("glass", 0, _core.Shape.box([1.0, 1.0, 0.004]), pose(t=(0, 0, -0.002)))
    tool = Tool.glue_gun()
    nozzle = s.add_body(
        "nozzle", f, _core.Shape.mesh_file(str(tool.nozzle_mesh), [tool.scale] * 3), np.eye(4)
    )
    s.set_clearance(glass, nozzle, 0.003)
    # Tool frame so that the tip (z = 452 mm in the tool frame, pointing down -z of R) is h above z = 0.
    down = Rotation.from_euler("x", np.pi).as_matrix()
    standoffs = np.array([0.010, 0.004, 0.0025, 0.001, -0.001])
    poses = np.array([[pose(down, (0.1, 0.2, h + 0.452))] for h in standoffs])
    c = s.check(poses)
    np.testing.assert_array_equal(c["collision"], standoffs < 0.003)
    np.testing.assert_array_equal(c["clearance_violation"], standoffs < 0.003)
    d = s.distance(poses, glass, nozzle)["distance"]
    np.testing.assert_allclose(d, np.maximum(standoffs, 0.0), atol=1e-6)


# ---- the HP6 -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hp6_scene():
    scene = Scene()
    scene.attach_tool(Tool.glue_gun())
    # Work table in front of the robot: top at z = 0.6 m.
    scene.add_box("table", (0.8, 1.4, 0.6), translation(0.95, 0.0, 0.3))
    return scene


def test_adjacent_links_allowed_and_tool_on_flange(hp6_scene):
    s = hp6_scene
    assert s.allowed("link_2_l", "link_3_u")
    assert s.allowed("link_6_t", "glue_gun")
    assert s.allowed("glue_gun", "glue_gun_nozzle")
    assert not s.allowed("link_5_b", "glue_gun")  # the gun can hit the wrist
    assert ("link_3_u", "glue_gun") in s.active_pairs()
    assert ("base_link", "table") not in s.active_pairs()  # both fixed
    np.testing.assert_allclose(Tool.glue_gun().T_flange_tip[:3, 3], [0, 0, 0.452])


def vertices_below(scene, robot, q, z_top, x_range, y_range):
    """Independent answer: bodies with a mesh vertex inside the table's top slab, from FK + numpy."""
    poses = robot.link_poses(q)
    links = robot.link_names
    hits = set()
    gun = Tool.glue_gun()
    for g in robot.collision_geometry():
        v, _ = load_mesh(g["mesh_path"], g["scale"])
        w = trimesh.transform_points(v, poses[links.index(g["link"])] @ g["origin"])
        inside = (w[:, 2] < z_top) & (w[:, 0] > x_range[0]) & (w[:, 0] < x_range[1])
        inside &= (w[:, 1] > y_range[0]) & (w[:, 1] < y_range[1])
        if inside.any():
            hits.add(g["link"])
    for name, path in (("glue_gun", gun.body_mesh), ("glue_gun_nozzle", gun.nozzle_mesh)):
        v, _ = load_mesh(path, gun.scale)
        w = trimesh.transform_points(v, poses[-1] @ gun.T_flange_tool)
        inside = (w[:, 2] < z_top) & (w[:, 0] > x_range[0]) & (w[:, 0] < x_range[1])
        inside &= (w[:, 1] > y_range[0]) & (w[:, 1] < y_range[1])
        if inside.any():
            hits.add(name)
    return hits


def test_hp6_driven_into_the_table_reports_the_pair(hp6_scene):
    robot = hp6_scene.robot
    # Lower the arm step by step with the nozzle pointing down until the check reports a contact.
    # L forward with B compensating keeps the nozzle vertical; the tip starts 28 mm above the top.
    qs = np.array([[0.0, a, 0.0, 0.0, -np.pi / 2 + a, 0.0] for a in np.linspace(0.0, 0.6, 121)])
    c = hp6_scene.check(qs)
    assert not c.collision[0]
    first = int(np.argmax(c.collision))
    assert c.collision[first]
    hits = vertices_below(hp6_scene, robot, qs[first], 0.6, (0.55, 1.35), (-0.7, 0.7))
    before = vertices_below(hp6_scene, robot, qs[first - 1], 0.6, (0.55, 1.35), (-0.7, 0.7))
    assert not before
    assert c.pair[first] is not None and "table" in c.pair[first]
    body = next(n for n in c.pair[first] if n != "table")
    assert body in hits
    assert body == "glue_gun_nozzle"
    # Just before, the nearest pair is nozzle-table, a small gap away (the lowering step is 5 mrad).
    d = hp6_scene.distance(qs[first - 1])
    assert d.pair[0] == ("glue_gun_nozzle", "table")
    assert 0.0 < d.distance[0] < 0.004
    assert d.point_b[0, 2] == pytest.approx(0.6, abs=1e-9)  # the witness on the table is on its top


def test_thin_wall_between_waypoints_is_caught_by_the_motion_check(hp6_scene):
    s = Scene()
    s.attach_tool(Tool.glue_gun())
    # A 4 mm sheet (a guard panel edge-on) in the plane y = 0, in front of the robot.
    s.add_box("sheet", (0.6, 0.004, 0.6), translation(0.9, 0.0, 1.0))
    q = np.array([[-0.25, 0.0, 0.0, 0.0, 0.0, 0.0], [0.25, 0.0, 0.0, 0.0, 0.0, 0.0]])
    ends = s.check(q)
    assert not ends.collision.any()  # a waypoint-only check passes
    m = s.check_motion(q, max_step=0.001)
    assert m.collision and m.segment == 0 and "sheet" in m.pair
    # Independent answer: a dense sampling (10x finer than the motion check's bound) first hits at
    # the same fraction, within the refinement tolerance.
    t = np.linspace(0.0, 1.0, 20001)
    dense = s.check(q[0] + t[:, None] * (q[1] - q[0])).collision
    t_first = t[np.argmax(dense)]
    assert m.fraction == pytest.approx(t_first, abs=2e-4)
    assert m.fraction < 0.5


def test_motion_check_per_segment_and_path(hp6_scene):
    s = Scene()
    s.add_box("sheet", (0.6, 0.004, 0.6), translation(0.9, 0.0, 1.0))
    q = np.zeros((4, 6))
    q[:, 0] = [-0.4, -0.2, 0.2, 0.4]  # only the middle segment crosses y = 0
    r = s.check_path(q, max_step=0.001, first_only=False)
    assert r.collision and r.segment == 1
    np.testing.assert_array_equal(r.segment_collision, [False, True, False])
    t = np.linspace(0.0, 1.0, 4001)
    dense = s.check(q[1] + t[:, None] * (q[2] - q[1])).collision
    assert r.segment_fraction[1] == pytest.approx(t[np.argmax(dense)], abs=5e-4)
    assert np.isnan(r.segment_fraction[0])
    # Clear path: nothing reported, every state checked.
    clear = s.check_motion(q[:2], max_step=0.001)
    assert not clear.collision and clear.segment is None and clear.states_checked > 100


def test_swept_bound_holds_for_the_hp6(hp6_scene):
    """No mesh vertex of any link or of the tool travels further than the bound along a segment."""
    robot = hp6_scene.robot
    core = hp6_scene.core
    rng = np.random.default_rng(3)
    gun = Tool.glue_gun()
    bodies = [
        (g["link"], load_mesh(g["mesh_path"], g["scale"])[0], g["origin"]) for g in robot.collision_geometry()
    ]
    bodies.append(("glue_gun", load_mesh(gun.body_mesh, gun.scale)[0], gun.T_flange_tool))
    for _ in range(5):
        a = rng.uniform(-1.5, 1.5, 6)
        b = a + rng.uniform(-0.3, 0.3, 6)
        t = np.linspace(0, 1, 201)
        poses = robot.link_poses(a + t[:, None] * (b - a))
        for name, v, origin in bodies:
            link = robot.link_names.index(name) if name in robot.link_names else len(robot.link_names) - 1
            w = np.einsum("nij,vj->nvi", poses[:, link] @ origin, np.c_[v, np.ones(len(v))])[..., :3]
            travelled = np.linalg.norm(np.diff(w, axis=0), axis=2).sum(axis=0).max()
            body = core.scene.body_index(name)
            bound = core.segment_swept_bound(body, list(a), list(b))
            assert travelled <= bound + 1e-9, name
            assert bound <= core.swept_bound(body, list(b - a)) + 1e-12


@settings(max_examples=20, deadline=None)
@given(
    st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
    st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
    st.floats(0.0005, 0.05),
)
def test_check_agrees_with_exact_distance(angles, offset, margin):
    """The broad phase and the threshold traversal never change the answer: a plain pair collides
    exactly when the convex solver finds contact, a clearance pair fails exactly when the exact
    distance is under its margin."""
    a = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    b = trimesh.creation.icosphere(subdivisions=1, radius=0.08)
    Ta = pose(Rotation.from_euler("xyz", angles[:3]).as_matrix(), (0, 0, 0))
    Tb = pose(Rotation.from_euler("xyz", angles[3:]).as_matrix(), offset)
    shapes = (
        _core.Shape.mesh(a.vertices, a.faces.astype(np.int32), "a"),
        _core.Shape.mesh(b.vertices, b.faces.astype(np.int32), "b"),
    )
    plain = two_bodies(*shapes)
    clear = two_bodies(*shapes)
    clear.set_clearance(0, 1, margin)
    poses = np.array([[Ta, Tb]])
    exact = convex_distance(
        trimesh.transform_points(a.vertices, Ta), trimesh.transform_points(b.vertices, Tb)
    )
    fcl_d = plain.distance(poses)["distance"][0]
    if exact > 1e-6:
        assert fcl_d == pytest.approx(exact, abs=1e-6)
    collided = bool(plain.check(poses)["collision"][0])
    if exact > 1e-6:
        assert not collided
    else:
        # FCL meshes are surfaces: a contact is seen unless the sphere lies wholly inside the box.
        inside = np.abs(trimesh.transform_points(trimesh.transform_points(b.vertices, Tb), np.linalg.inv(Ta)))
        if not (inside < np.array([0.15, 0.1, 0.05]) - 1e-6).all(axis=1).all():
            assert collided
    if abs(exact - margin) > 1e-6:
        c = clear.check(poses)
        assert bool(c["collision"][0]) == (exact < margin)
        if exact < margin:
            assert c["clearance_violation"][0]
            assert c["distance"][0] == pytest.approx(max(exact, 0.0), abs=1e-6)


def test_clearance_of_the_gun_nozzle_over_a_curved_mesh_glass():
    tool = Tool.glue_gun()
    # A 200 x 200 mm curved glass patch (radius 1.5 m), 4 mm thick, ~20k triangles.
    nu = 71
    u = np.linspace(-0.1, 0.1, nu)
    U, V = np.meshgrid(u, u, indexing="ij")
    R = 1.5
    Z = np.sqrt(R**2 - U**2) - R
    top = np.c_[U.ravel(), V.ravel(), Z.ravel()]
    vertices = np.vstack([top, top - [0, 0, 0.004]])
    idx = np.arange(nu * nu).reshape(nu, nu)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.vstack([np.c_[a, b, c], np.c_[a, c, d], np.c_[a, c, b] + nu * nu, np.c_[a, d, c] + nu * nu])
    s = _core.CollisionScene()
    f = s.add_frame("tool")
    g = s.add_body("glass", 0, _core.Shape.mesh(vertices, faces.astype(np.int32), "glass"), np.eye(4))
    n = s.add_body("nozzle", f, _core.Shape.mesh_file(str(tool.nozzle_mesh), [tool.scale] * 3), np.eye(4))
    margin = 0.002
    s.set_clearance(g, n, margin)
    # Nozzle along the surface normal at x = 0.05, tip at heights h, tilted by 10 degrees about y.
    x = 0.05
    nrm = np.array([x, 0, np.sqrt(R**2 - x**2)]) / R
    p = np.array([x, 0.0, np.sqrt(R**2 - x**2) - R])
    tilt = Rotation.from_rotvec([0, np.radians(10), 0]).as_matrix()
    z_axis = -nrm
    x_axis = np.cross([0, 1, 0], z_axis)
    R_tip = np.c_[x_axis / np.linalg.norm(x_axis), [0, 1, 0], z_axis] @ tilt
    heights = np.linspace(0.0005, 0.006, 23)
    T = []
    for h in heights:
        T_tip = pose(R_tip, p + h * nrm)
        T.append([T_tip @ np.linalg.inv(tool.T_tool_tip)])
    poses = np.array(T)
    d = s.distance(poses, g, n)["distance"]
    c = s.check(poses)
    keep = np.abs(d - margin) > 1e-6
    np.testing.assert_array_equal(c["collision"][keep], (d < margin)[keep])
    assert c["collision"].any() and not c["collision"].all()


def test_work_piece_gets_the_nozzle_clearance(tmp_path):
    s = Scene()
    with pytest.raises(ValueError, match="attach the tool"):
        s.add_work_piece("glass", trimesh.creation.box(extents=(0.4, 0.4, 0.004)))
    s.attach_tool()
    plate = trimesh.creation.box(extents=(400.0, 400.0, 4.0))  # mm, as CAD exports often are
    path = tmp_path / "glass.stl"
    plate.export(path)
    s.add_work_piece("glass", path, translation(0.8, 0.0, 0.5), scale=0.001, clearance=0.0025)
    core = s.core.scene
    assert core.clearance(core.body_index("glue_gun_nozzle"), core.body_index("glass")) == 0.0025
    assert core.body_triangles(core.body_index("glass")) == 12


def test_self_collision_gun_folded_onto_the_base():
    """Folding the forearm down drives the gun into the robot's own base: reported as that pair,
    confirmed by gun vertices entering the base envelope's convex hull (scipy, independent of FCL)."""
    from scipy.spatial import Delaunay

    s = Scene()
    s.attach_tool()
    robot = s.robot
    qs = np.array([[0.0, 0.3, u, 0.0, 0.0, 0.0] for u in np.linspace(-1.2, -1.7, 501)])
    c = s.check(qs)
    i = int(np.argmax(c.collision))
    assert c.collision[i] and i > 0
    assert c.pair[i] == ("base_link", "glue_gun")
    base = next(g for g in robot.collision_geometry() if g["link"] == "base_link")
    hull = Delaunay(load_mesh(base["mesh_path"], base["scale"])[0])
    gun = Tool.glue_gun()
    v = load_mesh(gun.body_mesh, gun.scale)[0]

    def gun_vertices_inside(q):
        T = robot.fk(q) @ gun.T_flange_tool
        return (hull.find_simplex(trimesh.transform_points(v, T)) >= 0).sum()

    assert gun_vertices_inside(qs[i - 1]) == 0
    assert s.distance(qs[i - 1], pair=("base_link", "glue_gun")).distance[0] > 0.0
    assert gun_vertices_inside(qs[min(i + 20, len(qs) - 1)]) > 0  # 1 mrad of U past the first contact x 20


def test_bundled_glue_gun_matches_its_script_and_tip(tmp_path):
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "tools/make_glue_gun.py"
    runpy.run_path(str(script))["main"](["make_glue_gun", str(tmp_path)])
    tool = Tool.glue_gun()
    fresh = Tool.from_toml(tmp_path / "glue_gun.toml")
    np.testing.assert_allclose(fresh.T_flange_tip, tool.T_flange_tip)
    for a, b in ((tool.body_mesh, fresh.body_mesh), (tool.nozzle_mesh, fresh.nozzle_mesh)):
        va, ta = load_mesh(a, tool.scale)
        vb, tb = load_mesh(b, fresh.scale)
        np.testing.assert_allclose(va, vb, atol=1e-9)
        np.testing.assert_array_equal(ta, tb)
    # The TCP is the centre of the nozzle's end face; the nozzle is a closed cone along tool z.
    v, t = load_mesh(tool.nozzle_mesh, tool.scale)
    tip = tool.T_tool_tip[:3, 3]
    end = v[np.isclose(v[:, 2], v[:, 2].max())]
    np.testing.assert_allclose(end.mean(axis=0), tip, atol=1e-9)
    assert trimesh.Trimesh(v, t).is_watertight
    body, _ = load_mesh(tool.body_mesh, tool.scale)
    assert body[:, 2].max() <= v[:, 2].min() + 1e-9  # the nozzle starts where the front cap ends


def test_tool_file_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        Tool.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[mesh]\nbody = 'b.stl'\n")
    with pytest.raises(InputError, match=r"bad\.toml"):
        Tool.from_toml(bad)
    bad.write_text("[mesh]\nbody = 'b.stl'\nnozzle = 'n.stl'\n[tip]\nxyz_mm = [1, 2]\n")
    with pytest.raises(InputError, match="tip"):
        Tool.from_toml(bad)


def test_query_arguments_are_checked():
    s = Scene()
    with pytest.raises(ValueError, match="q"):
        s.check(np.zeros((2, 5)))
    with pytest.raises(ValueError, match="not finite"):
        s.check(np.array([[0, 0, np.nan, 0, 0, 0]]))
    with pytest.raises(ValueError, match="max_step"):
        s.check_motion(np.zeros((2, 6)), max_step=0.0)
    with pytest.raises(ValueError, match="unknown body"):
        s.distance(np.zeros(6), pair=("link_2_l", "nothing"))
    single = s.check_motion(np.zeros((1, 6)))
    assert not single.collision and single.states_checked == 1


def test_queries_run_concurrently_with_the_gil_released(hp6_scene):
    from concurrent.futures import ThreadPoolExecutor

    lim = hp6_scene.robot.limits
    q = np.random.default_rng(5).uniform(lim.lower, lim.upper, (4000, 6))
    serial = hp6_scene.check(q)
    with ThreadPoolExecutor(4) as pool:
        parts = list(pool.map(hp6_scene.check, np.array_split(q, 8)))
    np.testing.assert_array_equal(np.concatenate([p.collision for p in parts]), serial.collision)
    assert [pair for p in parts for pair in p.pair] == serial.pair

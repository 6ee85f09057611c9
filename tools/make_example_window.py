#!/usr/bin/env python3
"""Generate the bundled example window (python/hp6glue/data/example/): a car's rear side window.

The glass is a cylinder of radius R about an axis parallel to W's x axis (the window bends vertically, as
side glass does), concave on the bead side (+z, the car's inside), 4.5 mm thick. Real side glass is cut
flat and then bent, so the outline is defined on the flat blank (the cylinder's development, coordinates
x and u = arclength across the bend): a convex rounded quadrilateral, about 0.80 m x 0.45 m, whose edges
are tangent lines between four corner circles. The bead is the outline moved 12 mm inward on the blank,
which on the bent glass is 12 mm along the surface (the cylinder is developable, so distances on the blank
are distances on the glass).

Outputs (W frame: glass surface at z = 0 in the middle, bead side +z):
- window_glass.stl  binary STL in metres: top (bead side) surface, bottom surface, rim.
- window.dxf        plan view (the development mapped onto the x-y plane), $INSUNITS = mm, layers
                    GLASS_EDGE (outline), BEAD (12 mm inside), BEAD_START (a POINT where the bead starts).
                    Straight edges along x or y stay LINEs; the corners and the slanted rear edge are
                    SPLINEs through points of the exact mapped curves.
- window.json       the parameters (for tests to compute exact answers).

Usage: python tools/make_example_window.py [OUTDIR]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from hp6glue.io import atomic_write

R = 2.0  # bend radius of the glass (m)
THICKNESS = 0.0045  # m
EDGE_OFFSET = 0.012  # bead distance from the glass edge along the surface (m)
# Corner circles on the flat blank, counter-clockwise: centre (x, u) and radius, metres.
CORNERS = [
    ((-0.36, -0.185), 0.040),  # bottom front
    ((0.34, -0.165), 0.060),  # bottom rear
    ((0.12, 0.145), 0.080),  # top rear
    ((-0.35, 0.175), 0.050),  # top front
]
BOUNDARY_STEP = 0.0025  # sample spacing of the mesh rim (m)
GRID_STEP = 0.010  # interior mesh spacing on the blank (m)


def outline_pieces(corners, shrink=0.0):
    """Lines and arcs of the convex hull of the corner circles (radii reduced by ``shrink``), CCW.

    Returns a list of dicts: {"kind": "line", "p0", "p1"} and {"kind": "arc", "c", "r", "a0", "a1"}
    (angles in rad, a1 > a0, counter-clockwise).
    """
    cs = [(np.array(c, dtype=float), r - shrink) for c, r in corners]
    n = len(cs)
    normals = []
    for i in range(n):
        (ci, ri), (cj, rj) = cs[i], cs[(i + 1) % n]
        d = cj - ci
        L = np.linalg.norm(d)
        dh = d / L
        right = np.array([dh[1], -dh[0]])
        s = (ri - rj) / L
        normals.append(np.sqrt(1 - s * s) * right + s * dh)
    pieces = []
    for i in range(n):
        c, r = cs[i]
        n_in, n_out = normals[i - 1], normals[i]
        a0 = np.arctan2(n_in[1], n_in[0])
        a1 = np.arctan2(n_out[1], n_out[0])
        if a1 <= a0:
            a1 += 2 * np.pi
        pieces.append({"kind": "arc", "c": c.tolist(), "r": r, "a0": a0, "a1": a1})
        cj, rj = cs[(i + 1) % n]
        pieces.append({"kind": "line", "p0": (c + r * n_out).tolist(), "p1": (cj + rj * n_out).tolist()})
    return pieces


def sample(piece, step):
    """Points (K, 2) along a piece with spacing <= step, first point included, last excluded."""
    if piece["kind"] == "arc":
        length = piece["r"] * (piece["a1"] - piece["a0"])
        k = max(int(np.ceil(length / step)), 1)
        a = piece["a0"] + (piece["a1"] - piece["a0"]) * np.arange(k) / k
        return np.array(piece["c"]) + piece["r"] * np.column_stack((np.cos(a), np.sin(a)))
    p0, p1 = np.array(piece["p0"]), np.array(piece["p1"])
    k = max(int(np.ceil(np.linalg.norm(p1 - p0) / step)), 1)
    return p0 + (p1 - p0) * (np.arange(k) / k)[:, None]


def to_surface(xu, offset=0.0):
    """Blank (x, u) -> W points on the cylinder surface moved ``offset`` along -normal (into the glass)."""
    x, u = xu[:, 0], xu[:, 1]
    rho = R + offset
    return np.column_stack((x, rho * np.sin(u / R), R - rho * np.cos(u / R)))


def inside(xu, pieces, margin):
    """Points of the blank at least ``margin`` inside the convex outline."""
    ok = np.ones(xu.shape[0], dtype=bool)
    for p in pieces:
        if p["kind"] == "line":
            p0, p1 = np.array(p["p0"]), np.array(p["p1"])
            d = (p1 - p0) / np.linalg.norm(p1 - p0)
            left = np.array([-d[1], d[0]])
            ok &= (xu - p0) @ left >= margin
    # Corners: inside the hull of the circles means, near a corner, within r - margin of its centre.
    for p in pieces:
        if p["kind"] == "arc":
            c = np.array(p["c"])
            rel = xu - c
            ang = np.mod(np.arctan2(rel[:, 1], rel[:, 0]) - p["a0"], 2 * np.pi)
            in_sector = ang <= (p["a1"] - p["a0"])
            ok &= ~in_sector | (np.linalg.norm(rel, axis=1) <= p["r"] - margin)
    return ok


def build_mesh(pieces):
    import trimesh
    from scipy.spatial import Delaunay

    rim = np.vstack([sample(p, BOUNDARY_STEP) for p in pieces])
    xs = np.arange(-0.5, 0.5, GRID_STEP)
    us = np.arange(-0.3, 0.3, GRID_STEP)
    grid = np.array(np.meshgrid(xs, us)).reshape(2, -1).T
    grid = grid[inside(grid, pieces, 0.6 * GRID_STEP)]
    xu = np.vstack((rim, grid))
    tri = Delaunay(xu).simplices
    a, b, c = xu[tri[:, 0]], xu[tri[:, 1]], xu[tri[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
    tri = tri[np.abs(area) > 1e-10]
    area = area[np.abs(area) > 1e-10]
    # Counter-clockwise on the blank = normal toward +z (the bead side) on the top surface.
    tri = np.where((area < 0)[:, None], tri[:, [0, 2, 1]], tri)
    n = xu.shape[0]
    nr = rim.shape[0]
    top = to_surface(xu)
    bottom = to_surface(xu, THICKNESS)
    i = np.arange(nr)
    j = (i + 1) % nr
    side = np.vstack((np.column_stack((i, i + n, j)), np.column_stack((j, i + n, j + n))))
    faces = np.vstack((tri, tri[:, [0, 2, 1]] + n, side))
    mesh = trimesh.Trimesh(np.vstack((top, bottom)), faces, process=True)
    # The rim of the top surface must be exactly the sampled outline (no vertex dropped by Delaunay).
    edges = np.sort(np.vstack((tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]])), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[count == 1]
    assert boundary.shape[0] == nr and set(boundary.ravel()) == set(range(nr)), "top boundary is not the rim"
    assert mesh.is_watertight and mesh.is_winding_consistent, "glass mesh not closed"
    return mesh


def write_dxf(path, outline, bead, start_xu):
    import ezdxf

    doc = ezdxf.new("R2010", setup=True)
    doc.header["$INSUNITS"] = 4  # millimetres
    doc.header["$MEASUREMENT"] = 1
    doc.layers.add("GLASS_EDGE", color=7)
    doc.layers.add("BEAD", color=1)
    doc.layers.add("BEAD_START", color=3)
    msp = doc.modelspace()

    def plan_mm(xu):
        return np.column_stack((xu[:, 0], R * np.sin(xu[:, 1] / R))) * 1000.0

    for layer, pieces in (("GLASS_EDGE", outline), ("BEAD", bead)):
        for p in pieces:
            if p["kind"] == "line":
                ends = plan_mm(np.array([p["p0"], p["p1"]]))
                axis_aligned = np.isclose(p["p0"][0], p["p1"][0]) or np.isclose(p["p0"][1], p["p1"][1])
                if axis_aligned:
                    msp.add_line(tuple(ends[0]), tuple(ends[1]), dxfattribs={"layer": layer})
                    continue
            pts = np.vstack((sample(p, 0.004), _end(p)))
            msp.add_spline_control_frame(
                [tuple(q) for q in plan_mm(pts)], degree=3, dxfattribs={"layer": layer}
            )
    s = plan_mm(np.array([start_xu]))[0]
    msp.add_point((s[0], s[1]), dxfattribs={"layer": "BEAD_START"})
    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        doc.write(f)


def _end(p):
    if p["kind"] == "line":
        return np.array([p["p1"]])
    return np.array(p["c"]) + p["r"] * np.array([[np.cos(p["a1"]), np.sin(p["a1"])]])


def main(argv):
    out = (
        Path(argv[1])
        if len(argv) > 1
        else Path(__file__).resolve().parents[1] / "python/hp6glue/data/example"
    )
    out.mkdir(parents=True, exist_ok=True)
    outline = outline_pieces(CORNERS)
    bead = outline_pieces(CORNERS, shrink=EDGE_OFFSET)
    # Bead start: the middle of the bead's straight bottom edge.
    bottom = bead[1]
    start_xu = (0.5 * (np.array(bottom["p0"]) + np.array(bottom["p1"]))).tolist()
    mesh = build_mesh(outline)
    with atomic_write(out / "window_glass.stl", "wb") as f:
        f.write(mesh.export(file_type="stl"))
    write_dxf(out / "window.dxf", outline, bead, start_xu)
    info = {
        "description": "rear side window, cylindrical bend about an axis parallel to x (see the generator)",
        "generator": "tools/make_example_window.py",
        "bend_radius_m": R,
        "thickness_m": THICKNESS,
        "edge_offset_m": EDGE_OFFSET,
        "surface": "z = R - sqrt(R^2 - y^2) on the bead side; blank coordinates (x, u): y = R sin(u/R)",
        "corners_blank_m": [{"centre": list(c), "radius": r} for c, r in CORNERS],
        "outline_blank": outline,
        "bead_blank": bead,
        "bead_start_blank_m": start_xu,
        "dxf_layers": {"edge": "GLASS_EDGE", "bead": "BEAD", "start": "BEAD_START"},
        "dxf_units": "mm",
        "mesh_units": "m",
        "mesh_faces": len(mesh.faces),
    }
    with atomic_write(out / "window.json", "w", encoding="utf-8") as f:
        f.write(json.dumps(info, indent=1) + "\n")
    print(
        f"wrote {out}: {len(mesh.faces)} faces, bend radius {R} m, bead {EDGE_OFFSET * 1e3} mm inside the edge"
    )


if __name__ == "__main__":
    main(sys.argv)

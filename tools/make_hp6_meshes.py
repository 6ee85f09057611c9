#!/usr/bin/env python3
"""Make the collision meshes of the bundled Motoman HP6 (python/hp6glue/data/robots/motoman_hp6/meshes).

Each link's mesh is the convex hull of a few primitives (cylinders, capsules, boxes) placed in the
link's URDF frame. How they are sized:

- Lengths come from the kinematic dimensions of the HP6 (docs/kinematics.md): base height to the L axis
  450 mm, S->L offset 150 mm, L arm 570 mm, U offset 155 mm, U->wrist 640 mm, wrist->flange 95 mm. Every
  primitive spans the joint axes it connects, plus the housings that stick out behind them.
- Cross-sections are estimates of a 6 kg-class Motoman arm's outline (no public HP6 CAD exists):
  base Ø 320 mm, S turret Ø 300 mm, L arm 170 mm across, U casing Ø 220 mm, forearm tube Ø 130 mm,
  wrist Ø 100 mm, flange Ø 63 mm. They are chosen on the generous side (a few cm), because a
  collision envelope that is too small is the dangerous error. They are [U]: replace the meshes with
  measured ones if the cell needs tighter clearances (the URDF points at these files).
- Convex hulls are watertight and small (a few hundred triangles), which keeps FCL queries fast.

Usage: python tools/make_hp6_meshes.py [OUTPUT_DIR]   (default: the bundled mesh directory)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[1] / "python/hp6glue/data/robots/motoman_hp6/meshes"
SECTIONS = 32


def _frame(rot: str, centre: tuple[float, float, float]) -> np.ndarray:
    """Transform placing a z-aligned primitive along `rot` ('x', 'y' or 'z') at `centre`."""
    T = np.eye(4)
    if rot == "x":
        T[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])[:3, :3]
    elif rot == "y":
        T[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])[:3, :3]
    T[:3, 3] = centre
    return T


def cyl(axis: str, a: float, b: float, radius: float, at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Cylinder along `axis` from coordinate a to b on that axis, its axis through `at`."""
    centre = list(at)
    centre["xyz".index(axis)] = 0.5 * (a + b)
    return trimesh.creation.cylinder(radius, abs(b - a), sections=SECTIONS, transform=_frame(axis, centre))


def capsule(axis: str, a: float, b: float, radius: float, at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Capsule whose sphere centres lie on `axis` at coordinates a and b."""
    centre = list(at)
    centre["xyz".index(axis)] = 0.5 * (a + b)
    m = trimesh.creation.capsule(height=abs(b - a), radius=radius, count=[SECTIONS, SECTIONS // 2])
    m.apply_transform(_frame(axis, centre))
    return m


def box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2)
    )


def hull(*parts: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.util.concatenate(parts).convex_hull


def links() -> dict[str, trimesh.Trimesh]:
    # Frames (URDF): base_link at the floor; link_1_s at z=0.45 on the S axis; link_2_l on the L axis;
    # link_3_u on the U axis; link_4_r, link_5_b, link_6_t at the wrist centre (x along the forearm).
    return {
        # fixed base: mounting plate 360 x 360 mm and the S-axis housing Ø 320 mm up to z = 0.30.
        "base_link": hull(box((-0.18, -0.18, 0.0), (0.18, 0.18, 0.04)), cyl("z", 0.0, 0.30, 0.16)),
        # S turret Ø 300 mm from z = 0.30 (frame z = -0.15) and the L-axis housing Ø 240 mm, 300 mm wide.
        "link_1_s": hull(cyl("z", -0.15, -0.05, 0.15), cyl("y", -0.15, 0.15, 0.12, at=(0.15, 0.0, 0.0))),
        # L arm: hubs Ø 220 mm at both axes (the L axis at z = 0, the U axis at z = 0.57), 170 mm across.
        "link_2_l": hull(
            cyl("y", -0.11, 0.11, 0.11),
            cyl("y", -0.11, 0.11, 0.10, at=(0.0, 0.0, 0.57)),
            box((-0.085, -0.085, 0.0), (0.085, 0.085, 0.57)),
        ),
        # U casing Ø 220 mm on the U axis, the R motor behind it (to x = -0.20) and the forearm root
        # (Ø 150 mm) up to x = 0.20 on the forearm axis z = 0.155.
        "link_3_u": hull(
            cyl("y", -0.12, 0.12, 0.11),
            capsule("x", -0.17, 0.20, 0.075, at=(0.0, 0.0, 0.155)),
        ),
        # Forearm tube Ø 130 mm from the U casing (x = 0.20 on link_3_u = -0.44 here) to the wrist fork,
        # fork 150 mm wide around the B axis.
        "link_4_r": hull(
            cyl("x", -0.44, -0.08, 0.065),
            box((-0.10, -0.075, -0.06), (0.02, 0.075, 0.06)),
        ),
        # B wrist body Ø 100 mm across the B axis, nose Ø 90 mm to the T bearing at x = 0.075.
        "link_5_b": hull(cyl("y", -0.055, 0.055, 0.05), cyl("x", 0.0, 0.075, 0.045)),
        # T flange Ø 63 mm, 20 mm thick, its face at x = 0.095 (the flange frame).
        "link_6_t": cyl("x", 0.075, 0.095, 0.0315),
    }


def main(out: Path = OUT) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, mesh in links().items():
        assert mesh.is_watertight, name
        mesh.export(out / f"{name}.stl")
        lo, hi = mesh.bounds
        print(f"{name:10s} {len(mesh.faces):5d} faces  bounds {np.round(lo, 3)} .. {np.round(hi, 3)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)

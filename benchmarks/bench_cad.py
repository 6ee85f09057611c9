#!/usr/bin/env python3
"""Benchmark of the CAD stage: a DXF of 10,000 entities (LINEs and ARCs of one closed bead, shuffled and
half of them drawn backwards) -> projected BeadPath on the bundled example glass.

Prints the wall time of the whole ``read_bead_path`` call (median of 5) and of its parts, for the ray engine
trimesh picked (Embree via embreex when installed) and for trimesh's rtree-based one.
Run: .venv/bin/python benchmarks/bench_cad.py [N_ENTITIES]
"""

from __future__ import annotations

import math
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

import ezdxf
import numpy as np
import trimesh

from hp6glue.cad import GlassMesh, example_window, read_bead_path
from hp6glue.cad.chain import chain_pieces
from hp6glue.cad.dxf import read_dxf_layer
from hp6glue.cad.read import contours_from_dxf, project_contour


def make_dxf(path: Path, n_entities: int, seed: int = 1) -> float:
    """A 460 x 300 mm rectangle with 40 mm corner radii inside the example glass, cut into ``n_entities``
    pieces. Returns its exact length (m)."""
    w, h, r = 460.0, 300.0, 40.0
    x0, y0 = -320.0, -h / 2
    per_corner = n_entities // 8
    per_side = (n_entities - 4 * per_corner) // 4
    extra = n_entities - 4 * per_corner - 4 * per_side
    rng = random.Random(seed)
    ents = []
    sides = [
        ((x0 + r, y0), (x0 + w - r, y0)),
        ((x0 + w, y0 + r), (x0 + w, y0 + h - r)),
        ((x0 + w - r, y0 + h), (x0 + r, y0 + h)),
        ((x0, y0 + h - r), (x0, y0 + r)),
    ]
    corners = [
        ((x0 + w - r, y0 + r), 270),
        ((x0 + w - r, y0 + h - r), 0),
        ((x0 + r, y0 + h - r), 90),
        ((x0 + r, y0 + r), 180),
    ]
    for k, (a, b) in enumerate(sides):
        n = per_side + (1 if k < extra else 0)
        t = np.linspace(0, 1, n + 1)
        pts = np.outer(1 - t, a) + np.outer(t, b)
        ents += [("line", tuple(pts[i]), tuple(pts[i + 1])) for i in range(n)]
    for c, a0 in corners:
        ang = np.linspace(a0, a0 + 90, per_corner + 1)
        ents += [("arc", c, ang[i], ang[i + 1]) for i in range(per_corner)]
    rng.shuffle(ents)
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4
    doc.layers.add("BEAD")
    msp = doc.modelspace()
    for e in ents:
        if e[0] == "line":
            a, b = (e[1], e[2]) if rng.random() < 0.5 else (e[2], e[1])
            msp.add_line(a, b, dxfattribs={"layer": "BEAD"})
        else:
            msp.add_arc(e[1], r, e[2], e[3], dxfattribs={"layer": "BEAD"})
    doc.saveas(path)
    return (2 * (w + h) - 8 * r + 2 * math.pi * r) / 1000


def timed(fn, repeat=5, cpu=None):
    """Median wall time (s) of ``repeat`` calls and the last result; appends the median CPU time to ``cpu``."""
    times, cpus, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    if cpu is not None:
        cpu.append(statistics.median(cpus))
    return statistics.median(times), out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    files = example_window()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.dxf"
        exact = make_dxf(path, n)
        glass = GlassMesh.load(files["mesh"])
        print(f"DXF: {n} entities (LINE + ARC, shuffled, half reversed), {path.stat().st_size / 1e6:.1f} MB")
        print(f"glass mesh: {len(glass.mesh.faces)} faces; ray engine: {type(glass.mesh.ray).__module__}")
        glass.project(np.zeros((1, 2)))  # build the ray engine's acceleration structure once
        cpu: list[float] = []
        total, beads = timed(lambda: read_bead_path(path, glass), cpu=cpu)
        bead = beads[0]
        print(
            f"read_bead_path (DXF -> projected BeadPath): {total * 1e3:.0f} ms wall, {cpu[0] * 1e3:.0f} ms CPU (median of 5)"
        )
        print(f"  machine load (1 min): {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(f"  bead: {len(bead)} points, length {bead.length:.6f} m (exact plan length {exact:.6f} m)")
        t_read, layer = timed(lambda: read_dxf_layer(path, "BEAD"), 3)
        t_chain, _ = timed(lambda: chain_pieces(layer.pieces, 1e-4), 3)
        t_all2d, (contours, _) = timed(lambda: contours_from_dxf(path), 3)
        t_proj, _ = timed(lambda: project_contour(contours[0], glass), 3)
        print(f"  ezdxf read + entity conversion: {t_read * 1e3:.0f} ms")
        print(f"  chaining {len(layer.pieces)} pieces: {t_chain * 1e3:.0f} ms")
        print(f"  DXF -> oriented, started 2D contours (read + chain + the rest): {t_all2d * 1e3:.0f} ms")
        print(f"  flatten + project + refine: {t_proj * 1e3:.0f} ms")
        # The rtree-based ray engine, for comparison.
        slow = GlassMesh(glass.mesh.copy())
        slow.mesh.ray = trimesh.ray.ray_triangle.RayMeshIntersector(slow.mesh)
        slow.project(np.zeros((1, 2)))
        t_slow, _ = timed(lambda: project_contour(contours[0], slow), 1)
        print(f"  flatten + project + refine with trimesh's rtree ray engine: {t_slow * 1e3:.0f} ms")
        t_mesh, mb = timed(lambda: read_bead_path(mesh=glass, edge_offset=0.012), 3)
        print(f"mesh-only bead (edge offset 12 mm): {t_mesh * 1e3:.0f} ms, {len(mb[0])} points")


if __name__ == "__main__":
    main()

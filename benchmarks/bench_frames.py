"""Benchmark: batched rotation conversions of hp6glue.frames against SciPy's Rotation on 1M rotations.

Run: tools/dev.sh bench frames   (or .venv/bin/python benchmarks/bench_frames.py [N])
Prints the best of 5 wall-clock times for each conversion and the ratio SciPy / hp6glue (> 1: we are faster).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from hp6glue import frames


def best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    rng = np.random.default_rng(0)
    rot = Rotation.random(n, random_state=rng)
    R = rot.as_matrix()
    q = rot.as_quat(scalar_first=True)
    aer = rot.as_euler("ZYX", degrees=True)
    rxyz = aer[:, ::-1].copy()
    rv = rot.as_rotvec()
    cases = [
        (
            "polhemus -> matrix",
            lambda: frames.polhemus_to_matrix(aer),
            lambda: Rotation.from_euler("ZYX", aer, degrees=True).as_matrix(),
        ),
        (
            "matrix -> polhemus",
            lambda: frames.matrix_to_polhemus(R),
            lambda: Rotation.from_matrix(R).as_euler("ZYX", degrees=True),
        ),
        (
            "motoman -> matrix",
            lambda: frames.motoman_to_matrix(rxyz),
            lambda: Rotation.from_euler("xyz", rxyz, degrees=True).as_matrix(),
        ),
        (
            "matrix -> motoman",
            lambda: frames.matrix_to_motoman(R),
            lambda: Rotation.from_matrix(R).as_euler("xyz", degrees=True),
        ),
        (
            "matrix -> quat",
            lambda: frames.matrix_to_quat(R),
            lambda: Rotation.from_matrix(R).as_quat(scalar_first=True),
        ),
        (
            "quat -> matrix",
            lambda: frames.quat_to_matrix(q),
            lambda: Rotation.from_quat(q, scalar_first=True).as_matrix(),
        ),
        ("matrix -> rotvec", lambda: frames.matrix_to_rotvec(R), lambda: Rotation.from_matrix(R).as_rotvec()),
        (
            "rotvec -> matrix",
            lambda: frames.rotvec_to_matrix(rv),
            lambda: Rotation.from_rotvec(rv).as_matrix(),
        ),
    ]
    print(
        f"hp6glue.frames vs SciPy {Rotation.__module__.split('.')[0]} on {n:,} rotations "
        f"(best of 5, 1 thread, pid {os.getpid()})"
    )
    print(f"{'conversion':22s} {'hp6glue ms':>11s} {'SciPy ms':>9s} {'SciPy/ours':>10s}")
    for name, ours, ref in cases:
        a, b = best(ours), best(ref)
        print(f"{name:22s} {a * 1e3:11.1f} {b * 1e3:9.1f} {b / a:10.2f}")


if __name__ == "__main__":
    main()

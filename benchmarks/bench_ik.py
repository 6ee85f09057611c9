"""IK speed and success: closed-form (all branches, batched Python API) against KDL's numeric solvers.

Run: ``.venv/bin/python benchmarks/bench_ik.py [--poses 1000000] [--kdl 2000]`` (or ``tools/dev.sh bench ik``).
Poses are FK of joints drawn uniformly inside the HP6 limits, so every pose is reachable and the
generating joints are a known answer. The closed form runs on all poses in chunks of ``--chunk`` poses
(default 2000, the size of one bead path handed over by planning; the arrays of 32 slots x 6 joints for
1M poses would need 1.5 GB at once, and small chunks stay in cache instead of page-faulting fresh
arrays), ``--repeat`` times over all 1M poses, reporting the fastest pass (as timeit does); KDL runs on the
first ``--kdl`` poses and its per-pose time is extrapolated to the full set. Everything is
single-threaded. Both CPU time (``time.process_time``: what one core spends, robust on a shared machine)
and wall time are printed.

The closed form runs on every SIMD instruction set this CPU has (``_core.kin_ik_simd_available()``; "best"
is what ``Robot.ik`` uses), and once more as one call on all poses, which must cost the same per pose as
the chunked calls. ``--opw PATH`` (a checkout of github.com/Jmeyer1292/opw_kinematics) builds
``benchmarks/opw_bench.cpp`` against that peer's headers in a temporary directory and times its
``inverse`` on the same poses in the same run (CPU time, best of ``--repeat``); the peer is never part of
hp6glue.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from hp6glue import _core
from hp6glue.robot import Robot, hp6_urdf_path


def closed_form(
    robot: Robot, T: np.ndarray, q: np.ndarray, turns: bool, chunk: int, simd: str = "best"
) -> dict:
    t_total = w_total = 0.0
    ok = found = 0
    for s in range(0, len(T), chunk):
        Tc = T[s : s + chunk]
        t0, w0 = time.process_time(), time.perf_counter()
        d = _core.kin_ik_closed_form(robot._model, Tc, None, turns, simd=simd)
        t_total += time.process_time() - t0
        w_total += time.perf_counter() - w0
        ok += int((d["status"] == 0).sum())
        dq = np.max(np.abs(d["q"] - q[s : s + chunk, None, :]), axis=2)
        found += int(np.any((dq < 1e-7) & d["valid"], axis=1).sum())
        del d
    return {"time": t_total, "wall": w_total, "ok": ok, "found": found, "K": 32 if turns else 8}


def opw_peer(opw_src: Path, T: np.ndarray, q: np.ndarray, repeat: int, robot: Robot) -> dict:
    """Builds benchmarks/opw_bench.cpp against the peer's headers and runs it on the same poses."""
    g, _ = _core.kin_arm_geometry(robot._model)
    a1, c1 = g["shoulder"]
    c2 = float(np.hypot(*g["upper_arm"]))
    c3, up = g["forearm"]
    flange = robot.fk(np.zeros((1, 6)))[0, 0, 3] - (a1 + c3)  # wrist centre -> flange along the forearm
    with tempfile.TemporaryDirectory() as d:
        exe = Path(d) / "opw_bench"
        cxx = os.environ.get("CXX", "g++")
        src = Path(__file__).with_name("opw_bench.cpp")
        cmd = [cxx, "-O3", "-march=native", "-std=c++17", "-DNDEBUG", f"-I{opw_src / 'include'}"]
        subprocess.run([*cmd, "-I/usr/include/eigen3", str(src), "-o", str(exe)], check=True)
        T.astype(np.float64).tofile(Path(d) / "T.bin")
        q.astype(np.float64).tofile(Path(d) / "q.bin")
        params = [a1, -up, 0.0, c1, c2, c3, flange]
        r = subprocess.run(
            [
                str(exe),
                f"{d}/T.bin",
                f"{d}/q.bin",
                f"{d}/out.bin",
                str(repeat),
                *map(repr, map(float, params)),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        sol = np.fromfile(Path(d) / "out.bin").reshape(len(T), 8, 6)
    info = dict(kv.split("=", 1) for kv in r.stdout.split())
    signs = np.array([int(v) for v in info["signs"].split(",")])
    # opw's joint values are in its own convention: compare FK of its solutions with the poses.
    found = 0
    for s in range(0, len(T), 100_000):
        e = sol[s : s + 100_000]
        dq = np.abs(np.remainder(e - q[s : s + 100_000, None, :] + np.pi, 2 * np.pi) - np.pi)
        found += int(np.any(np.all(dq < 1e-7, axis=2), axis=1).sum())
    return {"us": float(info["us_per_pose"]), "found": found, "signs": signs, "info": r.stdout.strip()}


def kdl(robot: Robot, T: np.ndarray, seeds: np.ndarray, solver: str) -> dict:
    t0 = time.process_time()
    res = robot.ik_numeric(T, seed=seeds, solver=solver)
    dt = time.process_time() - t0
    return {"time": dt, "converged": res.converged.mean(), "in_limits": res.in_limits.mean()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--poses", type=int, default=1_000_000)
    ap.add_argument("--kdl", type=int, default=2000, help="poses given to each KDL run")
    ap.add_argument("--chunk", type=int, default=2000, help="poses per closed-form call")
    ap.add_argument("--repeat", type=int, default=5, help="closed-form passes; the fastest is reported")
    ap.add_argument("--opw", help="path of an opw_kinematics checkout: time the peer on the same poses")
    args = ap.parse_args()
    robot = Robot.hp6()
    lim = robot.limits
    rng = np.random.default_rng(42)
    q = rng.uniform(lim.lower, lim.upper, size=(args.poses, 6))
    T = robot.fk(q)
    n = args.poses
    print(f"HP6 IK benchmark: {n} poses from FK of in-limit joints (single core, CPU time)")

    sets = _core.kin_ik_simd_available()
    print(f"  SIMD instruction sets: {', '.join(sets)} (best = {sets[0]})")
    cf_us = None
    for turns in (False, True):
        for simd in ["best"] + (sets[1:] if not turns else []):
            r = min(
                (closed_form(robot, T, q, turns, args.chunk, simd) for _ in range(args.repeat)),
                key=lambda x: x["time"],
            )
            us = r["time"] / n * 1e6
            label = f"closed form, 8 branches{' + U/T turns' if turns else ''} (K={r['K']}), {simd}"
            print(
                f"  {label:50s} {r['time']:7.3f} s  {us:6.3f} us/pose  {n / r['time'] / 1e6:5.2f} M poses/s "
                f"(wall {r['wall']:.3f} s)  "
                f"success {100 * r['ok'] / n:.3f} %  generating joints found {100 * r['found'] / n:.3f} %"
            )
            if cf_us is None:
                cf_us = us

    # One call on all poses (K = 8): the per-pose cost must not depend on the batch size. CPU time split
    # into user (the solve) and system (the kernel mapping and zeroing the fresh pages of the ~665 MB of
    # results: the chunked calls above recycle 1.3 MB of warm buffers instead), and against chunked calls
    # that keep every result, as a caller who needs all 1M answers must.
    def cpu_split() -> tuple[float, float]:
        t = os.times()
        return t.user, t.system

    whole = []
    for _ in range(args.repeat):
        u0, s0 = cpu_split()
        d = _core.kin_ik_closed_form(robot._model, T, None, False)
        u1, s1 = cpu_split()
        whole.append((u1 - u0 + s1 - s0, u1 - u0, s1 - s0))
        del d
    best = min(whole)
    us1 = best[0] / n * 1e6
    label = f"same, one call on all {n} poses"
    print(
        f"  {label:50s} {best[0]:7.3f} s  {us1:6.3f} us/pose  ({us1 / cf_us:.3f} x the {args.chunk}-pose calls; "
        f"user {best[1]:.3f} s = {best[1] / n * 1e6 / cf_us:.3f} x, system {best[2]:.3f} s; "
        f"user/system of every pass: {', '.join(f'{w[1]:.2f}/{w[2]:.2f}' for w in whole)})"
    )
    kept = []
    for _ in range(args.repeat):
        u0, s0 = cpu_split()
        parts = [
            _core.kin_ik_closed_form(robot._model, T[s : s + args.chunk], None, False)
            for s in range(0, n, args.chunk)
        ]
        u1, s1 = cpu_split()
        kept.append((u1 - u0 + s1 - s0, u1 - u0, s1 - s0))
        del parts
    best_k = min(kept)
    label = f"same, {args.chunk}-pose calls keeping every result"
    print(
        f"  {label:50s} {best_k[0]:7.3f} s  {best_k[0] / n * 1e6:6.3f} us/pose  (one call = {best[0] / best_k[0]:.3f} x "
        f"these; user {best_k[1]:.3f} s, system {best_k[2]:.3f} s)"
    )
    if args.opw:
        o = opw_peer(Path(args.opw), T, q, args.repeat, robot)
        label = "opw_kinematics 0.5.5 inverse (peer, -O3 -march=native)"
        print(
            f"  {label:50s} {o['us'] * n / 1e6:7.3f} s  {o['us']:6.3f} us/pose  generating joints found "
            f"{100 * o['found'] / n:.3f} %   hp6glue / opw = {cf_us / o['us']:.3f} (chunked), {us1 / o['us']:.3f} "
            f"(one call)  [{o['info']}]"
        )

    m = min(args.kdl, n)
    mid = 0.5 * (np.clip(lim.lower, -np.pi, None) + np.clip(lim.upper, None, np.pi))
    runs = [
        ("KDL LMA, seed mid-limits", "lma", np.broadcast_to(mid, (m, 6))),
        ("KDL NR_JL, seed mid-limits", "nr_jl", np.broadcast_to(mid, (m, 6))),
        ("KDL LMA, seed = answer + 0.05 rad (path following)", "lma", q[:m] + 0.05),
        ("KDL NR_JL, seed = answer + 0.05 rad", "nr_jl", q[:m] + 0.05),
    ]
    for label, solver, seeds in runs:
        r = kdl(robot, T[:m], np.ascontiguousarray(seeds), solver)
        us = r["time"] / m * 1e6
        print(
            f"  {label:50s} {r['time']:7.3f} s  {us:8.1f} us/pose  (x{us / cf_us:7.0f} closed form; "
            f"{n} poses ~ {us * n / 1e6:6.0f} s)  converged {100 * r['converged']:.1f} %  "
            f"in limits {100 * r['in_limits']:.1f} %"
        )

    # Path IK, the planning use: 2000 tool poses (a 0.6 m line in front of the robot, tool 250 mm long,
    # tool yaw turning by 180 deg), without and with a free spin of +-90 deg about the nozzle axis.
    from scipy.spatial.transform import Rotation

    m_path = 2000
    Tp = np.zeros((m_path, 4, 4))
    Tp[:, 3, 3] = 1
    Tp[:, 0, 3] = 0.9
    Tp[:, 1, 3] = np.linspace(-0.3, 0.3, m_path)
    Tp[:, 2, 3] = 0.3
    yaw = np.linspace(0, np.pi, m_path)[:, None]
    Tp[:, :3, :3] = Rotation.from_euler("z", yaw).as_matrix() @ np.diag([1.0, -1.0, -1.0])
    tool = np.eye(4)
    tool[2, 3] = 0.25
    for spin in ((0.0, 0.0), (-np.pi / 2, np.pi / 2)):
        times = []
        for _ in range(args.repeat):
            t0 = time.process_time()
            res = robot.path_ik(Tp, tool=tool, max_step=0.05, spin_range=spin)
            times.append(time.process_time() - t0)
        dt = min(times)
        label = f"path IK, {m_path} tool poses, spin {np.rad2deg(spin[1]):.0f} deg"
        print(f"  {label:50s} {dt:7.3f} s  {dt / m_path * 1e6:8.1f} us/pose  {res.message}")

    # A calibrated URDF (small offsets): closed form on the nominal layout seeds LMA for every branch.
    src = hp6_urdf_path()
    text = src.read_text().replace('filename="meshes/', f'filename="{src.parent}/meshes/')
    text = text.replace('xyz="0.640 0 0.155"', 'xyz="0.6405 0.0008 0.1552"')
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "hp6_calibrated.urdf"
        p.write_text(text)
        cal = Robot.from_urdf(p)
    mc = min(500, n)
    qc = q[:mc]
    Tc = cal.fk(qc)
    t0 = time.process_time()
    sol = cal.ik(Tc)
    dt = time.process_time() - t0
    d = np.max(np.abs(sol.q - qc[:, None, :]), axis=2)
    found = np.any((d < 1e-6) & sol.valid, axis=1).mean()
    print(
        f"  {'calibrated URDF: closed-form seeds + KDL LMA, all':50s} {dt:7.3f} s  {dt / mc * 1e6:8.1f} us/pose  "
        f"success {100 * sol.ok.mean():.1f} %  generating joints found {100 * found:.1f} %"
    )


if __name__ == "__main__":
    main()

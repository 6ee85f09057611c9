"""Benchmark: a 10-minute 240 Hz demonstration on the example window's 2.2 m bead -> a validated job.

The demonstration is simulated (hp6glue.capture.simulate) and written as a LIBERTY binary file first; the
timed pipeline then runs what ``hp6glue run`` does: read the recording, read the CAD bead path, transfer the
skill (automatic registration), plan and validate (path IK, every check, continuous collision checks), write
the job. Process start and imports are excluded. One core: BLAS threads are pinned to 1 before numpy loads.

Run:  .venv/bin/python benchmarks/bench_pipeline.py [--repeat 3]
Prints the time per stage (best of the repeats), the total, and the peak memory (tracemalloc, numpy's
buffers included; and the process's maximum resident set size).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

from hp6glue import cad, inform, plan, skill  # noqa: E402
from hp6glue.capture import read_recording  # noqa: E402
from hp6glue.capture import simulate as sim  # noqa: E402
from hp6glue.cell import load_cell  # noqa: E402


def make_recording(folder: Path) -> tuple[Path, object]:
    ex = cad.example_window()
    (bp,) = cad.read_bead_path(dxf=ex["dxf"], mesh=ex["mesh"], layer="BEAD")
    # ~55 s of gluing at 40 mm/s inside a recording left running for 10 minutes (long pauses at the ends)
    skill_model = sim.SkillModel(pause_start=270.0, pause_end=270.0)
    rec = sim.simulate_demonstration(bp.points, bp.normals, closed=bp.closed, skill=skill_model, seed=7)
    files = rec.write(folder, formats=("bin",), stem="demo10min")
    return files["bin"], rec


def run_once(path: Path, cell, out: Path) -> dict[str, float]:
    t = {}
    t0 = time.perf_counter()
    (demo,) = read_recording(path, units="in")
    t["capture (read binary)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    beads = cad.read_bead_path(
        dxf=cell.workpiece.dxf, mesh=cell.workpiece.mesh, layer=cell.workpiece.bead_layer
    )
    t["cad (DXF + projection)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    tp = skill.transfer_skill(demo, beads, cell)
    t["skill (registration .. waypoints)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    robot = plan.robot_for_cell(cell)
    scene = plan.build_scene(cell, robot)[0]
    t["plan: robot + scene"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    prog = plan.plan_program(tp, cell, robot=robot, scene=scene)
    total_plan = time.perf_counter() - t0
    for k, v in prog.timings.items():
        if k != "total":
            t[f"plan: {k}"] = v
    t["plan: other"] = total_plan - sum(v for k, v in prog.timings.items() if k != "total")
    if not prog.passed:
        raise SystemExit(
            "the benchmark's program failed its checks:\n" + "\n".join(map(str, prog.failures[:10]))
        )
    t0 = time.perf_counter()
    inform.save_program(prog, out)
    t["inform (write job)"] = time.perf_counter() - t0
    t["_samples"] = float(len(demo.t))
    t["_waypoints"] = float(len(prog))
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    cell = load_cell()
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        path, rec = make_recording(folder)
        print(
            f"recording: {path.stat().st_size / 1e6:.1f} MB, {rec.t[-1]:.0f} s at {rec.rate_hz:.0f} Hz, "
            f"bead {rec.path_length:.3f} m"
        )
        runs = [run_once(path, cell, folder / f"GLUE{i:02d}.JBI") for i in range(args.repeat)]
        # memory in a separate run: tracemalloc slows every allocation down
        tracemalloc.start()
        run_once(path, cell, folder / "GLUEMEM.JBI")
        peak_mb = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    keys = [k for k in runs[0] if not k.startswith("_")]
    best = {k: min(r[k] for r in runs) for k in keys}
    print(f"samples {runs[0]['_samples']:.0f}, waypoints {runs[0]['_waypoints']:.0f}, repeats {args.repeat}")
    for k in keys:
        print(f"  {k:38s} {best[k] * 1e3:8.1f} ms")
    totals = [sum(r[k] for k in keys) for r in runs]
    print(
        f"  {'total (best run)':38s} {min(totals) * 1e3:8.1f} ms   (runs: "
        + ", ".join(f"{x:.2f} s" for x in totals)
        + ")"
    )
    print(
        f"peak traced memory {peak_mb:.0f} MB; "
        f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

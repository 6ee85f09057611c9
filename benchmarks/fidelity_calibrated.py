"""Fidelity over the shared seeded worlds (hp6glue.sim.worlds) with and without a robot-measured field calibration.

For each world: CALIB.JBI (planned once in the example cell; the robot's gun carries the sensor where the
world's mount puts it, the cell told that mount within 2 mm / 1 deg) is run through the world's field and solved;
the worker's demonstration in the same world is then transferred (a) with every sample corrected and the
calibration's T_work_source, (b) as before (automatic registration), planned without collision checks and
scored against the simulator's ground truth as tests/python/sim_cases.run_case scores it.

Run: .venv/bin/python benchmarks/fidelity_calibrated.py [N]   (default 20 worlds; ~1 min per world on a shared
2-core machine)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import sim_cases as C
from hp6glue import frames, plan, skill
from hp6glue.calibrate.tracker import solve_tracker_field
from hp6glue.calibrate.tracker_plan import load_poses, plan_tracker_calibration
from hp6glue.cell import load_cell, pose_matrix
from hp6glue.sim import worlds
from hp6glue.sim.robot_run import simulate_calibration_run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_tracker_cal import as_demo


def calibrate(world, cell, job, poses, seed):
    """The world's source in the robot base, the world's mount on the robot's gun; solved calibration."""
    T_bs = cell.T_base_work @ np.linalg.inv(world.T_source_work)
    T_fs = cell.tool.T_flange_tcp @ np.linalg.inv(world.T_marker_tip)
    rng = np.random.default_rng(seed)
    told = dict(poses, T_flange_sensor_nominal=(T_fs @ pose_matrix(rng.normal(0, 0.002, 3),
                                                                    np.radians(rng.normal(0, 1, 3)))).tolist())  # fmt: skip
    rec, _t = simulate_calibration_run(job, cell, T_base_source=T_bs, T_flange_sensor=T_fs, field=world.field,
                                       seed=seed)  # fmt: skip
    return solve_tracker_field(as_demo(rec), told, cell)


def speed_bias_pct(prog, rec) -> float:
    """Mean relative error (%) of the commanded speed against the worker's progress along the path, over the
    bead samples, each sample on the MOVL segment nearest its true tip (as plan.score_fidelity places it):
    positive when the robot is faster than the worker."""
    tp = prog.tool_path
    (info,) = tp.beads
    a, b = info.first, info.last
    Ti, seg = plan.interpolate_movl(tp.T_work_tcp[a : b + 1], step=0.0005)
    p, _R, v, on = C.truth_arrays(rec)
    _, j = cKDTree(Ti[:, :3, 3]).query(p[on])
    v_cmd = prog.speed[a + 1 : b + 1][np.clip(seg[j], 0, b - a - 1)]
    ok = v[on] > 1e-6
    return float(np.mean(v_cmd[ok] / v[on][ok] - 1.0) * 100)


def score(rec, cell, robot, beads, fcal=None):
    demo = C.demo_of(rec)
    calib = C.Calib(rec.T_marker_tip)
    if fcal is not None:
        p, q, _out = fcal.correct(demo.position, demo.quaternion)
        demo = C.Demo(demo.t, p, frames.quat_continuous(q))
        calib = C.Calib(rec.T_marker_tip, fcal.T_work_source(cell))
    tp = skill.transfer_skill(demo, beads, cell, calibration=calib, field_corrected=fcal is not None)
    prog = plan.plan_program(tp, cell, robot=robot, check_collisions=False)
    f = plan.score_fidelity(prog, *C.truth_arrays(rec), T_work_source_true=np.linalg.inv(rec.T_source_work),
                            robot=robot, true_path_work=C.sim.bead_line(rec))  # fmt: skip
    return f, speed_bias_pct(prog, rec)


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    cell = load_cell(None)
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    rows = {"with": [], "without": []}
    print("| world | mount | z shape | calibration held out mm / deg | with: pos max mm, axis RMS/max, rot RMS/max deg, "
          "speed RMS % (bias %) | without: same |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        r = plan_tracker_calibration(cell, d, n_poses=120)
        poses = load_poses(r["poses"])
        for w in worlds(n, beads[0].points):
            rec = w.simulate(beads[0])
            fcal = calibrate(w, cell, r["job"], poses, w.seed)
            out = []
            for key, fc in (("with", fcal), ("without", None)):
                try:
                    f, bias = score(rec, cell, robot, beads, fc)
                except Exception as exc:  # a refused case is a result too
                    out.append(f"failed: {type(exc).__name__}: {str(exc)[:60]}")
                    continue
                rows[key].append((f, bias))
                out.append(f"{f.position_max_mm:.2f}, {f.axis_rms_deg:.2f}/{f.axis_max_deg:.2f}, "
                           f"{f.orientation_rms_deg:.2f}/{f.orientation_max_deg:.2f}, {f.speed_rms_pct:.1f} ({bias:+.1f})")  # fmt: skip
            a = fcal.report["held_out_after"]
            print(f"| {w.seed} | {w.mount} | {w.field.z_shape} | {a['position_rms_mm']:.2f} / "
                  f"{a['rotation_rms_deg']:.3f} | {out[0]} | {out[1]} |", flush=True)  # fmt: skip
    for key, fs in rows.items():
        if not fs:
            continue

        def col(name: str, fs: list = fs) -> np.ndarray:
            return np.array([getattr(f, name) for f, _ in fs])

        bias = np.array([b for _, b in fs])

        print(f"{key} ({len(fs)} scored): position max {col('position_max_mm').max():.2f} mm; nozzle axis RMS worst "
              f"{col('axis_rms_deg').max():.2f}, max worst {col('axis_max_deg').max():.2f} deg; full rotation RMS worst "
              f"{col('orientation_rms_deg').max():.2f}, max worst {col('orientation_max_deg').max():.2f} deg; speed RMS "
              f"worst {col('speed_rms_pct').max():.1f} % ({(col('speed_rms_pct') > 3.0).sum()} above 3 %); speed bias "
              f"mean {bias.mean():+.2f} %, worst {bias[np.argmax(np.abs(bias))]:+.2f} % ({(np.abs(bias) > 1.0).sum()} "
              f"beyond 1 %)")  # fmt: skip


if __name__ == "__main__":
    main()

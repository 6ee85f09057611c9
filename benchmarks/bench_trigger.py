"""Bead start/end from the gun's trigger in `hp6glue run`, against the simulator's ground truth, over the shared
seeded worlds (hp6glue.sim.worlds: source pose, sensor mount, skill, static field) and trigger timings.

For each world the robot measures the field (CALIB.JBI run through it, solved: tracker-cal.json); the worker's
demonstration with trigger presses is recorded through the simulated LIBERTY (fake USB bus) by the real
recorder, and `run` (run_pipeline, with the world's pivot calibration) takes the bead's start and end from the
trigger (a) with the cell's field calibration, (b) without it. Errors: summary.json's bead_ends (from run's own
stages up to the skill transfer, which decide them; planning and the report are left out to keep the sweep short,
tests/python/test_record_trigger.py runs the whole of `run`) against where the glue truly started and stopped
(tests/python/trigger_cases.py).

Run: .venv/bin/python benchmarks/bench_trigger.py [WORLDS] [TIMINGS]   (default 5 worlds x 4 timings = 20 cases,
each its own demonstration seed; ~15 s CPU per case)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import trigger_cases as TC
from hp6glue.cad import read_bead_path
from hp6glue.calibrate.tracker_plan import load_poses, plan_tracker_calibration
from hp6glue.cell import load_cell
from hp6glue.sim import draw_world

#: (press s into the motion, release s before its end)
TIMINGS = ((2.0, 1.5), (1.0, 1.0), (4.0, 3.0), (6.5, 5.0), (3.0, 2.0), (0.5, 0.5))


def main() -> None:
    n_worlds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    n_timings = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    cell = load_cell(None)
    wp = cell.workpiece
    bead = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)[0]
    rows: dict[bool, list] = {True: [], False: []}
    print(
        "| world | demo seed | mount | press, release s | with: start, end mm (sigma mm) | without: start, end mm (sigma mm) |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        r = plan_tracker_calibration(cell, Path(d) / "plan", n_poses=120)
        job = (r["job"], load_poses(r["poses"]))
        for ws in range(n_worlds):
            fcal = TC.field_calibration(draw_world(ws, bead.points), cell, *job, Path(d) / f"cal{ws}.json")
            for k, (a, b) in enumerate(TIMINGS[:n_timings]):
                seed = 100 * ws + k  # a demonstration of its own per case
                res = TC.trigger_case(cell, bead, ws, a, b, Path(d) / f"w{ws}-{k}", field_cal=fcal, full_run=False,
                                      demo_seed=seed)  # fmt: skip
                cells = {x.calibrated: x for x in res}
                for x in res:
                    rows[x.calibrated].append(x)
                txt = [f"{cells[c].error[0] * 1e3:.2f}, {cells[c].error[1] * 1e3:.2f} ({cells[c].uncertainty * 1e3:.2f})"
                       for c in (True, False)]  # fmt: skip
                print(f"| {ws} | {seed} | {res[0].mount} | {a}, {b} | {txt[0]} | {txt[1]} |", flush=True)
    for c, xs in rows.items():
        e = np.concatenate([x.error for x in xs]) * 1e3
        z = np.concatenate([x.error / x.uncertainty for x in xs])
        print(f"{'with' if c else 'without'} the field calibration ({len(xs)} cases, {len(e)} ends): max {e.max():.2f} mm, "
              f"median {np.median(e):.2f} mm, {(e >= 2.0).sum()} at or beyond 2 mm; error / stated uncertainty max "
              f"{z.max():.2f}")  # fmt: skip


if __name__ == "__main__":
    main()

"""Where the trigger's bead start/end error comes from, with the simulator's default tracker (no field
calibration): the worker of tests/python/test_record.py (hp6glue.sim.liberty.worker_for_cell, the example cell)
presses and releases the trigger, recorded through the simulated LIBERTY by the real recorder, transferred by
skill.transfer_skill as `run` does without a field calibration. Each end's signed error along the path (mm) is
split into:

- timing: the trigger edge's offset from the true press/release (samples);
- tracker: where the tracker put the tip at the instant, with the true registration: its orientation error
  through the sensor's lever, and its position error (constant x/y bias, z error, noise);
- registration: the automatic registration against the true one (it takes the constant x/y bias for a source
  shift);
- correction: the estimate of the tracker's offset along the path ([process] estimate_path_offset);
- reading: the progress read at the instant from the samples around it (noise, the monotone arclength).

Run: .venv/bin/python benchmarks/trigger_error_sources.py [datasheet]   (~10 s CPU per case)
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import trigger_cases as TC
from hp6glue import frames, skill
from hp6glue.cad import read_bead_path
from hp6glue.capture import read_recording
from hp6glue.capture.simulate import TrackerModel
from hp6glue.cell import load_cell
from hp6glue.sim import liberty as devsim
from hp6glue.skill.paths import _lateral, dense_path
from hp6glue.skill.transfer import _demo_arrays

#: (seed, press s into the motion, release s before its end)
CASES = ((1, 3.0, 2.0), (4, 3.0, 2.0), (3, 1.0, 1.0), (2, 6.0, 5.0), (1, 1.0, 1.0), (5, 2.0, 3.0))


def one(cell, beads, seed, a, b, tracker, d: Path) -> dict[str, np.ndarray]:
    _, sim = devsim.worker_for_cell(cell, seed=seed, tracker=tracker)
    moving = np.flatnonzero(sim.phase == 2)
    press, release = sim.t[moving[0]] + a, sim.t[moving[-1] + 1] - b
    w = devsim.SimulatedWorker.from_simulation(sim, trigger=(sim.t >= press) & (sim.t < release))
    TC.record(cell, w, d / "demo.bin")
    demo = read_recording(d / "demo.bin", sensors=(1,))[0]
    tp = skill.transfer_skill(demo, beads, cell)
    plain = cell.replace(process=dataclasses.replace(cell.process, estimate_path_offset=False))
    tp0 = skill.transfer_skill(demo, beads, plain)
    dp = dense_path(beads[0], 0.0005)
    dp = dp.reversed() if tp.beads[0].reversed else dp
    tau = np.array([press + cell.io.on_lead, release - cell.io.off_lag])

    def s_at(t, P):  # the projected arclength of points P (times t) at tau, unwrapped near the true one
        _, s, _, _ = _lateral([dp], P)
        return np.array([np.interp(x, t, s) for x in tau])

    s_true = s_at(sim.t, sim.path_position)
    t, p_src, _R, p_sensor = _demo_arrays(demo, cell.tracker.T_marker_tip)
    T_true = np.linalg.inv(sim.T_source_work)
    s_trk = s_at(t, p_src @ T_true[:3, :3].T + T_true[:3, 3])
    s_reg = s_at(t, tp0.registration.tip_in_work(p_src, p_sensor))
    got0 = np.array([tp0.beads[0].s_start, tp0.beads[0].s_end])
    got = np.array([tp.beads[0].s_start, tp.beads[0].s_end])
    k = np.round(tau * sim.rate_hz).astype(int)
    Rt, Rr = (frames.quat_to_matrix(q[0, k]) for q in (sim.marker_quaternion, sim.reported.quaternion))
    tangent = dp.at(s_true)[1]
    e_rot = ((Rr - Rt) @ sim.T_marker_tip[:3, 3]) @ T_true[:3, :3].T
    e_pos = (sim.reported.position[0, k] - sim.marker_position[0, k]) @ T_true[:3, :3].T
    ev = np.array([e for e, _ in demo.trigger_events()]) - np.array([press, release])

    def wrap(x):
        return (x + dp.length / 2) % dp.length - dp.length / 2

    return {
        "timing (samples)": ev * sim.rate_hz,
        "tracker: orientation x lever": np.sum(e_rot * tangent, axis=1),
        "tracker: position": np.sum(e_pos * tangent, axis=1),
        "tracker (true registration)": wrap(s_trk - s_true),
        "registration": wrap(s_reg - s_trk),
        "reading": wrap(got0 - s_reg),
        "correction": got - got0,
        "total": wrap(got - s_true),
    }


def main() -> None:
    tracker = TrackerModel.datasheet() if "datasheet" in sys.argv[1:] else None
    cell = load_cell(None)
    wp = cell.workpiece
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for i, (seed, a, b) in enumerate(CASES):
            (Path(d) / str(i)).mkdir()
            rows.append(one(cell, beads, seed, a, b, tracker, Path(d) / str(i)))
            r = rows[-1]
            print(f"seed {seed}, press {a} s in, release {b} s before the end: "
                  + "; ".join(f"{key} {v[0] * (1 if 'samples' in key else 1e3):+.2f}/{v[1] * (1 if 'samples' in key else 1e3):+.2f}"
                              for key, v in r.items()), flush=True)  # fmt: skip
    print(
        f"{'datasheet' if tracker else 'default'} tracker, {len(rows)} cases x (start, end), mm along the path:"
    )
    for key in rows[0]:
        v = np.concatenate([r[key] for r in rows]) * (1 if "samples" in key else 1e3)
        print(f"  {key}: {v.min():+.2f} .. {v.max():+.2f} (RMS {np.sqrt(np.mean(v**2)):.2f})")


if __name__ == "__main__":
    main()

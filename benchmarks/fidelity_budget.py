"""Orientation error budget against the simulator's ground truth: how much each stage adds.

Run: .venv/bin/python benchmarks/fidelity_budget.py [N_RANDOM] [default|datasheet]
(the example, then random cases 0..N-1; the tracker error model, default: the simulator's default)
Each column is the RMS / max (deg) of the full rotation error and of the nozzle axis, over the bead samples:
  raw       measured orientation, true registration, true T_marker_tip, per sample (tracker drift + noise)
  smooth    raw, true association, the skill's zero-phase smoothing (orientation_profile), read at the true s
  reg       as smooth, with the automatic registration's rotation
  skill     the tool path's dense target (registration + association + smoothing), nearest target point
  program   plan.score_fidelity: FK of the planned joints, MOVL-interpolated (planner spin removed)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import sim_cases as C
from hp6glue import frames, plan, skill
from hp6glue.cell import load_cell


def err(R_a, R_b):
    full = (Rotation.from_matrix(R_a).inv() * Rotation.from_matrix(R_b)).magnitude()
    ax = np.arccos(np.clip(np.sum(R_a[:, :, 2] * R_b[:, :, 2], axis=1), -1, 1))
    return full, ax


def fmt(e):
    full, ax = e
    d = np.rad2deg
    return f"{d(np.sqrt(np.mean(full**2))):.2f}/{d(full.max()):.2f} ax {d(np.sqrt(np.mean(ax**2))):.2f}/{d(ax.max()):.2f}"


def budget(rec, cell, robot, beads):
    bp = beads[0]
    dp = skill.dense_path(bp, 0.0005)
    kf = rec.reported.frame
    on = rec.phase[kf] == 2
    idx = kf[on]
    R_true = frames.quat_to_matrix(rec.gun_quaternion)[idx]
    R_meas_src = frames.quat_to_matrix(rec.reported.quaternion[0])[on] @ rec.T_marker_tip[:3, :3]
    T_WS = np.linalg.inv(rec.T_source_work)
    out = {}
    R_raw = T_WS[:3, :3] @ R_meas_src
    out["raw"] = err(R_raw, R_true)
    s = rec.s[idx]
    grid = np.linspace(s[0], s[-1], int(np.ceil((s[-1] - s[0]) / 0.0005)) + 1)
    a = skill.BeadAssociation(0, False, np.arange(len(s)), s, 0.0, 1.0, s[0], s[-1])
    sigma = cell.process.orientation_smoothing_length / 2

    def target(R_work):
        w, tr, sp = skill.orientation_profile(R_work, a, dp, grid, sigma)
        _, tt, nn = dp.at(s)
        ang = [np.interp(s, grid, x) for x in (w, tr, sp)]
        return skill.path_frames(tt, nn) @ skill.angles_to_matrix(*ang)

    out["smooth"] = err(target(R_raw), R_true)
    tp, _, f = C.run_case(rec, cell, robot, beads)
    R_reg = tp.registration.T_work_source[:3, :3] @ R_meas_src
    out["reg"] = err(target(R_reg), R_true)
    T_dense = tp.profiles[0][2]
    # nearest dense target to each true tip position, among those whose place fits the time (closed bead)
    tree = cKDTree(T_dense[:, :3, 3])
    pt = rec.tip_position[idx]
    _, jj = tree.query(pt, k=16)
    late = (np.arange(len(pt)) >= len(pt) / 2)[:, None]
    fits = np.where(late, jj > 0.25 * len(T_dense), jj < 0.75 * len(T_dense))
    j = jj[np.arange(len(pt)), np.argmax(fits, axis=1)]
    out["skill"] = err(T_dense[j, :3, :3], R_true)
    out["program"] = f
    return out


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    profile = sys.argv[2] if len(sys.argv) > 2 else "default"
    cell = load_cell()
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    cases = C.cases(C.TRACKERS[profile](), n)
    print(f"tracker: {profile}")
    print("case | raw | smooth | reg | skill | program")
    for name, rec in cases:
        o = budget(rec, cell, robot, beads)
        f = o["program"]
        print(
            f"{name} | {fmt(o['raw'])} | {fmt(o['smooth'])} | {fmt(o['reg'])} | {fmt(o['skill'])} | "
            f"{f.orientation_rms_deg:.2f}/{f.orientation_max_deg:.2f} ax {f.axis_rms_deg:.2f}/{f.axis_max_deg:.2f}"
        )


if __name__ == "__main__":
    main()

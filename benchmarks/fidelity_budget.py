"""What the pipeline itself adds to the tracker's orientation error, stage by stage, on the shared simulated worlds.

Run: .venv/bin/python benchmarks/fidelity_budget.py [N_WORLDS] [--no-offset] [--true-positions]
(the example under world 100's field, then hp6glue.sim.worlds 0..N-1, default 20; ``--no-offset`` switches the
path-offset estimate off, to see what it does; ``--true-positions`` replaces the tracker's positions by the
true sensor positions, orientations still measured: what is left of the association's share is the method's
own, the hand's sideways wander against the CAD path, not the tracker's position error). Every case runs with the *true* registration and the true
``T_marker_tip``, so what is left is the tracker's reading (the floor) and what each stage of the pipeline adds.
Each column is the full rotation RMS (deg) over the bead samples against the simulator's truth, each stage
matched to the true samples the way ``plan.score_fidelity`` matches the program (nearest point of the target's
positions to the true tip):

  raw        the tracker's own error: measured orientation, true registration, per sample (the floor)
  smooth     raw, placed at the samples' *true* arclength, the skill's smoothing (orientation_profile)
  assoc      the skill's dense target: the same with the pipeline's association (path offset estimate included)
  waypoints  the tool path's bead waypoints interpolated as MOVL (position linear, slerp by travelled fraction)
  program    plan.score_fidelity: FK of the planned joints, MOVL-interpolated (planner spin removed)

Then the share each stage adds (in quadrature over the one before; "-" when it removes error), and the
association's share split into the samples in corners (path radius < 60 mm) and on straights.
"""

from __future__ import annotations

import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import field_cases as FC
import sim_cases as C
from hp6glue import frames, plan, skill
from hp6glue.cell import load_cell

STAGES = ("raw", "smooth", "assoc", "waypoints", "program")
CORNER_RADIUS = 0.060


def match(T_target: np.ndarray, p_true: np.ndarray) -> np.ndarray:
    """Index of the target pose nearest each true tip, on a closed bead among those whose place fits the time
    (as plan.score_fidelity does)."""
    tree = cKDTree(T_target[:, :3, 3])
    _, jj = tree.query(p_true, k=16)
    late = (np.arange(len(p_true)) >= len(p_true) / 2)[:, None]
    fits = np.where(late, jj > 0.25 * len(T_target), jj < 0.75 * len(T_target))
    return jj[np.arange(len(p_true)), np.argmax(fits, axis=1)]


def angle_err(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    return (Rotation.from_matrix(R_a).inv() * Rotation.from_matrix(R_b)).magnitude()


def dense_target(dp, grid, angles, standoff: float) -> np.ndarray:
    pts, tt, nn = dp.at(grid)
    T = np.tile(np.eye(4), (len(grid), 1, 1))
    T[:, :3, :3] = skill.path_frames(tt, nn) @ skill.angles_to_matrix(*angles)
    T[:, :3, 3] = pts + standoff * nn
    return T


def movl(T_wp: np.ndarray, step: float = 0.0005) -> np.ndarray:
    """The waypoints as MOVL: position linear, orientation slerped by the travelled fraction."""
    d = np.linalg.norm(np.diff(T_wp[:, :3, 3], axis=0), axis=1)
    n = np.maximum(1, np.ceil(d / step)).astype(int)
    seg = np.concatenate([np.repeat(np.arange(len(d)), n), [len(d) - 1]])
    u = np.concatenate([np.concatenate([np.arange(k) / k for k in n]), [1.0]])
    out = np.tile(np.eye(4), (len(seg), 1, 1))
    out[:, :3, 3] = T_wp[seg, :3, 3] * (1 - u)[:, None] + T_wp[seg + 1, :3, 3] * u[:, None]
    key = np.arange(len(T_wp), dtype=float)
    out[:, :3, :3] = Slerp(key, Rotation.from_matrix(T_wp[:, :3, :3]))(seg + u).as_matrix()
    return out


def budget(rec, cell, robot, beads) -> dict[str, np.ndarray]:
    """Per-sample full-rotation errors (rad) of each stage, and the corner mask, over one bead."""
    kf = rec.reported.frame
    on = rec.phase[kf] == 2
    idx = kf[on]
    R_true = frames.quat_to_matrix(rec.gun_quaternion)[idx]
    p_true = rec.tip_position[idx]
    T_WS = np.linalg.inv(rec.T_source_work)
    R_raw = T_WS[:3, :3] @ frames.quat_to_matrix(rec.reported.quaternion[0])[on] @ rec.T_marker_tip[:3, :3]
    tp, _prog, f = FC.run_field_case(rec, cell, robot, beads, true_registration=True)
    (info,) = tp.beads
    dp, prof, T_dense = tp.profiles[0]
    out = {"raw": angle_err(R_raw, R_true)}
    # smoothing alone: the true arclength of every sample, the skill's smoothing, on the skill's own grid
    s = rec.s[idx]
    if info.reversed:
        s = dp.length - s
    a = skill.BeadAssociation(0, False, np.arange(len(s)), s, 0.0, 1.0, float(s.min()), float(s.max()))
    keep = (s >= prof.s[0]) & (s <= prof.s[-1])
    a = dataclasses.replace(a, sample_index=np.arange(keep.sum()), s=s[keep])
    ang = skill.orientation_profile(R_raw[keep], a, dp, prof.s, cell.process.orientation_smoothing_length / 2)
    T_smooth = dense_target(dp, prof.s, ang, tp.standoff)
    for name, T in (
        ("smooth", T_smooth),
        ("assoc", T_dense),
        ("waypoints", movl(tp.T_work_tcp[info.first : info.last + 1])),
    ):
        out[name] = angle_err(T[match(T, p_true), :3, :3], R_true)
    # corners: the path's radius at each sample's true place
    j = match(T_dense, p_true)
    _, t1, _ = dp.at(np.clip(prof.s[j] + 0.002, prof.s[0], prof.s[-1]))
    _, t0, _ = dp.at(np.clip(prof.s[j] - 0.002, prof.s[0], prof.s[-1]))
    curvature = np.linalg.norm(t1 - t0, axis=1) / 0.004
    out["corner"] = curvature > 1.0 / CORNER_RADIUS
    out["program_rms"] = np.radians(f.orientation_rms_deg)
    return out


def true_positions(rec):
    """The recording with the true sensor positions where the tracker reported one (orientation as measured)."""
    rep = rec.reported
    pos = rep.position.copy()
    p_true = rec.marker_position[0][rep.frame]
    pos[0] = np.where(np.isfinite(pos[0]), p_true, np.nan)
    return dataclasses.replace(rec, reported=dataclasses.replace(rep, position=pos))


def rms_deg(x: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(np.square(x))))) if len(x) else float("nan")


def added(a: float, b: float) -> str:
    d = b**2 - a**2
    return f"{np.sqrt(d):.2f}" if d > 0 else f"-{np.sqrt(-d):.2f}"


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    n = int(args[0]) if args else 20
    cell = load_cell()
    if "--no-offset" in sys.argv:
        cell = dataclasses.replace(
            cell, process=dataclasses.replace(cell.process, estimate_path_offset=False)
        )
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    print(f"true registration; path offset estimate {'on' if cell.process.estimate_path_offset else 'off'}; "
          f"positions {'true' if '--true-positions' in sys.argv else 'measured'}\n")  # fmt: skip
    print("| case | raw | smooth | assoc | waypoints | program | added: smooth, assoc, waypoints, program "
          "| assoc added: corners / straights (share of samples in corners) | pipeline's share |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for name, rec, _text in FC.world_cases(n):
        if "--true-positions" in sys.argv:
            rec = true_positions(rec)
        o = budget(rec, cell, robot, beads)
        r = {k: rms_deg(o[k]) for k in STAGES[:-1]}
        r["program"] = float(np.degrees(o["program_rms"]))
        c = o["corner"]
        corner = added(rms_deg(o["smooth"][c]), rms_deg(o["assoc"][c]))
        straight = added(rms_deg(o["smooth"][~c]), rms_deg(o["assoc"][~c]))
        share = float(np.sqrt(max(r["program"] ** 2 - r["raw"] ** 2, 0.0)))
        rows.append((r, share))
        steps = ", ".join(added(r[a], r[b]) for a, b in itertools.pairwise(STAGES))
        print(f"| {name} | " + " | ".join(f"{r[k]:.2f}" for k in STAGES) + f" | {steps} | {corner} / {straight} "
              f"({c.mean() * 100:.0f} %) | {share:.2f} |", flush=True)  # fmt: skip
    R = rows[1:] if len(rows) > 1 else rows

    def agg(k: str) -> float:
        return float(np.sqrt(np.mean([r[k] ** 2 for r, _ in R])))

    tot = {k: agg(k) for k in STAGES}
    print(f"\nover the {len(R)} worlds (RMS of the per-case RMS): " + ", ".join(f"{k} {tot[k]:.2f}" for k in STAGES)
          + "; added: " + ", ".join(f"{b} {added(tot[a], tot[b])}" for a, b in itertools.pairwise(STAGES))
          + f"; the pipeline's share RMS {np.sqrt(np.mean([s**2 for _, s in R])):.2f}, max {max(s for _, s in R):.2f} deg")  # fmt: skip


if __name__ == "__main__":
    main()

"""Per-case fidelity table of docs/skill-and-planning.md: the example and 20 seeded random demonstrations,
scored as tests/python/test_plan_fidelity.py scores them.

Run: .venv/bin/python benchmarks/fidelity_cases.py [worlds|field|default|datasheet]   (the tracker error model)

``worlds`` (hp6glue.sim.worlds: the shared richer simulator) and ``field`` (tests/python/field_cases.py, an
independent one: static position-dependent field of several z shapes, x/y and orientation distortion, sensor
mounts up the gun body) run every case twice: with the automatic registration and with the
true one (what the pipeline itself adds to the tracker's readings).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
import field_cases as FC
import sim_cases as C
from hp6glue import plan, skill
from hp6glue.cell import load_cell


def registration_statement(reg, rec) -> tuple[str, bool]:
    """The registration's error against what it states, per part: tilt (glass-plane axes) and yaw against 3
    stated standard deviations, the source position against 3 of its; within the issue's 2 mm / 0.5 deg, or
    flagged (axis) / stated ill-conditioned (position) with the error covered. Returns (cell text, ok)."""
    xi = skill._xi(reg.T_work_source, np.linalg.inv(rec.T_source_work))
    tilt, yaw, pos = np.degrees(np.linalg.norm(xi[:2])), np.degrees(abs(xi[2])), np.linalg.norm(xi[3:]) * 1e3
    n = reg.T_work_source[:3, :3] @ np.array([0.0, 0.0, 1.0])
    s_tilt, s_yaw = np.degrees(reg.axis_uncertainty), np.degrees(np.sqrt(n @ reg.covariance[:3, :3] @ n))
    s_pos = reg.translation_uncertainty * 1e3
    rot_ok = np.hypot(tilt, yaw) <= 0.5 or (reg.flagged and tilt <= 3 * s_tilt and yaw <= 3 * s_yaw)
    pos_ok = pos <= 2.0 or (reg.position_ill_conditioned and pos <= 3 * s_pos)
    text = (f"{tilt:.2f} / {s_tilt:.2f}, {yaw:.2f} / {s_yaw:.2f}, {pos:.1f} / {s_pos:.1f}; "
            f"{'flagged' if reg.flagged else 'not flagged'}; {reg.z_structure * 1e3:.1f}")  # fmt: skip
    return text, bool(rot_ok and pos_ok)


def field_table(cell, robot, beads, which: str) -> None:
    """A richer error model: automatic registration (flagged or not) and the pipeline's own share."""
    if which == "worlds":
        print("tracker: hp6glue.sim.worlds (static, position-dependent field; shared seeded worlds)\n")
        cases = FC.world_cases()
    else:
        print("tracker: field (static, position-dependent; tests/python/field_cases.py)\n")
        cases = [(n, r, f.describe()) for n, r, f in FC.field_cases()]
    print(
        "| case | field | other checks pass | registration error / stated 1 sigma: tilt deg, yaw deg, position mm; "
        "flagged; z structure mm | within or covered | axis RMS / max deg | orientation RMS / max deg "
        "| speed RMS all / interior % | tracker alone RMS deg | true registration: orientation RMS, pipeline's "
        "share deg |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    F, added = [], []
    for name, rec, text in cases:
        tp, prog, f = FC.run_field_case(rec, cell, robot, beads)
        _, _, ft = FC.run_field_case(rec, cell, robot, beads, true_registration=True)
        floor = C.tracker_orientation_rms_deg(rec)
        share = float(np.sqrt(max(ft.orientation_rms_deg**2 - floor**2, 0.0)))
        reg = tp.registration
        others = not [c for c in prog.failures if c.name != "registration"]  # collisions not run here
        stated, ok = registration_statement(reg, rec)
        F.append((name, f, reg, ok))
        added.append(share)
        print(
            f"| {name} | {text} | {'yes' if others else 'NO'} | {stated} | {'yes' if ok else 'NO'} | "
            f"{f.axis_rms_deg:.2f} / {f.axis_max_deg:.2f} | "
            f"{f.orientation_rms_deg:.2f} / {f.orientation_max_deg:.2f} | {f.speed_rms_pct:.1f} / "
            f"{f.speed_rms_interior_pct:.1f} | {floor:.2f} | {ft.orientation_rms_deg:.2f}, {share:.2f} |",
            flush=True,
        )
    R = [f for n, f, _, _ in F if not n.startswith("example")]

    def rms(k: str) -> float:
        return float(np.sqrt(np.mean([getattr(f, k) ** 2 for f in R])))

    print(
        f"\nover the 20: axis RMS {rms('axis_rms_deg'):.2f} (per case max {max(f.axis_rms_deg for f in R):.2f}), "
        f"max {max(f.axis_max_deg for f in R):.2f} deg; orientation RMS {rms('orientation_rms_deg'):.2f} (per case "
        f"max {max(f.orientation_rms_deg for f in R):.2f}) deg; speed RMS all {rms('speed_rms_pct'):.2f} % (per "
        f"case max {max(f.speed_rms_pct for f in R):.2f}), interior {rms('speed_rms_interior_pct'):.2f} %; "
        f"registration within 2 mm / 0.5 deg, or flagged with its error covered (3 sigma): "
        f"{sum(ok for *_, ok in F)}/{len(F)}, flagged {sum(r.flagged for _, _, r, _ in F)}/{len(F)}; "
        f"nozzle axis of the unflagged: RMS worst "
        f"{max([f.axis_rms_deg for _, f, r, _ in F if not r.flagged], default=float('nan')):.2f} deg; the "
        f"pipeline's share (true registration) RMS {np.sqrt(np.mean(np.square(added))):.2f}, max {max(added):.2f} deg"
    )


def main() -> None:
    profile = sys.argv[1] if len(sys.argv) > 1 else "worlds"
    cell = load_cell()
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    if profile in ("field", "worlds"):
        field_table(cell, robot, beads, profile)
        return
    print(f"tracker: {profile}\n")
    print(
        "| case | passed | waypoints | position max mm | tracker alone RMS deg | orientation RMS / max deg "
        "| axis RMS / max deg | speed RMS all / interior % | registration mm / deg | registration mm vs raw truth |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    F = []
    for name, rec in C.cases(C.TRACKERS[profile]()):
        tp, prog, f = C.run_case(rec, cell, robot, beads)
        floor = C.tracker_orientation_rms_deg(rec)
        raw_mm = C.pose_error(tp.registration.T_work_source, np.linalg.inv(rec.T_source_work))[0] * 1e3
        if name.startswith("random"):
            F.append((f, floor))
        print(
            f"| {name} | {'yes' if not prog.failures else 'NO'} | {len(tp)} | {f.position_max_mm:.3f} | {floor:.2f} | "
            f"{f.orientation_rms_deg:.2f} / {f.orientation_max_deg:.2f} | {f.axis_rms_deg:.2f} / "
            f"{f.axis_max_deg:.2f} | {f.speed_rms_pct:.1f} / {f.speed_rms_interior_pct:.1f} | "
            f"{f.registration_mm:.2f} / {f.registration_deg:.3f} | {raw_mm:.2f} |"
        )

    def rms(k: str) -> float:
        return float(np.sqrt(np.mean([getattr(f, k) ** 2 for f, _ in F])))

    def worst(k: str) -> float:
        return max(getattr(f, k) for f, _ in F)

    added = max(np.sqrt(max(f.orientation_rms_deg**2 - fl**2, 0.0)) for f, fl in F)
    print(
        f"\nover the 20: position max {worst('position_max_mm'):.3f} mm; orientation RMS {rms('orientation_rms_deg'):.2f} "
        f"(per case max {worst('orientation_rms_deg'):.2f}), max {worst('orientation_max_deg'):.2f} deg; axis RMS "
        f"{rms('axis_rms_deg'):.2f}, max {worst('axis_max_deg'):.2f} deg; speed RMS all {rms('speed_rms_pct'):.2f} % "
        f"(per case max {worst('speed_rms_pct'):.2f}), interior {rms('speed_rms_interior_pct'):.2f} % (per case max "
        f"{worst('speed_rms_interior_pct'):.2f}); registration max {worst('registration_mm'):.2f} mm / "
        f"{worst('registration_deg'):.3f} deg; the pipeline's share of the orientation RMS (in quadrature over the "
        f"tracker alone) at most {added:.2f} deg"
    )


if __name__ == "__main__":
    main()

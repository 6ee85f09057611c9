"""The automatic registration alone against what it states, on the shared worlds (the example and worlds 0-19)
and on field_cases.py's independent plane-wave fields (the example and random 0-19): ~1 s per case.

Run: .venv/bin/python benchmarks/fidelity_registration.py [worlds|field]

Per case: the error of ``T_work_source`` against the raw truth split into the tilt about the glass-plane axes
(what tilts the nozzle axis), the yaw about the normal and the source position, each with the stated standard
deviation (axis uncertainty; the covariance about the source's z; translation uncertainty), whether it is
flagged (the program's registration check fails) and stated ill-conditioned in position, the z-model spread
(each model's tilt against the chosen one) and the residual structure. "ok": within 2 mm / 0.5 deg, or flagged
(axis) / stated ill-conditioned (position) with the error within 3 stated standard deviations.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import field_cases as FC
import sim_cases as C
from fidelity_cases import registration_statement
from hp6glue import skill
from hp6glue.cell import load_cell
from hp6glue.skill.model import FLAG_SIGMAS


def main() -> None:
    which = sys.argv[1] if len(sys.argv) > 1 else "worlds"
    cell = load_cell()
    paths = [skill.dense_path(b, 0.0005, bead=i) for i, b in enumerate(C.example_beads())]
    if which == "field":
        cases = [(n, r, f.z_shape) for n, r, f in FC.field_cases()]
    else:
        cases = FC.world_cases()
    print(f"registration alone, {which}\n")
    print("| case | field | error / stated 1 sigma: tilt deg, yaw deg, position mm; flagged; z structure mm "
          "| z models' tilt vs chosen deg | ok | s |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    n_ok = n_flag = 0
    for name, rec, text in cases:
        t0 = time.process_time()
        t, p, _R, ps = skill._demo_arrays(C.demo_of(rec), rec.T_marker_tip)
        reg = skill.register_demonstration(
            t, p, paths, p_sensor=ps, standoff=cell.process.demo_standoff,
            axis_tol=cell.process.registration_axis_tol,
        )  # fmt: skip
        stated, ok = registration_statement(reg, rec)
        n_ok += ok
        n_flag += reg.flagged
        models = " ".join(f"{m['tilt_deg']:+.2f}" for m in reg.z_models)
        print(f"| {name} | {text} | {stated} | {models} | {'yes' if ok else 'NO'} | "
              f"{time.process_time() - t0:.1f} |", flush=True)  # fmt: skip
    tol = math.degrees(cell.process.registration_axis_tol)
    print(f"\n{n_ok}/{len(cases)} within or covered, {n_flag}/{len(cases)} flagged "
          f"(beyond {FLAG_SIGMAS:g} sigma; bound {tol:.2f} deg)")  # fmt: skip


if __name__ == "__main__":
    main()

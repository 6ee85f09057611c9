"""Fidelity against the simulator's ground truth on 20 seeded random demonstrations (different skills, speeds,
tracker placements), on the example window: demonstration -> tool path -> planned program, FK of the program's
joints interpolated as MOVL, scored by :func:`hp6glue.plan.score_fidelity`.

Two tracker error models (docs/capture.md gives their sources):
- the default (the LIBERTY's datasheet orientation accuracy, the paper's 60 mm z error): the issue's targets,
  per case and over the 20;
- ``TrackerModel.distorted()`` (five times the slow orientation error, the FASTRAK study's level): the tracker
  alone then exceeds 1 deg RMS in some cases, so what is asserted is what the pipeline adds to it and bounds
  on the nozzle axis (docs/skill-and-planning.md gives the figures and why the corners suffer).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from hp6glue import plan, skill
from hp6glue.capture import simulate as sim
from hp6glue.cell import load_cell

sys.path.insert(0, str(Path(__file__).parent))
import sim_cases as C

SEEDS = range(20)
TRACKERS = {"default": sim.TrackerModel, "distorted": sim.TrackerModel.distorted}


@pytest.fixture(scope="module")
def setup():
    cell = load_cell()
    return cell, plan.robot_for_cell(cell), C.example_beads()


@pytest.fixture(scope="module", params=sorted(TRACKERS))
def scores(request, setup):
    cell, robot, beads = setup
    out = {}
    for seed in SEEDS:
        rec = C.random_case(seed, tracker=TRACKERS[request.param]())
        tp = skill.transfer_skill(C.demo_of(rec), beads, cell, calibration=C.Calib(rec.T_marker_tip))
        prog = plan.plan_program(tp, cell, robot=robot, check_collisions=False)
        f = plan.score_fidelity(
            prog,
            *C.truth_arrays(rec),
            T_work_source_true=C.biased_truth(rec),
            robot=robot,
            true_path_work=sim.bead_line(rec),
        )
        out[seed] = (prog, f, C.tracker_orientation_rms_deg(rec))
    return request.param, out


def test_random_demonstrations(scores):
    tracker, out = scores
    for seed, (prog, f, floor) in out.items():
        where = f"{tracker} tracker, seed {seed}: {f}"
        assert prog.passed, where + "\n" + "\n".join(map(str, prog.failures[:5]))
        assert f.position_max_mm <= 0.5, where
        assert f.registration_mm <= 2.0 and f.registration_deg <= 0.5, where
        if tracker == "default":
            assert f.orientation_rms_deg <= 1.0 and f.orientation_max_deg <= 3.0, where
            assert f.speed_rms_pct <= 5.0, where
            assert floor < 0.3, where  # the default tracker is what the docstring says
        else:
            assert floor > 0.8, where
            assert f.axis_rms_deg <= 1.1 and f.axis_max_deg <= 3.0, where
            # the drift moves the tip along the path over time, which reads as speed
            assert f.speed_rms_interior_pct <= 6.5 and f.speed_rms_pct <= 9.0, where
            # the pipeline's own share, in quadrature over the tracker's error
            assert np.sqrt(max(f.orientation_rms_deg**2 - floor**2, 0.0)) <= 1.0, where


def test_aggregate(scores):
    tracker, out = scores
    F = [f for _, f, _ in out.values()]
    pos = max(f.position_max_mm for f in F)
    ax = np.sqrt(np.mean([f.axis_rms_deg**2 for f in F]))
    ori = np.sqrt(np.mean([f.orientation_rms_deg**2 for f in F]))
    spd = np.sqrt(np.mean([f.speed_rms_interior_pct**2 for f in F]))
    reg_mm = max(f.registration_mm for f in F)
    reg_deg = max(f.registration_deg for f in F)
    assert pos <= 0.5 and spd <= 4.5 and reg_mm <= 2.0 and reg_deg <= 0.5
    if tracker == "default":
        assert ori <= 0.75 and ax <= 0.5
    else:
        assert ori <= 1.25 and ax <= 0.9

"""Fidelity against the simulator's ground truth, on a few of the shared worlds: what catches a regression.

The example and worlds 0-3 (the four sensor mounts, three z shapes) of hp6glue.sim.worlds (a static field over
the sensor's position, z error of several shapes up to 55 mm, x/y distortion up to 4 mm, orientation
distortion 0.2-1 deg RMS, datasheet white noise; docs/sim.md), on the example window: demonstration -> tool
path -> planned program, FK of the program's joints interpolated as MOVL, scored by
:func:`hp6glue.plan.score_fidelity`. No field calibration: every case runs with the automatic registration and
with the true registration (what the pipeline adds to the tracker's readings).

The evidence for the issue's bounds is the 20-world sweep, a benchmark: benchmarks/fidelity_cases.py worlds,
fidelity_budget.py (the pipeline's share stage by stage) and fidelity_calibrated.py (with a field
calibration), their figures in docs/skill-and-planning.md and docs/sim.md. The bounds here are those figures
on these five cases with a margin, tight enough that undoing a fix fails them.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from hp6glue import plan, sim, skill
from hp6glue.cell import load_cell

sys.path.insert(0, str(Path(__file__).parent))
import field_cases as FC
import sim_cases as C

N_WORLDS = 4
NAMES = ["example"] + [f"world {i}" for i in range(N_WORLDS)]


@pytest.fixture(scope="module")
def scores():
    cell = load_cell()
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    out = {}
    for key, (_name, rec, _text) in zip(NAMES, FC.world_cases(N_WORLDS), strict=True):
        tp, prog, f = FC.run_field_case(rec, cell, robot, beads)
        _, prog_t, f_t = FC.run_field_case(rec, cell, robot, beads, true_registration=True)
        out[key] = (tp, prog, f, prog_t, f_t, C.tracker_orientation_rms_deg(rec))
    return out


def pipeline_share(f, floor):
    """What the pipeline adds to the tracker's own orientation error, in quadrature (deg)."""
    return float(np.sqrt(max(f.orientation_rms_deg**2 - floor**2, 0.0)))


@pytest.mark.parametrize("case", NAMES)
def test_world_demonstration(scores, case):
    tp, prog, f, prog_t, f_t, floor = scores[case]
    # every check but the registration's passes; that one fails exactly when the registration is flagged
    # (collisions are not run here: run_field_case switches them off, so they are "not run", not passed)
    assert not [c for c in prog.failures if c.name != "registration"], prog.failures[:5]
    (reg_check,) = [c for c in prog.checks if c.name == "registration"]
    assert reg_check.passed == (not tp.registration.flagged)
    assert not prog_t.failures, prog_t.failures[:5]
    assert f.position_max_mm <= 0.5 and f_t.position_max_mm <= 0.5, (f, f_t)
    # speed is the progress along the path: inside the beads it is close whatever the registration
    assert f.speed_rms_interior_pct <= 2.0 and f.speed_rms_pct <= 8.0, f
    # what the pipeline adds to the tracker's readings (true registration), in quadrature: measured 0.28-0.59
    # deg on these cases (the issue asks 0.3 deg RMS: not met, the corners; docs/skill-and-planning.md)
    assert pipeline_share(f_t, floor) <= 0.8, (f_t, floor)
    reg = tp.registration
    if not reg.flagged:
        # a registration that is not flagged keeps the nozzle axis near the bounds (1 deg RMS, 3 deg max)
        assert f.axis_rms_deg <= 1.2 and f.axis_max_deg <= 3.5, (f, reg.describe())
    else:
        # a flagged one moves the axis by about its own error, which its statement names
        assert f.axis_rms_deg <= f.registration_deg + 1.0, (f, reg.describe())


def test_aggregate(scores):
    F = [scores[k][2] for k in NAMES[1:]]
    Ft = [(scores[k][4], scores[k][5]) for k in NAMES[1:]]
    regs = [scores[k][0] for k in NAMES]

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))

    # measured on worlds 0-3 (benchmarks/fidelity_cases.py worlds): axis 0.75, rotation 0.88 deg RMS, speed
    # 3.6 % (interior 0.8 %), the pipeline's share 0.40 deg (0.59 with the former waypoint tolerance and the
    # open-ended path offset: this bound fails if either comes back)
    assert rms([f.axis_rms_deg for f in F]) <= 0.9
    assert rms([f.orientation_rms_deg for f in F]) <= 1.0
    assert rms([f.speed_rms_pct for f in F]) <= 4.5  # the bound without a calibration: 5 %
    assert rms([f.speed_rms_interior_pct for f in F]) <= 1.2
    assert rms([pipeline_share(f, fl) for f, fl in Ft]) <= 0.5
    # the registration meets 2 mm / 0.5 deg or is flagged or covered by its stated uncertainty (world 0 is
    # not: 0.61 deg off, 0.17 deg stated, docs)
    ok = [FC.registration_within_statement(tp, scores[k][2]) for k, tp in zip(NAMES, regs, strict=True)]
    assert sum(ok) >= len(ok) - 1, [k for k, o in zip(NAMES, ok, strict=True) if not o]
    # and it is flagged where its error would tilt the nozzle axis by more than 1 deg
    for k, tp in zip(NAMES, regs, strict=True):
        if scores[k][2].registration_deg > 1.0:
            assert tp.registration.flagged, (k, tp.registration.describe())


def test_path_offset_of_a_closed_bead_is_periodic():
    """A closed bead ends where it starts: the offset estimate is one periodic spline, so a constant offset is
    recovered at both ends (open-ended, its component along the path past the last corner was extrapolated)."""
    bp = C.example_beads()[0]
    dp = skill.dense_path(bp, 0.0005)
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0.0, dp.length, 6000))
    _, tt, nn = dp.at(s)
    side = np.cross(nn, tt)
    c0 = np.array([0.0015, -0.001, 0.0])
    lateral = side @ c0 + rng.normal(0, 0.001, len(s))
    ends = (s < 0.05) | (s > dp.length - 0.05)
    off, _ = skill.estimate_path_offset(s, lateral, side, period=dp.length)
    err = np.linalg.norm((off - c0)[:, :2], axis=1)
    # measured 0.5 mm at the ends (1 mm noise per sample, the prior pulls the unseen components toward 0)
    assert err[ends].max() < 0.0008 and np.linalg.norm(off[0] - off[-1]) < 0.0001, err[ends].max()
    off_open, _ = skill.estimate_path_offset(s, lateral, side)  # the former fit: 1.5 mm, 1.2 mm jump
    assert np.linalg.norm((off_open - c0)[:, :2], axis=1)[ends].max() > 2 * err[ends].max()


def test_speed_is_the_progress_along_the_path_not_the_tip_speed():
    """With a shaky hand (sideways tremor of several mm) the tip's 3D speed exceeds the progress along the
    path; the skill's speed is that progress, unbiased."""
    cell = load_cell()
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    bp = beads[0]
    shaky = sim.simulate_demonstration(
        bp.points,
        bp.normals,
        closed=bp.closed,
        skill=sim.SkillModel(lateral_wander=0.006),
        tracker=FC.noise_only(),
        seed=5,
    )
    cal = C.Calib(shaky.T_marker_tip, T_work_source=np.linalg.inv(shaky.T_source_work))
    tp = skill.transfer_skill(C.demo_of(shaky), beads, cell, calibration=cal)
    prog = plan.plan_program(tp, cell, robot=robot, check_collisions=False)
    p, R, _v, on = C.truth_arrays(shaky)
    f_progress = plan.score_fidelity(prog, p, R, C.progress_speed(shaky), on, robot=robot)
    f_tip = plan.score_fidelity(prog, p, R, shaky.tcp_speed, on, robot=robot)
    assert f_progress.speed_rms_interior_pct <= 2.0, f_progress
    assert f_tip.speed_rms_interior_pct > f_progress.speed_rms_interior_pct + 1.0, (f_tip, f_progress)


def test_tilt_error_estimate_stays_off_by_default_and_still_stands_down_for_an_unsteady_hand():
    """The tracker tilt estimate (skill.estimate_tilt_error) is off by default (it reads a z model's misfit as
    tilt under a field); switched on, it still refuses a hand whose own height changes dominate."""
    cell = load_cell()
    assert not cell.process.estimate_tilt_error
    on = dataclasses.replace(cell, process=dataclasses.replace(cell.process, estimate_tilt_error=True))
    robot = plan.robot_for_cell(cell)
    beads = C.example_beads()
    bp = beads[0]
    shaky = sim.simulate_demonstration(
        bp.points, bp.normals, closed=bp.closed, skill=sim.SkillModel(height_wander=0.004), seed=2
    )
    tp, _, _ = C.run_case(shaky, on, robot, beads)
    assert any("tilt error not removed" in n for n in tp.notes), tp.notes
    tp_off, _, _ = C.run_case(shaky, cell, robot, beads)
    assert not any("tilt error" in n for n in tp_off.notes), tp_off.notes

"""The must-show of issue 17: a demonstration recorded with trigger events gives bead start/end within 2 mm of the
true trigger positions in `run` -- in one of the shared worlds (a static field, the sensor 280 mm up the gun), with
the cell's robot-measured field calibration; without it, summary.json states an uncertainty that covers the error.
benchmarks/bench_trigger.py runs the wider sweep (docs/recording.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import trigger_cases as TC
from hp6glue.cad import read_bead_path
from hp6glue.calibrate.tracker_plan import load_poses, plan_tracker_calibration
from hp6glue.cell import load_cell
from hp6glue.sim import draw_world


@pytest.fixture(scope="module")
def cell():
    return load_cell(None)


@pytest.fixture(scope="module")
def bead(cell):
    wp = cell.workpiece
    return read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)[0]


def test_trigger_bead_ends_in_run_within_2_mm_with_the_field_calibration(cell, bead, tmp_path):
    r = plan_tracker_calibration(cell, tmp_path / "plan", n_poses=120)
    w = draw_world(2, bead.points)
    assert w.mount == "up the body"  # the longest lever: orientation error moves the tip the most
    fcal = TC.field_calibration(w, cell, r["job"], load_poses(r["poses"]), tmp_path / "tracker-cal.json")
    res = {
        x.calibrated: x for x in TC.trigger_case(cell, bead, 2, 2.0, 1.5, tmp_path / "case", field_cal=fcal)
    }
    for x in res.values():
        print(f"world 2, {'with' if x.calibrated else 'without'} the field calibration: bead start, end "
              f"{x.error[0] * 1e3:.2f}, {x.error[1] * 1e3:.2f} mm from the true trigger positions "
              f"(stated +- {x.uncertainty * 1e3:.2f} mm)")  # fmt: skip
    cal, plain = res[True], res[False]
    assert cal.error.max() < 0.002, f"bead start/end {cal.error * 1e3} mm from the trigger positions"
    assert "field calibration" in cal.basis and cal.uncertainty < 0.001
    # without it the tracker's error along the path moves the ends, and summary.json says by how much
    assert "no tracker field calibration" in plain.basis
    assert plain.error.max() < 3 * plain.uncertainty
    assert plain.error.max() > cal.error.max()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trigger_instant_is_read_between_samples_and_not_from_the_running_maximum(seed):
    """A slow gun (15 mm/s) whose tip jitters 0.6 mm RMS along the path (the datasheet's orientation noise
    through a 160 mm lever), a trigger instant between two samples: the bead starts and ends within 0.2 mm of
    the progress there (the monotone arclength's next sample runs ~1 mm ahead)."""
    import numpy as np

    from hp6glue.skill import bead_span_from_trigger
    from hp6glue.skill.model import BeadAssociation

    rng = np.random.default_rng(seed)
    t = np.arange(2400) / 240.0
    s_true = 0.015 * t
    s_raw = s_true + rng.normal(0, 0.0006, len(t))
    a = BeadAssociation(0, False, np.arange(len(t)), np.maximum.accumulate(s_raw), 0.0, t[-1], 0.0, s_raw.max(),
                        (), s_raw)  # fmt: skip
    on, off = 2.0 + 0.4 / 240, 8.0 + 0.7 / 240
    (b,) = bead_span_from_trigger([a], t, [(on, True), (off, False)], 0.15, -0.1)
    want = 0.015 * np.array([on + 0.15, off + 0.1])
    assert abs(b.t_start - (on + 0.15)) < 1e-9 and abs(b.t_end - (off + 0.1)) < 1e-9
    assert np.abs(np.array([b.s_start, b.s_end]) - want).max() < 0.0002

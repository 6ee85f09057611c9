"""The must-show of issue 17: a demonstration recorded with trigger events gives bead start/end within 2 mm of the
true trigger positions in `run` -- in one of the shared worlds (a static field, the sensor 280 mm up the gun), with
the cell's robot-measured field calibration; without it, summary.json states an uncertainty that covers the error.
benchmarks/bench_trigger.py runs the wider sweep (docs/recording.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import trigger_cases as TC  # noqa: E402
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
    res = {x.calibrated: x for x in TC.trigger_case(cell, bead, 2, 2.0, 1.5, tmp_path / "case", field_cal=fcal)}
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

"""Run the bundled example from Python, stage by stage, through the public API.

What it shows: the data flow of ``hp6glue run`` as calls a program can make, each stage taking the previous
stage's plain data object:

    load_cell          cell TOML -> Cell (SI, the bundled example cell)
    read_bead_path     the window's DXF + glass mesh -> [BeadPath] (positions from the CAD)
    read_recording     a LIBERTY recording -> [Demonstration] (orientations and speed from the worker)
    FieldCalibration   the robot-measured tracker field: every sample corrected, the source pose and its
                       uncertainty (hp6glue calibrate tracker plan|solve)
    transfer_skill     Demonstration + BeadPath + Cell -> ToolPath (registration, association, profiles)
    plan_program       ToolPath + Cell -> RobotProgram (IK and every check: reach, limits, speeds, collisions)
    save_program       RobotProgram -> INFORM job (.JBI), only when every check passed

The example ships no recording, so the inputs are simulated first as ``hp6glue demo`` does
(``pipeline.prepare_demo_inputs``): a pivot calibration, a robot calibration run through a tracker field, solved
into tracker-cal.json, and a worker's demonstration on the example window, written as LIBERTY binary
recordings, as the tracker would have written them; with real recordings, start at ``read_recording``. Without
the field calibration the automatic registration cannot know the tilt of the source to the 0.5 deg the nozzle
axis allows (a tilt and a z error that varies across the glass look alike), and the program's ``registration``
check fails (docs/skill-and-planning.md).

Usage: ``python examples/run_from_python.py [OUT_DIR]`` (default: a temporary folder). Exit 0 when the job
was written, 1 when a check failed (the failures are printed), 2 for bad input.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from hp6glue import InputError, ValidationError, plan, skill
from hp6glue.cad import read_bead_path
from hp6glue.calibrate import Calibration
from hp6glue.calibrate.tracker import FieldCalibration
from hp6glue.capture import read_recording
from hp6glue.cell import load_cell
from hp6glue.inform import save_program
from hp6glue.pipeline import prepare_demo_inputs


def main(out_dir: Path) -> int:
    cell = load_cell()  # the bundled example cell (data/cells/example.toml)
    wp = cell.workpiece
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    print(f"cell {cell.name!r}: {len(beads)} bead(s), {beads[0].length * 1e3:.0f} mm long")

    # The inputs, simulated: the tip calibration, the robot-measured tracker field and a demonstration.
    inputs = prepare_demo_inputs(out_dir, seed=1)
    recording = inputs["recording"]
    demo = read_recording(recording)[0]
    print(f"recording {recording.name}: {len(demo.t)} samples at {demo.rate_hz:g} Hz")
    field = FieldCalibration.load(inputs["field_calibration"])
    demo, _outside = field.correct_demonstration(demo)  # every sample, before anything else

    tool_path = skill.transfer_skill(  # the registration refines the pose within the field calibration's
        demo,
        beads,
        cell,
        Calibration.load(inputs["calibration"]),
        registration_prior=field.registration_prior(cell),
    )
    program = plan.plan_program(tool_path, cell, robot=plan.robot_for_cell(cell))
    for name in dict.fromkeys(c.name for c in program.checks):  # one line per kind of check
        same = [c for c in program.checks if c.name == name]
        failed = [c for c in same if c.failed]
        verdict = f"{len(failed)} failed, first: {failed[0]}" if failed else "ok"
        print(f"  {name}: {len(same)} checked, {verdict}")
    try:
        # every file written: the parts (above the controller's points per job), then the main job
        files = save_program(program, out_dir / f"{cell.controller.job_name}.JBI")
    except ValidationError as exc:
        print(f"not written: {exc}")
        return 1
    jobs = [p.name for p in files]
    speed = program.speed[np.isfinite(program.speed)]
    print(
        f"wrote {', '.join(jobs)} in {out_dir}: {len(program)} points, TCP speed up to {speed.max() * 1e3:.0f} mm/s"
    )
    return 0


if __name__ == "__main__":
    try:
        if len(sys.argv) > 1:
            target = Path(sys.argv[1])
            target.mkdir(parents=True, exist_ok=True)
            sys.exit(main(target))
        with tempfile.TemporaryDirectory() as tmp:
            sys.exit(main(Path(tmp)))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)

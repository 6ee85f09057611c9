"""Run the bundled example from Python, stage by stage, through the public API.

What it shows: the data flow of ``hp6glue run`` as calls a program can make, each stage taking the previous
stage's plain data object:

    load_cell          cell TOML -> Cell (SI, the bundled example cell)
    read_bead_path     the window's DXF + glass mesh -> [BeadPath] (positions from the CAD)
    read_recording     a LIBERTY recording -> [Demonstration] (orientations and speed from the worker)
    transfer_skill     Demonstration + BeadPath + Cell -> ToolPath (registration, association, profiles)
    plan_program       ToolPath + Cell -> RobotProgram (IK and every check: reach, limits, speeds, collisions)
    save_program       RobotProgram -> INFORM job (.JBI), only when every check passed

The example ships no recording, so a worker's demonstration on the example window is simulated first
(``hp6glue.sim``) and written as a LIBERTY binary recording, as the tracker would have written it; with a real
recording, start at ``read_recording``.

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
from hp6glue.capture import read_recording
from hp6glue.cell import load_cell
from hp6glue.inform import save_program
from hp6glue.sim import default_T_source_work, simulate_demonstration


def main(out_dir: Path) -> int:
    cell = load_cell()  # the bundled example cell (data/cells/example.toml)
    wp = cell.workpiece
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    print(f"cell {cell.name!r}: {len(beads)} bead(s), {beads[0].length * 1e3:.0f} mm long")

    # A worker's demonstration, simulated on the first bead; the gun's sensor sits where the cell says.
    bead = beads[0]
    sim = simulate_demonstration(
        bead.points, bead.normals, closed=bead.closed, seed=1,
        T_source_work=default_T_source_work(), T_marker_tip=cell.tracker.T_marker_tip,
    )  # fmt: skip
    recording = sim.write(out_dir, formats=("bin",), stem="demonstration")["bin"]
    demo = read_recording(recording)[0]
    print(f"recording {recording.name}: {len(demo.t)} samples at {demo.rate_hz:g} Hz")

    tool_path = skill.transfer_skill(demo, beads, cell)  # automatic registration: no calibration file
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

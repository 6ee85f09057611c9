"""Composes the stages for ``hp6glue demo``, ``run``, ``validate`` and ``view``; no stage logic of its own.

capture (Demonstration) -> calibrate -> cad (BeadPath) -> skill (ToolPath) -> plan (RobotProgram)
-> inform (job files, :mod:`hp6glue.outputs`) -> report data (:mod:`hp6glue.report.compose`, the 3D view of
:mod:`hp6glue.report.cell_view`) -> report.html and summary.json (:mod:`hp6glue.outputs`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .calibrate import Calibration
from .errors import InputError, ValidationError
from .fidelity import Fidelity
from .outputs import Outcome, require_file, save_registration, write_outputs, write_program_job
from .report import ReportData
from .report.cell_view import cell_scene, robot_scene
from .report.compose import build_report, demonstration_angles, field_plots, now, validation_plots_and_scene

if TYPE_CHECKING:
    from .capture import Demonstration
    from .cell import Cell
    from .plan import RobotProgram
    from .robot import Robot
    from .skill import ToolPath

__all__ = [
    "DEMO_STAGES",
    "RUN_STAGES",
    "Outcome",
    "Progress",
    "demonstration_angles",
    "now",
    "prepare_demo_inputs",
    "robot_scene",
    "run_demo",
    "run_pipeline",
    "validate_job",
    "validation_plots_and_scene",
    "view_cell",
]

log = logging.getLogger("hp6glue.pipeline")


# ---------------------------------------------------------------------------------------------- progress
class Progress:
    """Stage-by-stage progress on stderr (tqdm), silent when stderr is not a terminal or when quiet."""

    def __init__(self, stages: Sequence[str], enabled: bool | None = None) -> None:
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.timings: dict[str, float] = {}  # wall time (s) per stage, for summary.json and benchmarks
        self._bar = None
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=len(stages), unit="stage", leave=False, file=sys.stderr)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        log.debug("stage: %s", name)
        if self._bar is not None:
            self._bar.set_description(name)
        t0 = time.perf_counter()
        yield
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# ---------------------------------------------------------------------------------------------- validate, view
def validate_job(*args: Any, **kwargs: Any) -> Outcome:
    """:func:`hp6glue.validate.validate_job` (the validate stage lives in :mod:`hp6glue.validate`)."""
    from .validate import validate_job as _validate

    return _validate(*args, **kwargs)


def place_job_positions(job: Any, cell: Any, robot: Any, notes: list[str] | None = None) -> tuple | None:
    """The job's robot positions solved in the cell as ``(q (K, 6), found (K,), labels, T_base_tcp (K, 4, 4))``,
    None when none can be placed (:func:`hp6glue.validate.place_job_positions`, for callers of this form);
    ``notes`` gets a line when some cannot be placed."""
    from .validate import place_job_positions as place

    placed = place(job, cell, robot)
    if notes is not None and placed.unplaced:
        notes.append(f"{len(placed.unplaced)} position(s) of the job cannot be placed in this cell")
    if not placed.labels:
        return None
    return placed.q, placed.found, placed.labels, placed.T_base_tcp


def view_cell(
    cell_path: str | os.PathLike[str] | None,
    out: Path,
    *,
    dxf: str | None = None,
    mesh: str | None = None,
    job: str | os.PathLike[str] | None = None,
) -> Path:
    """Write the 3D view of a cell to ``out``: the robot at home, or posed at a job's positions (those the
    cell can place: RECTAN in its user frame or the base frame), the glass and the bead path."""
    from .cad import read_bead_path
    from .cell import load_cell
    from .report import write_report

    if cell_path is not None:
        require_file(cell_path, "cell file")
    cell = load_cell(cell_path)
    dxf_path = dxf or cell.workpiece.dxf
    mesh_path = mesh or cell.workpiece.mesh
    beads = []
    notes = []
    if dxf_path is not None or mesh_path is not None:
        paths = read_bead_path(
            dxf=dxf_path,
            mesh=mesh_path,
            layer=cell.workpiece.bead_layer,
            mesh_units=cell.workpiece.mesh_unit_m,
        )
        beads = [p.points for p in paths]
    else:
        notes.append("the cell names no DXF or glass mesh: no bead path shown")
    q, labels, title = None, ["home"], f"Cell {cell.name}"
    if job is not None:
        from .inform import parse_job
        from .plan import robot_for_cell
        from .validate import place_job_positions

        parsed = parse_job(require_file(job, "job file"))
        placed = place_job_positions(parsed, cell, robot_for_cell(cell), any_tool=True)
        title = f"Job {parsed.name} in cell {cell.name}"
        if placed.unplaced:
            notes.append(f"{len(placed.unplaced)} position(s) of the job cannot be placed in this cell")
        if not placed.found.any():
            notes.append(
                "no position of the job can be placed and reached in this cell: the robot is shown at home"
            )
        else:
            found = placed.found
            q, labels = placed.q[found], [lb for lb, ok in zip(placed.labels, found, strict=True) if ok]
            if not found.all():
                notes.append(f"{int((~found).sum())} position(s) unreachable with their RCONF are not shown")
    scene = cell_scene(cell, q, labels, beads_work=beads, glass_mesh=mesh_path)
    return write_report(ReportData(title, notes=notes, scene=scene), out, view_only=True)


# ---------------------------------------------------------------------------------------------- run
RUN_STAGES = ("cell", "recording", "CAD path", "skill transfer", "planning", "job", "report")


DEMO_STAGES = ("simulate inputs", *RUN_STAGES)


def _read_in_units(path: Path, override: str | None, expected: str | None) -> list:
    """The recording, its positions in ``override``, else checked against the cell's ``expected`` unit."""
    from .capture import read_recording

    if override is not None:
        return read_recording(path, units=override)
    demos = read_recording(path)
    if expected is None or demos[0].units == expected:
        return demos
    if demos[0].units_method == "declared":
        raise InputError(
            f"the recording declares its positions in {demos[0].units} ({demos[0].units_reason}) but the cell's "
            f"[tracker] units is {expected!r}: correct the cell, or pass --units to read it in another unit",
            path=path,
        )
    return read_recording(path, units=expected)


def _with_pivot_file(cell: Any) -> Any:
    """The cell with ``[tracker] pivot`` (a calibration JSON from ``calibrate pivot``) giving T_marker_tip."""
    import dataclasses

    from .calibrate import Calibration

    if cell.tracker.pivot is None:
        return cell
    T = Calibration.load(cell.tracker.pivot).T_marker_tip
    if T is None:
        raise InputError(
            "has no tip offset (T_marker_tip): run 'hp6glue calibrate pivot'", path=cell.tracker.pivot
        )
    return cell.replace(tracker=dataclasses.replace(cell.tracker, T_marker_tip=T))


def _cell_and_calibration(
    cell_path: str | os.PathLike[str] | None,
    calibration: str | os.PathLike[str] | None,
    field_calibration: str | os.PathLike[str] | None,
) -> tuple[Cell, Robot, Calibration | None, Any]:
    """The cell (its pivot file's tip offset, then the calibration's, which wins; the field calibration
    given overrides the cell's), its robot, the calibration given and its T_work_source (or None)."""
    from . import plan
    from .cell import load_cell

    cell = _with_pivot_file(load_cell(cell_path))  # before --calibration, which wins
    if field_calibration is not None:  # overrides the cell's [tracker] field_calibration
        cell = cell.replace(
            tracker=dataclasses.replace(cell.tracker, field_calibration=Path(field_calibration))
        )
    robot = plan.robot_for_cell(cell)
    cal = Calibration.load(calibration) if calibration is not None else None
    T_work_source = None
    if cal is not None:
        if cal.T_marker_tip is not None:
            cell = cell.replace(tracker=dataclasses.replace(cell.tracker, T_marker_tip=cal.T_marker_tip))
        T_work_source = cal.T_work_source
    return cell, robot, cal, T_work_source


def _demonstration(
    rec: Path, cell: Cell, units: str | None, sensor: int | None, T_work_source: Any, notes: list[str]
) -> tuple[Demonstration, Any, Any]:
    """The gun's demonstration in the recording (field-corrected when the cell has a field calibration),
    T_work_source and the registration's prior; what was repaired or chosen goes to ``notes``."""
    demos = _read_in_units(rec, units, cell.tracker.units)
    if sensor is not None:
        demos = [d for d in demos if d.sensor == sensor]
        if not demos:
            raise InputError(f"no sensor {sensor} in the recording", path=rec, field="--sensor")
    # The gun's sensor is the one that travels (a second sensor, if any, is a static reference).
    demo = max(demos, key=lambda d: float(np.nansum(np.linalg.norm(np.diff(d.position, axis=0), axis=1))))
    if len(demos) > 1:
        notes.append(f"sensor {demo.sensor} used (it moved the most of {len(demos)} sensors)")
    notes += [f"recording: {i.message} ({i.action})" for i in demo.issues if i.sensor in (None, demo.sensor)]
    if demo.units_method != "declared":
        notes.append(f"recording units {demo.units}: {demo.units_reason}")
    if cell.tracker.field_calibration is not None:
        return _apply_field_calibration(cell, demo, T_work_source, notes)
    return demo, T_work_source, None


def _score_against_truth(
    program: RobotProgram, ground_truth: str | os.PathLike[str], robot: Robot
) -> Fidelity:
    """The program's fidelity against the simulator's ground truth file."""
    from . import frames, plan
    from .capture.simulate import bead_line, load_ground_truth

    gt = load_ground_truth(ground_truth)
    R_true = frames.quat_to_matrix(gt.gun_quaternion)
    # Scored while the worker moves along the path (simulator phase 2), not in the start and end pauses.
    moving = np.asarray(gt.phase) == 2
    # speed: the worker's progress along the path (the hand's sideways wander is not laid by the robot)
    progress_speed = np.gradient(np.asarray(gt.s, dtype=float), np.asarray(gt.t, dtype=float))
    return plan.score_fidelity(program, gt.tip_position, R_true, progress_speed, moving,
                               T_work_source_true=np.linalg.inv(np.asarray(gt.T_source_work, dtype=np.float64)), robot=robot,
                               true_path_work=bead_line(gt))  # fmt: skip


def _run_facts(
    rec: Path, demo: Demonstration, cell: Cell, beads: Sequence[Any], tp: ToolPath, program: RobotProgram,
    job_path: Path | None, fidelity: Fidelity | None, extra_facts: Sequence[tuple[str, str]],
) -> list[tuple[str, str]]:  # fmt: skip
    """The report's facts of a run: inputs, beads, waypoints, registration, job, fidelity."""
    facts = [
        ("recording", f"{rec} ({demo.format}, sensor {demo.sensor}, {len(demo.t)} samples at {demo.rate_hz:g} Hz)"),
        ("cell", str(cell.path or "bundled example cell")),
        ("beads", ", ".join(f"{b.length * 1e3:.0f} mm" + (" closed" if b.closed else "") for b in beads)),
        ("waypoints", str(len(program))),
        ("registration", f"{tp.registration.method}, lateral residual {tp.registration.residual_xy_rms * 1e3:.2f} mm RMS"),
        ("registration uncertainty", tp.registration.describe()),
        ("job", str(job_path) if job_path else "not written"),
        *extra_facts,
    ]  # fmt: skip
    if fidelity is not None:
        facts.append(("fidelity (vs ground truth)",
                      f"position max {fidelity.position_max_mm:.3f} mm, orientation RMS {fidelity.orientation_rms_deg:.2f} deg "
                      f"/ max {fidelity.orientation_max_deg:.2f} deg (nozzle axis {fidelity.axis_rms_deg:.2f} "
                      f"/ {fidelity.axis_max_deg:.2f} deg), speed RMS {fidelity.speed_rms_pct:.2f} %, "
                      f"registration {fidelity.registration_mm:.2f} mm / {fidelity.registration_deg:.2f} deg"))  # fmt: skip
    return facts


def _require_inputs(recording: str | os.PathLike[str], *others: str | os.PathLike[str] | None) -> Path:
    """The recording's path; an InputError when it or another input (cell file, DXF, glass mesh,
    calibration, tracker field calibration, in that order; None: not given) is missing or unreadable."""
    rec = require_file(recording, "recording")
    for p, what in zip(others, ("cell file", "DXF", "glass mesh", "calibration", "tracker field calibration"),
                       strict=True):  # fmt: skip
        require_file(p, what)
    return rec


def _run_outcome(
    data: ReportData, cell: Cell, tp: ToolPath, program: RobotProgram, fidelity: Fidelity | None,
    written: list[Path], progress: Progress, from_trigger: bool = False,
) -> Outcome:  # fmt: skip
    """A run's outcome: the report data (with the tracker-field plots), the job files, the fidelity."""
    if cell.tracker.field_calibration is not None:
        data.plots.extend(field_plots(cell.tracker.field_calibration))
    return Outcome(data, job=written[-1] if written else None, extra_jobs=written[:-1], fidelity=fidelity,
                   facts={"command": "run", "waypoints": len(program), "planning_timings_s": program.timings,
                          "stage_timings_s": progress.timings, "registration": tp.registration.summary(),
                          "bead_ends": _bead_ends(cell, tp, from_trigger)})  # fmt: skip


def _bead_ends(cell: Cell, tp: ToolPath, from_trigger: bool) -> list[dict[str, Any]]:
    """summary.json's ``bead_ends``: each bead's start and end with their uncertainty along the path."""
    from .calibrate.tracker import FieldCalibration
    from .skill.beads import along_path_sigma, bead_ends

    held = None
    if cell.tracker.field_calibration is not None:
        held = FieldCalibration.load(cell.tracker.field_calibration).report.get("held_out_after")
    T = cell.tracker.T_marker_tip
    lever = 0.0 if T is None else float(np.linalg.norm(T[:3, 3]))
    return bead_ends(tp, *along_path_sigma(tp, lever, held), from_trigger)


def _transfer_skill(
    demo: Demonstration,
    beads: Sequence[Any],
    cell: Cell,
    cal: Calibration | None,
    T_work_source: Any,
    prior: Any,
    units: str | None,
    rec: Path,
) -> ToolPath:
    """The skill stage of :func:`run_pipeline`: the calibration that wins, and an unregistrable recording as
    bad input (exit 2) naming the unit it was read in."""
    from . import skill

    # the calibration named in the cell serves when none was given (loaded here: skill opens no files)
    named = Calibration.load(cell.tracker.calibration) if cell.tracker.calibration is not None else None
    try:
        if prior is not None:
            # the registration refines the work piece's pose only within the field calibration's uncertainty
            return skill.transfer_skill(demo, beads, cell, named, registration_prior=prior)
        # the calibration itself (not only its pose): a saved registration carries its uncertainty along
        given = cal if cal is not None and cal.T_work_source is not None else T_work_source
        return skill.transfer_skill(demo, beads, cell, given if given is not None else named)
    except ValidationError as exc:
        # The recording cannot be put on the CAD: bad input (exit 2), and the unit is the usual suspect.
        why = (
            "--units" if units else "the cell's [tracker] units" if cell.tracker.units else demo.units_reason
        )
        raise InputError(
            f"{exc} -- positions were read in {demo.units} ({why}); if that is not the recording's unit, "
            "set [tracker] units in the cell or pass --units",
            path=rec,
        ) from None


def run_pipeline(
    recording: str | os.PathLike[str],
    cell_path: str | os.PathLike[str] | None,
    out_dir: Path,
    *,
    dxf: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    calibration: str | os.PathLike[str] | None = None,
    field_calibration: str | os.PathLike[str] | None = None,
    ground_truth: str | os.PathLike[str] | None = None,
    sensor: int | None = None,
    force: bool = False,
    progress: Progress | None = None,
    title: str | None = None,
    extra_facts: Sequence[tuple[str, str]] = (),
    units: str | None = None,
) -> Outcome:
    """The whole pipeline on a user's data: recording + CAD + cell -> job, report.html, summary.json.

    The job is written only when every check passes (or ``force``: then its comments list the failures).
    ``units`` (``run --units``) is the recording's position unit whatever the file or the cell say; else the
    cell's ``[tracker] units`` is the unit expected (a file that declares another one is refused); else the
    file's declaration, else the unit inferred from its ranges.
    """
    from . import plan
    from .cad import read_bead_path

    rec = _require_inputs(recording, cell_path, dxf, mesh, calibration, field_calibration)
    progress = progress or Progress(RUN_STAGES, enabled=False)
    notes: list[str] = []
    with progress.stage("cell"):
        cell, robot, cal, T_work_source = _cell_and_calibration(cell_path, calibration, field_calibration)
    with progress.stage("recording"):
        demo, T_work_source, prior = _demonstration(rec, cell, units, sensor, T_work_source, notes)
    with progress.stage("CAD path"):
        dxf = dxf or cell.workpiece.dxf
        mesh = mesh or cell.workpiece.mesh
        beads = read_bead_path(
            dxf=dxf, mesh=mesh, layer=cell.workpiece.bead_layer, mesh_units=cell.workpiece.mesh_unit_m
        )
    with progress.stage("skill transfer"):
        tp = _transfer_skill(demo, beads, cell, cal, T_work_source, prior, units, rec)
    with progress.stage("planning"):
        program = plan.plan_program(tp, cell, robot=robot)
    fidelity = None if ground_truth is None else _score_against_truth(program, ground_truth, robot)
    with progress.stage("job"):
        written = write_program_job(program, out_dir, force=force, notes=notes)
    facts = _run_facts(
        rec, demo, cell, beads, tp, program, written[-1] if written else None, fidelity, extra_facts
    )
    with progress.stage("report"):
        data = build_report(title or f"Gluing job {cell.controller.job_name}", cell, demo, beads, tp, program,
                            fidelity, facts, notes, robot)  # fmt: skip
        outcome = _run_outcome(
            data, cell, tp, program, fidelity, written, progress, getattr(demo, "trigger", None) is not None
        )
        if tp.registration.method == "automatic":
            save_registration(outcome, tp, cell, out_dir)
        write_outputs(outcome, out_dir, view=True)
    return outcome


def _apply_field_calibration(
    cell: Any, demo: Any, T_work_source: Any, notes: list[str]
) -> tuple[Any, Any, Any]:
    """Every sample corrected by the cell's robot-measured field calibration, before anything else; its
    T_base_source gives T_work_source (unless a touch-up registration was given) and the registration's prior
    (None when a touch-up registration was given)."""
    from .calibrate.tracker import FieldCalibration, cell_fingerprint

    path = cell.tracker.field_calibration
    fcal = FieldCalibration.load(path)
    fp = fcal.cell.get("fingerprint")
    if fp is not None and fp != cell_fingerprint(cell):
        raise InputError(f"the field calibration was made in cell {fcal.cell.get('name')!r} with another robot, "
                         "tool or work piece pose: calibrate again in this cell", path=path)  # fmt: skip
    demo, outside = fcal.correct_demonstration(demo)
    notes.append(f"tracker field calibration {path.name}: every sample corrected; T_base_source +- "
                 f"{fcal.sigma_translation * 1e3:.2f} mm / {math.degrees(fcal.sigma_rotation):.3f} deg")  # fmt: skip
    if outside:
        notes.append(
            f"{outside} samples lay outside the calibrated volume: their correction is held at its edge"
        )
    if T_work_source is not None:
        return demo, T_work_source, None
    return demo, fcal.T_work_source(cell), fcal.registration_prior(cell)


# ---------------------------------------------------------------------------------------------- demo
#: Where the demo's tracker source really stands, relative to the cell's nominal source pose: a few cm
#: and degrees off, as on a real bench, so the automatic registration has something to find.
DEMO_SOURCE_ERROR = ((0.02, -0.015, 0.01), (0.0, 0.0, 3.0))  # m, deg (rx, ry, rz)


def prepare_demo_inputs(in_dir: Path, seed: int = 1, field: bool = True) -> dict[str, Path]:
    """Simulate the bundled example's inputs into ``in_dir``: a pivot-calibration recording and its
    calibration, and a worker's LIBERTY recording on the example window (with the ground truth).

    With ``field`` the tracker has a static field distortion (hp6glue.sim.field) and white noise, and the robot
    measures it first: a simulated run of CALIB.JBI, solved into ``field_calibration``.

    Returns the files: ``pivot``, ``calibration``, ``recording``, ``truth`` (and ``field_calibration``).
    """
    from .cad import read_bead_path
    from .calibrate import Calibration, pivot_calibration
    from .capture import read_recording
    from .capture.simulate import TrackerModel, default_T_marker_tip, simulate_demonstration, simulate_pivot
    from .capture.writers import write_binary
    from .cell import load_cell, pose_matrix

    cell = load_cell(None)
    in_dir.mkdir(parents=True, exist_ok=True)
    # 1. Pivot calibration of the gun's tracker sensor, as a worker does before demonstrating.
    T_MT = default_T_marker_tip()
    pivot_file = in_dir / "pivot.bin"
    write_binary(pivot_file, simulate_pivot(T_MT, seed=seed))
    pivot_demo = read_recording(pivot_file)[0]
    res = pivot_calibration(pivot_demo.transforms()[pivot_demo.valid])
    # Pivoting finds the tip offset but cannot see the sensor's rotation on the gun: that comes from the
    # sensor bracket's drawing (a design value of the gun, like the TCP's rotation on the flange).
    cal = Calibration(
        T_marker_tip=res.T_marker_tip(R_marker_tip=T_MT[:3, :3]),
        pivot={"sensor": pivot_demo.sensor, **res.to_dict()},
        notes=["tip offset from pivot calibration; sensor rotation on the gun from the bracket's drawing"],
    )
    cal_file = in_dir / "calibration.json"
    cal.save(cal_file)
    # 2. The worker's demonstration on the example window, recorded by the tracker (binary stream).
    beads = read_bead_path(dxf=cell.workpiece.dxf, mesh=cell.workpiece.mesh, layer=cell.workpiece.bead_layer,
                           mesh_units=cell.workpiece.mesh_unit_m)  # fmt: skip
    bead = beads[0]
    (dx, dy, dz), rpy = DEMO_SOURCE_ERROR
    if cell.tracker.T_world_source is None:
        raise InputError(
            "the example cell places no tracker source ([tracker] T_world_source)", path=cell.path
        )
    T_FS = cell.tracker.T_world_source @ pose_matrix([dx, dy, dz], np.radians(rpy))
    T_SW = np.linalg.inv(T_FS) @ cell.workpiece.T_world_work
    out = {"pivot": pivot_file, "calibration": cal_file}
    kwargs = {}
    if field:  # the robot measures the tracker first, in the same world (source pose and field)
        T_BS = np.linalg.inv(cell.robot.T_world_base) @ T_FS
        out["field_calibration"], kwargs["field"] = _demo_field_calibration(cell, in_dir, T_BS, seed)
        kwargs["tracker"] = TrackerModel.noise_only()
    sim = simulate_demonstration(bead.points, bead.normals, closed=bead.closed, seed=seed, T_source_work=T_SW,
                                 T_marker_tip=T_MT, **kwargs)  # fmt: skip
    files = sim.write(in_dir, formats=("bin",), stem="demonstration")
    return {**out, "recording": files["bin"], "truth": files["truth_json"]}


def _demo_field_calibration(
    cell: Any, in_dir: Path, T_base_source: np.ndarray, seed: int
) -> tuple[Path, Any]:
    """Plan CALIB.JBI, simulate its run through a random field (the sensor's mount a few mm / deg off its
    nominal) and solve it: (tracker-cal.json, the true field)."""
    from .calibrate.tracker import solve_tracker_field
    from .calibrate.tracker_plan import load_poses, plan_tracker_calibration
    from .capture import read_recording
    from .capture.writers import write_binary
    from .cell import pose_matrix
    from .sim.field import draw_field
    from .sim.robot_run import simulate_calibration_run

    r = plan_tracker_calibration(cell, in_dir / "calibration-run", seed=seed)
    poses = load_poses(r["poses"])
    rng = np.random.default_rng(90_000 + seed)
    T_fs = np.asarray(poses["T_flange_sensor_nominal"]) @ pose_matrix(
        rng.normal(0, 0.002, 3), np.radians(rng.normal(0, 1, 3))
    )
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]])
    f = draw_field(rng, (np.linalg.inv(T_base_source) @ T_bf @ T_fs)[:, :3, 3])
    rec, _truth = simulate_calibration_run(r["job"], cell, T_base_source=T_base_source, T_flange_sensor=T_fs,
                                           field=f, seed=seed)  # fmt: skip
    write_binary(in_dir / "calibration-run" / "calibration.bin", rec)
    demo = read_recording(in_dir / "calibration-run" / "calibration.bin")[0]
    path = in_dir / "tracker-cal.json"
    solve_tracker_field(demo, poses, cell).save(path)
    return path, f


def run_demo(out_dir: Path, progress: Progress | None = None, seed: int = 1) -> Outcome:
    """``hp6glue demo``: the whole pipeline on the bundled example (simulated inputs in ``out_dir/input``)."""
    progress = progress or Progress(DEMO_STAGES, enabled=False)
    with progress.stage("simulate inputs"):
        inputs = prepare_demo_inputs(out_dir / "input", seed=seed)
    fcal = inputs.get("field_calibration")
    outcome = run_pipeline(
        inputs["recording"], None, out_dir, calibration=inputs["calibration"], ground_truth=inputs["truth"],
        field_calibration=fcal, progress=progress, title="hp6glue demo: the example rear side window",
        extra_facts=[("inputs", f"simulated pivot calibration, {'robot-measured tracker field, ' if fcal else ''}"
                                f"demonstration in {out_dir / 'input'} (seed {seed})")],
    )  # fmt: skip
    if fcal is not None:  # the same demonstration without the field calibration, for comparison
        plain = run_pipeline(inputs["recording"], None, out_dir / "without-field-calibration",
                             calibration=inputs["calibration"], ground_truth=inputs["truth"],
                             title="hp6glue demo without the tracker field calibration")  # fmt: skip
        outcome.facts["fidelity_without_field_calibration"] = (
            plain.fidelity.to_json() if plain.fidelity else None
        )
        outcome.facts["field_calibration"] = str(fcal)
        outcome.facts["field_calibration_note"] = (
            "with the field calibration, registration_mm/deg compare T_work_source in the calibration's gauge (the "
            "tracker's mean error over the calibrated volume belongs to the source pose) with the physical source "
            "pose: a difference of the gauge, not an error of the gun's path")  # fmt: skip
    outcome.facts["command"] = "demo"
    outcome.facts["inputs"] = {k: str(v) for k, v in inputs.items()}
    write_outputs(outcome, out_dir)
    return outcome

"""Trigger cases for tests and benchmarks: a worker in one of the shared worlds (hp6glue.sim.worlds) presses the
gun's trigger into the motion and releases it before its end, recorded through the simulated LIBERTY (fake USB
bus) by the real recorder; ``hp6glue run`` (run_pipeline) then takes the bead's start and end from the trigger,
with or without the robot-measured field calibration of the same world; its summary.json is scored against the
simulator's ground truth (where the glue truly started and stopped: the CAD path point the hand followed at
press + on_lead and at release - off_lag)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hp6glue.calibrate import Calibration
from hp6glue.calibrate.tracker import solve_tracker_field
from hp6glue.capture import device, livecheck, read_recording, recorder
from hp6glue.capture.model import FLAG_DEVICE_ERROR, FLAG_OUT_OF_MAP
from hp6glue.cell import pose_matrix
from hp6glue.pipeline import run_pipeline
from hp6glue.sim import draw_world
from hp6glue.sim import liberty as devsim
from hp6glue.sim.robot_run import simulate_calibration_run


@dataclass
class TriggerResult:
    """Errors (m) of the bead start and end in summary.json from the true glue start and end, and what the
    run said of them."""

    world: int
    mount: str
    calibrated: bool
    error: np.ndarray  # (2,) start, end
    uncertainty: float  # m, 1 sigma along the path, as summary.json says
    basis: str


def _as_demo(rec):
    from types import SimpleNamespace

    code = rec.error_code[0]
    flags = np.where(code == ord("u"), FLAG_OUT_OF_MAP, np.where(code != 0, FLAG_DEVICE_ERROR, 0)).astype(
        np.uint8
    )
    return SimpleNamespace(t=rec.frame / rec.rate_hz, position=rec.position[0], quaternion=rec.quaternion[0],
                           flags=flags)  # fmt: skip


def field_calibration(world, cell, job, poses, path: Path) -> Path:
    """The world's field measured by the robot (CALIB.JBI run through it, the mount told within 2 mm / 1 deg)
    and solved; saved to ``path``."""
    T_bs = cell.T_base_work @ np.linalg.inv(world.T_source_work)
    T_fs = cell.tool.T_flange_tcp @ np.linalg.inv(world.T_marker_tip)
    rng = np.random.default_rng(world.seed)
    told = dict(poses, T_flange_sensor_nominal=(T_fs @ pose_matrix(rng.normal(0, 0.002, 3),
                                                                    np.radians(rng.normal(0, 1, 3)))).tolist())  # fmt: skip
    rec, _t = simulate_calibration_run(job, cell, T_base_source=T_bs, T_flange_sensor=T_fs, field=world.field,
                                       seed=world.seed)  # fmt: skip
    solve_tracker_field(_as_demo(rec), told, cell).save(path)
    return path


def record(cell, worker, path: Path) -> None:
    """The real client and recorder against the simulated unit on the fake USB bus, as fast as it reads."""
    settings = device.DeviceSettings(hemisphere=device.hemisphere_from_cell(cell), baud=921600)
    link = device.UsbLink(device.find_usb_device(devsim.FakeUsbBackend(devsim.SimulatedLiberty(worker))))
    try:
        client = device.LibertyClient(link, settings)
        st = client.configure()
        checks = livecheck.LiveChecks(livecheck.CheckSettings(hemisphere=settings.hemisphere),
                                      output_list=settings.output_list, units=settings.units, stations=st,
                                      rate_hz=settings.rate_hz)  # fmt: skip
        recorder.record(client, path, checks=checks, duration_s=worker.frames / worker.rate_hz, stations=st)
    finally:
        link.close()


def run_bead_ends(rec: Path, pivot: Path, fcal: Path | None) -> list[dict]:
    """summary.json's ``bead_ends`` from run_pipeline's own stages up to the skill transfer (cell and
    calibrations, the recording field-corrected, the CAD path, the skill transfer): what ``run`` writes, without
    the planning and the report that follow."""
    from hp6glue import pipeline as P
    from hp6glue.cad import read_bead_path

    cell, _robot, cal, T_ws = P._cell_and_calibration(None, pivot, fcal)
    demo, T_ws, prior = P._demonstration(rec, cell, None, None, T_ws, [])
    wp = cell.workpiece
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    tp = P._transfer_skill(demo, beads, cell, cal, T_ws, prior, None, rec)
    return P._bead_ends(cell, tp, demo.trigger is not None)


def trigger_case(cell, bead, world_seed: int, press_after: float, release_before: float, tmp: Path,
                 field_cal: Path | None = None, without: bool = True,
                 full_run: bool = True, demo_seed: int | None = None) -> list[TriggerResult]:  # fmt: skip
    """One worker in world ``world_seed`` pressing ``press_after`` s into the motion along the path and
    releasing ``release_before`` s before its end; run without (``without``) and with the world's field
    calibration ``field_cal`` (:func:`field_calibration`), when given; ``demo_seed`` seeds the demonstration
    (the hand's wander, the tracker's noise) in that world. ``full_run``: the whole of
    ``run_pipeline`` and its summary.json; else only its stages up to the skill transfer
    (:func:`run_bead_ends`), which decide the bead ends, for sweeps."""
    w = draw_world(world_seed, bead.points)
    # the worker's own wander and the tracker's noise from demo_seed (default: the world's)
    _, sim = devsim.worker_for_world(w if demo_seed is None else dataclasses.replace(w, seed=demo_seed), bead)
    moving = np.flatnonzero(sim.phase == 2)
    press = sim.t[moving[0]] + press_after
    release = sim.t[moving[-1] + 1] - release_before
    worker = devsim.SimulatedWorker.from_simulation(sim, trigger=(sim.t >= press) & (sim.t < release))
    tmp.mkdir(parents=True, exist_ok=True)
    rec = tmp / "demo.bin"
    record(cell, worker, rec)
    assert [on for _, on in read_recording(rec, sensors=(1,))[0].trigger_events()] == [True, False]
    pivot = tmp / "calibration.json"  # the worker's pivot calibration of the world's mount
    Calibration(T_marker_tip=w.T_marker_tip).save(pivot)
    # where the glue truly started and stopped: the path point the hand followed then
    tau = np.array([press + cell.io.on_lead, release - cell.io.off_lag])
    truth = np.stack([np.interp(tau, sim.t, sim.path_position[:, k]) for k in range(3)], axis=1)
    fcals = ([None] if without else []) + ([field_cal] if field_cal is not None else [])
    out = []
    for fcal in fcals:
        o = tmp / ("out-cal" if fcal else "out")
        if full_run:
            run_pipeline(rec, None, o, calibration=pivot, field_calibration=fcal)
            (b,) = json.loads((o / "summary.json").read_text())["bead_ends"]
        else:
            (b,) = run_bead_ends(rec, pivot, fcal)
        assert b["from"] == "trigger"
        got = np.array([b["start_work_mm"], b["end_work_mm"]]) * 1e-3
        out.append(TriggerResult(w.seed, w.mount, fcal is not None, np.linalg.norm(got - truth, axis=1),
                                 b["along_path_uncertainty_mm"] * 1e-3, b["uncertainty_basis"]))  # fmt: skip
    return out

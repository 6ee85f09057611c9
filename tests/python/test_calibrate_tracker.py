"""Robot-measured tracker field calibration: CALIB.JBI planned and validated, its run simulated through a
random field (hp6glue.sim.robot_run), solved against the simulator's ground truth, and the six faults."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hp6glue import frames, inform
from hp6glue.calibrate.tracker import FieldCalibration, solve_tracker_field
from hp6glue.calibrate.tracker_plan import load_poses, plan_tracker_calibration
from hp6glue.capture.model import FLAG_DEVICE_ERROR, FLAG_OUT_OF_MAP
from hp6glue.cell import load_cell
from hp6glue.errors import InputError
from hp6glue.sim.robot_run import Faults, random_calibration_world, simulate_calibration_run, zero_mean_source


@pytest.fixture(scope="module")
def cell():
    return load_cell(None)


@pytest.fixture(scope="module")
def planned(cell, tmp_path_factory):
    d = tmp_path_factory.mktemp("calib")
    r = plan_tracker_calibration(cell, d, n_poses=120, hold_s=2.0)
    return d, r, load_poses(d / "poses.json")


def as_demo(rec):
    code = rec.error_code[0]
    flags = np.where(code == ord("u"), FLAG_OUT_OF_MAP, np.where(code != 0, FLAG_DEVICE_ERROR, 0)).astype(
        np.uint8
    )
    return SimpleNamespace(t=rec.frame / rec.rate_hz, position=rec.position[0], quaternion=rec.quaternion[0],
                           flags=flags)  # fmt: skip


def run(planned, cell, seed=0, faults=Faults()):  # noqa: B008
    d, _r, poses = planned
    T_bs, T_fs, f = random_calibration_world(cell, poses, seed)
    rec, truth = simulate_calibration_run(d / "CALIB.JBI", cell, T_base_source=T_bs, T_flange_sensor=T_fs,
                                          field=f, faults=faults, seed=seed)  # fmt: skip
    return rec, truth, poses


def angle_deg(Ra, Rb):
    return float(np.degrees(np.linalg.norm(frames.matrix_to_rotvec(Ra.T @ Rb))))


def test_calibration_job_is_an_ordinary_validated_job(planned, cell):
    d, r, poses = planned
    job = inform.parse_job(d / "CALIB.JBI")
    moves = [i for i in job.instructions if getattr(i, "op", "") == "move"]
    timers = [i for i in job.instructions if getattr(i, "op", "") == "timer"]
    assert len(moves) == len(timers) == 120 == len(poses["poses"])
    assert {m.command for m in moves} == {"MOVJ"} and {t.seconds for t in timers} == {2.0}
    assert r["program"].passed and {"reach", "joint_limits", "collision"} <= {
        c.name for c in r["program"].checks
    }
    assert poses["duration_s"] <= 600.0  # at most 10 min of robot time
    # the planned flange poses are the job's positions (USER frame) through the tool
    T_user = inform.rectan_to_poses([p.values[:6] for p in job.positions])
    T_bf = cell.T_base_work @ T_user @ np.linalg.inv(cell.tool.T_flange_tcp)
    assert np.allclose(
        T_bf[:, :3, 3], np.array([p["T_base_flange"] for p in poses["poses"]])[:, :3, 3], atol=2e-4
    )


@pytest.mark.parametrize("seed", [0, 2])
def test_field_calibration_meets_the_bounds_against_ground_truth(planned, cell, seed):
    rec, truth, poses = run(planned, cell, seed)
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    a = cal.report["held_out_after"]
    assert a["position_rms_mm"] <= 1.0 and a["rotation_rms_deg"] <= 0.15
    assert cal.report["held_out_before"]["position_rms_mm"] > 3.0  # there was a field to correct
    # T_base_source against the truth in the calibration's gauge (the field's mean is the source's)
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]])
    p_true = (np.linalg.inv(truth.T_base_source) @ T_bf @ truth.T_flange_sensor)[:, :3, 3]
    Tg = zero_mean_source(truth.T_base_source, truth.field, p_true)
    assert np.linalg.norm(cal.T_base_source[:3, 3] - Tg[:3, 3]) <= 1e-3
    assert angle_deg(cal.T_base_source[:3, :3], Tg[:3, :3]) <= 0.1
    assert np.linalg.norm(cal.T_flange_sensor[:3, 3] - truth.T_flange_sensor[:3, 3]) <= 1e-3
    # gauge-free: random true sensor poses near the calibrated ones, corrected into the base frame
    rng = np.random.default_rng(seed)
    P = p_true[rng.integers(0, len(p_true), 400)] + rng.normal(0, 0.01, (400, 3))
    R = frames.rotvec_to_matrix(rng.normal(0, 1, (400, 3)))
    pm, qm = truth.field.apply(P, frames.matrix_to_quat(R))
    pc, qc, _out = cal.correct(pm, qm)
    e = (pc @ cal.T_base_source[:3, :3].T + cal.T_base_source[:3, 3]) - (P @ truth.T_base_source[:3, :3].T
                                                                          + truth.T_base_source[:3, 3])  # fmt: skip
    assert np.sqrt(np.mean(np.sum(e**2, 1))) <= 1e-3
    Rc = cal.T_base_source[:3, :3] @ frames.quat_to_matrix(qc)
    Rt = truth.T_base_source[:3, :3] @ R
    ang = np.degrees(np.linalg.norm(frames.matrix_to_rotvec(np.transpose(Rt, (0, 2, 1)) @ Rc), axis=1))
    assert np.sqrt(np.mean(ang**2)) <= 0.15


class _PlaneWaveField:
    """tests/python/field_cases.py's independent field (plane waves, other z shapes: not the sim.field family
    the calibration was developed on) in the interface the simulated robot run uses."""

    def __init__(self, field):
        self.field = field

    def position_error(self, p):
        return self.field.position_error(np.atleast_2d(p))

    def rotation_error(self, p):
        return self.field.orientation_error(np.atleast_2d(p))

    def apply(self, p, q):
        p, q = np.atleast_2d(p), np.atleast_2d(q)
        return p + self.position_error(p), frames.quat_multiply(
            frames.rotvec_to_quat(self.rotation_error(p)), q
        )


@pytest.mark.parametrize("seed", [0, 1])
def test_field_calibration_under_a_field_model_it_was_not_developed_on(planned, cell, seed):
    """The field model (polynomial or B-spline chosen by held-out error) and the frames solve under
    field_cases' plane-wave field with its z shapes: gauge-free within 1 mm / 0.15 deg (measured 0.11 and
    0.62 mm, 0.007 deg)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import field_cases as FC

    d, _r, poses = planned
    T_bs, T_fs, _f = random_calibration_world(cell, poses, seed)
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]])
    vol = (np.linalg.inv(T_bs) @ T_bf @ T_fs)[:, :3, 3]
    f = _PlaneWaveField(FC.random_field(np.random.default_rng(700 + seed), vol))
    rec, _truth = simulate_calibration_run(d / "CALIB.JBI", cell, T_base_source=T_bs, T_flange_sensor=T_fs,
                                           field=f, seed=seed)  # fmt: skip
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    assert cal.report["held_out_before"]["position_rms_mm"] > 3.0  # there was a field to correct
    assert cal.report["held_out_after"]["position_rms_mm"] <= 1.0
    assert cal.report["held_out_after"]["rotation_rms_deg"] <= 0.15
    rng = np.random.default_rng(seed)
    P = vol[rng.integers(0, len(vol), 400)] + rng.normal(0, 0.01, (400, 3))
    R = frames.rotvec_to_matrix(rng.normal(0, 1, (400, 3)))
    pc, qc, _out = cal.correct(*f.apply(P, frames.matrix_to_quat(R)))
    e = (pc @ cal.T_base_source[:3, :3].T + cal.T_base_source[:3, 3]) - (P @ T_bs[:3, :3].T + T_bs[:3, 3])
    assert np.sqrt(np.mean(np.sum(e**2, 1))) <= 1e-3
    Rc = cal.T_base_source[:3, :3] @ frames.quat_to_matrix(qc)
    ang = np.linalg.norm(frames.matrix_to_rotvec(np.transpose(T_bs[:3, :3] @ R, (0, 2, 1)) @ Rc), axis=1)
    assert np.degrees(np.sqrt(np.mean(ang**2))) <= 0.15


def test_faults_are_solved_and_named(planned, cell):
    faults = Faults(missed_hold=(10,), extra_stop=(30,), moving_pose=(50,), outlier_fraction=0.05,
                    flagged_fraction=0.01)  # fmt: skip
    rec, _truth, poses = run(planned, cell, 4, faults)
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    issues = "\n".join(cal.report["issues"])
    assert "pose 10: missed" in issues
    assert "pose 50:" in issues  # taken while moving: never still
    assert "extra stop" in issues
    assert "outlier samples (5." in issues or "outlier samples (4." in issues
    assert cal.report["held_out_after"]["position_rms_mm"] <= 1.0
    assert 115 <= cal.report["poses_used"] <= 118  # the missed and the moving pose are left out


def test_a_pose_that_still_drifts_is_named_moving(planned, cell):
    rec, _truth, poses = run(planned, cell, 5, Faults(moving_pose=(20,), creep=0.0015))
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    named = [s for s in cal.report["issues"] if s.startswith("pose 20:")]
    assert named and ("moving" in named[0] or "missed" in named[0])
    assert (
        20 not in [int(s.split(":")[0].split()[1]) for s in cal.report["issues"] if s.startswith("pose ")][1:]
    )


def test_sensor_out_of_range_is_named_or_refused(planned, cell):
    _d, _r, poses = planned
    T_bs, T_fs, _f = random_calibration_world(cell, poses, 6)
    T_bf = np.array([p["T_base_flange"] for p in poses["poses"]])
    dist = np.linalg.norm((np.linalg.inv(T_bs) @ T_bf @ T_fs)[:, :3, 3], axis=1)
    rec, _t, _p = run(planned, cell, 6, Faults(range_m=float(np.quantile(dist, 0.9))))
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    flagged = [s for s in cal.report["issues"] if "flagged" in s]
    assert len(flagged) >= 8
    rec, _t, _p = run(planned, cell, 6, Faults(range_m=float(np.quantile(dist, 0.3))))
    with pytest.raises(InputError, match="out of the tracker's range"):
        solve_tracker_field(as_demo(rec), poses, cell)


def test_recording_from_another_cell_is_refused(planned, cell, tmp_path):
    other = plan_tracker_calibration(cell, tmp_path, n_poses=80, hold_s=2.0, seed=7)
    T_bs, T_fs, f = random_calibration_world(cell, load_poses(other["poses"]), 0)
    rec, _t = simulate_calibration_run(other["job"], cell, T_base_source=T_bs, T_flange_sensor=T_fs, field=f)
    _d, _r, poses = planned
    with pytest.raises(InputError, match=r"poses|another"):
        solve_tracker_field(as_demo(rec), poses, cell)
    # poses.json planned in another cell: refused before looking at the recording
    moved = cell.replace(robot=type(cell.robot)(T_world_base=cell.robot.T_world_base + np.eye(4) * 0
                                                + np.pad(np.array([[0, 0, 0, 0.1]]), ((0, 3), (0, 0)))))  # fmt: skip
    with pytest.raises(InputError, match="planned for cell"):
        solve_tracker_field(as_demo(rec), poses, moved)


def test_field_calibration_round_trips_and_corrects_a_demonstration(planned, cell, tmp_path):
    rec, _truth, poses = run(planned, cell, 1)
    cal = solve_tracker_field(as_demo(rec), poses, cell)
    cal.save(tmp_path / "tracker-cal.json")
    back = FieldCalibration.load(tmp_path / "tracker-cal.json")
    p = rec.position[0, ::500]
    q = rec.quaternion[0, ::500]
    a, b = cal.correct(p, q), back.correct(p, q)
    assert np.allclose(a[0], b[0]) and np.allclose(a[1], b[1])
    (tmp_path / "bad.json").write_text('{"T_base_source": [[1]]}')
    with pytest.raises(InputError, match=r"bad\.json"):
        FieldCalibration.load(tmp_path / "bad.json")


def test_cli_simulate_and_solve_and_refuse_in_one_line(planned, capsys, tmp_path):
    from hp6glue.cli import main

    d, _r, _poses = planned
    rec = tmp_path / "run.bin"
    assert main(["calibrate", "tracker", "simulate", "--job", str(d / "CALIB.JBI"), "--out", str(rec)]) == 0
    out = tmp_path / "tracker-cal.json"
    assert main(["calibrate", "tracker", "solve", "--recording", str(rec), "--poses", str(d / "poses.json"),
                 "--out", str(out)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "held out" in text and "T_base_source +-" in text and out.is_file()
    FieldCalibration.load(out)
    code = main(["calibrate", "tracker", "solve", "--recording", str(rec), "--poses", str(tmp_path / "no.json"),
                 "--out", str(tmp_path / "x.json")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no.json: does not exist" in err[0]


def test_a_world_demonstration_through_the_calibration_meets_the_bounds(planned, cell):
    """The worker in one of the shared worlds (sensor up the gun body, saturating z error), corrected by the
    calibration of the same world, through skill transfer and planning, scored against the ground truth."""
    from hp6glue import plan, skill
    from hp6glue.cell import pose_matrix
    from hp6glue.sim import draw_world

    sys.path.insert(0, str(Path(__file__).parent))
    import sim_cases as C

    beads = C.example_beads()
    w = draw_world(2, beads[0].points)
    assert w.mount == "up the body"
    d, _r, poses = planned
    T_bs = cell.T_base_work @ np.linalg.inv(w.T_source_work)
    T_fs = cell.tool.T_flange_tcp @ np.linalg.inv(w.T_marker_tip)
    told = dict(
        poses,
        T_flange_sensor_nominal=(T_fs @ pose_matrix([0.002, -0.001, 0.001], np.radians([1, 0, -1]))).tolist(),
    )
    rec, _t = simulate_calibration_run(
        d / "CALIB.JBI", cell, T_base_source=T_bs, T_flange_sensor=T_fs, field=w.field
    )
    fcal = solve_tracker_field(as_demo(rec), told, cell)
    demo_rec = w.simulate(beads[0])
    demo = C.demo_of(demo_rec)
    p, q, outside = fcal.correct(demo.position, demo.quaternion)
    assert outside.mean() < 0.05  # the calibration covered where the worker went
    tp = skill.transfer_skill(C.Demo(demo.t, p, frames.quat_continuous(q)), beads, cell,
                              calibration=C.Calib(demo_rec.T_marker_tip, fcal.T_work_source(cell)))  # fmt: skip
    prog = plan.plan_program(tp, cell, check_collisions=False)
    f = plan.score_fidelity(prog, *C.truth_arrays(demo_rec), T_work_source_true=np.linalg.inv(demo_rec.T_source_work),
                            true_path_work=C.sim.bead_line(demo_rec))  # fmt: skip
    assert f.position_max_mm <= 0.3
    assert f.axis_rms_deg <= 0.5 and f.axis_max_deg <= 1.5
    assert f.orientation_rms_deg <= 0.8 and f.orientation_max_deg <= 2.5


def test_cell_names_the_field_calibration_and_the_mount(tmp_path):
    import tomllib

    from hp6glue.calibrate.tracker_plan import calibration_mount
    from hp6glue.cell import cell_from_dict, example_cell_path

    d = tomllib.loads(example_cell_path().read_text(encoding="utf-8"))
    base = example_cell_path()
    d["tracker"]["field_calibration"] = str(tmp_path / "missing.json")
    with pytest.raises(InputError, match="field_calibration"):
        cell_from_dict(d, base)
    (tmp_path / "cal.json").write_text("{}")
    d["tracker"]["field_calibration"] = str(tmp_path / "cal.json")
    d["tracker"]["calibration_mount_xyz_mm"] = [10.0, 20.0, 300.0]
    c = cell_from_dict(d, base)
    assert c.tracker.field_calibration == tmp_path / "cal.json"
    assert np.allclose(calibration_mount(c)[:3, 3], [0.01, 0.02, 0.3])
    # without a mount: the sensor on the glue gun where the worker's gun has it
    del d["tracker"]["calibration_mount_xyz_mm"]
    c = cell_from_dict(d, base)
    assert np.allclose(calibration_mount(c), c.tool.T_flange_tcp @ np.linalg.inv(c.tracker.T_marker_tip))

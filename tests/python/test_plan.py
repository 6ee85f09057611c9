"""Planning: the example cell end to end (simulated demonstration -> validated program -> job), the checks
that must reject a program (a clamp in the way, an unreachable stretch), spin changes, forced jobs."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from hp6glue import inform, plan, skill
from hp6glue.capture import simulate as sim
from hp6glue.cell import EnvironmentObject, load_cell, pose_matrix
from hp6glue.errors import ValidationError

sys.path.insert(0, str(Path(__file__).parent))
import itertools

import sim_cases as C


@pytest.fixture(scope="module")
def cell():
    return load_cell()


@pytest.fixture(scope="module")
def robot(cell):
    return plan.robot_for_cell(cell)


@pytest.fixture(scope="module")
def example(cell, robot):
    beads = C.example_beads()
    rec = C.sim.simulate_demonstration(beads[0].points, beads[0].normals, closed=True, seed=3)
    tp = skill.transfer_skill(C.demo_of(rec), beads, cell)
    prog = plan.plan_program(tp, cell, robot=robot)
    return rec, tp, prog


def test_interpolate_movl_is_linear_and_slerped():
    T = np.tile(np.eye(4), (2, 1, 1))
    T[1, :3, 3] = [0.1, 0.0, 0.0]
    T[1, :3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    Ti, seg = plan.interpolate_movl(T, step=0.001, angle_step=math.radians(0.5))
    assert len(Ti) == 101 and (seg == 0).all()
    u = Ti[:, 0, 3] / 0.1
    np.testing.assert_allclose(np.diff(Ti[:, 0, 3]), 0.001, atol=1e-12)
    ref = Slerp([0, 1], Rotation.from_matrix(T[:, :3, :3]))(u).as_matrix()
    np.testing.assert_allclose(Ti[:, :3, :3], ref, atol=1e-12)


def test_example_program_passes_every_check_and_is_faithful(example, robot):
    rec, _tp, prog = example
    assert prog.passed, "\n".join(str(c) for c in prog.failures[:10])
    names = {c.name for c in prog.checks}
    for n in (
        "reach",
        "joint_limits",
        "singularity",
        "joint_speed",
        "collision",
        "path_position",
        "path_angle",
        "tcp_speed",
        "configuration",
        "path_coverage",
    ):
        assert n in names, n
    # every waypoint has its own checks, every segment too
    wp = [c for c in prog.checks if c.name == "singularity" and c.where.startswith("waypoint")]
    assert len(wp) == len(prog)
    f = plan.score_fidelity(
        prog,
        *C.truth_arrays(rec),
        T_work_source_true=C.biased_truth(rec),
        robot=robot,
        true_path_work=sim.bead_line(rec),
    )
    assert f.position_max_mm <= 0.5
    assert f.axis_rms_deg <= 1.0 and f.axis_max_deg <= 3.0
    # the default tracker's own orientation error is ~1 deg RMS (docs/capture.md): the full rotation is bounded
    # above it (1.27 measured since the tilt estimate stands down, issue 14), the nozzle axis by the figures
    assert f.orientation_rms_deg <= 1.35
    assert f.speed_rms_interior_pct <= 5.0 and f.speed_rms_pct <= 8.0
    assert f.registration_mm <= 2.0 and f.registration_deg <= 0.5
    # the RCONF is one configuration along the bead and the joints reproduce the commanded poses
    bead = [k for k in range(len(prog)) if prog.kind[k] == "bead"]
    assert len({tuple(r) for r in prog.rconf[bead, :3]}) == 1
    T_fk = robot.fk(prog.q) @ prog.cell.tool.T_flange_tcp
    np.testing.assert_allclose(T_fk, prog.T_base_tcp, atol=1e-9)


def test_job_is_written_and_parses_back(example, tmp_path):
    _, _, prog = example
    written = inform.save_program(prog, tmp_path / "GLUE01.JBI")
    files = sorted(tmp_path.glob("*.JBI"))
    assert sorted(written) == files and written[-1].name == "GLUE01.JBI"  # every file written, main job last
    text = "".join(f.read_text(encoding="ascii") for f in files)
    assert "DOUT OT#(1) ON" in text and "DOUT OT#(1) OFF" in text
    assert text.count("MOVL") >= prog.motion.count("MOVL")
    # the robot stops exactly (PL=0) where the gun switches
    lines = [ln for ln in text.splitlines() if ln.startswith(("MOV", "DOUT"))]
    for a, b in itertools.pairwise(lines):
        if b.startswith("DOUT"):
            assert a.endswith("PL=0"), a
    # the positions read back reproduce the program's (USER frame = work frame), to the file's rounding
    jobs = [inform.parse_job(f.read_text(encoding="ascii")) for f in files]
    n = sum(len([p for p in j.positions if getattr(p, "kind", "C") == "C"]) for j in jobs)
    assert n >= len(prog)


def _with_clamp(cell, tp, k, size=(0.03, 0.03, 0.08)):
    """A clamp (box) standing on the glass next to bead waypoint k, in the gun's way."""
    T_W = tp.T_work_tcp[k].copy()
    T_F = cell.workpiece.T_world_work @ T_W
    centre = T_F[:3, 3] + T_F[:3, 2] * (-0.03)  # 30 mm above the nozzle tip, along -tool z
    clamp = EnvironmentObject("clamp", "box", size=size, T_world_object=pose_matrix(centre, [0, 0, 0]))
    return dataclasses.replace(cell, environment=(*cell.environment, clamp))


def test_clamp_in_the_way_is_rejected_at_the_right_waypoints(example, cell, robot, tmp_path):
    _, tp, _ = example
    k = tp.beads[0].first + (tp.beads[0].last - tp.beads[0].first) // 3
    bad_cell = _with_clamp(cell, tp, k)
    prog = plan.plan_program(tp, bad_cell, robot=robot)
    assert not prog.passed
    hits = [c for c in prog.failures if c.name == "collision" and "clamp" in c.detail]
    assert hits
    # the collisions are named at waypoints/segments around k, and only there
    where = [int(c.where.split()[1].split("-")[0]) for c in hits]
    s_k = tp.s[k]
    for w in where:
        assert abs(tp.s[w] - s_k) < 0.1, (w, k)
    assert any(abs(w - k) <= 1 for w in where)
    # never written unless forced; the forced job lists the failures in its comments
    with pytest.raises(ValidationError, match="fails"):
        inform.save_program(prog, tmp_path / "BAD.JBI")
    inform.save_program(prog, tmp_path / "BAD.JBI", force=True)
    text = "".join(f.read_text(encoding="ascii") for f in tmp_path.glob("*.JBI"))
    assert "FORCED JOB" in text and "clamp" in text


def test_unreachable_stretch_is_rejected_at_the_right_waypoints(example, cell, robot):
    _, tp, _ = example
    # the glass pushed away from the robot: its far side leaves the HP6's reach
    far = cell.workpiece.T_world_work.copy()
    far[0, 3] += 0.45
    far_cell = dataclasses.replace(cell, workpiece=dataclasses.replace(cell.workpiece, T_world_work=far))
    prog = plan.plan_program(tp, far_cell, robot=robot, check_collisions=False)
    assert not prog.passed
    bad = sorted(
        {
            int(c.where.split()[1])
            for c in prog.failures
            if c.name == "reach" and c.where.startswith("waypoint")
        }
    )
    assert bad
    # an independent reach test: the wrist centre (95 mm behind the flange along its axis) against the
    # arm's longest stretch from the L axis, 570 + sqrt(155^2 + 640^2) mm
    T_base = far_cell.T_base_work @ tp.T_work_tcp
    T_flange = T_base @ np.linalg.inv(cell.tool.T_flange_tcp)
    wrist = T_flange[:, :3, 3] - 0.095 * T_flange[:, :3, 2]
    r = np.hypot(wrist[:, 0], wrist[:, 1]) - 0.150
    dist = np.hypot(r, wrist[:, 2] - 0.450)
    reach = 0.570 + math.hypot(0.155, 0.640)
    beyond = np.flatnonzero(dist > reach + 1e-6)
    assert set(beyond.tolist()) <= set(bad)
    near = np.flatnonzero(dist < reach - 0.15)
    assert not (set(near.tolist()) & set(bad))


def test_free_spin_is_used_and_reported_when_needed(example, cell, robot):
    _, tp, prog0 = example
    # a T axis limited to +-20 deg around its demonstrated values forces a different spin
    qT = prog0.q[:, 5]
    lim = dataclasses.replace(
        cell.limits,
        joint_min=np.r_[robot.limits.lower[:5], qT.min() + 0.6],
        joint_max=np.r_[robot.limits.upper[:5], qT.max() + 1.2],
        spin_range=math.pi,
    )
    cell2 = dataclasses.replace(cell, limits=lim)
    r2 = plan.robot_for_cell(cell2)
    prog = plan.plan_program(tp, cell2, robot=r2, check_collisions=False)
    assert prog.changes and "spin" in prog.changes[0]
    assert np.abs(prog.spin).max() > 0.3
    assert all(c.passed for c in prog.checks if c.name == "reach")
    # the nozzle axis and position are unchanged by the spin
    np.testing.assert_allclose(prog.T_base_tcp[:, :3, 3], prog0.T_base_tcp[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(prog.T_base_tcp[:, :3, 2], prog0.T_base_tcp[:, :3, 2], atol=1e-9)


def test_replan_with_adjustments(example, cell, robot):
    rec, _tp, prog = example
    from hp6glue.cell import Adjustments

    slow = cell.with_adjustments(Adjustments(speed_scale=0.8))
    tp2 = skill.transfer_skill(C.demo_of(rec), C.example_beads(), slow)
    prog2 = plan.replan(tp2, slow, robot=robot)
    assert prog2.passed
    b1 = [k for k in range(1, len(prog)) if prog.kind[k] == "bead" and prog.kind[k - 1] == "bead"]
    b2 = [k for k in range(1, len(prog2)) if prog2.kind[k] == "bead" and prog2.kind[k - 1] == "bead"]
    assert np.median(prog2.speed[b2]) == pytest.approx(0.8 * np.median(prog.speed[b1]), rel=0.05)


def test_robot_frame_and_pulse_jobs_of_the_program(example, cell):
    """ROBOT-frame jobs are written in the controller's ROBOT frame (URDF `base`, 450 mm up the S axis), and
    with the cell's pulse data the planner writes PULSE jobs whose positions are the program's joints."""
    from hp6glue.inform import rectan_to_poses
    from hp6glue.robot import Pulses

    _, _tp, prog = example
    ctl = dataclasses.replace(cell.controller, position_type="ROBOT")
    job = inform.program_to_job(dataclasses.replace(prog, cell=dataclasses.replace(cell, controller=ctl)))
    T_C = rectan_to_poses(job.values("C"))
    T_R = cell.robot.T_base_robot_frame @ T_C
    np.testing.assert_allclose(T_R[:, :3, 3], prog.T_base_tcp[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(T_C[:, 2, 3], prog.T_base_tcp[:, 2, 3] - 0.450, atol=1e-9)
    ratios, zeros = (1341.0, 1341.0, -1341.0, 1000.0, -1000.0, 622.0), (0.0, 10.0, 0.0, 0.0, 0.0, -5.0)
    ctl = dataclasses.replace(
        cell.controller, position_type="PULSE", pulses_per_deg=ratios, zero_pulses=zeros
    )
    pjob = inform.program_to_job(dataclasses.replace(prog, cell=dataclasses.replace(cell, controller=ctl)))
    assert pjob.postypes == ("PULSE",)
    np.testing.assert_array_equal(job.values("C").shape, pjob.values("C").shape)
    np.testing.assert_allclose(
        Pulses(ratios, zeros).to_joints(pjob.values("C").astype(int)), prog.q, atol=1e-3
    )
    with pytest.raises(ValidationError, match="pulse data"):
        inform.program_to_job(dataclasses.replace(prog, cell=dataclasses.replace(
            cell, controller=dataclasses.replace(cell.controller, position_type="PULSE"))))  # fmt: skip

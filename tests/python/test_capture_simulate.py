"""The demonstration simulator: skill model, conventions (docs/conventions.md), tracker errors, ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hp6glue import frames
from hp6glue.capture import simulate as sim

W, H, R, SAG = 0.3, 0.2, 0.03, 0.008


@pytest.fixture(scope="module")
def steady():
    P, N = sim.rounded_rectangle(W, H, R, sag=SAG)
    return sim.simulate_demonstration(P, N, closed=True, skill=sim.SkillModel.steady(), seed=0)


def _regions(rec):
    """Travel samples on straight parts (away from corners) and in the corner arcs."""
    x, y = rec.path_position[:, 0], rec.path_position[:, 1]
    a, b = W / 2 - R, H / 2 - R
    # travelling, away from the speed ramps at the start and end
    ramp = 2 * rec.skill.accel_distance
    trav = (rec.phase == sim.PHASE_TRAVEL) & (rec.s > ramp) & (rec.s < rec.path_length - ramp)
    corner = trav & (np.abs(x) > a) & (np.abs(y) > b)
    straight = trav & ((np.abs(x) < a - 0.04) | (np.abs(y) < b - 0.04)) & ~corner
    return straight, corner


def test_path_length_and_arclength(steady):
    perim = 2 * (W - 2 * R) + 2 * (H - 2 * R) + 2 * np.pi * R
    # the cylinder's sag stretches the path slightly (< 0.5 %)
    assert perim <= steady.path_length < perim * 1.005
    assert steady.s[0] == 0 and steady.s[-1] == pytest.approx(steady.path_length)
    assert np.all(np.diff(steady.s) >= 0)


def test_gun_orientation_follows_the_documented_convention(steady):
    """R_W_T = R_W_P @ Ry(travel) @ Rx(work) @ Rz(spin), R_W_P = [t, (-n) x t, -n], checked with SciPy."""
    straight, _ = _regions(steady)
    idx = np.flatnonzero(straight)[::50]
    x = steady.path_position[idx, 0]
    n = np.column_stack([SAG * 8 * x / W**2, np.zeros_like(x), np.ones_like(x)])  # analytic cylinder normal
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.gradient(steady.path_position, axis=0)[idx]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    R_WP = np.stack([t, np.cross(-n, t), -n], axis=2)
    R_PT = Rotation.from_euler(
        "YXZ", np.column_stack([steady.travel_angle, steady.work_angle, steady.spin])[idx]
    )
    want = Rotation.from_matrix(R_WP) * R_PT
    got = Rotation.from_quat(steady.gun_quaternion[idx][:, [1, 2, 3, 0]])
    assert np.degrees((want.inv() * got).magnitude()).max() < 0.3  # tangent from finite differences
    # push angle > 0: the nozzle axis (tool z) leans ahead along travel
    z = got.as_matrix()[:, :, 2]
    assert np.all((z * t).sum(1) > 0)


def test_corners_are_slower_and_steeper(steady):
    straight, corner = _regions(steady)
    sk = steady.skill
    assert np.median(steady.tcp_speed[straight]) == pytest.approx(sk.speed, rel=0.03)
    assert steady.tcp_speed[corner].mean() < 0.8 * sk.speed
    assert steady.tcp_speed[corner].min() >= 0.9 * sk.corner_speed
    assert np.degrees(steady.travel_angle[corner].max()) > np.degrees(steady.travel_angle[straight].max()) + 5
    assert steady.work_angle[corner].mean() > steady.work_angle[straight].mean() + np.radians(3)
    # glue-bead speeds: 20-60 mm/s while travelling (ramps at the ends aside)
    trav = steady.phase == sim.PHASE_TRAVEL
    assert np.percentile(steady.tcp_speed[trav], 5) > 0.015 and steady.tcp_speed[trav].max() < 0.06


def test_pauses_lead_in_and_lead_out(steady):
    sk = steady.skill
    ph = steady.phase
    for p in (sim.PHASE_PAUSE_START, sim.PHASE_PAUSE_END):
        assert (ph == p).sum() == pytest.approx((sk.pause_start if p == 1 else sk.pause_end) * 240, abs=2)
        assert steady.tcp_speed[ph == p][2:-2].max() < 1e-3
    # lead-in from above (along the normal) down to the start point; lead-out back up
    up = steady.tip_position - steady.path_position
    n0 = np.array([0, 0, 1.0])
    h_in = up[ph == sim.PHASE_LEAD_IN] @ n0
    h_out = up[ph == sim.PHASE_LEAD_OUT] @ n0
    assert h_in[0] == pytest.approx(sk.lead_in_height, rel=0.02) and np.all(np.diff(h_in) <= 1e-12)
    assert h_out[-1] == pytest.approx(sk.lead_out_height, rel=0.02) and np.all(np.diff(h_out) >= -1e-12)
    assert np.array_equal(steady.bead_on, (ph == 1) | (ph == 2))


def test_hand_wander_is_a_few_mm_and_seeded():
    P, N = sim.rounded_rectangle(W, H, R, sag=SAG)
    a = sim.simulate_demonstration(P, N, closed=True, seed=7)
    b = sim.simulate_demonstration(P, N, closed=True, seed=7)
    c = sim.simulate_demonstration(P, N, closed=True, seed=8)
    assert np.array_equal(a.reported.position, b.reported.position)
    assert not np.array_equal(a.reported.position, c.reported.position)
    trav = a.phase == sim.PHASE_TRAVEL
    off = np.linalg.norm((a.tip_position - a.path_position)[trav], axis=1)
    assert 0.0005 < np.sqrt(np.mean(off**2)) < 0.005 and off.max() < 0.01


def test_tracker_error_model():
    P, N = sim.rounded_rectangle(W, H, R, sag=SAG)
    tr = sim.TrackerModel(dropout_rate=0.0, repeat_fraction=0.0)
    rec = sim.simulate_demonstration(P, N, closed=True, tracker=tr, seed=3)
    true_p = rec.marker_position[0]
    err = rec.reported.position[0] - true_p
    d = np.linalg.norm(true_p, axis=1)
    want_z = tr.z_error_max * np.minimum(1, (d / tr.z_error_distance) ** 2)
    assert np.abs(err[:, 2] - want_z).max() < 6 * tr.position_noise
    assert np.mean(err[:, 0]) == pytest.approx(tr.xy_bias[0], abs=1e-4)
    # orientation error: 0.1 - 1 deg
    ang = np.degrees(frames.quat_angle(rec.reported.quaternion[0], rec.marker_quaternion[0]))
    assert 0.1 < np.median(ang) < 1.0
    # a source-sensor distance of 1 m and more gives the paper's 60 mm
    far = sim.simulate_demonstration(
        P, N, closed=True, tracker=tr, seed=3, T_source_work=frames.make_transform(None, [1.2, 0, 0.3])
    )
    zerr = far.reported.position[0, :, 2] - far.marker_position[0, :, 2]
    assert np.median(zerr) == pytest.approx(0.060, abs=0.001)


def test_ground_truth_round_trip_and_open_paths(tmp_path):
    s = np.linspace(0, 0.3, 151)
    P = np.column_stack([s, 0.05 * np.sin(s / 0.3 * np.pi), np.zeros_like(s)])
    N = np.tile([0, 0, 1.0], (s.size, 1))
    rec = sim.simulate_demonstration(P, N, closed=False, seed=1)
    assert rec.s[-1] == pytest.approx(rec.path_length) and not rec.closed
    files = rec.write(tmp_path, formats=("bin",))
    gt = sim.load_ground_truth(tmp_path)
    assert gt.rate_hz == 240.0 and gt.meta["files"]["bin"] == files["bin"].name
    np.testing.assert_array_equal(gt.tip_position, rec.tip_position)
    np.testing.assert_array_equal(gt.T_marker_tip, rec.T_marker_tip)
    assert gt.meta["skill"]["speed"] == rec.skill.speed
    assert gt.meta["dirt"]["dropped_frames"] == rec.t.size - rec.reported.frame.size
    np.testing.assert_array_equal(
        sim.load_ground_truth(files["truth_npz"]).reported_frame, rec.reported.frame
    )


def test_bead_line_gives_the_path_and_its_analytic_normals():
    # rounded rectangle on z = -sag (2x/w)^2: normal (-dz/dx, 0, 1) normalised
    w, sag = 0.4, 0.01
    P, N = sim.rounded_rectangle(width=w, sag=sag)
    rec = sim.simulate_demonstration(P, N, closed=True, seed=4)
    pts, nrm = sim.bead_line(rec)
    assert len(pts) == int(np.sum(rec.phase == sim.PHASE_TRAVEL))
    np.testing.assert_allclose(pts[:, 2], -sag * (2 * pts[:, 0] / w) ** 2, atol=2e-6)
    n_true = np.column_stack([sag * 8 * pts[:, 0] / w**2, 0 * pts[:, 0], np.ones(len(pts))])
    n_true /= np.linalg.norm(n_true, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(nrm * n_true, axis=1), -1, 1))).max() < 0.05

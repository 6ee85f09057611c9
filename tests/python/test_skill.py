"""Skill transfer against known answers: synthetic demonstrations built from the conventions (skill_synth.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hp6glue import skill
from hp6glue.cell import Adjustments, RangeAdjustment, cell_from_dict
from hp6glue.errors import ValidationError

sys.path.insert(0, str(Path(__file__).parent))
import itertools

import skill_synth as S


@pytest.fixture(scope="module")
def path():
    return S.rounded_rectangle()


@pytest.fixture(scope="module")
def cell():
    return cell_from_dict({"tool": {"tcp_xyz_mm": [0, 0, 452]}, "workpiece": {"xyz_mm": [750, 0, 300]}})


def pose_error(T_est, T_true):
    E = np.linalg.inv(T_true) @ T_est
    return np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]), np.rad2deg(
        Rotation.from_matrix(E[:3, :3]).magnitude()
    )


# ---- conventions -------------------------------------------------------------------------------------


def test_angles_match_conventions_and_scipy():
    rng = np.random.default_rng(0)
    w, a, s = rng.uniform(-1.2, 1.2, (3, 200))
    R = skill.angles_to_matrix(w, a, s)
    # R_P_T = Ry(travel) @ Rx(work) @ Rz(spin) is SciPy's intrinsic "YXZ" with (travel, work, spin)
    np.testing.assert_allclose(R, Rotation.from_euler("YXZ", np.stack([a, w, s], 1)).as_matrix(), atol=1e-12)
    w2, a2, s2 = skill.matrix_to_angles(R)
    np.testing.assert_allclose(np.stack([w2, a2, s2]), np.stack([w, a, s]), atol=1e-10)
    # work > 0 tilts the tool axis toward -y; travel > 0 toward +x (ahead)
    z = skill.angles_to_matrix([0.3], [0.0], [0.0])[0][:, 2]
    np.testing.assert_allclose(z, [0, -math.sin(0.3), math.cos(0.3)], atol=1e-15)
    z = skill.angles_to_matrix([0.0], [0.3], [0.0])[0][:, 2]
    np.testing.assert_allclose(z, [math.sin(0.3), 0, math.cos(0.3)], atol=1e-15)


def test_path_frame_is_tangent_and_into_the_glass():
    t = np.array([[1.0, 0.0, 0.0]])
    n = np.array([[0.0, 0.0, 1.0]])
    R = skill.path_frames(t, n)[0]
    np.testing.assert_allclose(R, [[1, 0, 0], [0, -1, 0], [0, 0, -1]], atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_dense_path_keeps_vertices_and_length(path):
    dp = skill.dense_path(path, step=0.002)
    assert dp.closed and dp.length == pytest.approx(path.length, rel=1e-12)
    assert np.all(np.diff(dp.s) <= 0.002 + 1e-12) and np.all(np.diff(dp.s) > 0)
    # every original vertex is in the dense path (exact polyline)
    d = np.min(np.linalg.norm(path.points[::50, None, :] - dp.points[None], axis=2), axis=1)
    assert d.max() < 1e-12
    p, _, _ = dp.at(np.array([dp.length + 0.1]))  # wraps
    np.testing.assert_allclose(p[0], dp.at(np.array([0.1]))[0][0], atol=1e-12)


# ---- registration -------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_automatic_registration_with_60mm_z_error(path, seed):
    demo = S.demonstration(path, seed=seed, z_bias_max=0.06)
    dp = skill.dense_path(path)
    # without a bias model, the z error would tilt the fit by degrees (shown for contrast)
    reg = skill.register_demonstration(demo.t, demo.position, [dp], standoff=0.003)
    dt, dr = pose_error(reg.T_work_source, demo.T_work_source)
    assert dt < 0.002 and dr < 0.5, (dt, dr)
    assert reg.method == "automatic" and reg.coverage > 0.95 and reg.residual_xy_rms < 0.004


def test_registration_needs_the_z_model(path):
    demo = S.demonstration(path, seed=1, z_bias_max=0.06)
    dp = skill.dense_path(path)
    reg = skill.register_demonstration(demo.t, demo.position, [dp], bias_powers=(), standoff=0.003)
    _dt, dr = pose_error(reg.T_work_source, demo.T_work_source)
    assert dr > 1.0  # the tracker's z error, trusted, tilts the registration


def test_registration_refuses_a_demonstration_off_the_path(path):
    other = S.rounded_rectangle(width=0.5, height=0.5, radius=0.2)
    demo = S.demonstration(other, seed=2)
    with pytest.raises(ValidationError, match="does not follow the bead path"):
        skill.register_demonstration(demo.t, demo.position, [skill.dense_path(path)], standoff=0.003)


# ---- association and profiles ---------------------------------------------------------------------------


def test_association_finds_bead_start_and_end(path):
    demo = S.demonstration(path, seed=5, pause=1.0, approach=1.5)
    dp = skill.dense_path(path)
    Tws = demo.T_work_source
    p_work = demo.true_p_work
    (a,) = skill.associate(demo.t, p_work, [dp])
    t_on = demo.t[demo.bead_mask]
    assert a.t_start == pytest.approx(t_on[0], abs=0.1)
    assert a.t_end == pytest.approx(t_on[-1], abs=0.1)
    assert not a.reversed
    assert np.all(np.diff(a.s) >= 0)
    assert a.s_end - a.s_start == pytest.approx(path.length, abs=0.01)
    assert Tws.shape == (4, 4)


def test_association_detects_reversed_demonstration(path):
    rev = S.SynthBeadPath(
        path.points[::-1].copy(), -path.tangents[::-1], path.normals[::-1].copy(), path.s, path.length, True
    )
    demo = S.demonstration(rev, seed=6)
    (a,) = skill.associate(demo.t, demo.true_p_work, [skill.dense_path(path)])
    assert a.reversed and np.all(np.diff(a.s) >= 0)


def test_zero_phase_smoothing_has_no_lag():
    grid = np.linspace(0.0, 1.0, 1001)
    step = (grid > 0.5).astype(float)
    from scipy.ndimage import gaussian_filter1d

    sm = gaussian_filter1d(step, 10.0, mode="nearest")
    # the smoothed step crosses one half exactly at the step (a causal filter would lag)
    assert abs(np.interp(0.5, sm, grid) - 0.5) < 1e-3


# ---- waypoints ------------------------------------------------------------------------------------------


def test_waypoints_on_a_line_are_its_ends():
    P = np.linspace([0, 0, 0], [0.5, 0.1, 0], 501)
    R = np.tile(np.eye(3), (501, 1, 1))
    keep = skill.reduce_waypoints(P, R, np.full(501, 0.05), pos_tol=2e-4, ang_tol=math.radians(1))
    assert keep.tolist() == [0, 500]


def test_waypoints_on_a_circle_meet_the_analytic_minimum():
    r, tol = 0.1, 2e-4
    th = np.linspace(0, 2 * np.pi, 20001)
    P = np.stack([r * np.cos(th), r * np.sin(th), 0 * th], 1)
    R = np.tile(np.eye(3), (len(th), 1, 1))
    keep = skill.reduce_waypoints(P, R, np.full(len(th), 0.05), pos_tol=tol, ang_tol=1.0)
    # a chord of angle a deviates r (1 - cos(a / 2)) from the arc
    a_max = 2 * math.acos(1 - tol / r)
    n_min = math.ceil(2 * math.pi / a_max)
    assert n_min <= len(keep) - 1 <= n_min + 1
    # every dense point within tolerance of its chord
    for i, j in itertools.pairwise(keep):
        mid = P[(i + j) // 2]
        d = np.linalg.norm(np.cross(P[j] - P[i], mid - P[i])) / np.linalg.norm(P[j] - P[i])
        assert d <= tol + 1e-9


def test_waypoints_follow_orientation_and_speed_changes():
    n = 1001
    P = np.linspace([0, 0, 0], [1.0, 0, 0], n)
    ang = np.deg2rad(np.where(np.arange(n) < 500, 0.0, 20.0) * np.linspace(0, 1, n))
    R = Rotation.from_rotvec(np.stack([0 * ang, ang, 0 * ang], 1)).as_matrix()
    keep = skill.reduce_waypoints(P, R, np.full(n, 0.05), pos_tol=2e-4, ang_tol=math.radians(1))
    assert len(keep) > 2
    slerp_err = []
    for i, j in itertools.pairwise(keep):
        u = np.linspace(0, 1, j - i + 1)
        Ri = Rotation.from_matrix(R[[i, j]])
        from scipy.spatial.transform import Slerp

        e = (Slerp([0, 1], Ri)(u).inv() * Rotation.from_matrix(R[i : j + 1])).magnitude()
        slerp_err.append(e.max())
    assert max(slerp_err) <= math.radians(1) + 1e-9
    V = np.where(np.arange(n) < 300, 0.05, 0.02)
    keep = skill.reduce_waypoints(
        P, np.tile(np.eye(3), (n, 1, 1)), V, pos_tol=2e-4, ang_tol=1.0, speed_tol=0.02
    )
    assert 299 in keep or 300 in keep


def _movl_errors(P, R_dense, keep, R_wp):
    """Angle (rad) between each dense orientation and SciPy's slerp of the waypoints at the point's travelled
    fraction along its chord (an implementation independent of hp6glue's)."""
    from scipy.spatial.transform import Slerp

    out = []
    for k, (i, j) in enumerate(itertools.pairwise(keep)):
        d = P[j] - P[i]
        u = np.clip((P[i : j + 1] - P[i]) @ d / (d @ d), 0, 1)
        interp = Slerp([0, 1], Rotation.from_matrix(R_wp[[k, k + 1]]))(u)
        out.append((interp.inv() * Rotation.from_matrix(R_dense[i : j + 1])).magnitude())
    return np.concatenate(out)


def test_fitted_waypoint_orientations_halve_the_chord_error_of_a_parabola():
    # one segment, rotation about a fixed axis by c u^2: the chord's error is u - u^2 (RMS 1/sqrt(30)), the
    # least-squares line's is that of the best line to u^2 (RMS 1/sqrt(180), max 1/6 at the ends)
    n, c = 2001, math.radians(3.0)
    u = np.linspace(0, 1, n)
    P = np.column_stack([u * 0.1, 0 * u, 0 * u])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    R = Rotation.from_rotvec((c * u**2)[:, None] * axis).as_matrix()
    keep = np.array([0, n - 1])
    chord = _movl_errors(P, R, keep, R[keep])
    np.testing.assert_allclose(np.sqrt(np.mean(chord**2)), c / math.sqrt(30), rtol=1e-3)
    R_fit = skill.fit_waypoint_orientations(P, R, keep, ang_tol=c)
    fit = _movl_errors(P, R, keep, R_fit)
    np.testing.assert_allclose(np.sqrt(np.mean(fit**2)), c / math.sqrt(180), rtol=1e-3)
    np.testing.assert_allclose(fit.max(), c / 6, rtol=1e-3)
    # a tolerance below what the fit needs at the waypoints: the correction is scaled back to fit in it
    tight = skill.fit_waypoint_orientations(P, R, keep, ang_tol=0.9 * chord.max())
    e = _movl_errors(P, R, keep, tight)
    assert e.max() <= 0.9 * chord.max() + 1e-12
    assert np.sqrt(np.mean(e**2)) < np.sqrt(np.mean(chord**2))


def test_fitted_waypoint_orientations_stay_within_the_tolerance_on_random_profiles():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = int(rng.integers(200, 2000))
        s = np.linspace(0, 1, n)
        P = np.column_stack([s, 0.05 * np.sin(3 * s), 0 * s])
        f = rng.uniform(0.5, 4, 3)
        rv = np.column_stack(
            [0.3 * np.sin(f[0] * 2 * np.pi * s), 0.2 * np.cos(f[1] * 2 * np.pi * s), f[2] * s]
        )
        R = Rotation.from_rotvec(rv).as_matrix()
        tol = math.radians(rng.uniform(0.3, 2.0))
        keep = skill.reduce_waypoints(P, R, np.full(n, 0.05), pos_tol=1.0, ang_tol=tol)
        chord = _movl_errors(P, R, keep, R[keep])
        fit = _movl_errors(P, R, keep, skill.fit_waypoint_orientations(P, R, keep, tol))
        assert fit.max() <= tol + 1e-12
        assert np.sqrt(np.mean(fit**2)) <= np.sqrt(np.mean(chord**2)) + 1e-12


def _tilt_case(noise, seed=0, turning=True):
    """Synthetic heights: a slow in-plane error e(t) seen through a 0.16 m lever lying in the glass plane that
    turns with the path heading (four 90 deg corners over 60 s), plus white height noise (m)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 60.0, 1 / 240)
    heading = (np.floor(t / 15.0) + np.clip((t % 15.0) / 2.0, 0, 1)) * (np.pi / 2) if turning else 0 * t
    lever = 0.16 * np.column_stack([np.cos(heading), np.sin(heading), 0 * t])
    n = np.array([0.0, 0.0, 1.0])
    e = np.zeros((len(t), 3))
    for c in range(2):  # in-plane components, periods 8-30 s, 0.5 deg RMS each
        f, ph = rng.uniform(1 / 30, 1 / 8, 3), rng.uniform(0, 2 * np.pi, 3)
        e[:, c] = np.radians(0.5) * np.sqrt(2 / 3) * np.sin(2 * np.pi * f * t[:, None] + ph).sum(axis=1)
    J = np.cross(lever, n)
    h = np.sum(e * J, axis=1) + rng.normal(0, noise, len(t))
    return t, h, J, e


def test_tilt_error_is_recovered_where_the_height_sees_it():
    t, h, J, e = _tilt_case(noise=0.0005)
    est = skill.estimate_tilt_error(t, h, J, spacing=2.0, prior=math.radians(1.0), noise=0.001)
    u = J / np.linalg.norm(J, axis=1, keepdims=True)
    seen_true = np.sum(e * u, axis=1)
    seen_est = np.sum(est.at(t) * u, axis=1)
    # the component each sample sees: within a fifth of its own size
    assert np.sqrt(np.mean((seen_est - seen_true) ** 2)) < 0.2 * np.sqrt(np.mean(seen_true**2))
    # and the model explains the height the error makes
    assert est.explained_rms > 2 * est.residual_rms
    # a constant height (a stand-off not as configured) is the offset's, not the tracker's
    est2 = skill.estimate_tilt_error(t, h + 0.003, J, spacing=2.0, prior=math.radians(1.0), noise=0.001)
    np.testing.assert_allclose(est2.offset, est.offset + 0.003, atol=1e-6)
    np.testing.assert_allclose(est2.at(t), est.at(t), atol=1e-7)
    # on a path that never turns, one in-plane component is never seen either
    t, h, J, e = _tilt_case(noise=0.0005, turning=False)
    est = skill.estimate_tilt_error(t, h, J, spacing=2.0, prior=math.radians(1.0), noise=0.001)
    assert np.abs(est.at(t)[:, 0]).max() < 1e-9 and np.abs(e[:, 0]).max() > math.radians(0.5)
    assert np.sqrt(np.mean((est.at(t)[:, 1] - e[:, 1]) ** 2)) < 0.2 * np.sqrt(np.mean(e[:, 1] ** 2))


def test_tilt_error_is_held_by_the_prior_when_the_height_is_all_noise():
    t, h, J, e = _tilt_case(noise=0.004)
    h = h - np.sum(e * J, axis=1)  # nothing but noise left
    est = skill.estimate_tilt_error(t, h, J, spacing=2.0, prior=math.radians(1.0), noise=0.004)
    assert est.explained_rms < est.residual_rms  # the gate in transfer_skill would not apply it
    assert np.degrees(np.linalg.norm(est.at(t), axis=1)).max() < 0.3


# ---- the whole transfer ---------------------------------------------------------------------------------


def score(tp, demo, path):
    _dp, prof, Td = tp.profiles[0]
    m = demo.bead_mask
    L = path.length
    s_true = demo.true_s[m]
    s_true = s_true - np.floor((s_true[0] + 0.01) / L) * L
    idx = np.clip(np.searchsorted(prof.s, s_true), 0, len(prof.s) - 1)
    E = Rotation.from_matrix(Td[idx, :3, :3]).inv() * Rotation.from_matrix(demo.true_R_work_tcp[m])
    a = np.rad2deg(E.magnitude())
    v = np.interp(s_true, prof.s, prof.speed)
    ev = (v - demo.true_speed[m]) / demo.true_speed[m]
    return float(np.sqrt(np.mean(a**2))), float(a.max()), float(np.sqrt(np.mean(ev**2)))


def test_transfer_reproduces_orientation_and_speed(path, cell):
    demo = S.demonstration(path, seed=7)
    tp = skill.transfer_skill(demo, [path], cell)
    rms, mx, v_rms = score(tp, demo, path)
    assert rms < 1.0 and mx < 3.0 and v_rms < 0.05, (rms, mx, v_rms)
    # waypoints on the CAD path, raised by the standoff along the normal
    bead = np.array([k == "bead" for k in tp.kind])
    dp = skill.dense_path(path)
    p, _, n = dp.at(tp.s[bead])
    np.testing.assert_allclose(tp.T_work_tcp[bead, :3, 3], p + cell.process.standoff * n, atol=1e-9)
    # approach and retract along the tool axis, at the configured height
    assert tp.kind[0] == "approach" and tp.kind[-1] == "retract"
    d = tp.T_work_tcp[1, :3, 3] - tp.T_work_tcp[0, :3, 3]
    np.testing.assert_allclose(d, cell.process.approach_height * tp.T_work_tcp[1, :3, 2], atol=1e-12)
    on, off = tp.events
    assert on.on and on.index == 1 and not off.on and off.index == len(tp) - 2
    assert tp.where(5).startswith("waypoint 5 (bead 0, s = ")


def test_transfer_with_calibration_uses_it(path, cell):
    demo = S.demonstration(path, seed=8)
    tp = skill.transfer_skill(demo, [path], cell, calibration=demo.T_work_source)
    assert tp.registration.method == "calibration"
    np.testing.assert_array_equal(tp.registration.T_work_source, demo.T_work_source)
    # the bias is not modelled with a calibration: z is not used for positions anyway
    rms, _mx, v_rms = score(tp, demo, path)
    assert rms < 1.0 and v_rms < 0.05


def test_adjustments_scale_speed_offset_angles_and_override_spin(path, cell):
    demo = S.demonstration(path, seed=9)
    base = skill.transfer_skill(demo, [path], cell)
    adj = Adjustments(
        speed_scale=0.5,
        work_offset=math.radians(2.0),
        ranges=(RangeAdjustment(bead=0, s_from=0.2, s_to=0.4, spin=math.radians(45.0)),),
    )
    tp = skill.transfer_skill(demo, [path], cell.with_adjustments(adj))
    p0, p1 = base.profiles[0][1], tp.profiles[0][1]
    np.testing.assert_allclose(
        p1.speed, np.clip(p0.speed * 0.5, cell.process.min_bead_speed, None), rtol=1e-12
    )
    np.testing.assert_allclose(p1.work, p0.work + math.radians(2.0), atol=1e-12)
    inside = (p1.s >= 0.2) & (p1.s <= 0.4)
    np.testing.assert_allclose(p1.spin[inside], math.radians(45.0))
    bead = np.array([k == "bead" for k in tp.kind])
    s_wp = tp.s[bead]
    free = tp.spin_free[bead]
    assert not free[(s_wp > 0.2) & (s_wp < 0.4)].any() and free[s_wp > 0.5].all()
    # waypoints at the range boundaries
    assert np.min(np.abs(s_wp - 0.2)) < 0.0015 and np.min(np.abs(s_wp - 0.4)) < 0.0015


def test_gun_lead_and_lag_place_events(path):
    cell = cell_from_dict(
        {
            "tool": {"tcp_xyz_mm": [0, 0, 452]},
            "workpiece": {"xyz_mm": [0, 0, 0]},
            "io": {"on_lead_ms": 200, "off_lag_ms": -500},
        }
    )
    demo = S.demonstration(path, seed=10)
    tp = skill.transfer_skill(demo, [path], cell)
    on, off = tp.events
    assert on.wait == pytest.approx(0.2) and on.index == tp.beads[0].first
    # off: 0.5 s before the end, at a waypoint inserted there
    last = tp.beads[0].last
    seg_t = (
        np.linalg.norm(np.diff(tp.T_work_tcp[off.index : last + 1, :3, 3], axis=0), axis=1)
        / tp.speed[off.index + 1 : last + 1]
    )
    # to within one dense step (1 mm at about 40 mm/s)
    assert seg_t.sum() == pytest.approx(0.5, abs=0.03)


def test_two_beads_in_the_order_demonstrated(cell):
    outer = S.rounded_rectangle()
    inner = S.rounded_rectangle(width=0.4, height=0.2, radius=0.05)
    inner.bead = 1
    T = S.demonstration(outer, seed=11).T_work_source
    d_in = S.demonstration(inner, seed=12, T_work_source=T)
    d_out = S.demonstration(outer, seed=13, T_work_source=T)
    # the worker glues the inner bead first, then the outer one
    demo = S.SynthDemo(
        np.concatenate([d_in.t, d_in.t[-1] + 1.0 + d_out.t]),
        np.vstack([d_in.position, d_out.position]),
        np.vstack([d_in.quaternion, d_out.quaternion]),
    )
    tp = skill.transfer_skill(demo, [outer, inner], cell)
    assert [b.bead for b in tp.beads] == [1, 0]
    assert tp.beads[0].t_end < tp.beads[1].t_start
    assert [e.on for e in tp.events] == [True, False, True, False]
    assert [e.index for e in tp.events] == [
        tp.beads[0].first,
        tp.beads[0].last,
        tp.beads[1].first,
        tp.beads[1].last,
    ]
    kinds = list(tp.kind)
    assert kinds[0] == "approach" and kinds[tp.beads[0].last + 1] == "retract"
    assert kinds[tp.beads[1].first - 1] == "approach" and kinds[-1] == "retract"
    for info, (dp, prof, _) in zip(tp.beads, tp.profiles, strict=True):
        assert dp.bead == info.bead
        assert prof.s[-1] - prof.s[0] == pytest.approx(dp.length, abs=0.01)

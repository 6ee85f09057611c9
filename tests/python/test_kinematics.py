"""Kinematics of the bundled HP6: URDF loading, FK against an independent DH table."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import hp6glue
from hp6glue.robot import Robot, hp6_urdf_path

DEG = np.pi / 180


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.hp6()


def random_q(robot: Robot, n: int, seed: int = 0) -> np.ndarray:
    lim = robot.limits
    return np.random.default_rng(seed).uniform(lim.lower, lim.upper, size=(n, robot.dof))


def rotation_error(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Angle (rad) of A^T B per pose, accurate near zero (SciPy)."""
    R = np.einsum("nji,njk->nik", A[:, :3, :3], B[:, :3, :3])
    return Rotation.from_matrix(R).magnitude()


def dh_flange(q: np.ndarray) -> np.ndarray:
    """Standard DH model of the HP6, coded independently of the library (derivation in docs/kinematics.md)."""
    a = [0.150, 0.570, 0.155, 0, 0, 0]
    alpha = [-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, np.pi / 2, 0]
    d = [0.450, 0, 0, 0.640, 0, 0.095]
    sign = [1, 1, -1, -1, 1, -1]
    offset = [0, -np.pi / 2, 0, 0, 0, 0]
    n = len(q)
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for i in range(6):
        th = sign[i] * q[:, i] + offset[i]
        ct, st = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        A = np.zeros((n, 4, 4))
        A[:, 0] = np.stack([ct, -st * ca, st * sa, a[i] * ct], axis=1)
        A[:, 1] = np.stack([st, ct * ca, -ct * sa, a[i] * st], axis=1)
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3], A[:, 3, 3] = sa, ca, d[i], 1
        T = T @ A
    C = np.eye(4)
    C[:3, :3] = [[0, 0, 1], [0, -1, 0], [1, 0, 0]]
    return T @ C


def test_public_entry_point(robot: Robot) -> None:
    assert hp6glue.Robot is Robot
    assert robot.dof == 6
    assert robot.joint_names == ["joint_1_s", "joint_2_l", "joint_3_u", "joint_4_r", "joint_5_b", "joint_6_t"]
    assert robot.link_names[0] == "base_link" and robot.link_names[-1] == "tool0"
    np.testing.assert_allclose(robot.limits.lower[:3], np.array([-170, -90, -175]) * DEG)
    np.testing.assert_allclose(robot.limits.upper[:3], np.array([170, 155, 250]) * DEG)


def test_fk_matches_independent_dh_10k(robot: Robot) -> None:
    q = random_q(robot, 10_000, seed=1)
    T = robot.fk(q, frame="flange")
    T_dh = dh_flange(q)
    assert np.abs(T[:, :3, 3] - T_dh[:, :3, 3]).max() < 1e-9  # m
    # rotation error angle (rad)
    assert rotation_error(T, T_dh).max() < 1e-9
    # tool0 = flange rotated by rpy (pi, -pi/2, 0): z out of the flange face.
    T0 = robot.fk(q)
    np.testing.assert_allclose(T0[:, :3, 2], T[:, :3, 0], atol=1e-12)
    np.testing.assert_allclose(T0[:, :3, 3], T[:, :3, 3], atol=1e-12)


def test_zero_pose_and_single_input(robot: Robot) -> None:
    T = robot.fk(np.zeros(6), frame="flange")
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, 3], [0.885, 0, 1.175], atol=1e-12)


def test_link_poses_end_at_tip(robot: Robot) -> None:
    q = random_q(robot, 50, seed=2)
    P = robot.link_poses(q)
    assert P.shape == (50, len(robot.link_names), 4, 4)
    np.testing.assert_allclose(P[:, -1], robot.fk(q), atol=1e-14)
    np.testing.assert_allclose(P[:, 0], np.broadcast_to(np.eye(4), (50, 4, 4)))
    for i, name in enumerate(robot.link_names):
        np.testing.assert_allclose(P[:, i], robot.fk(q, frame=name), atol=1e-14)


def test_collision_geometry_is_sized_to_the_arm(robot: Robot) -> None:
    trimesh = pytest.importorskip("trimesh")
    geoms = robot.collision_geometry()
    assert {g["link"] for g in geoms} == set(robot.link_names[:7])
    # The union of link meshes at the zero pose spans the arm: base to beyond the wrist, flange reached.
    pts = []
    P = robot.link_poses(np.zeros(6))
    for g in geoms:
        m = trimesh.load(g["mesh_path"])
        assert m.is_watertight
        T = P[robot.link_names.index(g["link"])] @ g["origin"]
        pts.append(trimesh.transform_points(m.vertices, T))
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    assert 0.0 <= lo[2] < 0.01 and 1.20 < hi[2] < 1.35  # floor to the top of the forearm
    assert 0.88 < hi[0] < 0.9  # the flange face at x = 0.885
    assert 0.1 < hi[1] < 0.25 and -0.25 < lo[1] < -0.1  # widest part (base, turret) about 0.3-0.4 m


def test_errors(robot: Robot) -> None:
    with pytest.raises(hp6glue.InputError, match="nope"):
        Robot.from_urdf(hp6_urdf_path(), base="base_link", tip="nope")
    with pytest.raises(ValueError, match="q"):
        robot.fk(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="frame"):
        robot.fk(np.zeros(6), frame="nope")
    with pytest.raises(ValueError, match="not finite"):
        robot.fk(np.full(6, np.nan))


def test_set_limits_override() -> None:
    r = Robot.hp6()
    r.set_limits(upper=np.full(6, 1.0), lower=np.full(6, -1.0))
    np.testing.assert_allclose(r.limits.upper, 1.0)
    with pytest.raises(ValueError):
        r.set_limits(velocity=np.zeros(6))


# ---- Jacobian -------------------------------------------------------------------------------------


def test_jacobian_matches_finite_differences(robot: Robot) -> None:
    q = random_q(robot, 30, seed=3)
    J = robot.jacobian(q, frame="flange")
    assert J.shape == (30, 6, 6)
    h = 1e-6
    T0 = robot.fk(q, frame="flange")
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        T1 = robot.fk(q + dq, frame="flange")
        v = (T1[:, :3, 3] - T0[:, :3, 3]) / h
        w = Rotation.from_matrix(np.einsum("nij,nkj->nik", T1[:, :3, :3], T0[:, :3, :3])).as_rotvec() / h
        np.testing.assert_allclose(J[:, :3, j], v, atol=2e-6)
        np.testing.assert_allclose(J[:, 3:, j], w, atol=2e-6)


# ---- closed-form IK -------------------------------------------------------------------------------


def test_ik_round_trip_100k(robot: Robot) -> None:
    """Every branch reproduces the pose; the generating joints are always among the valid solutions."""
    worst_p = worst_r = 0.0
    found = total = 0
    for chunk in range(5):
        q = random_q(robot, 20_000, seed=100 + chunk)
        T = robot.fk(q)
        sol = robot.ik(T)
        assert sol.q.shape == (20_000, 32, 6)
        assert np.all(sol.status == 0)
        idx = np.nonzero(sol.exists)
        T_back = robot.fk(sol.q[idx])
        worst_p = max(worst_p, np.abs(T_back[:, :3, 3] - T[idx[0], :3, 3]).max())
        worst_r = max(worst_r, rotation_error(T_back, T[idx[0]]).max())
        d = np.max(np.abs(sol.q - q[:, None, :]), axis=2)
        found += int(np.any((d < 1e-7) & sol.valid, axis=1).sum())
        total += len(q)
        assert np.all(np.isnan(sol.q[~sol.exists]))
        assert np.all(sol.solver[sol.exists] == 1)
    assert worst_p < 1e-9 and worst_r < 1e-9
    assert found == total == 100_000


def test_ik_branch_count_and_limits(robot: Robot) -> None:
    """A generic pose in the middle of the workspace has all 8 branches; turns are +-360 deg apart."""
    q = np.array([[0.2, -0.3, 0.9, 0.5, -0.7, 0.4]])
    sol = robot.ik(robot.fk(q), turns=False)
    assert sol.q.shape == (1, 8, 6) and sol.exists.all()
    solt = robot.ik(robot.fk(q))
    lim = robot.limits
    inside = np.all((solt.q >= lim.lower - 1e-9) & (solt.q <= lim.upper + 1e-9), axis=2)
    np.testing.assert_array_equal(solt.valid, inside & solt.exists)
    # T alternatives differ by exactly 2 pi in T only.
    base, alt = solt.q[0, 0], solt.q[0, 2]  # slot bits: U turn = bit 0, T turn = bit 1
    assert solt.turn_joints == [2, 5]
    np.testing.assert_allclose(np.abs(alt - base), [0, 0, 0, 0, 0, 2 * np.pi], atol=1e-12)
    m = np.minimum(solt.q - lim.lower, lim.upper - solt.q).min(axis=2)
    np.testing.assert_allclose(solt.limit_margin[solt.exists], m[solt.exists], atol=1e-12)


def test_ik_unreachable_gets_status_not_exception(robot: Robot) -> None:
    T = np.broadcast_to(np.eye(4), (3, 4, 4)).copy()
    T[0, :3, 3] = [3.0, 0, 0.5]  # 3 m away
    T[1, :3, 3] = [0.8, 0, 0.6]  # reachable
    T[2, :3, 3] = [0.3, 0.2, -1.5]  # far below the floor
    sol = robot.ik(T)
    assert sol.status[0] == 1 and sol.status[2] == 1 and sol.status[1] in (0, 2)
    assert np.all(np.isnan(sol.q[0])) and not sol.valid[0].any()


def test_ik_singularity_distances(robot: Robot) -> None:
    def at_generator(q: np.ndarray):
        sol = robot.ik(robot.fk(q))
        k = np.argmin(np.nan_to_num(np.max(np.abs(sol.q[0] - q[0]), axis=1), nan=9.0))
        return sol.wrist_singularity[0, k], sol.shoulder_singularity[0, k], sol.elbow_singularity[0, k]

    assert at_generator(np.array([[0.1, 0.2, 0.3, 0.4, 0.0, 0.6]]))[0] < 1e-9  # B = 0
    np.testing.assert_allclose(at_generator(np.array([[0.1, 0.2, 0.3, 0.4, 0.3, 0.6]]))[0], 0.3, atol=1e-9)
    # Stretched arm: the U->wrist line continues the L arm -> elbow distance 0.
    psi = np.arctan2(0.155, 0.640)
    assert at_generator(np.array([[0.0, 0.4, np.pi / 2 - psi, 0.0, 0.3, 0.0]]))[2] < 1e-6
    # Zero pose: wrist centre 0.150 + 0.640 = 0.790 m from the S axis; elbow psi from folded/stretched.
    _, s, e = at_generator(np.zeros((1, 6)))
    np.testing.assert_allclose([s, e], [0.790, np.pi / 2 - psi], atol=1e-9)


def test_ik_with_tool_offset(robot: Robot) -> None:
    T_E_T = np.eye(4)
    T_E_T[:3, :3] = Rotation.from_euler("y", 30, degrees=True).as_matrix()
    T_E_T[:3, 3] = [0.0, 0.05, 0.25]
    q = random_q(robot, 2000, seed=4)
    T_tool = robot.fk(q) @ T_E_T
    sol = robot.ik(T_tool, tool=T_E_T)
    idx = np.nonzero(sol.exists)
    back = robot.fk(sol.q[idx]) @ T_E_T
    assert np.abs(back - T_tool[idx[0]]).max() < 1e-9
    d = np.max(np.abs(sol.q - q[:, None, :]), axis=2)
    assert np.all(np.any((d < 1e-7) & sol.valid, axis=1))


# ---- RCONF ----------------------------------------------------------------------------------------


def test_rconf_flags_tell_the_branches_apart(robot: Robot) -> None:
    q = random_q(robot, 3000, seed=5)
    sol = robot.ik(robot.fk(q))
    flags = sol.rconf
    for i in range(len(q)):
        v = np.flatnonzero(sol.valid[i])
        keys = [tuple(f) for f in flags[i, v]]
        for key in set(keys):
            same = v[[k == key for k in keys]]
            # Only U's second turn has no flag: solutions sharing flags differ by 2 pi in U alone.
            assert len(same) <= 2
            if len(same) == 2:
                diff = np.abs(sol.q[i, same[0]] - sol.q[i, same[1]])
                np.testing.assert_allclose(diff, [0, 0, 2 * np.pi, 0, 0, 0], atol=1e-9)


def test_rconf_yaskawa_sample_tool_down_front(robot: Robot) -> None:
    """Yaskawa's sample: a tool-down pose in front of the robot is 1,0,0 (No-flip, Upper, Front)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool0 z pointing down, x forward
    T[:3, 3] = [0.8, 0.0, 0.3]
    sol = robot.ik(T)
    # The natural teach pose: front, elbow up, R near 0 and B near -90 deg.
    k = np.nanargmin(
        np.where(sol.valid[0], np.abs(sol.q[0, :, 3]) + np.abs(sol.q[0, :, 5]) + 10 * sol.slots[:, 0], np.inf)
    )
    qn = sol.q[0, k]
    assert abs(qn[3]) < 1e-9 and -np.pi / 2 - 0.6 < qn[4] < -0.2
    np.testing.assert_array_equal(robot.rconf(qn), [1, 0, 0, 0, 0, 0])


def test_rconf_reverse_and_conventions(robot: Robot) -> None:
    q = random_q(robot, 500, seed=6)
    flags = robot.rconf(q)
    T = robot.fk(q)
    q2, found = robot.ik_rconf(T, flags)
    assert found.all()
    np.testing.assert_array_equal(robot.rconf(q2), flags)
    assert np.abs(robot.fk(q2) - T).max() < 1e-9
    same = np.max(np.abs(q2 - q), axis=1) < 1e-7
    u_twin = np.abs(np.abs(q2[:, 2] - q[:, 2]) - 2 * np.pi) < 1e-7
    assert np.all(same | u_twin)
    # Turn flags: T beyond +-180 deg.
    qq = np.zeros((3, 6))
    qq[:, 5] = np.deg2rad([179.0, 180.0, -200.0])
    np.testing.assert_array_equal(robot.rconf(qq)[:, 4], [0, 1, 1])
    r2 = Robot.hp6()
    from hp6glue.robot import RconfConvention

    r2.rconf_convention = RconfConvention(invert_front=True, turn_signed=True)
    f2 = r2.rconf(qq)
    np.testing.assert_array_equal(f2[:, 2], 1 - robot.rconf(qq)[:, 2])
    np.testing.assert_array_equal(f2[:, 4], [0, 1, 0])
    r2.rconf_convention = RconfConvention(flip_rule="r_range")
    qf = np.array([[0, 0, 0, 0.0, 0.5, 0], [0, 0, 0, 2.0, 0.5, 0]])
    np.testing.assert_array_equal(r2.rconf(qf)[:, 0], [0, 1])
    with pytest.raises(ValueError, match="flip_rule"):
        r2.rconf_convention = RconfConvention(flip_rule="x")
        r2.rconf(qf)


# ---- numeric IK -----------------------------------------------------------------------------------


def test_numeric_ik_seeded_from_closed_form(robot: Robot) -> None:
    q = random_q(robot, 200, seed=7)
    T = robot.fk(q)
    res = robot.ik_numeric(T, q_ref=q + 0.01)
    assert res.solver == "kdl_lma" and res.converged.all()
    np.testing.assert_allclose(res.q, q, atol=1e-7)
    res2 = robot.ik_numeric(T, seed=q + 0.02, solver="nr_jl")
    assert res2.solver == "kdl_nr_jl" and res2.converged.mean() > 0.95
    sol = robot.ik(T[:20], solver="lma")
    assert np.all(sol.solver[sol.exists] == 2)
    idx = np.nonzero(sol.exists)
    assert np.abs(robot.fk(sol.q[idx]) - T[idx[0]]).max() < 1e-8


def test_calibrated_urdf_uses_numeric_solver(tmp_path) -> None:
    """A URDF with small calibration offsets: the closed form only seeds KDL, which says so."""
    src = hp6_urdf_path()
    text = src.read_text()
    text = text.replace('filename="meshes/', f'filename="{src.parent}/meshes/')
    text = text.replace('xyz="0.640 0 0.155"', 'xyz="0.6405 0.0008 0.1552"')
    p = tmp_path / "hp6_cal.urdf"
    p.write_text(text)
    r = Robot.from_urdf(p)
    assert r.closed_form == "approximate"
    q = random_q(r, 300, seed=8)
    T = r.fk(q)
    sol = r.ik(T)
    assert np.all(sol.solver[sol.exists] == 2)
    idx = np.nonzero(sol.exists)
    assert np.abs(r.fk(sol.q[idx]) - T[idx[0]]).max() < 1e-8
    d = np.max(np.abs(sol.q - q[:, None, :]), axis=2)
    assert np.mean(np.any((d < 1e-6) & sol.valid, axis=1)) > 0.98
    with pytest.raises(ValueError, match="approximate"):
        r.ik(T, solver="closed_form")


# ---- path IK --------------------------------------------------------------------------------------


def _wrist_bend(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Angle between the R and T axes (the wrist bend |B|) from link poses: independent of the IK."""
    P = robot.link_poses(q)
    i4, i6 = robot.link_names.index("link_4_r"), robot.link_names.index("link_6_t")
    c = np.einsum("ni,ni->n", P[:, i4, :3, 0], P[:, i6, :3, 0])
    return np.arccos(np.clip(c, -1, 1))


def test_path_through_wrist_singularity_is_reported_at_the_right_index(robot: Robot) -> None:
    q_sing = np.array([0.3, 0.2, -0.1, 0.0, 0.0, 0.5])
    T0 = robot.fk(q_sing)
    t = np.linspace(-0.3, 0.3, 121)
    T = np.repeat(T0[None], len(t), axis=0)
    T[:, 2, 3] += t  # straight vertical line, fixed orientation, B = 0 at t = 0
    # Left alone, path IK avoids the singularity on another branch; start on the one that crosses it.
    assert robot.path_ik(T, max_step=0.2).ok
    res = robot.path_ik(T, max_step=0.2, q_start=q_sing)
    bend = _wrist_bend(robot, res.q)
    assert np.abs(robot.fk(res.q) - T).max() < 1e-9
    expected = int(np.argmax(bend < np.deg2rad(5.0)))
    assert 0 < expected < 60
    assert res.first_failure == expected and res.reason == "singularity", res.message
    assert str(expected) in res.message
    np.testing.assert_array_equal(res.status == 3, bend < np.deg2rad(5.0) - 1e-9)


def test_path_passing_near_the_wrist_singularity(robot: Robot) -> None:
    q_sing = np.array([0.3, 0.2, -0.1, 0.0, 0.0, 0.5])
    T0 = robot.fk(q_sing)
    t = np.linspace(-0.3, 0.3, 121)
    T = np.repeat(T0[None], len(t), axis=0)
    T[:, 2, 3] += t
    T[:, :3, 3] += 0.002 * T0[:3, 1]  # 2 mm beside the singular point: R must swing half a turn
    res = robot.path_ik(T, max_step=0.2, wrist_singularity=np.deg2rad(1.0), q_start=q_sing)
    assert res.reason in ("singularity", "configuration_change")
    assert 50 <= res.first_failure <= 70


def _arc_poses(alpha_deg: np.ndarray, rho: np.ndarray, z: float = 0.5) -> np.ndarray:
    a = np.deg2rad(alpha_deg)
    T = np.zeros((len(a), 4, 4))
    down = np.diag([-1.0, 1.0, -1.0])  # tool0 z down
    Rz = Rotation.from_euler("z", a[:, None]).as_matrix()
    T[:, :3, :3] = Rz @ down
    T[:, 0, 3], T[:, 1, 3], T[:, 2, 3], T[:, 3, 3] = rho * np.cos(a), rho * np.sin(a), z, 1
    return T


def test_path_forcing_a_configuration_change(robot: Robot) -> None:
    """Start far out in front (only the front branch reaches), end past S = +170 deg (only rear fits)."""
    alpha = np.linspace(150, 200, 101)
    rho = np.interp(alpha, [150, 165, 200], [1.15, 0.7, 0.7])
    T = _arc_poses(alpha, rho)
    # The wrist centre's azimuth decides S for the front branch (tool-down: it is above the flange).
    expected = int(np.argmax(alpha > 170.0 + 1e-9))
    res = robot.path_ik(T, max_step=0.3)
    assert res.first_failure == expected, res.message
    assert res.reason == "configuration_change"
    assert res.branch[expected - 1] // 4 == 0 and res.branch[-1] // 4 == 1  # front, then rear
    ok = res.status == 0
    assert np.abs(robot.fk(res.q[ok]) - T[ok]).max() < 1e-9


def test_path_spin_freedom_keeps_a_path_feasible(robot: Robot) -> None:
    """A pose beyond T's range with the nominal spin becomes reachable by spinning the nozzle."""
    r = Robot.hp6()
    lim = r.limits
    upper = lim.upper.copy()
    upper[5] = np.deg2rad(20.0)
    lower = lim.lower.copy()
    lower[5] = np.deg2rad(-20.0)
    r.set_limits(lower=lower, upper=upper)
    q = np.zeros((40, 6))
    q[:, 1], q[:, 2], q[:, 4] = 0.2, 0.1, -1.2
    q[:, 5] = np.deg2rad(np.linspace(0, 40, 40))  # T would have to pass +20 deg
    T = r.fk(q)
    fixed = r.path_ik(T, max_step=0.2)
    assert not fixed.ok and fixed.reason in ("joint_limit", "configuration_change")
    spun = r.path_ik(T, max_step=0.2, spin_range=(-np.pi / 2, np.pi / 2), spin_step=np.deg2rad(2))
    assert spun.ok, spun.message
    assert np.all(np.abs(spun.spin) <= np.pi / 2 + 1e-12) and np.abs(spun.spin).max() > np.deg2rad(15)
    Rz = Rotation.from_euler("z", spun.spin[:, None]).as_matrix()
    T_spun = T.copy()
    T_spun[:, :3, :3] = T[:, :3, :3] @ Rz
    assert np.abs(r.fk(spun.q) - T_spun).max() < 1e-9
    assert np.all(spun.q[:, 5] <= upper[5] + 1e-9)


def test_path_unreachable_and_steps(robot: Robot) -> None:
    q = np.zeros((10, 6))
    q[:, 1], q[:, 4] = 0.3, -1.0
    q[:, 0] = np.linspace(0, 0.9, 10)
    T = robot.fk(q)
    T[6, :3, 3] = [5.0, 0, 0]
    res = robot.path_ik(T, max_step=0.5)
    assert res.first_failure == 6 and res.reason == "unreachable"
    assert np.all(np.isnan(res.q[6])) and res.status[7] == 0
    small = robot.path_ik(robot.fk(q), max_step=0.05)
    assert small.reason == "joint_step" and small.first_failure == 1


# ---- pulses ---------------------------------------------------------------------------------------


def test_pulses_round_trip_and_rc1g(tmp_path) -> None:
    from hp6glue.robot import Pulses

    p = Pulses((1341.0, 1341.0, -1341.0, 1000.0, 1000.0, 622.0), (10.0, 0.0, 0.0, -3.0, 0.0, 0.0))
    q = np.deg2rad([[10.0, -20.0, 30.0, 45.0, -90.0, 180.0]])
    pulses = p.to_pulses(q)
    np.testing.assert_array_equal(pulses, [[13420, -26820, -40230, 44997, -90000, 111960]])
    np.testing.assert_allclose(p.to_joints(pulses), q, atol=np.deg2rad(0.5 / 622))
    prm = "//RC1G\n" + "\n".join(
        ",".join(str(v) for v in row)
        for row in np.arange(1000).reshape(100, 10) * 0
        + np.where(np.arange(1000).reshape(100, 10) >= 980, 360, 1)
    )
    f = tmp_path / "ALL.PRM"
    f.write_text(prm + "\n//RC2G\n5,5\n")
    got = Pulses.from_rc1g(f)
    np.testing.assert_allclose(got.pulses_per_deg, [4096.0] * 6)
    with pytest.raises(hp6glue.InputError, match="RC1G"):
        Pulses.from_rc1g("//RC1G\n1,2,3\n")


def test_margins_agree_with_ik_flags(robot: Robot) -> None:
    q = random_q(robot, 2000, seed=12)
    sol = robot.ik(robot.fk(q))
    m = robot.margins(q)
    d = np.nan_to_num(np.max(np.abs(sol.q - q[:, None, :]), axis=2), nan=9.0)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(q))
    np.testing.assert_allclose(m["wrist"], sol.wrist_singularity[rows, k], atol=1e-9)
    np.testing.assert_allclose(m["shoulder"], sol.shoulder_singularity[rows, k], atol=1e-9)
    np.testing.assert_allclose(m["elbow"], sol.elbow_singularity[rows, k], atol=1e-7)
    np.testing.assert_allclose(m["limit"].min(axis=1), sol.limit_margin[rows, k], atol=1e-9)


# Property test: edge and near-singular configurations (B near 0, joints at their limits, stretched arm).
_angle = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    u=st.lists(_angle, min_size=6, max_size=6),
    b_small=st.sampled_from([None, 0.0, 1e-7, -1e-7, 1e-4]),
    at_limit=st.sampled_from([None, 0, 1, 2, 3, 4, 5]),
)
def test_ik_round_trip_property(
    robot: Robot, u: list[float], b_small: float | None, at_limit: int | None
) -> None:
    lim = robot.limits
    q = lim.lower + (np.asarray(u) + 1) / 2 * (lim.upper - lim.lower)
    if b_small is not None:
        q[4] = b_small
    if at_limit is not None:
        q[at_limit] = lim.upper[at_limit]
    T = robot.fk(q)
    sol = robot.ik(T)
    assert sol.status[0] == 0
    ex = sol.exists[0]
    back = robot.fk(sol.q[0, ex])
    assert np.abs(back - T).max() < 1e-9
    # The generating joints are found, except that at B = 0 exactly only R + T is defined. R and T span
    # exactly 360 / 720 deg: a joint at the very end of such a range is the same position as one turn
    # back from the other end, and either may be returned.
    # Near B = 0, R and T individually are only determined to ~eps / |B| (their sum stays exact).
    tol = 1e-7 if abs(np.sin(q[4])) > 1e-6 else 1e-2
    diff = sol.q[0] - q
    for j in (3, 5):
        if min(abs(q[j] - lim.lower[j]), abs(q[j] - lim.upper[j])) > 1e-12:
            continue
        turn = np.round(diff[:, j] / (2 * np.pi)) * 2 * np.pi
        diff[:, j] = np.where(np.abs(diff[:, j] - turn) < tol, diff[:, j] - turn, diff[:, j])
    d = np.max(np.abs(diff), axis=1)
    if abs(np.sin(q[4])) < 1e-12:
        s = sol.q[0, :, 3] + sol.q[0, :, 5] - q[3] - q[5]
        assert np.any(np.abs((s + np.pi) % (2 * np.pi) - np.pi) < 1e-9)
    else:
        assert np.any((d < tol) & sol.valid[0])

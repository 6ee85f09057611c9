"""Kinematics of the bundled HP6: URDF loading, FK against an independent DH table."""

from __future__ import annotations

import numpy as np
import pytest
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

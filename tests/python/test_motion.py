"""The one MOVL motion model (hp6glue.motion) against SciPy's Rotation/Slerp, an independent implementation."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hp6glue import motion


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()
    T[:, :3, 3] = rng.uniform(-0.5, 0.5, (n, 3))
    return T


def test_interpolation_is_linear_in_position_and_slerped_in_proportion():
    rng = np.random.default_rng(7)
    T = _poses(rng, 4)
    Ti, seg = motion.interpolate_movl(T, step=0.01, angle_step=math.radians(2.0))
    assert seg[0] == 0 and seg[-1] == 2 and np.all(np.diff(seg) >= 0)
    np.testing.assert_allclose(Ti[-1], T[-1], atol=1e-12)
    for k in range(3):
        rows = np.flatnonzero(seg == k)[: -1 if k == 2 else None]
        a, b = T[k, :3, 3], T[k + 1, :3, 3]
        u = motion.segment_fraction(
            Ti[rows, :3, 3], np.repeat(a[None], len(rows), 0), np.repeat(b[None], len(rows), 0)
        )
        np.testing.assert_allclose(Ti[rows, :3, 3], a + u[:, None] * (b - a), atol=1e-12)  # on the chord
        ref = Slerp([0.0, 1.0], Rotation.from_matrix(T[k : k + 2, :3, :3]))(u).as_matrix()
        np.testing.assert_allclose(Ti[rows, :3, :3], ref, atol=1e-9)
        steps = np.linalg.norm(np.diff(Ti[np.flatnonzero(seg == k), :3, 3], axis=0), axis=1)
        assert steps.max() <= 0.01 + 1e-12
    angles = motion.relative_angle(Ti[:-1, :3, :3], Ti[1:, :3, :3])
    assert angles.max() <= math.radians(2.0) + 1e-9


def test_slerp_along_stations_matches_scipy_and_clips():
    rng = np.random.default_rng(3)
    s = np.cumsum(rng.uniform(0.01, 0.1, 6))
    R = Rotation.random(6, random_state=5)
    at = np.concatenate([rng.uniform(s[0], s[-1], 50), [s[0] - 1.0, s[-1] + 1.0, s[-1]]])
    got = motion.slerp_along(s, R.as_matrix(), at)
    ref = Slerp(s, R)(np.clip(at, s[0], s[-1])).as_matrix()
    np.testing.assert_allclose(got, ref, atol=1e-9)


def test_relative_angle_and_spin_about_tool_z():
    rng = np.random.default_rng(11)
    T = _poses(rng, 20)
    spin = rng.uniform(-math.pi, math.pi, 20)
    Ts = motion.spin_about_tool_z(T, spin)
    ref = (Rotation.from_matrix(T[:, :3, :3]) * Rotation.from_euler("z", spin[:, None])).as_matrix()
    np.testing.assert_allclose(Ts[:, :3, :3], ref, atol=1e-12)
    np.testing.assert_array_equal(Ts[:, :3, 3], T[:, :3, 3])
    np.testing.assert_allclose(motion.relative_angle(T[:, :3, :3], Ts[:, :3, :3]), np.abs(spin), atol=1e-9)
    # the fraction along a segment is clipped, and 0 on a segment of no length
    p = np.array([[2.0, 0, 0], [-1.0, 0, 0], [0.25, 1, 0], [5.0, 5, 5]])
    a = np.zeros((4, 3))
    b = np.array([[1.0, 0, 0]] * 3 + [[0.0, 0, 0]])
    np.testing.assert_allclose(motion.segment_fraction(p, a, b), [1.0, 0.0, 0.25, 0.0])

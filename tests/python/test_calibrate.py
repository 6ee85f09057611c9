"""Calibration: pivot (tip offset) against simulated pivoting, point registration against known transforms."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hp6glue import frames
from hp6glue.calibrate import Calibration, pivot_calibration, register_points
from hp6glue.capture import simulate as sim
from hp6glue.capture.writers import write_fieldtrip_csv
from hp6glue.errors import InputError


def _poses(tf):
    return frames.quat_to_matrix(tf.quaternion[0]), tf.position[0]


def test_pivot_recovers_the_tip_offset_to_half_a_mm_with_half_a_degree_noise():
    T_MT = sim.default_T_marker_tip()
    errs = []
    for seed in range(8):
        tf = sim.simulate_pivot(
            T_MT,
            (0.45, -0.1, 0.25),
            n=1000,
            orientation_noise=np.radians(0.5),
            position_noise=0.0003,
            seed=seed,
        )
        res = pivot_calibration(_poses(tf))
        errs.append(res.tip_in_marker - T_MT[:3, 3])
        np.testing.assert_allclose(res.pivot_in_source, (0.45, -0.1, 0.25), atol=1e-3)
        # residual RMS is the noise level: 0.5 deg at a 16 cm lever ~ 1.4 mm per axis, plus 0.3 mm
        assert 1e-3 < res.rms < 4e-3
    rms = float(np.sqrt(np.mean(np.sum(np.square(errs), axis=1))))
    assert rms < 0.5e-3, rms


def test_pivot_ransac_rejects_outliers_where_plain_least_squares_fails():
    T_MT = sim.default_T_marker_tip()
    tf = sim.simulate_pivot(T_MT, n=800, seed=11)
    R, p = _poses(tf)
    # 20 % of the samples disturbed the same way (metal near the sensor shifts it by 3 cm)
    bad = np.random.default_rng(0).random(p.shape[0]) < 0.2
    p = p.copy()
    p[bad] += (0.03, 0.0, -0.01)
    robust = pivot_calibration((R, p))
    plain = pivot_calibration((R, p), ransac=False)
    assert np.linalg.norm(robust.tip_in_marker - T_MT[:3, 3]) < 0.5e-3
    # the disturbance drags the least-squares pivot point by ~20 % of 3 cm; RANSAC ignores it
    pivot = np.array([0.5, 0.0, 0.3])
    assert np.linalg.norm(plain.pivot_in_source - pivot) > 4e-3
    assert np.linalg.norm(robust.pivot_in_source - pivot) < 1e-3
    assert plain.rms > 3 * robust.rms
    assert not robust.inliers[bad].any() and robust.inliers[~bad].mean() > 0.95


def test_pivot_refuses_too_little_rotation_and_says_how_much():
    tf = sim.simulate_pivot(n=600, max_tilt=np.radians(4), seed=1)
    with pytest.raises(InputError, match=r"too little rotation.*deg about the second"):
        pivot_calibration(_poses(tf))
    # rotation about one axis only: the offset along that axis is unobservable
    n = 300
    R = Rotation.from_rotvec(np.outer(np.linspace(-1, 1, n), [0, 0, 1])).as_matrix()
    p = np.array([0.5, 0, 0.2]) - R @ np.array([0.01, 0.02, 0.15])
    with pytest.raises(InputError, match=r"0\.0 deg about the second"):
        pivot_calibration((R, p))


def test_register_points_recovers_a_known_transform_with_residuals():
    rng = np.random.default_rng(3)
    T = frames.make_transform(Rotation.from_rotvec([0.3, -1.2, 2.0]).as_matrix(), [0.4, -0.2, 0.1])
    W = rng.uniform(-0.3, 0.3, (6, 3))
    S = frames.apply(frames.invert(T), W)
    reg = register_points(S, W)
    np.testing.assert_allclose(reg.T_work_source, T, atol=1e-12)
    assert reg.rms < 1e-12
    noisy = S + rng.normal(0, 0.001, S.shape)
    reg = register_points(noisy, W)
    # residuals are the independent per-point distances
    np.testing.assert_allclose(
        reg.residuals, np.linalg.norm(frames.apply(reg.T_work_source, noisy) - W, axis=1)
    )
    assert reg.rms < 0.002
    # three points are enough
    assert register_points(S[:3], W[:3]).rms < 1e-12


def test_register_points_refuses_bad_point_sets():
    W = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0.0005, 0]])
    with pytest.raises(InputError, match="collinear"):
        register_points(W, W)
    D = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.0001, 0], [0, 0.2, 0]])
    with pytest.raises(InputError, match="points 1 and 2 are duplicated"):
        register_points(D, D)
    with pytest.raises(InputError, match="at least 3"):
        register_points(W[:2], W[:2])


def test_cli_pivot_and_register_write_one_calibration(tmp_path):
    T_MT = sim.default_T_marker_tip()
    tf = sim.simulate_pivot(T_MT, n=900, seed=4)
    rec = tmp_path / "pivot.csv"
    write_fieldtrip_csv(rec, tf, units="cm")
    cal = tmp_path / "calibration.json"
    out = subprocess.run(
        [sys.executable, "-m", "hp6glue", "calibrate", "pivot", str(rec), "--out", str(cal), "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert np.linalg.norm(np.array(json.loads(out)["tip_in_marker_m"]) - T_MT[:3, 3]) < 0.5e-3
    T = frames.make_transform(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix(), [0.5, 0.0, 0.2])
    W = np.array([[0, 0, 0], [0.4, 0, 0], [0.4, 0.25, 0], [0, 0.25, 0.01]])
    S = frames.apply(frames.invert(T), W)
    pts = tmp_path / "points.csv"
    pts.write_text(
        "name,source_x_mm,source_y_mm,source_z_mm,work_x_mm,work_y_mm,work_z_mm\n"
        + "".join(
            f"P{i},{s[0] * 1e3!r},{s[1] * 1e3!r},{s[2] * 1e3!r},{w[0] * 1e3!r},{w[1] * 1e3!r},{w[2] * 1e3!r}\n"
            for i, (s, w) in enumerate(zip(S.tolist(), W.tolist(), strict=True))
        )
    )
    subprocess.run(
        [sys.executable, "-m", "hp6glue", "calibrate", "register", str(pts), "--out", str(cal)],
        capture_output=True,
        text=True,
        check=True,
    )
    c = Calibration.load(cal)
    np.testing.assert_allclose(c.T_work_source, T, atol=1e-9)
    np.testing.assert_allclose(c.T_marker_tip[:3, 3], T_MT[:3, 3], atol=0.5e-3)
    little = sim.simulate_pivot(n=300, max_tilt=np.radians(3), seed=2)
    write_fieldtrip_csv(rec, little, units="cm")
    bad = subprocess.run(
        [sys.executable, "-m", "hp6glue", "calibrate", "pivot", str(rec)], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "too little rotation" in bad.stderr and "pivot.csv" in bad.stderr

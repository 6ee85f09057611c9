"""Capture on the real corpus (shereus/HelicalAxisProject LIBERTY recordings): rate, duplicates, motion.

What the files are (corpus README): two sensors, one turned by about 90 deg per trial; host Unix time written
in bursts; many rows repeating the previous one; units not stated.
"""

from __future__ import annotations

import numpy as np
import pytest

from hp6glue import frames
from hp6glue.capture import read_recording

FILES = ["Polhemus_90degXclean_data.csv", "Polhemus_90degY_2data.csv", "Polhemus_90degZ_1data.csv"]
pytestmark = pytest.mark.corpus


def _rows(path):
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    return raw[:, 0], raw[:, 1:]


@pytest.mark.parametrize("name", FILES)
def test_true_rate_and_duplicates(corpus, name):
    path = corpus / "liberty" / name
    demos = read_recording(path)
    assert [d.sensor for d in demos] == [1, 2]
    host, vals = _rows(path)
    # independent count: rows equal to the previous row in every value column (time excluded)
    dup_rows = int(np.all(vals[1:] == vals[:-1], axis=1).sum())
    assert dup_rows > 0.3 * len(vals)  # "many exact duplicate rows"
    for d in demos:
        # Each frame of this recording appears as 3 rows (sensor 1 updated, sensor 2 updated, repeat), and new
        # samples arrive every 8.33 ms inside the host's write bursts: the tracker ran at 120 Hz (the LIBERTY's
        # half rate). The measured rate is a least-squares fit over ~8 s of bursty host time; 2 % tolerance
        # covers the burst latency (up to ~0.33 s at either end of the fit).
        assert d.rate_hz == 120.0
        assert abs(d.rate_measured_hz - 120.0) < 2.4
        assert "duplicate structure" in d.rate_method
        assert d.issue_count("duplicate_rows") == dup_rows
        cols = [0, 1, 2, 3, 8, 9, 10] if d.sensor == 1 else [4, 5, 6, 7, 11, 12, 13]
        rep = int(np.all(vals[1:, cols] == vals[:-1, cols], axis=1).sum())
        assert d.issue_count("repeated_samples") == rep
        # the recovered timeline spans the host-time span (minus at most one write burst of latency)
        assert abs(d.duration - (host[-1] - host[0])) < 0.4
        assert any(i.kind == "bursty_host_time" for i in d.issues)
        assert d.units == "in" and d.units_method == "inferred"


def _rotation_about_axis(d):
    """Largest rotation from the first sample, and its axis in the sensor frame."""
    ang = frames.quat_angle(d.quaternion[0], d.quaternion)
    k = int(np.argmax(ang))
    rv = frames.quat_to_rotvec(frames.quat_multiply(frames.quat_conjugate(d.quaternion[0]), d.quaternion))
    return ang, k, rv


@pytest.mark.parametrize("name", FILES)
def test_turned_sensor_rotates_about_90_deg_about_one_axis_the_other_stays_still(corpus, name):
    demos = read_recording(corpus / "liberty" / name)
    moved = [float(np.degrees(frames.quat_angle(d.quaternion[0], d.quaternion).max())) for d in demos]
    turned, still = (demos[1], demos[0]) if moved[1] > moved[0] else (demos[0], demos[1])
    ang, k, rv = _rotation_about_axis(turned)
    # The trials turned the sensor "by about 90 deg" by hand (and back); the peaks are 80-92 deg. +-15 deg
    # allows for the hand, not for a different motion (45 or 180 deg would fail).
    assert 75.0 < np.degrees(ang[k]) < 105.0
    axis = rv[k] / np.linalg.norm(rv[k])
    dominant = int(np.argmax(np.abs(axis)))
    # one dominant axis: the peak rotation's axis is within ~18 deg of a sensor axis (|component| > 0.95) ...
    assert abs(axis[dominant]) > 0.95
    # ... and stays about it throughout the turn: every sample rotated > 20 deg has its axis within 20 deg
    big = ang > np.radians(20)
    axes = rv[big] / np.linalg.norm(rv[big], axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.abs(axes @ axis), 0, 1))).max() < 20.0
    # the other sensor stays still: LIBERTY static accuracy is 0.15 deg RMS and 0.03 in RMS; allow 0.5 deg, 2 mm
    assert np.degrees(frames.quat_angle(still.quaternion[0], still.quaternion).max()) < 0.5
    assert np.ptp(still.position, axis=0).max() < 0.002


def test_hemisphere_flips_in_the_x_trial_are_repaired(corpus):
    _, turned = read_recording(corpus / "liberty" / FILES[0])
    # The raw y and z of sensor 2 jump between about -31 and +31 in twice (x crosses 0): a hemisphere flip.
    assert turned.issue_count("hemisphere_flip") == 2
    step = np.linalg.norm(np.diff(turned.position, axis=0), axis=1)
    # after repair the path is continuous: no step above 1 cm at 120 Hz (hand speed < 1.2 m/s)
    assert step.max() < 0.01


def _max_deviation_deg(q):
    """Largest angle (deg) of the orientations (N, 4) from their mean rotation."""
    from scipy.spatial.transform import Rotation

    r = Rotation.from_quat(np.asarray(q)[:, [1, 2, 3, 0]])
    return float(np.degrees((r.mean().inv() * r).magnitude().max()))


def test_simulated_trackers_are_no_steadier_over_time_than_the_real_one(corpus):
    """Over time, the simulator's least noisy non-ideal tracker (``TrackerModel.datasheet()``, docs/capture.md)
    is not steadier than this LIBERTY: a still simulated sensor wanders more over the same time than the
    corpus's still sensors do. (Still sensors say nothing of the distortion met along a path.)"""
    from hp6glue.capture import simulate as sim

    P, N = sim.rounded_rectangle()
    T_ref = frames.make_transform(np.eye(3), [0.3, 0.1, 0.1])
    for name in FILES:
        demos = read_recording(corpus / "liberty" / name)
        moved = [float(np.degrees(frames.quat_angle(d.quaternion[0], d.quaternion).max())) for d in demos]
        still = demos[int(np.argmin(moved))]
        real = _max_deviation_deg(still.quaternion)
        assert real < 0.15, (name, real)  # the figures docs/capture.md quotes: 0.02-0.12 deg over 7-8 s
        for seed in range(3):
            rec = sim.simulate_demonstration(
                P, N, closed=True, seed=seed, T_source_reference=T_ref, tracker=sim.TrackerModel.datasheet()
            )
            t = rec.reported.frame / rec.rate_hz
            simulated = _max_deviation_deg(rec.reported.quaternion[1][t <= still.duration])
            assert simulated > 2 * real, (name, seed, simulated, real)

"""Capture: every reader against what the simulator wrote (ground truth), dirt handling, errors, CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hp6glue import frames
from hp6glue.capture import (
    FLAG_FLIP_REPAIRED,
    FLAG_GAP_BEFORE,
    FLAG_OUT_OF_MAP,
    ColumnMap,
    read_bytes,
    read_recording,
)
from hp6glue.capture import simulate as sim
from hp6glue.capture.raw import UNIT_SCALE
from hp6glue.capture.writers import TrackerFrames, binary_bytes, write_ascii, write_fieldtrip_csv
from hp6glue.errors import InputError

UNITS = {"csv": "cm", "corpus": "in", "bin": "in", "ascii": "in"}


def small_path():
    return sim.rounded_rectangle(0.12, 0.08, 0.02, spacing=0.002, sag=0.004)


@pytest.fixture(scope="module")
def ideal(tmp_path_factory):
    P, N = small_path()
    rec = sim.simulate_demonstration(P, N, closed=True, tracker=sim.TrackerModel.ideal(), seed=1)
    files = rec.write(tmp_path_factory.mktemp("ideal"), formats=("csv", "corpus", "bin", "ascii"))
    return rec, files


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    P, N = small_path()
    tr = sim.TrackerModel(dropout_rate=0.5, repeat_fraction=0.05)
    rec = sim.simulate_demonstration(
        P,
        N,
        closed=True,
        tracker=tr,
        seed=2,
        T_source_reference=frames.make_transform(None, [0.3, -0.2, 0.1]),
    )
    files = rec.write(tmp_path_factory.mktemp("noisy"), formats=("csv", "corpus", "bin", "ascii"))
    return rec, files


def f32_round_trip(values_m, unit):
    """What a float32 file in ``unit`` holds, back in metres."""
    return np.float32(values_m / UNIT_SCALE[unit]).astype(np.float64) * UNIT_SCALE[unit]


@pytest.mark.parametrize("fmt", ["csv", "corpus", "bin", "ascii"])
def test_ideal_tracker_recording_gives_the_true_tip_exactly(ideal, fmt):
    rec, files = ideal
    (demo,) = read_recording(files[fmt])
    assert demo.sensor == 1 and demo.rate_hz == 240.0
    assert demo.n == rec.t.size and np.array_equal(demo.frame, np.arange(rec.t.size))
    np.testing.assert_allclose(demo.t, rec.t, rtol=0, atol=1e-12)
    # the tip through the true calibration, in the work frame, equals the simulated tip (float32 of the file)
    T_WS = frames.invert(rec.T_source_work)
    tip_w = frames.apply(
        frames.compose(T_WS, demo.transforms()), np.broadcast_to(rec.T_marker_tip[:3, 3], (demo.n, 3))
    )
    np.testing.assert_allclose(demo.tip_poses(rec.T_marker_tip, T_WS)[:, :3, 3], tip_w, atol=1e-12)
    assert (
        np.abs(tip_w - rec.tip_position).max() < 2e-6
    )  # float32 of ~30 in is 2e-6 in; the lever adds rotation
    gun = frames.quat_multiply(
        frames.matrix_to_quat(T_WS[:3, :3]),
        frames.quat_multiply(demo.quaternion, frames.matrix_to_quat(rec.T_marker_tip[:3, :3])),
    )
    assert frames.quat_angle(gun, rec.gun_quaternion).max() < 1e-6
    assert demo.issues == [] or all(i.kind == "bursty_host_time" for i in demo.issues)


@pytest.mark.parametrize("fmt", ["csv", "bin", "ascii"])
def test_noisy_recording_matches_what_the_tracker_reported(noisy, fmt):
    rec, files = noisy
    demos = read_recording(files[fmt])
    assert [d.sensor for d in demos] == [1, 2]
    rp = rec.reported
    for k, d in enumerate(demos):
        assert np.array_equal(d.frame, rp.frame)  # dropouts keep their place on the device clock
        # binary holds the float32 itself; text holds 9 significant digits of it (within one float32 ulp)
        rtol = 1e-15 if fmt == "bin" else 1.2e-7
        np.testing.assert_allclose(d.position, f32_round_trip(rp.position[k], UNITS[fmt]), rtol=rtol, atol=0)
        tol = (
            1e-6 if fmt == "csv" else 2e-7
        )  # csv holds float32 Euler degrees, the others float32 quaternions
        assert frames.quat_angle(d.quaternion, rp.quaternion[k]).max() < tol
        assert d.issue_count("repeated_samples") == int(rp.repeat.sum())
        # gaps: the sample after each dropout is flagged, and the count is right
        gap_after = np.flatnonzero(np.diff(rp.frame) > 1) + 1
        assert np.array_equal(np.flatnonzero(d.flags & FLAG_GAP_BEFORE), gap_after)
        sub = d.select(d.frame % 2 == 0)
        assert sub.n == int((rp.frame % 2 == 0).sum()) and np.all(sub.frame % 2 == 0)
        assert d.issue_count("gap") == gap_after.size > 0
        assert d.summary()["missing_samples"] == rec.t.size - rp.frame.size
    # binary locations are byte offsets of records; text ones line numbers
    assert demos[0].issues[0].where_unit == ("byte" if fmt == "bin" else "line")


def test_corpus_layout_recovers_rate_from_the_duplicate_structure(noisy):
    rec, files = noisy
    demos = read_recording(files["corpus"])
    rp = rec.reported
    for k, d in enumerate(demos):
        # host time only: the samples come back in order, dropouts shorter than a write burst are invisible
        assert d.n == rp.frame.size
        np.testing.assert_allclose(d.position, f32_round_trip(rp.position[k], "in"), rtol=1.2e-7)
        assert frames.quat_angle(d.quaternion, rp.quaternion[k]).max() < 2e-7
        assert d.rate_hz == 240.0 and "duplicate structure" in d.rate_method
        assert abs(d.rate_measured_hz - 240.0) < 240.0 * 0.02 * (rec.t.size / rp.frame.size)
    kinds = {i.kind for i in demos[0].issues}
    assert {"bursty_host_time", "duplicate_rows", "repeated_samples"} <= kinds


def test_hemisphere_flips_are_detected_and_repaired(tmp_path):
    P, N = small_path()
    # the source's x axis passes through the path: without hemisphere tracking, half the path is mirrored
    T_SW = frames.make_transform(frames.polhemus_to_matrix([0, 0, 180]), [0.05, 0.02, 0.3])
    T_MT = frames.make_transform(None, [0.0, 0.0, 0.1])
    tr = sim.TrackerModel.ideal()
    tr.hemisphere = (1.0, 0.0, 0.0)
    rec = sim.simulate_demonstration(
        P, N, closed=True, tracker=tr, T_source_work=T_SW, T_marker_tip=T_MT, seed=3
    )
    assert 0 < rec.mirrored.sum() < rec.mirrored.size
    files = rec.write(tmp_path, formats=("bin",))
    (d,) = read_recording(files["bin"], units="in")
    first_mirrored = rec.mirrored[0, 0]
    want = rec.mirrored[0] != first_mirrored  # the first sample's hemisphere is trusted
    assert np.array_equal((d.flags & FLAG_FLIP_REPAIRED) != 0, want)
    truth = rec.marker_position[0] * (-1.0 if first_mirrored else 1.0)
    np.testing.assert_allclose(d.position, f32_round_trip(truth, "in"), atol=1e-9)
    starts = np.flatnonzero(np.diff(rec.mirrored[0].astype(int)) != 0).size
    assert d.issue_count("hemisphere_flip") == starts
    # only flag, don't repair
    (d2,) = read_recording(files["bin"], units="in", repair_flips=False)
    np.testing.assert_allclose(d2.position, f32_round_trip(rec.reported.position[0], "in"), atol=1e-9)
    with pytest.raises(InputError, match="hemisphere"):
        read_recording(files["bin"], units="in", strict=True)


def test_out_of_map_error_bytes_are_flagged(tmp_path):
    P, N = small_path()
    tr = sim.TrackerModel.ideal()
    tr.out_of_map_distance = 0.58
    rec = sim.simulate_demonstration(P, N, closed=True, tracker=tr, seed=4)
    want = rec.reported.error_code[0] != 0
    assert 0 < want.sum() < want.size
    files = rec.write(tmp_path, formats=("bin", "csv", "ascii"))
    for fmt in ("bin", "csv", "ascii"):
        (d,) = read_recording(files[fmt])
        assert np.array_equal((d.flags & FLAG_OUT_OF_MAP) != 0, want), fmt
        assert d.issue_count("out_of_map") == want.sum()
        assert np.array_equal(d.valid, ~want)


def _frames(n=50, sensors=(1,), rate=240.0, seed=0):
    rng = np.random.default_rng(seed)
    S = len(sensors)
    p = np.array([0.4, 0.1, 0.2]) + rng.normal(0, 0.01, (S, n, 3))
    q = frames.rotvec_to_quat(rng.normal(0, 0.5, (S * n, 3))).reshape(S, n, 4)
    return TrackerFrames(
        np.arange(n, dtype=np.int64),
        tuple(sensors),
        p,
        q,
        np.zeros((S, n), np.uint8),
        np.zeros(n, np.int64),
        rate,
    )


def test_binary_resynchronises_after_garbage_and_names_byte_offsets():
    tf = _frames(40)
    data = binary_bytes(tf)
    size = len(data) // 40
    junk = b"\x00garbageLY\x07"  # includes a false preamble
    dirty = data[: 10 * size] + junk + data[10 * size : 30 * size] + data[30 * size : 30 * size + 5]
    (d,) = read_bytes(dirty, name="x.bin", units="in")
    assert d.n == 30
    g = next(i for i in d.issues if i.kind == "garbage_bytes")
    assert g.where[0] == 10 * size and g.count == len(junk) and g.where_unit == "byte"
    assert any(i.kind == "truncated_record" for i in d.issues)
    np.testing.assert_allclose(d.position, f32_round_trip(tf.position[0, :30], "in"), rtol=1e-15)
    with pytest.raises(InputError, match=rf"x\.bin: strict mode: .*\(byte {10 * size}\)"):
        read_bytes(dirty, name="x.bin", units="in", strict=True)


@pytest.mark.parametrize(
    "ol", [(2, 4, 1), (2, 7, 8, 0), (8, 9, 11, 3, 7), (2, 6, 1), (9, 3, 5, 1), (2, 7, 11, 12, 1)]
)
def test_binary_any_output_list_declared_or_inferred(ol):
    tf = _frames(30)
    data = binary_bytes(tf, output_list=ol, units="cm")
    for given in (ol, None):
        if given is None and ol == (2, 7, 11, 12, 1):
            with pytest.raises(InputError, match="output_list"):  # not a common list: must be declared
                read_bytes(data, units="cm")
            continue
        (d,) = read_bytes(data, units="cm", output_list=given)
        np.testing.assert_allclose(d.position, f32_round_trip(tf.position[0], "cm"), rtol=1e-15)
        assert frames.quat_angle(d.quaternion, tf.quaternion[0]).max() < 2e-6


def test_ascii_and_csv_skip_truncated_and_nan_lines_with_line_numbers(tmp_path):
    tf = _frames(40)
    p = tmp_path / "a.txt"
    write_ascii(p, tf, units="in")
    lines = p.read_text().splitlines()
    lines[5] = lines[5][: len(lines[5]) // 2]  # truncated
    lines[9] = lines[9].replace(lines[9].split()[2], "nan", 1)
    p.write_text("\n".join(lines) + "\n")
    (d,) = read_recording(p)
    assert d.n == 38
    bad = next(i for i in d.issues if i.kind == "bad_line")
    assert bad.where == [6] and bad.count == 1
    nan = next(i for i in d.issues if i.kind == "nan_row")
    assert nan.where == [10]
    with pytest.raises(InputError, match=r"a\.txt:6"):
        read_recording(p, strict=True)
    c = tmp_path / "f.csv"
    write_fieldtrip_csv(c, tf, units="mm", orientation="quaternion")
    rows = c.read_text().splitlines()
    rows[12] = rows[12][:20]
    c.write_text("\n".join(rows) + "\n")
    (d,) = read_recording(c)
    assert d.units == "mm" and d.units_method == "declared"
    assert next(i for i in d.issues if i.kind == "bad_line").where == [13]
    assert d.n == 39


def test_units_inferred_or_declared_and_said_why(tmp_path):
    tf = _frames(20)
    # 0.4 m from the source: inches (the LIBERTY default), mm and m can be told apart, cm and inches cannot
    for unit, declare in (("in", False), ("mm", False), ("m", False), ("cm", True), ("mm", True)):
        c = tmp_path / f"u_{unit}_{declare}.csv"
        write_fieldtrip_csv(c, tf, units=unit, declare_units=declare)
        (d,) = read_recording(c)
        assert d.units == unit
        assert d.units_method == ("declared" if declare else "inferred")
        assert ("inferred" in d.units_reason) != declare
        np.testing.assert_allclose(d.position, f32_round_trip(tf.position[0], unit), rtol=1e-6)
    (d,) = read_recording(tmp_path / "u_cm_True.csv", units="in")  # an explicit option wins
    assert d.units == "in" and d.units_reason.startswith("declared")


def test_explicit_column_map(tmp_path):
    tf = _frames(25, sensors=(3,))
    p = tmp_path / "other.csv"
    q = tf.quaternion[0]
    pos = tf.position[0] * 1000
    t = np.arange(25) / 240.0
    rows = ["qx;qy;qz;qw;when;X;Y;Z"] + [
        ";".join(repr(float(v)) for v in (q[i, 1], q[i, 2], q[i, 3], q[i, 0], t[i], *pos[i]))
        for i in range(25)
    ]
    p.write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match="column_map"):
        read_recording(p)
    cmap = {
        "time": "when",
        "time_is_device": True,
        "units": "mm",
        "sensors": {3: {"position": ["X", "Y", "Z"], "quaternion": ["qw", "qx", "qy", "qz"]}},
    }
    for m in (cmap, ColumnMap.from_dict(cmap)):
        (d,) = read_recording(p, column_map=m)
        assert d.sensor == 3 and d.rate_hz == 240.0 and "device timestamps" in d.rate_method
        np.testing.assert_allclose(d.position, tf.position[0], rtol=1e-12)
        assert frames.quat_angle(d.quaternion, q).max() < 1e-7
    bad = {**cmap, "sensors": {3: {"position": ["X", "Y", "nope"], "quaternion": ["qw", "qx", "qy", "qz"]}}}
    with pytest.raises(InputError, match="nope"):
        read_recording(p, column_map=bad)


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"hello world\nthis is not a recording\n",
        b"a,b,c\n1,2,3\n4,5,6\n",
        b"\x00\x01\x02\x03" * 100,
        b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n1 0 obj\n",
        b"Time,w1,x1,y1,z1,loc1_x,loc1_y,loc1_z\nfoo,bar\nbaz,qux\n",
    ],
)
def test_non_recordings_fail_with_one_input_error_naming_the_file(tmp_path, content):
    p = tmp_path / "junk.dat"
    p.write_bytes(content)
    with pytest.raises(InputError) as e:
        read_recording(p)
    assert "junk.dat" in str(e.value)


def test_strict_mode_and_unknown_options(noisy):
    _rec, files = noisy
    with pytest.raises(InputError, match=r"strict mode: .*repeat"):
        read_recording(files["csv"], strict=True)
    with pytest.raises(TypeError, match="unknown option"):
        read_recording(files["csv"], speling=1)
    P, N = small_path()
    clean = sim.simulate_demonstration(P, N, closed=True, tracker=sim.TrackerModel.ideal(), seed=5)
    assert read_bytes(binary_bytes(clean.reported), strict=True)[0].issues == []


def test_inspect_cli_json(noisy):
    rec, files = noisy
    out = subprocess.run(
        [sys.executable, "-m", "hp6glue", "inspect", str(files["bin"]), "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    facts = json.loads(out)
    assert facts["format"] == "liberty-binary" and facts["device"] == "LIBERTY"
    s1 = facts["sensors"][0]
    assert s1["rate_hz"] == 240.0 and s1["duplicates_removed"] == int(rec.reported.repeat.sum())
    assert s1["missing_samples"] == rec.t.size - rec.reported.frame.size
    text = subprocess.run(
        [sys.executable, "-m", "hp6glue", "inspect", str(files["corpus"])],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "sensor 2" in text and "duplicate structure" in text
    bad = subprocess.run(
        [sys.executable, "-m", "hp6glue", "inspect", str(files["truth_json"])], capture_output=True, text=True
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "truth.json" in bad.stderr


def test_inspect_cli_column_map_and_strict(tmp_path):
    tf = _frames(30)
    p = tmp_path / "own.csv"
    rows = ["t,x,y,z,qw,qx,qy,qz"] + [
        ",".join(repr(float(v)) for v in (i / 240.0, *tf.position[0, i], *tf.quaternion[0, i]))
        for i in range(30)
    ]
    p.write_text("\n".join(rows) + "\n")
    cmap = {
        "time": "t",
        "time_is_device": True,
        "units": "m",
        "sensors": {"1": {"position": ["x", "y", "z"], "quaternion": ["qw", "qx", "qy", "qz"]}},
    }
    run = [sys.executable, "-m", "hp6glue", "inspect", str(p), "--json"]
    facts = json.loads(
        subprocess.run(
            [*run, "--columns", json.dumps(cmap)], capture_output=True, text=True, check=True
        ).stdout
    )
    s = facts["sensors"][0]
    assert s["samples"] == 30 and s["rate_hz"] == 240.0 and s["units_method"] == "declared"
    np.testing.assert_allclose(s["position_min_m"], tf.position[0].min(axis=0))
    bad = subprocess.run(run, capture_output=True, text=True)
    assert bad.returncode == 2 and "own.csv:1: not a recording" in bad.stderr


def test_instant_flips_inside_fast_motion_and_sensor_selection():
    # a sensor swinging fast (2 m/s) that flips hemisphere in the middle of the swing, no filter transients
    n = 400
    t = np.arange(n) / 240.0
    p = np.column_stack(
        [0.05 * np.sin(2 * np.pi * 1.5 * t) + 0.002, 0.3 + 0.2 * np.sin(2 * np.pi * 1.5 * t), 0.1 + 0 * t]
    )
    mirrored = p[:, 0] < 0
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    pr = np.where(mirrored[:, None], -p, p)
    tf = TrackerFrames(
        np.arange(n, dtype=np.int64),
        (4,),
        pr[None],
        q[None],
        np.zeros((1, n), np.uint8),
        np.zeros(n, np.int64),
        240.0,
    )
    (d,) = read_bytes(binary_bytes(tf), units="in", sensors=[4])
    assert d.issue_count("hemisphere_flip") == int((np.diff(mirrored.astype(int)) != 0).sum()) > 2
    np.testing.assert_allclose(d.position, f32_round_trip(p, "in") * (-1 if mirrored[0] else 1), atol=1e-9)
    with pytest.raises(InputError, match="no tracker samples"):
        read_bytes(binary_bytes(tf), units="in", sensors=[1])


@pytest.mark.parametrize("ol", [(2, 4, 1), (2, 7, 8, 0), (8, 9, 11, 3, 7), (2, 6, 1)])
def test_ascii_any_output_list(tmp_path, ol):
    tf = _frames(30)
    p = tmp_path / "a.txt"
    write_ascii(p, tf, output_list=ol, units="cm")
    (d,) = read_recording(p, units="cm")
    np.testing.assert_allclose(d.position, f32_round_trip(tf.position[0], "cm"), rtol=1.2e-7)
    assert frames.quat_angle(d.quaternion, tf.quaternion[0]).max() < 2e-6
    assert d.rate_hz == 240.0


def test_patriot_and_latus_preambles_name_the_device_and_its_rate():
    tf = _frames(20)
    for pre, dev, rate in ((b"PA", "PATRIOT", 60.0), (b"LU", "LATUS", 188.0), (b"LY", "LIBERTY", 240.0)):
        (d,) = read_bytes(binary_bytes(tf, output_list=(2, 7, 1), preamble=pre), units="in")
        # no timestamps or frame counts in this output list: the device's nominal rate, said so
        assert d.device == dev and d.rate_hz == rate and d.rate_method.startswith("nominal")


def test_explicit_column_maps_read_the_simulator_files_like_the_built_in_layouts(noisy):
    _, files = noisy
    long_map = {
        "time": "timestamp",
        "time_scale": 0.001,
        "time_is_device": True,
        "frame": "sample",
        "sensor": "sensor",
        "sensors": {
            0: {
                "position": ["position_x", "position_y", "position_z"],
                "euler": ["orientation_azimuth", "orientation_elevation", "orientation_roll"],
                "error": "error",
            }
        },
    }
    wide_map = {
        "time": "Time",
        "sensors": {
            i: {
                "position": [f"loc{i}_x", f"loc{i}_y", f"loc{i}_z"],
                "quaternion": [f"w{i}", f"x{i}", f"y{i}", f"z{i}"],
            }
            for i in (1, 2)
        },
    }
    for fmt, cmap in (("csv", long_map), ("corpus", wide_map)):
        ref = read_recording(files[fmt])
        got = read_recording(files[fmt], column_map=cmap)
        assert got[0].format == "csv-map"
        for a, b in zip(ref, got, strict=True):
            assert a.sensor == b.sensor and a.units == b.units
            np.testing.assert_array_equal(a.frame, b.frame)
            np.testing.assert_array_equal(a.position, b.position)
            np.testing.assert_array_equal(a.quaternion, b.quaternion)

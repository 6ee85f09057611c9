"""hp6glue record: the LIBERTY client against the device simulator (pty and fake USB), the recording file, the
readers taking units/output list/stations from its header, faults, refusals and the live checks."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hp6glue.capture import device, livecheck, read_recording, recorder
from hp6glue.capture.binary import record_dtype
from hp6glue.capture.recording import HEADER_SIZE, split_recording
from hp6glue.cell import load_cell
from hp6glue.sim import liberty as devsim

EXE = shutil.which("hp6glue", path=os.path.dirname(sys.executable)) or "hp6glue"


@pytest.fixture(scope="module")
def cell():
    return load_cell(None)


@pytest.fixture(scope="module")
def worker(cell):
    return devsim.worker_for_cell(cell, seed=2)


def _link(kind: str, unit, speed, baud=921600):
    if kind == "pty":
        pty = devsim.PtyLiberty(unit, speed=speed)
        return device.SerialLink(pty.port, baud), pty
    return device.UsbLink(device.find_usb_device(devsim.FakeUsbBackend(unit, speed=speed))), None


def _record(cell, unit, tmp_path, kind="usb", speed=None, duration=20.0, name="demo.bin", **kw):
    settings = kw.pop("settings", None) or device.DeviceSettings(
        hemisphere=device.hemisphere_from_cell(cell), baud=921600
    )
    link, pty = _link(kind, unit, speed, settings.baud)
    try:
        client = device.LibertyClient(link, settings)
        st = client.configure()
        checks = livecheck.LiveChecks(
            kw.pop("check_settings", livecheck.CheckSettings(hemisphere=settings.hemisphere)),
            output_list=settings.output_list, units=settings.units, stations=st, rate_hz=settings.rate_hz,
        )  # fmt: skip
        res = recorder.record(client, tmp_path / name, checks=checks, duration_s=duration, stations=st, **kw)
    finally:
        link.close()
        if pty is not None:
            pty.close()
    return res


# ------------------------------------------------------------------------------------------ the parser
def test_record_stream_resynchronises_and_keeps_records_byte_for_byte():
    dt = record_dtype(device.DEFAULT_OUTPUT_LIST)
    rec = np.zeros(6, dtype=dt)
    rec["pre"] = int.from_bytes(b"LY", "little")
    rec["station"] = [1, 2, 1, 2, 1, 2]
    rec["cmd"] = 67
    rec["length"] = dt.itemsize - 8
    rec["frame"] = [5, 5, 6, 6, 7, 7]
    good = rec.tobytes()
    other = bytearray(rec[:1].tobytes()[:8] + bytes(12))
    other[6:8] = (12).to_bytes(2, "little")  # a record of another length
    data = b"\x00LYgarbage" + good[:104] + bytes(other) + good[104:]
    s = device.RecordStream(dt.itemsize, (1, 2))
    out = b"".join(s.feed(data[i : i + 7]) for i in range(0, len(data), 7))
    assert out == good
    assert s.unexpected == 1 and s.garbage == 10 and s.pending == 0


# --------------------------------------------------------------------------------- round trips, both links
@pytest.mark.parametrize("kind", ["pty", "usb"])
def test_recording_is_bit_identical_to_what_the_unit_sent(cell, worker, tmp_path, kind):
    w, _ = worker
    unit = devsim.SimulatedLiberty(w, faults=devsim.SimFaults(streaming_at_start=True, garbage_every_s=0.5))
    res = _record(cell, unit, tmp_path, kind, duration=20.0)
    assert res.ending == "duration" and not res.fault
    data = (tmp_path / "demo.bin").read_bytes()
    header, body = split_recording(data)
    assert body == bytes(unit.sent)  # every record the unit sent, nothing else (garbage left out)
    assert res.garbage_bytes > 0 and header["garbage_bytes"] == res.garbage_bytes
    assert header["units"] == "cm" and header["stations"] == [1, 2] and header["trigger_item"] == 10
    assert header["output_list"] == list(device.DEFAULT_OUTPUT_LIST)
    # the unit was left streaming ASCII: the client stopped it, drained it and set everything itself
    assert unit.commands[0] == "p" and {"f1", "u1", "O*,8,9,11,3,7,10"} <= set(unit.commands)
    assert any(c.startswith("h*,") for c in unit.commands)
    demos = read_recording(tmp_path / "demo.bin")
    assert [d.sensor for d in demos] == [1, 2]
    for d in demos:
        assert d.units == "cm" and d.units_method == "declared" and "header" in d.units_reason
        assert d.format == "hp6glue-recording" and d.trigger is not None
        assert d.n == res.per_station[d.sensor] and np.all(np.diff(d.frame) == 1)
    # positions read back are the worker's, in metres (float32 in cm on the wire)
    k = (demos[0].frame - demos[0].frame[0])[:100]
    assert np.allclose(demos[0].position[:100], w.position[0, k], atol=1e-6)


@pytest.mark.parametrize("kind", ["pty", "usb"])
def test_ten_minutes_at_240_hz_two_stations_lose_no_record(cell, worker, tmp_path, kind):
    """The must-show run, faster than real time: 600 s of device time, 2 stations, 144000 frames each
    (benchmarks/bench_record.py runs it at real time)."""
    w, _ = worker
    unit = devsim.SimulatedLiberty(w, faults=devsim.SimFaults())
    res = _record(cell, unit, tmp_path, kind, duration=600.0)
    assert res.ending == "duration"
    assert min(res.per_station.values()) >= 600 * 240
    body = (tmp_path / "demo.bin").read_bytes()[HEADER_SIZE:]
    assert body == bytes(unit.sent)
    rec = np.frombuffer(body, dtype=record_dtype(device.DEFAULT_OUTPUT_LIST))
    for st in (1, 2):
        fr = rec["frame"][rec["station"] == st].astype(np.int64)
        assert np.all(np.diff(fr) == 1), f"station {st}: frames lost"


def test_a_second_recording_never_overwrites_the_first(cell, worker, tmp_path):
    from hp6glue.errors import InputError

    w, _ = worker
    _record(cell, devsim.SimulatedLiberty(w), tmp_path, duration=1.0)
    first = (tmp_path / "demo.bin").read_bytes()
    with pytest.raises(InputError, match="never overwritten"):
        _record(cell, devsim.SimulatedLiberty(w), tmp_path, duration=1.0)
    assert (tmp_path / "demo.bin").read_bytes() == first


def test_the_recorder_checks_the_link_carries_the_rate(cell, worker, tmp_path):
    w, _ = worker
    settings = device.DeviceSettings(baud=115200)
    with pytest.raises(device.DeviceError, match=r"kB/s.*--baud"):
        _record(cell, devsim.SimulatedLiberty(w), tmp_path, "pty", settings=settings)
    assert not (tmp_path / "demo.bin").exists()


@pytest.mark.parametrize("fault", ["ignore_units", "ignore_output_list"])
def test_a_unit_that_does_not_obey_is_refused(cell, worker, tmp_path, fault):
    w, _ = worker
    unit = devsim.SimulatedLiberty(w, faults=devsim.SimFaults(**{fault: True}))
    with pytest.raises(device.DeviceError, match="refused"):
        _record(cell, unit, tmp_path)
    assert not (tmp_path / "demo.bin").exists()


def test_a_unit_streaming_another_output_list_than_it_polled_is_refused(cell, worker, tmp_path):
    w, _ = worker
    unit = devsim.SimulatedLiberty(w, faults=devsim.SimFaults(forget_output_list_on_start=True))
    res = _record(cell, unit, tmp_path, duration=5.0)
    assert res.ending == "refused" and res.fault and res.records == 0 and res.unexpected_records > 0
    header, body = split_recording((tmp_path / "demo.bin").read_bytes())
    assert header["ending"] == "refused" and body == b""  # nothing recorded in a layout it did not set


def test_header_contradicting_an_option_is_an_error(cell, worker, tmp_path):
    from hp6glue.errors import InputError

    w, _ = worker
    _record(cell, devsim.SimulatedLiberty(w), tmp_path, duration=1.0)
    with pytest.raises(InputError, match="header says units"):
        read_recording(tmp_path / "demo.bin", units="in")


# ---------------------------------------------------------------------------------------------- faults
def _cli(tmp_path, *extra, faults=None, wait=None, timeout=120):
    out = tmp_path / "f.bin"
    cmd = [EXE, "record", "--simulate", "serial", "--baud", "921600", "--out", str(out), *extra]
    if faults:
        cmd += ["--sim-faults", json.dumps(faults)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if wait is not None:
        wait(proc, out)
    _, se = proc.communicate(timeout=timeout)
    return proc.returncode, out, se


def _ending(out: Path) -> dict:
    header, _ = split_recording(out.read_bytes())
    return header


def _readable(out: Path) -> None:
    demos = read_recording(out)
    assert demos and all(d.n > 100 for d in demos)
    assert any(i.kind == "recording_ended" for i in demos[0].issues)


@pytest.mark.parametrize(
    ("faults", "ending"),
    [({"cable_pull_at_s": 2.0}, "cable_pulled"), ({"silent_at_s": 2.0}, "device_silent")],
)
def test_faults_leave_a_readable_file_naming_the_ending(tmp_path, faults, ending):
    code, out, err = _cli(tmp_path, "--speed", "0", "--duration", "30", faults=faults)
    assert code == 3, err
    assert _ending(out)["ending"] == ending
    _readable(out)
    assert ending in err


@pytest.mark.parametrize(
    ("faults", "ending"),
    [({"cable_pull_at_s": 2.0}, "cable_pulled"), ({"silent_at_s": 2.0}, "device_silent")],
)
def test_faults_on_the_usb_bus_end_the_same_way(cell, worker, tmp_path, faults, ending):
    w, _ = worker
    unit = devsim.SimulatedLiberty(w, faults=devsim.SimFaults(**faults))
    res = _record(cell, unit, tmp_path, "usb", duration=30.0)
    assert res.ending == ending and res.fault
    header, body = split_recording((tmp_path / "demo.bin").read_bytes())
    assert header["ending"] == ending and body == bytes(unit.sent)  # every record sent before the fault
    _readable(tmp_path / "demo.bin")


def _after_records(proc, out):
    deadline = time.monotonic() + 60
    while not (out.exists() and out.stat().st_size > HEADER_SIZE + 20000):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)


def test_ctrl_c_leaves_a_readable_file_naming_the_ending(tmp_path):
    # a duration far beyond the wait, so that a loaded machine cannot finish the recording before the Ctrl-C
    code, out, err = _cli(tmp_path, "--duration", "900", wait=_after_records)
    assert code == 3, err
    assert _ending(out)["ending"] == "interrupted"
    _readable(out)


def test_disk_full_leaves_a_readable_file_naming_the_ending(tmp_path):
    small = tmp_path / "small"
    small.mkdir()
    mounted = False
    if os.geteuid() == 0 and shutil.which("mount"):
        mounted = (
            subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(small)]).returncode == 0
        )
    try:
        out = small / "f.bin"
        cmd = [EXE, "record", "--simulate", "--speed", "0", "--duration", "60", "--out", str(out)]
        limit = None
        if not mounted:  # a file-size limit makes the same write fail (EFBIG) without root
            import resource

            def limit():
                resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, preexec_fn=limit)
        assert proc.returncode == 3, proc.stderr
        assert _ending(out)["ending"] == "disk_full"
        _readable(out)
    finally:
        if mounted:
            subprocess.run(["umount", str(small)])


# ---------------------------------------------------------------------------------------------- live checks
def test_live_checks_see_each_fault(cell, worker, tmp_path):
    w, _ = worker
    faults = devsim.SimFaults(station_dropout=(2, 3.0, 3.5), distortion=(5.0, 6.0, 400), flip=(7.0, 7.5),
                              actual_rate_hz=228.0)  # fmt: skip
    seen = []
    cs = livecheck.CheckSettings(hemisphere=device.hemisphere_from_cell(cell), volume_min=(-1, -1, -1),
                                 volume_max=(1, 1, 1), T_marker_tip=cell.tracker.T_marker_tip)  # fmt: skip
    _record(cell, devsim.SimulatedLiberty(w, faults=faults), tmp_path, duration=10.0, check_settings=cs,
            on_alert=seen.append)  # fmt: skip
    kinds = {(a.kind, a.station, a.on) for a in seen}
    assert ("distortion", 1, True) in kinds and ("distortion", 1, False) in kinds
    assert ("hemisphere_flip", 1, True) in kinds and ("hemisphere_flip", 1, False) in kinds
    assert ("frame_gap", 2, True) in kinds
    assert ("rate_off", 1, True) in kinds
    dist = next(a for a in seen if a.kind == "distortion" and a.on)
    assert abs(dist.t - 5.0) < 0.1  # raised by the first record that shows it
    flip = next(a for a in seen if a.kind == "hemisphere_flip" and a.on)
    assert abs(flip.t - 7.0) < 0.1


def test_live_checks_station_lost_and_out_of_volume(cell, worker, tmp_path):
    w, _ = worker
    seen = []
    cs = livecheck.CheckSettings(volume_min=(-0.05, -0.05, -0.05), volume_max=(0.05, 0.05, 0.05))
    _record(cell, devsim.SimulatedLiberty(w, faults=devsim.SimFaults(station_dropout=(2, 2.0, 4.0))), tmp_path,
            kind="pty", speed=1.0, duration=5.0, check_settings=cs, on_alert=seen.append)  # fmt: skip
    kinds = {(a.kind, a.station, a.on) for a in seen}
    assert ("station_lost", 2, True) in kinds and ("station_lost", 2, False) in kinds
    assert ("out_of_volume", 1, True) in kinds


# ------------------------------------------------------------------------------------------ the trigger
def _trigger_errors(cell, tmp_path, seed, after_start, before_end, tracker):
    """Record a worker pressing the trigger ``after_start`` s into the motion and releasing it ``before_end``
    s before its end; returns the bead start/end errors (m) from the true glue start/end and the tool path."""
    from hp6glue import skill
    from hp6glue.cad import read_bead_path

    _, sim = devsim.worker_for_cell(cell, seed=seed, tracker=tracker)
    rate = sim.rate_hz
    t2 = sim.t[np.flatnonzero(sim.phase == 2)[0]]
    t3 = sim.t[np.flatnonzero(sim.phase == 3)[0]]
    press, release = t2 + after_start, t3 - before_end
    w = devsim.SimulatedWorker.from_simulation(sim, trigger=(sim.t >= press) & (sim.t < release))
    _record(cell, devsim.SimulatedLiberty(w), tmp_path, duration=w.frames / rate)
    demo = read_recording(tmp_path / "demo.bin", sensors=(1,))[0]
    ev = demo.trigger_events()
    assert [on for _, on in ev] == [True, False]
    assert abs(ev[0][0] - press) < 1.5 / rate and abs(ev[1][0] - release) < 1.5 / rate
    wp = cell.workpiece
    beads = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)
    tp = skill.transfer_skill(demo, beads, cell)
    info = tp.beads[0]
    dp = skill.dense_path(beads[0], 0.0005)
    dp = dp.reversed() if info.reversed else dp
    got = dp.at(np.array([info.s_start, info.s_end]))[0]
    # glue flows on_lead after the press and stops -off_lag after the release
    k = [round((press + cell.io.on_lead) * rate), round((release - cell.io.off_lag) * rate)]
    err = np.linalg.norm(got - sim.path_position[k], axis=1)
    print(
        f"seed {seed}: bead start, end {err[0] * 1e3:.2f}, {err[1] * 1e3:.2f} mm from the true trigger positions"
    )
    # the motion alone would have put the bead's ends elsewhere: the trigger decided them
    moving = sim.path_position[[np.flatnonzero(sim.phase == 2)[0], np.flatnonzero(sim.phase == 3)[0]]]
    assert np.linalg.norm(got - moving, axis=1).min() > 0.01
    assert any("trigger" in n for n in tp.notes)
    return err


@pytest.mark.parametrize(("seed", "after_start", "before_end"), [(4, 3.0, 2.0), (3, 1.0, 1.0)])
def test_trigger_marks_the_bead_start_and_end_within_2_mm(cell, tmp_path, seed, after_start, before_end):
    """With a tracker at the LIBERTY's datasheet orientation accuracy (the tip is 160 mm from the sensor, so
    orientation error moves the measured tip): within 2 mm of where the glue truly started and stopped."""
    from hp6glue.capture.simulate import TrackerModel

    err = _trigger_errors(cell, tmp_path, seed, after_start, before_end, TrackerModel.datasheet())
    assert err.max() < 0.002, f"bead start/end {err * 1e3} mm from the trigger positions"


def test_trigger_with_the_default_tracker_error_is_within_its_tip_error(cell, tmp_path):
    """The simulator's default (paper-level, 0.5 deg RMS slow orientation error: ~1.4 mm RMS at the tip) moves
    the measured tip along the path by a few mm at the press: the bead ends follow the measurement."""
    err = _trigger_errors(cell, tmp_path, 1, 3.0, 2.0, None)
    assert err.max() < 0.005


def test_record_simulate_then_run_is_the_whole_product(tmp_path):
    rec = tmp_path / "d.bin"
    r = subprocess.run([EXE, "record", "--simulate", "--speed", "0", "--out", str(rec)], capture_output=True,
                       text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    r = subprocess.run([EXE, "inspect", str(rec)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ended: duration" in r.stdout and "units: cm (set on the device" in r.stdout
    example = Path(load_cell(None).path)
    r = subprocess.run([EXE, "run", "--recording", str(rec), "--cell", str(example), "--out", str(tmp_path / "o"),
                        "--json"], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert (tmp_path / "o" / "GLUE01.JBI").exists()
    assert any("trigger" in n for n in json.dumps(summary).split('"'))


def test_no_device_is_one_line_and_exit_3(capsys, tmp_path):
    from hp6glue.cli import main

    example = str(load_cell(None).path)
    code = main(
        ["record", "--cell", example, "--out", str(tmp_path / "a.bin"), "--port", str(tmp_path / "ttyX")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1 and "cannot open serial port" in err[0]
    code = main(
        ["record", "--cell", example, "--out", str(tmp_path / "b.bin")]
    )  # USB: nothing plugged in here
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1 and ("no tracker found on USB" in err[0] or "no libusb" in err[0])
    assert not (tmp_path / "a.bin").exists() and not (tmp_path / "b.bin").exists()

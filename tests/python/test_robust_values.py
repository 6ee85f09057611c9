"""Hostile but well-formed values (issue 20): every cell number at +-huge, +-tiny, NaN and inf; time
going backwards and repeated blocks in recordings; INFORM numbers out of range; environment values; secrets
in -vv output; the read-back restore of an upload.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import re
import time
import tomllib

import numpy as np
import pytest

from hp6glue.errors import InputError

HOSTILE = (1e308, -1e308, 1e-308, -1e-308, math.nan, math.inf, -math.inf)


# ---------------------------------------------------------------------------------------------- cell values
def _example_cell_dict():
    from hp6glue.cell import example_cell_path

    p = example_cell_path()
    return tomllib.loads(p.read_text(encoding="utf-8")), p


def _numeric_leaves(d, path=()):
    """Paths to every number in a TOML document (list items included)."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _numeric_leaves(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _numeric_leaves(v, (*path, i))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        yield path


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def test_every_cell_number_at_hostile_values_is_refused_or_runs_in_the_usual_time():
    from hp6glue import plan
    from hp6glue.cell import cell_from_dict

    base, path = _example_cell_dict()
    base.setdefault("limits", {}).update(joint_min_deg=[-170, -90, -175, -190, -130, -360])
    base["limits"].update(joint_max_deg=[170, 155, 190, 190, 130, 360], joint_speed_deg_s=[200] * 6)
    base["environment"].append({"name": "ball", "kind": "sphere", "radius_mm": 50.0, "xyz_mm": [900, 0, 100]})
    base["environment"].append(
        {"name": "pole", "kind": "cylinder", "radius_mm": 50.0, "length_mm": 500.0, "xyz_mm": [0, 900, 100]}
    )
    leaves = list(_numeric_leaves(base))
    assert len(leaves) > 60
    loaded = refused = 0
    slow = []
    for leaf in leaves:
        for value in HOSTILE:
            d = copy.deepcopy(base)
            _set(d, leaf, value)
            try:
                cell = cell_from_dict(d, path)
            except InputError as exc:
                assert ".".join(map(str, leaf[:1])) in str(exc) or "[" in str(exc), (leaf, value, exc)
                refused += 1
                continue
            loaded += 1
            if leaf[0] not in ("robot", "tool", "workpiece", "environment", "limits"):
                continue  # values that shape no collision scene: loading them is the check
            # What loads must build its collision scene and check a configuration in the usual time.
            t0 = time.perf_counter()
            robot = plan.robot_for_cell(cell)
            scene, _, _ = plan.build_scene(cell, robot)
            r = scene.check(np.zeros((1, 6)))
            assert r.collision.dtype == bool
            if time.perf_counter() - t0 > 10.0:
                slow.append((leaf, value))
    assert refused > 0 and loaded > 0
    assert not slow, slow


def test_large_boxes_within_the_bounds_are_seen_not_missed():
    """The largest box a cell allows (100 m edges) still collides and measures distances correctly."""
    from hp6glue.collision import Scene, translation

    scene = Scene()
    scene.add_box("huge", (100.0, 100.0, 100.0), pose=translation(0, 0, -49.4))  # top face 0.6 m above R
    assert scene.check(np.zeros((1, 6))).collision[0]  # the moving links are inside it
    scene2 = Scene()
    scene2.add_box("far", (100.0, 100.0, 1.0), pose=translation(0, 0, -10.0))
    d = scene2.distance(np.zeros((1, 6)), pair=("far", "link_1_s")).distance[0]
    assert np.isfinite(d) and 9.5 < d < 10.0  # the top face is 9.5 m under R; link 1 is above R


def test_cell_refuses_huge_integers_and_long_strings_in_one_line(tmp_path):
    from hp6glue.cell import load_cell

    _, src = _example_cell_dict()
    text = src.read_text(encoding="utf-8").replace('"../example/', f'"{src.parent.parent / "example"}/')
    for bad in ("user_frame = " + "9" * 5000, "user_frame = " + "9" * 400, 'mesh = "' + "x" * 5000 + '"'):
        p = tmp_path / "c.toml"
        p.write_text(
            text.replace("user_frame = 1", bad, 1)
            if "user" in bad
            else text.replace('mesh = "', bad[:-1] + '"\n#', 1),
            encoding="utf-8",
        )
        with pytest.raises(InputError) as ei:
            load_cell(p)
        assert len(str(ei.value)) < 400 and "\n" not in str(ei.value)


# ---------------------------------------------------------------------------------------------- capture
def _frames(n=400):
    from hp6glue.capture.simulate import simulate_pivot

    return simulate_pivot(n=n, seed=5)


def test_time_never_goes_backwards_and_a_repeated_block_is_reported(tmp_path):
    import dataclasses

    from hp6glue.capture import read_recording
    from hp6glue.capture.writers import write_binary

    tf = _frames()
    # the host wrote frames 200..299 a second time after frame 349 (a repeated block)
    idx = np.concatenate([np.arange(350), np.arange(200, 300), np.arange(350, 400)])
    rep = dataclasses.replace(
        tf,
        frame=tf.frame[idx],
        position=tf.position[:, idx],
        quaternion=tf.quaternion[:, idx],
        error_code=tf.error_code[:, idx],
        repeat=tf.repeat[idx],
        host_time=None if tf.host_time is None else tf.host_time[idx],
    )
    p = tmp_path / "rep.bin"
    write_binary(p, rep)
    (demo,) = read_recording(p)
    assert np.all(np.diff(demo.t) > 0)
    assert len(demo.t) == 400
    kinds = {i.kind for i in demo.issues}
    assert kinds & {"time_backwards", "repeated_samples"}, demo.issues


def test_rate_recovery_survives_extreme_timestamps():
    from hp6glue.capture.clean import _slope

    x = np.array([1e308, -1e308, 0.0, 1e308])
    assert _slope(x, x) is None or np.isfinite(_slope(x, x))
    assert _slope(np.zeros(5), np.arange(5.0)) is None
    assert _slope(np.arange(5.0), 2 * np.arange(5.0)) == pytest.approx(2.0)


# ---------------------------------------------------------------------------------------------- INFORM
def _job(line: str) -> str:
    return (
        "/JOB\n//NAME T\n//POS\n///NPOS 1,0,0,0,0,0\n///TOOL 0\n///POSTYPE PULSE\n///PULSE\n"
        f"C00000=0,0,0,0,0,0\n//INST\n///DATE 2024/01/01 00:00\n///ATTR SC,RW\n///GROUP1 RB1\nNOP\n{line}\nEND\n"
    )


@pytest.mark.parametrize(
    "line", ["MOVL C00000 V=" + "9" * 400, "MOVL C00000 V=1e400", "DOUT OT#(" + "9" * 5000 + ") ON"]
)
def test_inform_numbers_out_of_range_are_input_errors_with_the_line(line):
    from hp6glue.inform import parse_job

    with pytest.raises(InputError) as ei:
        parse_job(_job(line))
    assert ei.value.line == 14 and "out of range" in str(ei.value)


def test_names_labels_and_comments_that_look_like_huge_numbers_are_not_numbers():
    from hp6glue.inform import parse_job

    text = _job("'a comment: 1e400 and " + "9" * 30 + "\n*L9E999\nJUMP *L9E999\nCALL JOB:1E100")
    job = parse_job(text.replace("//NAME T", "//NAME 0E100"))
    assert job.name == "0E100"
    assert [type(i).__name__ for i in job.instructions][-4:] == ["Comment", "Label", "Jump", "Call"]
    with pytest.raises(InputError, match="out of range"):  # a number beside them still is one
        parse_job(text.replace("CALL JOB:1E100", "CALL JOB:1E100\nMOVL C00000 V=1e400"))


def test_job_show_json_is_valid_json(tmp_path, capsys):
    from hp6glue.cli import main

    p = tmp_path / "T.JBI"
    p.write_text(_job("MOVL C00000 V=1e99"), encoding="ascii")
    main(["job", "show", str(p), "--json"])
    json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))


def test_bad_source_date_epoch_is_an_input_error(monkeypatch):
    from hp6glue.inform.writer import _job_date

    class Job:
        date = None

    class Options:
        date = None

    for bad in ("abc", "1e9", "-5", "9" * 30, "99999999999999"):
        monkeypatch.setenv("SOURCE_DATE_EPOCH", bad)
        with pytest.raises(InputError, match="SOURCE_DATE_EPOCH"):
            _job_date(Job(), Options())  # type: ignore[arg-type]
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert _job_date(Job(), Options()).year == 2023  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------- secrets
def test_scrub_removes_every_secret_from_logs_and_tracebacks(capsys):
    from hp6glue.cli import _fail, _scrub_record
    from hp6glue.errors import TransferError
    from hp6glue.transfer.credentials import Secret, scrub

    Secret("hunter2-PASS")
    assert scrub("530 Login incorrect for hunter2-PASS") == "530 Login incorrect for ***"
    rec = logging.LogRecord("x", logging.DEBUG, "f", 1, "reply %s", ("530 hunter2-PASS",), None)
    _scrub_record(rec)
    assert "hunter2" not in rec.getMessage()

    class Args:
        verbose, command = 2, "transfer"

    try:
        try:
            raise OSError("530 Login incorrect: hunter2-PASS")
        except OSError as cause:
            raise TransferError("ftp://h: login failed") from cause
    except TransferError as exc:
        _fail(Args(), exc, 3)  # type: ignore[arg-type]
    err = capsys.readouterr().err
    assert "Traceback" in err and "hunter2" not in err and "***" in err


# ---------------------------------------------------------------------------------------------- upload
def test_failed_final_read_back_restores_the_previous_job(tmp_path, monkeypatch):
    from hp6glue.errors import TransferError
    from hp6glue.transfer.base import RetryPolicy
    from hp6glue.transfer.media import MediaTransport

    card = tmp_path / "card"
    card.mkdir()
    old = b"/JOB\r\n//NAME GLUE01\r\n'old\r\n"
    new = b"/JOB\r\n//NAME GLUE01\r\n'new\r\n"
    (card / "GLUE01.JBI").write_bytes(old)
    t = MediaTransport(card, backup_dir=tmp_path / "b", retry=RetryPolicy(attempts=1, initial_delay_s=0.0))
    state = {"renamed": False, "failed": False}
    real_rename, real_read = t._rename, t._read_file

    def rename(a, b):
        real_rename(a, b)
        state["renamed"] = True

    def read(name):
        if state["renamed"] and not state["failed"]:
            state["failed"] = True
            raise OSError(5, "Input/output error")
        return real_read(name)

    monkeypatch.setattr(t, "_rename", rename)
    monkeypatch.setattr(t, "_read_file", read)
    with pytest.raises(TransferError, match=r"could not be verified; the previous GLUE01\.JBI was restored"):
        t.upload("GLUE01", new, overwrite=True)
    assert (card / "GLUE01.JBI").read_bytes() == old


# ---------------------------------------------------------------------------------------------- run --force
@pytest.mark.slow
def test_run_force_on_an_unreachable_program_still_writes_report_and_summary(tmp_path, capsys):
    """The robot base 3 m away: no joint solution anywhere. --force cannot write a job, but the report and
    the summary are written and say why."""
    from hp6glue.cell import example_cell_path
    from hp6glue.cli import main
    from hp6glue.pipeline import prepare_demo_inputs

    files = prepare_demo_inputs(tmp_path / "in")
    src = example_cell_path()
    text = src.read_text(encoding="utf-8").replace('"../example/', f'"{src.parent.parent / "example"}/')
    cell = tmp_path / "far.toml"
    far = re.sub(r"base_xyz_mm = \[[^\]]*\]", "base_xyz_mm = [-3000.0, 0.0, 500.0]", text, count=1)
    assert far != text  # (the example cell's base height changed once, and the old literal no longer matched)
    cell.write_text(far, "utf-8")
    out = tmp_path / "out"
    argv = ["run", "--recording", str(files["recording"]), "--cell", str(cell), "--out", str(out)]
    code = main([*argv, "--calibration", str(files["calibration"]), "--force", "--json"])
    assert code == 1
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert (out / "report.html").is_file() and not list(out.glob("*.JBI"))
    assert "no job written although --force was given" in json.dumps(summary)

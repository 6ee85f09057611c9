"""Command-line habits, for every subcommand that exists (new ones are covered as soon as they are registered).

Every subcommand: ``--help`` with examples; ``-q`` and ``-v`` after it; its output into a closed pipe
(``| head``) ends quietly with no traceback. Commands that the table below knows are driven on real inputs
(the demo's); any other is driven as far as its arguments allow without them. Plus: one case-insensitive
``--controller``, ``--json`` on every reporting command, and ``run``'s units (cell, ``--units``, mismatch).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hp6glue.cli import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE, EXIT_OK, build_parser, main, subcommand_parsers

PARSERS = subcommand_parsers(build_parser())
# Leaves: the commands that run something (not groups such as "calibrate" or "job").
LEAVES = [w for w in PARSERS if not any(o.startswith(w + " ") for o in PARSERS)]
EXE = shutil.which("hp6glue", path=str(Path(sys.executable).parent))


def _no_traceback(err: str) -> None:
    assert "Traceback" not in err and "BrokenPipeError" not in err and "Exception ignored" not in err, err


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict:
    """Real inputs: the demo's output (run in-process with -q after the command, which must print nothing)."""
    from hp6glue.cell import example_cell_path

    tmp = tmp_path_factory.mktemp("habits")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["demo", "--out", str(tmp / "demo"), "-q"])
    assert code == EXIT_OK and out.getvalue() == "" and err.getvalue() == ""  # demo -q: nothing printed
    src = example_cell_path()
    cell = tmp / "cell.toml"
    cell.write_text(src.read_text().replace('"../example/', f'"{src.parent.parent / "example"}/'))
    points = tmp / "points.csv"
    rng = np.random.default_rng(3)
    work = rng.uniform(-0.3, 0.3, (5, 3))
    rows = [f"{s[0] * 1e3},{s[1] * 1e3},{s[2] * 1e3},{w[0] * 1e3},{w[1] * 1e3},{w[2] * 1e3}" for s, w in
            zip(work + np.array([0.5, -0.2, 0.1]), work, strict=True)]  # fmt: skip
    points.write_text("source_x_mm,source_y_mm,source_z_mm,work_x_mm,work_y_mm,work_z_mm\n" + "\n".join(rows))
    (tmp / "card").mkdir()
    return {"tmp": tmp, "demo": tmp / "demo", "cell": cell, "points": points, "card": tmp / "card"}


def known_invocation(words: str, f: dict, tag: str) -> list[str] | None:
    """Arguments that drive the command on real inputs to exit 0, or None for a command not known here."""
    d, out = f["demo"], f["tmp"] / tag
    out.mkdir(exist_ok=True)
    card = f"media:{f['card']}"
    backups = ["--backup-dir", str(f["tmp"] / "backups")]  # not ./hp6glue-backups in the work tree
    table = {
        "demo": ["--out", str(out / "demo")],
        "run": ["--recording", str(d / "input/demonstration.bin"), "--cell", str(f["cell"]),
                "--calibration", str(d / "input/calibration.json"), "--out", str(out / "run"),
                # the demo's field calibration, as the demo runs: without it the registration is 0.69 deg off
                # and flagged (issue 14), and no job is written
                "--field-calibration", str(d / "input/tracker-cal.json")],
        "validate": [str(d / "GLUE01.JBI")],
        "view": ["--out", str(out / "view.html")],
        "inspect": [str(d / "input/demonstration.bin")],
        "calibrate pivot": [str(d / "input/pivot.bin")],
        "calibrate register": [str(f["points"])],
        "job show": [str(d / "GLUE01.JBI")],
        "upload": [str(d / "GLUE01.JBI"), "--to", card, "--overwrite", *backups],
        "download": ["GLUE01", "--from", card, "--out", str(out / "GLUE01.JBI"), "--overwrite", *backups],
    }  # fmt: skip
    if words == "download":  # needs the job on the card first
        assert main(["upload", str(d / "GLUE01.JBI"), "--to", card, "--overwrite", *backups, "-q"]) == EXIT_OK
    return table.get(words)


# ---------------------------------------------------------------------------------------------- help
@pytest.mark.parametrize("words", list(PARSERS))
def test_every_subcommand_has_help_with_examples(capsys, words):
    with pytest.raises(SystemExit) as exc:
        main([*words.split(), "--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    assert "example" in out.lower() and f"hp6glue {words}" in out, out
    assert "-q, --quiet" in out and "-v, --verbose" in out


def test_the_table_knows_the_original_commands():
    """So that the real-input tests below do drive them (a renamed command would silently fall back)."""
    known = {"demo", "run", "validate", "view", "inspect", "calibrate pivot", "calibrate register", "job show",
             "upload", "download"}  # fmt: skip
    assert known <= set(LEAVES), set(LEAVES)


# ---------------------------------------------------------------------------------------------- -q / -v
@pytest.mark.parametrize("words", LEAVES)
def test_every_subcommand_takes_q_and_v_after_it(capsys, inputs, words):
    argv = known_invocation(words, inputs, "qv")
    if argv is None:  # someone else's new command: -q/-v must parse; its own arguments may be missing
        for flag in ("-q", "-v"):
            try:
                code = main([*words.split(), flag])
            except SystemExit as exc:  # argparse: a missing argument of its own
                code = exc.code
            err = capsys.readouterr().err
            assert code in (0, 1, 2, 3) and "unrecognized arguments" not in err, err
            _no_traceback(err)
        return
    if words != "demo":  # (the inputs fixture ran demo -q)
        code = main([*words.split(), *argv, "-q"])
        out, err = capsys.readouterr()
        assert code == EXIT_OK, err
        assert out == "" and err == "", (out, err)  # quiet: nothing but errors
    code = main([*words.split(), *argv, "-v"])
    out, err = capsys.readouterr()
    assert code == EXIT_OK and out.strip(), err
    _no_traceback(err)
    with pytest.raises(SystemExit) as exc:  # both: a usage error, like argparse's own
        main(["-q", *words.split(), *argv, "-v"])
    assert exc.value.code == EXIT_BAD_INPUT and "exclude each other" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- | head
def _into_closed_pipe(argv: list[str]) -> subprocess.CompletedProcess:
    """Run the console script with its stdout a pipe whose reader is already gone (what | head leaves)."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run([EXE, *argv], stdout=w, stderr=subprocess.PIPE, text=True, timeout=180)
    finally:
        os.close(w)


@pytest.mark.parametrize("words", LEAVES)
def test_every_subcommand_is_quiet_when_its_reader_goes_away(inputs, words):
    help_run = _into_closed_pipe([*words.split(), "--help"])
    # argparse itself ignores a failed write of the help (exit 0); either way nothing on stderr
    assert help_run.returncode in (EXIT_OK, EXIT_BROKEN_PIPE) and help_run.stderr == "", help_run.stderr
    argv = known_invocation(words, inputs, "pipe")
    if argv is None:
        return
    proc = _into_closed_pipe([*words.split(), *argv])
    _no_traceback(proc.stderr)
    assert proc.returncode == EXIT_BROKEN_PIPE, proc.stderr


@pytest.mark.parametrize("words", ["validate", "job show"])
def test_pipe_into_head(inputs, words):
    """The habit itself, through a shell: `hp6glue validate JOB | head -1`."""
    argv = known_invocation(words, inputs, "head")
    cmd = " ".join([EXE, *words.split(), *argv, "-v", "| head -1"])
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and len(proc.stdout.splitlines()) == 1
    _no_traceback(proc.stderr)


# ---------------------------------------------------------------------------------------------- --json
# (demo and run: test_cli.py and test_report_pipeline.py read their --json)
@pytest.mark.parametrize("words", ["validate", "view", "inspect", "calibrate pivot", "calibrate register",
                                   "job show", "upload", "download"])  # fmt: skip
def test_every_reporting_command_has_json(capsys, inputs, words):
    argv = known_invocation(words, inputs, "json")
    code = main([*words.split(), *argv, "--json"])
    out, err = capsys.readouterr()
    assert code == EXIT_OK, err
    assert isinstance(json.loads(out), dict)


def test_upload_dry_run_json_says_what_it_would_do(capsys, inputs):
    card = f"media:{inputs['card']}"
    code = main(
        ["upload", str(inputs["demo"] / "GLUE01.JBI"), "--to", card, "--overwrite", "--dry-run", "--json"]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == EXIT_OK and out["dry_run"] is True and out["job"] == "GLUE01.JBI" and out["actions"]


# ---------------------------------------------------------------------------------------------- controller
@pytest.mark.parametrize("spelling", ["NX100", "nx100", "Nx100"])
def test_controller_is_one_case_insensitive_option(capsys, inputs, spelling):
    job = str(inputs["demo"] / "GLUE01.JBI")
    code = main(["job", "show", job, "--controller", spelling, "--json"])
    assert code in (0, 1) and json.loads(capsys.readouterr().out)["rules"]["controller"] == "NX100"
    card = f"media:{inputs['card']}"
    code = main(["upload", job, "--to", card, "--controller", spelling, "--overwrite", "--dry-run", "--json"])
    assert code == EXIT_OK, capsys.readouterr().err
    capsys.readouterr()
    # the older spellings still work, in any case too
    assert main(["upload", job, "--to", card, "--profile", spelling, "--overwrite", "--dry-run", "-q"]) == 0
    assert main(["job", "show", job, "--check", spelling, "-q"]) in (0, 1)


def test_unknown_controller_is_bad_input(capsys, inputs):
    with pytest.raises(SystemExit) as exc:
        main(["job", "show", str(inputs["demo"] / "GLUE01.JBI"), "--controller", "R30"])
    err = capsys.readouterr().err
    assert exc.value.code == EXIT_BAD_INPUT and "unknown controller 'R30'" in err and "NX100" in err


# ---------------------------------------------------------------------------------------------- units
@pytest.fixture(scope="module")
def cm_recording(inputs) -> Path:
    """The demo's demonstration again, written as a LIBERTY binary stream in cm (a unit it does not declare)."""
    from hp6glue.cad import read_bead_path
    from hp6glue.capture.simulate import default_T_marker_tip, simulate_demonstration
    from hp6glue.cell import load_cell, pose_matrix
    from hp6glue.pipeline import DEMO_SOURCE_ERROR

    cell = load_cell(None)
    bead = read_bead_path(dxf=cell.workpiece.dxf, mesh=cell.workpiece.mesh, layer=cell.workpiece.bead_layer,
                          mesh_units=cell.workpiece.mesh_unit_m)[0]  # fmt: skip
    (dx, dy, dz), rpy = DEMO_SOURCE_ERROR
    T_SW = np.linalg.inv(cell.tracker.T_world_source @ pose_matrix([dx, dy, dz], np.radians(rpy)))
    T_SW = T_SW @ cell.workpiece.T_world_work
    sim = simulate_demonstration(bead.points, bead.normals, closed=bead.closed, seed=1, T_source_work=T_SW,
                                 T_marker_tip=default_T_marker_tip())  # fmt: skip
    return sim.write(inputs["tmp"] / "cm", formats=("bin",), stem="demo_cm", units={"bin": "cm"})["bin"]


def _cell_with_units(inputs: dict, units: str) -> Path:
    text = inputs["cell"].read_text().replace("[tracker]\n", f'[tracker]\nunits = "{units}"\n', 1)
    assert f'units = "{units}"' in text
    path = inputs["tmp"] / f"cell_{units}.toml"
    path.write_text(text)
    return path


def test_cm_recording_with_a_cell_that_says_cm_runs_to_a_job(capsys, inputs, cm_recording):
    cal = str(inputs["demo"] / "input/calibration.json")
    out = inputs["tmp"] / "cm-run"
    # the demo's field calibration, as the demo runs (see known_invocation)
    args = ["run", "--recording", str(cm_recording), "--calibration", cal, "--out", str(out), "--json",
            "--field-calibration", str(inputs["demo"] / "input/tracker-cal.json")]  # fmt: skip
    code = main([*args, "--cell", str(_cell_with_units(inputs, "cm"))])
    captured = capsys.readouterr()
    assert code == EXIT_OK, captured.err
    assert json.loads(captured.out)["ok"] and (out / "GLUE01.JBI").is_file()
    # --units overrides the cell
    code = main([*args, "--cell", str(_cell_with_units(inputs, "mm")), "--units", "CM", "-q"])
    assert code == EXIT_OK, capsys.readouterr().err


@pytest.mark.parametrize("units", ["mm", "in"])
def test_a_mismatched_unit_fails_with_a_line_naming_it(capsys, inputs, cm_recording, units):
    cal = str(inputs["demo"] / "input/calibration.json")
    code = main(["run", "--recording", str(cm_recording), "--calibration", cal, "--out",
                 str(inputs["tmp"] / f"bad-{units}"), "--cell", str(_cell_with_units(inputs, units))])  # fmt: skip
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == EXIT_BAD_INPUT and len(err) == 1, err
    assert f"positions were read in {units} (the cell's [tracker] units)" in err[0], err[0]
    assert not list((inputs["tmp"] / f"bad-{units}").glob("*.JBI"))

"""Fail at load: a cell whose controller set-up the INFORM writer cannot produce is refused when it is read
(naming the file, the section and the key), and every command that reads it exits 2 (bad input) with one
line, never "checks failed" when the job is written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hp6glue.cell import cell_from_dict, load_cell
from hp6glue.errors import InputError

MINIMAL = """
[tool]
tcp_xyz_mm = [0.0, 0.0, 452.0]
[workpiece]
xyz_mm = [750.0, 0.0, 800.0]
"""

DX200_USER_0 = (
    MINIMAL.replace("[workpiece]", "[workpiece]\nuser_frame = 0") + "[controller]\ntype = 'DX200'\n"
)
REFUSED = [
    (MINIMAL + "[controller]\ntype = 'R30'", "controller.type", "not one of"),
    (MINIMAL + "[controller]\nposition_type = 'TOOL'", "controller.position_type", "not one of"),
    (MINIMAL + "[controller]\nposition_type = 'PULSE'", "controller.position_type", "pulse data"),
    # USER positions in user frame 0: an NX100 has it, a DX200 (user frames 1..63) does not
    (DX200_USER_0, "workpiece.user_frame", "1..63"),
]


@pytest.mark.parametrize(("text", "key", "words"), REFUSED)
def test_refused_at_load_naming_file_section_and_key(tmp_path, text, key, words):
    p = tmp_path / "cell.toml"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_cell(p)
    assert exc.value.field == key and words in str(exc.value)
    assert p.name in str(exc.value) and key in str(exc.value)


def test_what_the_writer_can_produce_loads():
    base = {"tool": {"tcp_xyz_mm": [0.0, 0.0, 452.0]}, "workpiece": {"xyz_mm": [750.0, 0.0, 800.0]}}
    pulses = {"position_type": "PULSE", "pulses_per_deg": [1341.0, 1341.0, -1341.0, 1000.0, -1000.0, 622.0]}
    assert cell_from_dict({**base, "controller": pulses}).controller.position_type == "PULSE"
    # a DX200 has no user frame 0, but ROBOT positions do not use one
    dx = {"tool": base["tool"], "workpiece": {**base["workpiece"], "user_frame": 0}}
    cell = cell_from_dict({**dx, "controller": {"type": "DX200", "position_type": "ROBOT"}})
    assert cell.controller.type == "DX200" and cell.workpiece.user_frame == 0
    # the NX100 has user frames 0..23
    assert cell_from_dict({**dx}).workpiece.user_frame == 0


@pytest.mark.parametrize("command", ["validate", "run"])
def test_commands_exit_2_with_one_line(tmp_path, command):
    p = tmp_path / "cell.toml"
    p.write_text(MINIMAL + "[controller]\nposition_type = 'PULSE'\n")
    job = tmp_path / "JOB.JBI"
    job.write_text(
        "/JOB\n//NAME JOB\n//POS\n///NPOS 0,0,0,0,0,0\n//INST\n///DATE 2024/01/01 00:00\nNOP\nEND\n"
    )
    args = [str(job), "--cell", str(p)]
    if command == "run":  # the cell is read before the recording (which is not one)
        (tmp_path / "rec.csv").write_text("not a recording\n")
        args = ["--recording", str(tmp_path / "rec.csv"), "--cell", str(p), "--out", str(tmp_path / "out")]
    run = subprocess.run(
        [sys.executable, "-m", "hp6glue", command, *args], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "controller.position_type" in lines[0] and "cell.toml" in lines[0], lines

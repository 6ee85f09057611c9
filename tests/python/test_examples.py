"""The runnable examples in examples/ run as documented (subprocess, against the installed package)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, cwd=ROOT)


@pytest.mark.parametrize("name", ["run_from_python.py", "validate_foreign_job.py"])
def test_every_example_says_what_it_shows(name):
    doc = ast.get_docstring(ast.parse((EXAMPLES / name).read_text(encoding="utf-8")))
    assert doc and "What it shows" in doc and "Usage" in doc


def test_run_from_python_writes_a_checked_job(tmp_path):
    run = _run(str(EXAMPLES / "run_from_python.py"), str(tmp_path))
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "GLUE01.JBI").is_file() and (tmp_path / "demonstration.bin").is_file()
    assert "FAILED" not in run.stdout and "wrote GLUE01.JBI" in run.stdout
    from hp6glue.inform import parse_job

    job = parse_job(tmp_path / "GLUE01.JBI")
    assert job.name == "GLUE01" and len(job.positions) > 100


def test_validate_foreign_job_says_safe_for_the_taught_job():
    run = _run(str(EXAMPLES / "validate_foreign_job.py"))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("TOUCHUP.JBI: SAFE")


def test_validate_foreign_job_never_says_safe_for_what_it_could_not_check(tmp_path):
    corpus = Path(os.environ.get("HP6GLUE_CORPUS", ROOT.parent / "shared" / "corpus"))
    job = corpus / "jbi" / "PROG1-ROBODK.JBI"  # another robot's PULSE job, TOOL 9
    if not job.is_file():
        pytest.skip("corpus not available")
    run = _run(str(EXAMPLES / "validate_foreign_job.py"), str(job))
    assert run.returncode == 1 and "SAFE" not in run.stdout.splitlines()[0].replace("UNSAFE", "")
    assert "not run" in run.stdout
    bad = _run(str(EXAMPLES / "validate_foreign_job.py"), str(tmp_path / "absent.JBI"))
    assert bad.returncode == 2 and "Traceback" not in bad.stderr

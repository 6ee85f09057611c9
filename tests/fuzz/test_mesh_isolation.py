"""The assimp child of hp6glue.meshes: a file that makes assimp spin ends at the child's time limit, within
5 s of the call, as one InputError naming the file; the persistent fuzz worker of the campaign reports
crashes and CPU-time hangs and carries on with a new child.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fuzz_isolate import Outcome, Worker
from fuzz_targets import TARGETS, Target, _seeds_dae

from hp6glue.errors import InputError


def test_the_assimp_cpu_limit_keeps_a_spinning_importer_within_5_s():
    from hp6glue import meshes

    # RLIMIT_CPU: SIGXCPU at the limit, SIGKILL one second later; both counted from the child's start
    assert 1 <= meshes.ASSIMP_CPU_LIMIT and meshes.ASSIMP_CPU_LIMIT + 1 < 5


def test_a_child_over_the_time_limit_is_killed_and_an_input_error_names_the_file(tmp_path, monkeypatch):
    from hp6glue import meshes

    p = tmp_path / "slow_cell_object.dae"
    p.write_bytes(_seeds_dae()[0])
    # a limit shorter than the child's start: the same path as an importer that spins
    monkeypatch.setattr(meshes, "ASSIMP_TIME_LIMIT", 0.01)
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="limit") as info:
        meshes.read_mesh(p)
    assert "slow_cell_object.dae" in str(info.value)
    assert time.perf_counter() - t0 < 30  # killed, not waited for (a generous bound for a loaded machine)


def _spin(path: Path) -> object:
    while True:  # a reader that never returns
        pass


def _segfault(path: Path) -> object:
    os.kill(os.getpid(), signal.SIGSEGV)
    return None


def _raise(path: Path) -> object:
    raise KeyError("not an InputError")


def test_the_campaign_worker_counts_crashes_and_hangs_and_carries_on():
    targets: dict[str, Target] = {
        "points": TARGETS["points"],
        "spin": Target("spin", ".bin", lambda: [b""], _spin),
        "segv": Target("segv", ".bin", lambda: [b""], _segfault),
        "raise": Target("raise", ".bin", lambda: [b""], _raise),
    }
    seed = TARGETS["points"].seeds()[0]
    w = Worker(targets, cpu_limit=0.5, wall_limit=60)
    try:
        kinds = [w.run(name, seed).kind for name in ("points", "spin", "points", "segv", "raise", "points")]
        first = w.run("points", b"not,a,points\nfile")
    finally:
        w.recycle()
    assert kinds == ["ok", "hang", "ok", "crash", "untyped", "ok"]
    assert isinstance(first, Outcome) and first.kind == "input_error"

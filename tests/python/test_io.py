"""hp6glue.io.atomic_write: all or nothing, and the file mode a plain open() would give."""

from __future__ import annotations

import os

import pytest

from hp6glue.io import atomic_write


def test_new_file_gets_umask_mode_and_replacement_keeps_mode(tmp_path):
    old = os.umask(0o022)
    try:
        p = tmp_path / "job.jbi"
        with atomic_write(p, "w") as f:
            f.write("A")
        assert p.read_text() == "A"
        assert p.stat().st_mode & 0o777 == 0o644
        p.chmod(0o600)
        with atomic_write(p, "wb") as f:
            f.write(b"B")
        assert p.read_bytes() == b"B"
        assert p.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


def test_failure_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "report.html"
    p.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(p, "w") as f:
        f.write("half")
        raise RuntimeError("disk gone")
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["report.html"]

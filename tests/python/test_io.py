"""hp6glue.io: atomic_write (all or nothing, and the file mode a plain open() would give) and raised_in."""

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


def _raiser(module: str, body: str, **names):
    """A function whose frames belong to ``module`` (as a library's or hp6glue's own would)."""
    scope = {"__name__": module, **names}
    exec(f"def f():\n    {body}\n", scope)
    return scope["f"]


def _caught(f) -> BaseException:
    try:
        f()
    except Exception as exc:
        return exc
    raise AssertionError("no exception")


def test_raised_in_names_the_library_whose_call_raised_even_from_below_it():
    import numpy as np

    from hp6glue.io import raised_in

    singular = _raiser("ezdxf.math.fake", "np.linalg.solve(np.zeros((2, 2)), np.ones(2))", np=np)
    exc = _caught(singular)  # numpy's LinAlgError, from a call ezdxf made
    assert raised_in(exc, "ezdxf") and not raised_in(exc, "trimesh")
    ours = _raiser("hp6glue.fake", "lib()", lib=singular)  # our code calling ezdxf: still ezdxf's
    assert raised_in(_caught(ours), "ezdxf")
    bug = _raiser("hp6glue.fake", "np.linalg.solve(np.zeros((2, 2)), np.ones(2))", np=np)
    assert not raised_in(_caught(bug), "ezdxf")  # our own call into numpy: a bug of ours, not ezdxf's
    callback = _raiser("ezdxf.fake", "cb()", cb=bug)  # ezdxf calling back into our buggy code
    assert not raised_in(_caught(callback), "ezdxf")

"""The installed package: version, location (not the source tree), error hierarchy, typing files."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
from pathlib import Path

import hp6glue
from hp6glue import errors

ROOT = Path(__file__).resolve().parents[2]


def test_version_matches_metadata():
    assert hp6glue.__version__ == importlib.metadata.version("hp6glue")
    from hp6glue import _core

    assert _core.__version__ == hp6glue.__version__


def test_tests_run_against_the_installed_package_not_the_source_tree():
    pkg = Path(hp6glue.__file__).resolve().parent
    assert (ROOT / "python") not in pkg.parents, pkg
    assert "site-packages" in pkg.parts or "dist-packages" in pkg.parts


def test_wheel_ships_typing_files_and_no_cpp_headers():
    pkg = Path(hp6glue.__file__).resolve().parent
    assert (pkg / "py.typed").is_file()
    assert (pkg / "_core.pyi").is_file()
    site = pkg.parent
    assert not (site / "include").exists() or not any((site / "include").rglob("hp6glue/*.hpp"))
    dist = importlib.metadata.distribution("hp6glue")
    files = [str(f) for f in dist.files or []]
    assert not any(f.endswith(".hpp") or "cmake" in f.lower() for f in files), files


def test_error_hierarchy():
    assert issubclass(errors.InputError, errors.Hp6glueError)
    assert issubclass(errors.InputError, ValueError)
    for cls in (errors.UnreachableError, errors.ValidationError, errors.TransferError):
        assert issubclass(cls, errors.Hp6glueError)
    e = errors.InputError("bad number", path="rec.csv", line=12, column=3)
    assert str(e) == "rec.csv:12:3: bad number"
    assert str(errors.InputError("unknown key", path="cell.toml", field="tool.tcp")) == (
        "cell.toml, field 'tool.tcp': unknown key"
    )


def test_import_is_lazy_and_fast():
    # Importing the package must not pull in the heavy stages (trimesh, ezdxf, scipy).
    code = "import sys, hp6glue; print(sorted(m for m in ('trimesh', 'ezdxf', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"

"""The import rules of the stages (architecture.py) hold on the source tree, and the checker catches breaks.

The rules and the stage map are data in architecture.py; docs/DEVELOPING.md's module map must list the
same modules in the same stages.
"""

from __future__ import annotations

import ast
import sys
import textwrap
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import architecture as A

SRC = A.ROOT / "python"


def test_no_break_outside_the_whitelist() -> None:
    found = A.scan(SRC)
    new = A.unexplained(found, A.WHITELIST, A.IN_FLIGHT)
    assert not new, (
        "import rule broken (fix it, or whitelist it in architecture.py with a reason):\n"
        + "\n".join(map(str, new))
    )


def test_whitelist_has_no_stale_entry() -> None:
    gone = A.stale(A.scan(SRC), A.WHITELIST)
    assert not gone, "fixed; remove from architecture.WHITELIST:\n" + "\n".join(map(str, gone))


def test_every_whitelist_entry_says_why() -> None:
    for v, why in {**A.WHITELIST, **A.IN_FLIGHT}.items():
        assert v.rule in {"order", "isolated", "opens-files", "rotation-math"}, v
        assert len(why.split()) >= 5, f"{v}: give the reason and what removes it"


def test_every_module_has_a_stage() -> None:
    missing = [name for name in A.modules_in(SRC) if A.stage_of(name) is None]
    assert not missing, f"add these modules to architecture.STAGES: {missing}"


def test_stage_ranks_follow_the_flow() -> None:
    rank = {s.name: s.rank for s in A.STAGES}
    flow = [
        "base",
        "capture",
        "calibrate",
        "cad",
        "sim",
        "skill",
        "plan",
        "inform",
        "transfer",
        "report",
        "compose",
    ]
    assert [rank[s] for s in flow] == sorted(rank[s] for s in flow)
    assert len({rank[s] for s in flow}) == len(flow)
    assert rank["kinematics"] < rank["capture"] and rank["cell"] < rank["capture"]


# ---- the checker on synthetic modules -------------------------------------------------------------


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / "hp6glue" / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    for d in [tmp_path / "hp6glue", *(tmp_path / "hp6glue").rglob("*")]:
        if d.is_dir() and not (d / "__init__.py").exists():
            (d / "__init__.py").write_text("")
    return tmp_path


def test_checker_finds_a_function_local_import_of_a_later_stage(tmp_path: Path) -> None:
    src = _package(
        tmp_path,
        {
            "skill.py": "def f():\n    from .plan import plan_program\n    return plan_program\n",
            "plan.py": "from . import skill\n",
        },
    )
    found = A.scan(src)
    assert A.Violation("order", "hp6glue.skill", "hp6glue.plan") in found
    assert not [v for v in found if v.module == "hp6glue.plan"]  # plan may import skill
    # and the gate fails on it, whatever else is whitelisted
    assert A.unexplained(found, A.WHITELIST, A.IN_FLIGHT) == [
        A.Violation("order", "hp6glue.skill", "hp6glue.plan")
    ]


def test_checker_resolves_relative_and_absolute_imports(tmp_path: Path) -> None:
    src = _package(
        tmp_path,
        {
            "cad/read.py": "import hp6glue.skill\nfrom .. import frames\nfrom ..errors import InputError\n",
            "inform/writer.py": "from hp6glue.transfer import base\nfrom .model import Job\n",
            "report/html.py": "from .. import plan, __version__\n",
            "skill.py": "",
            "frames.py": "",
            "errors.py": "",
            "plan.py": "",
            "inform/model.py": "",
            "transfer/base.py": "",
        },
    )
    found = set(A.scan(src))
    assert A.Violation("order", "hp6glue.cad.read", "hp6glue.skill") in found
    assert A.Violation("order", "hp6glue.inform.writer", "hp6glue.transfer.base") in found
    # the rendering half of report is isolated although report comes after plan
    assert A.Violation("isolated", "hp6glue.report.html", "hp6glue.plan") in found
    assert not [v for v in found if v.target in ("hp6glue.frames", "hp6glue.errors", "hp6glue")]


def test_checker_finds_isolation_breaks_of_earlier_stages(tmp_path: Path) -> None:
    src = _package(tmp_path, {"inform/build.py": "from ..cell import Cell\nfrom ..frames import compose\n"})
    assert A.scan(src) == [A.Violation("isolated", "hp6glue.inform.build", "hp6glue.cell")]


def test_checker_finds_file_access_in_skill(tmp_path: Path) -> None:
    src = _package(
        tmp_path,
        {
            "skill.py": """
            import numpy as np
            def transfer(cell):
                with open(cell.path) as f:
                    f.read()
                return np.loadtxt(cell.other), Calibration.load(cell.calibration), read_bead_path(cell)
            """
        },
    )
    targets = {v.target for v in A.scan(src) if v.rule == "opens-files"}
    assert targets == {
        "transfer: open",
        "transfer: np.loadtxt",
        "transfer: Calibration.load",
        "transfer: read_bead_path",
    }


def test_checker_finds_rotation_math_outside_frames(tmp_path: Path) -> None:
    src = _package(
        tmp_path,
        {
            "plan.py": """
            from scipy.spatial.transform import Rotation
            import math
            def rz(a):
                c, s = math.cos(a), math.sin(a)
                return [[c, -s, 0], [s, c, 0], [0, 0, 1]]
            class K:
                def qmul(self, a, b):
                    aw, ax, ay, az = a
                    bw, bx, by, bz = b
                    return (
                        aw * bw - ax * bx - ay * by - az * bz,
                        aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx,
                        aw * bz + ax * by - ay * bx + az * bw,
                    )
            EYE = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]  # a constant, not rotation math
            """,
            "capture/sim.py": "import scipy.spatial.transform as T\n",
            "frames.py": "from scipy.spatial.transform import Rotation\n",
        },
    )
    found = {(v.module, v.target) for v in A.scan(src) if v.rule == "rotation-math"}
    assert found == {
        ("hp6glue.plan", "scipy.spatial.transform"),
        ("hp6glue.plan", "rz: rotation matrix"),
        ("hp6glue.plan", "K.qmul: quaternion product"),
        ("hp6glue.capture.sim", "scipy.spatial.transform"),
    }


def test_stale_entries_are_reported() -> None:
    ghost = A.Violation("order", "hp6glue.nowhere", "hp6glue.plan")
    assert A.stale([], {ghost: "gone"}) == [ghost]


@pytest.mark.parametrize(
    ("module", "stage"),
    [
        ("hp6glue", "base"),
        ("hp6glue.frames", "base"),
        ("hp6glue.capture.clean", "capture"),
        ("hp6glue.report.svg", "report"),
        ("hp6glue.report.compose", "report-compose"),
        ("hp6glue.commands.run", "compose"),
        ("numpy", None),
    ],
)
def test_stage_of(module: str, stage: str | None) -> None:
    st = A.stage_of(module)
    assert (st.name if st else None) == stage


# ---- typed stage boundaries -----------------------------------------------------------------------------


def test_every_exported_stage_function_is_typed_without_any() -> None:
    problems = A.boundary_problems(SRC)
    assert not problems, "type these with the stages' data classes (no Any):\n" + "\n".join(problems)


def test_boundary_check_finds_untyped_and_any_typed_exports(tmp_path: Path) -> None:
    src = _package(
        tmp_path,
        {
            "capture/__init__.py": """
            from .reader import read_recording, typed
            from .reader import parse as parse_file
            __all__ = ["parse_file", "read_recording", "typed", "Demonstration"]
            class Demonstration: ...
            """,
            "capture/reader.py": """
            from typing import Any
            import typing
            def read_recording(path, **options: Any) -> "list[Any]":
                return []
            def parse(cell: typing.Any, table: dict[str, Any]) -> tuple[int, Any]:
                return 0, None
            def typed(doc: "Mapping[str, Any]", *xs: float, **options: object) -> dict[str, Any]:
                return {}
            """,
            "cad.py": "def example(scale: float):\n    return scale\ndef _private(x):\n    return x\n",
            "frames.py": "def untyped_base_function(x):\n    return x\n",  # base: mypy's strict override
        },
    )
    assert A.boundary_problems(src) == [
        "hp6glue.capture.parse_file (hp6glue.capture.reader): cell: typing.Any",
        "hp6glue.capture.parse_file (hp6glue.capture.reader): -> tuple[int, Any]",
        "hp6glue.capture.read_recording (hp6glue.capture.reader): path has no annotation",
        "hp6glue.capture.read_recording (hp6glue.capture.reader): **options: Any",
        "hp6glue.capture.read_recording (hp6glue.capture.reader): -> 'list[Any]'",
        "hp6glue.cad.example (hp6glue.cad): no return annotation",
    ]


def test_cpp_sources_one_per_header() -> None:
    assert A.cpp_layout_problems(A.ROOT / "cpp") == []


def test_cpp_layout_check_finds_a_stray_source(tmp_path: Path) -> None:
    (tmp_path / "include" / "hp6glue").mkdir(parents=True)
    (tmp_path / "src").mkdir()
    for h in ("collision", "error", "mesh"):
        (tmp_path / "include" / "hp6glue" / f"{h}.hpp").write_text("")
    for c in ("collision", "collision_geometry", "helpers"):
        (tmp_path / "src" / f"{c}.cpp").write_text("")
    problems = A.cpp_layout_problems(tmp_path)
    assert problems == [
        "include/hp6glue/mesh.hpp has no src/mesh.cpp",
        "src/helpers.cpp is named after no public header and is no listed step (CPP_STEPS)",
    ]


# ---- docs/DEVELOPING.md's module map ----------------------------------------------------------------


def test_developing_md_module_map_matches_the_tree_and_the_stages() -> None:
    text = (A.ROOT / "docs" / "DEVELOPING.md").read_text(encoding="utf-8")
    documented = A.doc_rows(text)
    assert documented, "docs/DEVELOPING.md: no module map between <!-- module-map --> markers"
    actual = [(st, f) for st, f, _ in A.module_rows(SRC)]
    missing = sorted(set(actual) - set(documented))
    extra = sorted(set(documented) - set(actual))
    assert not missing and not extra, (
        f"docs/DEVELOPING.md module map: missing {missing}, not in the tree (or wrong stage) {extra}; "
        "rewrite it with `python tests/python/architecture.py --write-map`"
    )
    assert len(documented) == len(set(documented)), "a module is listed twice"


def test_every_module_says_what_it_is_for() -> None:
    """A file's first lines say what it is for (the map quotes them)."""
    silent = [f for _, f, what in A.module_rows(SRC) if not what and not f.endswith("__main__.py")]
    assert not silent, f"modules without a docstring: {silent}"


def test_checker_parses_every_module() -> None:
    for path in A.modules_in(SRC).values():
        ast.parse(path.read_text(encoding="utf-8"))


# ---- sizes: no file over 600 lines, no Python function over 80 (issue 16) --------------------------
MAX_FILE_LINES, MAX_FUNCTION_LINES = 600, 80


def _size_reasons(text: str) -> set[str]:
    """Names given a one-line reason in the file: ``# size: NAME ...`` (C++: ``// size: NAME ...``)."""
    out = set()
    for line in text.splitlines():
        s = line.strip()
        for mark in ("# size:", "// size:"):
            if s.startswith(mark):
                out.add(s[len(mark) :].split()[0].rstrip("(),:;"))
    return out


def oversized(files: list[Path]) -> list[str]:
    """Files over MAX_FILE_LINES and Python functions over MAX_FUNCTION_LINES without a reason in the file."""
    out = []
    for f in files:
        text = f.read_text(encoding="utf-8")
        reasons = _size_reasons(text)
        if text.count("\n") > MAX_FILE_LINES and "file" not in reasons:
            out.append(f"{f}: {text.count(chr(10))} lines")
        if f.suffix != ".py":
            continue
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_FUNCTION_LINES and node.name not in reasons:
                    out.append(f"{f}:{node.lineno}: {node.name} is {n} lines")
    return out


def test_no_file_over_600_lines_and_no_function_over_80() -> None:
    py = sorted((SRC / "hp6glue").rglob("*.py"))
    cpp = [p for d in ("src", "include", "bindings") for p in sorted((A.ROOT / "cpp" / d).rglob("*.[ch]*"))]
    assert not oversized(py + cpp), "split them, or give a one-line `# size: NAME reason` in the file"


def test_size_check_finds_a_long_function_and_honours_a_reason(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(85))
    f = tmp_path / "m.py"
    f.write_text(f"def long():\n{body}\n", encoding="utf-8")
    assert oversized([f]) == [f"{f}:1: long is 86 lines"]
    f.write_text(f"# size: long is one table\ndef long():\n{body}\n", encoding="utf-8")
    assert oversized([f]) == []
    g = tmp_path / "big.cpp"
    g.write_text("int x;\n" * 601, encoding="utf-8")
    assert oversized([g]) == [f"{g}: 601 lines"]

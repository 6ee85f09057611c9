"""The package's stage map and import rules, as data, and the `ast` checker that enforces them.

``STAGES`` lists every layer of ``python/hp6glue`` bottom first; docs/DEVELOPING.md shows the same map
(its module table is checked against the tree and against ``STAGES`` by test_architecture.py). The rules:

- ``order``: no module imports a module of a later stage (same stage or earlier only);
- ``isolated``: ``cad``, ``inform`` and the rendering half of ``report`` import only ``base`` and themselves;
- ``opens-files``: ``skill`` receives a Calibration and a Cell and opens no files;
- ``rotation-math``: only ``frames`` (over the C++ core) holds rotation math: no ``scipy.spatial.transform``,
  no hand-written quaternion products, no elementary rotation matrices written out.

Every ``import`` and ``from ... import`` counts, function-local ones included; dynamic imports
(``importlib.import_module``, the root package's lazy names) are not followed. Today's breaks are listed in
``WHITELIST`` with the reason each still exists; the list must shrink to empty (issue 16), and a stale entry
fails the test as much as a new break does.

Run ``python tests/python/architecture.py`` to print the violations and the module map.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "hp6glue"


@dataclass(frozen=True)
class Stage:
    """One layer of the package: its modules (a name covers the package below it) and its place in the flow."""

    name: str
    rank: int
    modules: tuple[str, ...]
    what: str
    isolated: bool = False


# Bottom first. A module may import its own stage and stages of a lower rank; an isolated stage only
# its own and ``base``. Names are module paths under hp6glue ("" is the package's __init__).
STAGES: tuple[Stage, ...] = (
    Stage(
        "base",
        0,
        ("", "errors", "io", "_arrays", "_core", "frames", "motion", "meshes", "checks", "controllers"),
        "errors, file reading and atomic writes, array checks, mesh files, the Check record, the controller "
        "profiles; rotations and transforms (the C++ core), the MOVL motion model",
    ),
    Stage("kinematics", 1, ("robot", "collision"), "the C++ core's robot kinematics and collision scene"),
    Stage("cell", 1, ("cell",), "the cell configuration (TOML) every stage is given"),
    Stage("capture", 2, ("capture",), "LIBERTY recordings -> Demonstration"),
    Stage("calibrate", 3, ("calibrate",), "pivot, touched points, registration -> Calibration"),
    Stage("cad", 4, ("cad",), "DXF + glass mesh -> BeadPath", isolated=True),
    Stage(
        "sim",
        5,
        ("sim", "capture.simulate"),
        "the simulated world (worker, tracker, field) -> recordings + ground truth (capture.simulate: its old name)",
    ),
    Stage("skill", 6, ("skill",), "Demonstration + BeadPath + Calibration + Cell -> ToolPath"),
    Stage("plan", 7, ("plan", "fidelity"), "ToolPath + Cell -> RobotProgram, every check; fidelity scores"),
    Stage("inform", 8, ("inform",), "Job model, INFORM writer, parser and controller rules", isolated=True),
    Stage("transfer", 9, ("transfer",), "jobs -> controller (removable media, FTP)"),
    Stage("report", 10, ("report",), "rendering: HTML report, plots, SVG", isolated=True),
    Stage(
        "report-compose", 10, ("report.compose", "report.cell_view"), "report data gathered from every stage"
    ),
    Stage(
        "compose",
        11,
        ("pipeline", "outputs", "validate", "cli", "commands", "__main__"),
        "the pipeline, validate (a job against a cell) and the hp6glue command",
    ),
    Stage(
        "calibrate-plan",
        11,
        ("calibrate.tracker_plan",),
        "the tracker-calibration job: poses planned and checked (plan), written (inform) -> CALIB.JBI + poses.json",
    ),
    Stage(
        "sim-robot",
        11,
        ("sim.robot_run",),
        "a planned job (CALIB.JBI) run by a simulated robot through a tracker field -> recording + ground truth",
    ),
)

ISOLATED_MAY_IMPORT = ("base",)

# Modules of the stage that holds the rotation toolkit; everyone else calls it.
ROTATION_HOME = ("frames", "_core")
# What a stage that "opens no files" must not call (names or attribute names).
FILE_CALLS = frozenset(
    {
        "open",
        "load",
        "loadtxt",
        "genfromtxt",
        "fromfile",
        "save",
        "savez",
        "savetxt",
        "read_text",
        "read_bytes",
        "write_text",
        "write_bytes",
        "atomic_write",
        "mkdir",
        "unlink",
    }
)
FILE_CALL_PREFIXES = ("load_", "read_", "write_")
NO_FILES = ("skill",)


@dataclass(frozen=True, order=True)
class Violation:
    """One break of a rule: ``rule``, the module (``hp6glue.x``) and what it does (an imported module or a
    call / construct inside a named function)."""

    rule: str
    module: str
    target: str

    def __str__(self) -> str:
        return f"{self.rule}: {self.module} -> {self.target}"


# Today's breaks, each with why it still exists. Remove an entry when its break is fixed (the test
# fails on a stale entry); never add one without a reason and an issue that removes it.
WHITELIST: dict[Violation, str] = {}

# Breaks that branches still in flight bring, seen in their work trees during this session (none now:
# h17's device simulator moved to sim/, the live page's scene to commands/record.py). Not checked for
# staleness; once merged, move the ones that exist into WHITELIST (or fix them).
IN_FLIGHT: dict[Violation, str] = {}


# ---- the checker ------------------------------------------------------------------------------------


def stage_of(module: str) -> Stage | None:
    """The stage of ``hp6glue.x.y`` (longest matching name in STAGES), None outside the package."""
    if module != PACKAGE and not module.startswith(PACKAGE + "."):
        return None
    rel = module[len(PACKAGE) + 1 :] if module != PACKAGE else ""
    best: tuple[int, Stage] | None = None
    for st in STAGES:
        for name in st.modules:
            hit = rel == name if name == "" else (rel == name or rel.startswith(name + "."))
            if hit and (best is None or len(name) > best[0]):
                best = (len(name), st)
    return None if best is None else best[1]


def modules_in(src: Path) -> dict[str, Path]:
    """Every module of the package under ``src`` (the folder holding ``hp6glue/``): name -> file."""
    out = {}
    for f in sorted((src / PACKAGE).rglob("*.py")):
        parts = f.relative_to(src).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom, known: set[str]) -> list[str]:
    """Module names a ``from ... import`` statement reaches (a submodule when the name is one)."""
    if node.level:
        base = importer.split(".") if is_package else importer.split(".")[:-1]
        if node.level > 1:
            base = base[: len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    out = []
    for a in node.names:
        sub = f"{mod}.{a.name}"
        out.append(sub if sub in known else mod)
    return out


def imports_of(module: str, tree: ast.AST, is_package: bool, known: set[str]) -> set[str]:
    """Every module imported anywhere in ``tree`` (function-local imports included)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            out.update(_resolve(module, is_package, node, known))
    return out


def _functions(tree: ast.AST) -> list[tuple[str, ast.AST]]:
    """(qualified name, node) of the module body and of every function, innermost owner first."""
    out: list[tuple[str, ast.AST]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    out.append((name, child))
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def _owner(tree: ast.AST) -> dict[int, str]:
    """id(node) -> qualified name of the innermost function holding it ("<module>" at top level)."""
    owner: dict[int, str] = {}
    for node in ast.walk(tree):
        owner[id(node)] = "<module>"
    for name, fn in sorted(_functions(tree), key=lambda x: x[0].count(".")):
        for node in ast.walk(fn):
            owner[id(node)] = name
    return owner


def _call_name(node: ast.Call) -> str:
    f = node.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute):
        base = f.value.id + "." if isinstance(f.value, ast.Name) else ""
        return base + f.attr
    return ""


def _opens_file(name: str) -> bool:
    last = name.rsplit(".", 1)[-1]
    return last in FILE_CALLS or last.startswith(FILE_CALL_PREFIXES)


def _sum_terms(e: ast.expr) -> list[ast.expr]:
    if isinstance(e, ast.BinOp) and isinstance(e.op, ast.Add | ast.Sub):
        return _sum_terms(e.left) + _sum_terms(e.right)
    if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub):
        return _sum_terms(e.operand)
    return [e]


def _is_quaternion_product(node: ast.AST) -> bool:
    """Four components, each a signed sum of four products: the shape of a Hamilton product."""
    if not isinstance(node, ast.List | ast.Tuple) or len(node.elts) != 4:
        return False
    for e in node.elts:
        terms = _sum_terms(e)
        if len(terms) != 4 or not all(isinstance(t, ast.BinOp) and isinstance(t.op, ast.Mult) for t in terms):
            return False
    return True


def _is_rotation_literal(node: ast.AST) -> bool:
    """A 3x3 literal with the zeros and one of an elementary rotation (Rx, Ry, Rz) and variable entries."""
    if not isinstance(node, ast.List | ast.Tuple) or len(node.elts) != 3:
        return False
    rows = node.elts
    if not all(isinstance(r, ast.List | ast.Tuple) and len(r.elts) == 3 for r in rows):
        return False
    cells = [c for r in rows for c in r.elts]  # type: ignore[attr-defined]
    const = [c.value for c in cells if isinstance(c, ast.Constant)]
    return const.count(0) >= 4 and const.count(1) >= 1 and len(const) < 9


def _rotation_math(tree: ast.AST) -> set[str]:
    out: set[str] = set()
    owner = _owner(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(
                "scipy.spatial.transform" for a in node.names if a.name.startswith("scipy.spatial.transform")
            )
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.startswith("scipy.spatial.transform") or (
                node.module == "scipy.spatial" and any(a.name == "transform" for a in node.names)
            ):
                out.add("scipy.spatial.transform")
        elif _is_quaternion_product(node):
            out.add(f"{owner[id(node)]}: quaternion product")
        elif _is_rotation_literal(node):
            out.add(f"{owner[id(node)]}: rotation matrix")
    return out


def check_module(module: str, tree: ast.AST, is_package: bool, known: set[str]) -> list[Violation]:
    """Every rule's breaks in one parsed module."""
    out: list[Violation] = []
    me = stage_of(module)
    if me is None:
        return out
    for target in sorted(imports_of(module, tree, is_package, known)):
        other = stage_of(target)
        if other is None or other is me:
            continue
        if other.rank > me.rank:
            out.append(Violation("order", module, target))
        elif me.isolated and other.name not in ISOLATED_MAY_IMPORT:
            out.append(Violation("isolated", module, target))
    if me.name in NO_FILES:
        owner = _owner(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and _opens_file(name := _call_name(node)):
                out.append(Violation("opens-files", module, f"{owner[id(node)]}: {name}"))
    rel = module[len(PACKAGE) + 1 :]
    if rel not in ROTATION_HOME:
        out.extend(Violation("rotation-math", module, what) for what in sorted(_rotation_math(tree)))
    return sorted(set(out))


def scan(src: Path) -> list[Violation]:
    """Every rule's breaks in the package under ``src`` (the folder that holds ``hp6glue/``)."""
    mods = modules_in(src)
    known = set(mods) | {f"{PACKAGE}._core"}
    out: list[Violation] = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        out.extend(check_module(name, tree, path.name == "__init__.py", known))
    return sorted(out)


def unexplained(violations: list[Violation], *whitelists: dict[Violation, str]) -> list[Violation]:
    """Breaks no whitelist explains (new ones)."""
    return [v for v in violations if not any(v in w for w in whitelists)]


def stale(violations: list[Violation], whitelist: dict[Violation, str]) -> list[Violation]:
    """Whitelist entries whose break is gone (remove them)."""
    found = set(violations)
    return sorted(v for v in whitelist if v not in found)


# ---- typed stage boundaries -------------------------------------------------------------------------
# Every public function a stage module exports (its ``__all__``, followed through ``from .x import``; without
# ``__all__`` the functions it defines) annotates every parameter and its return, and no annotation names
# ``Any``: the stages pass their data classes. A parsed TOML/JSON document, ``dict[str, Any]`` or
# ``Mapping[str, Any]`` (string keys, any JSON value), is the one use of ``Any`` allowed. ``base`` is left to
# mypy's strict override in pyproject.toml (``io.atomic_write`` yields typeshed's ``IO[Any]``).
BOUNDARY_EXEMPT_STAGES = ("base",)
DOCUMENT_TYPES = ("dict", "Mapping")


def _is_document(node: ast.expr) -> bool:
    """``dict[str, Any]`` / ``Mapping[str, Any]`` (any module prefix)."""
    if not isinstance(node, ast.Subscript) or not isinstance(node.slice, ast.Tuple):
        return False
    head = node.value.attr if isinstance(node.value, ast.Attribute) else getattr(node.value, "id", "")
    key, value = (ast.unparse(e) for e in node.slice.elts) if len(node.slice.elts) == 2 else ("", "")
    return head in DOCUMENT_TYPES and key == "str" and value in ("Any", "typing.Any")


def _names_any(node: ast.expr | None) -> bool:
    """Does an annotation name ``Any`` outside a document type? (String annotations are parsed.)"""
    if node is None:
        return False
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return _names_any(ast.parse(node.value, mode="eval").body)
    if _is_document(node):
        return False
    if isinstance(node, ast.Name | ast.Attribute):
        return (node.id if isinstance(node, ast.Name) else node.attr) == "Any"
    return any(_names_any(c) for c in ast.iter_child_nodes(node) if isinstance(c, ast.expr))


def signature_problems(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list[str]:
    """What a public boundary function leaves untyped or types ``Any``."""
    a = fn.args
    params = [*a.posonlyargs, *a.args, *a.kwonlyargs]
    if params and params[0].arg in ("self", "cls"):
        params = params[1:]
    params += [*([a.vararg] if a.vararg else []), *([a.kwarg] if a.kwarg else [])]
    out = []
    for p in params:
        star = "*" if p is a.vararg else "**" if p is a.kwarg else ""
        if p.annotation is None:
            out.append(f"{star}{p.arg} has no annotation")
        elif _names_any(p.annotation):
            out.append(f"{star}{p.arg}: {ast.unparse(p.annotation)}")
    if fn.returns is None:
        out.append("no return annotation")
    elif _names_any(fn.returns):
        out.append(f"-> {ast.unparse(fn.returns)}")
    return out


def _exported_functions(
    module: str, trees: dict[str, tuple[ast.Module, bool]], seen: frozenset[str] = frozenset()
) -> dict[str, tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """Public name -> (defining module, def) of the functions ``module`` exports."""
    tree, is_package = trees[module]
    defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}
    exported: list[str] | None = None
    for n in tree.body:
        if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets):
            exported = [e.value for e in getattr(n.value, "elts", []) if isinstance(e, ast.Constant)]
    if exported is None:
        return {k: (module, v) for k, v in defs.items() if not k.startswith("_")}
    out: dict[str, tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]] = {}
    for name in exported:
        if name in defs:
            out[name] = (module, defs[name])
            continue
        for n in tree.body:
            if isinstance(n, ast.ImportFrom) and any((x.asname or x.name) == name for x in n.names):
                orig = next(x.name for x in n.names if (x.asname or x.name) == name)
                one = ast.ImportFrom(n.module, [ast.alias(orig)], n.level)
                src = _resolve(module, is_package, one, set(trees))[0]
                if src in trees and src not in seen:
                    found = _exported_or_defined(src, orig, trees, seen | {module})
                    if found is not None:
                        out[name] = found
    return out


def _exported_or_defined(
    module: str, name: str, trees: dict[str, tuple[ast.Module, bool]], seen: frozenset[str]
) -> tuple[str, ast.FunctionDef | ast.AsyncFunctionDef] | None:
    tree, _ = trees[module]
    for n in tree.body:
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name == name:
            return module, n
    return _exported_functions(module, trees, seen).get(name)


def boundary_problems(src: Path) -> list[str]:
    """``module.name: problem`` for every exported function of a stage module that is not fully typed."""
    mods = modules_in(src)
    trees = {m: (ast.parse(p.read_text(encoding="utf-8")), p.name == "__init__.py") for m, p in mods.items()}
    out = []
    for st in STAGES:
        if st.name in BOUNDARY_EXEMPT_STAGES:
            continue
        for rel in st.modules:
            module = f"{PACKAGE}.{rel}"
            if module not in trees:
                continue
            for name, (where, fn) in sorted(_exported_functions(module, trees).items()):
                out += [f"{module}.{name} ({where}): {p}" for p in signature_problems(fn)]
    return out


# ---- the C++ core: one .cpp per header (cpp/CMakeLists.txt) ----------------------------------------

# Header-only public headers, and the files of a header whose algorithm steps have their own file.
CPP_HEADER_ONLY = ("error",)
CPP_STEPS: dict[str, tuple[str, ...]] = {
    "kinematics": ("ik_hp6", "ik_hp6_simd", "path_ik", "pulses"),
    "collision": ("collision_geometry",),
}


def cpp_layout_problems(cpp: Path) -> list[str]:
    """How ``cpp/src`` differs from "src/<name>.cpp per include/hp6glue/<name>.hpp, plus the listed steps"."""
    headers = {p.stem for p in (cpp / "include" / "hp6glue").glob("*.hpp")}
    sources = {p.stem for p in (cpp / "src").glob("*.cpp")}
    problems = [
        f"include/hp6glue/{h}.hpp has no src/{h}.cpp"
        for h in sorted(headers - sources - set(CPP_HEADER_ONLY))
    ]
    steps = {s: h for h, ss in CPP_STEPS.items() for s in ss}
    for src in sorted(sources - headers):
        if src not in steps:
            problems.append(
                f"src/{src}.cpp is named after no public header and is no listed step (CPP_STEPS)"
            )
        elif steps[src] not in headers:
            problems.append(f"src/{src}.cpp: step of {steps[src]}.hpp, which does not exist")
    return problems


# ---- the module map (docs/DEVELOPING.md) ------------------------------------------------------------


def _summary(doc: str, width: int = 110) -> str:
    """The docstring's first paragraph on one line, cut at ``width`` characters."""
    para = " ".join(doc.strip().split("\n\n")[0].split()) if doc.strip() else ""
    para = para.replace("|", "\\|")
    if len(para) <= width:
        return para
    return para[: para.rfind(" ", 0, width - 1)].rstrip(",;:") + " …"


def module_rows(src: Path) -> list[tuple[str, str, str]]:
    """(stage, file relative to python/, what it is for) of every module, in stage order."""
    rows = []
    for name, path in modules_in(src).items():
        st = stage_of(name)
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        rows.append((st.name if st else "?", path.relative_to(src).as_posix(), _summary(doc)))
    order = {s.name: i for i, s in enumerate(STAGES)}
    return sorted(rows, key=lambda r: (order.get(r[0], 99), r[1]))


MAP_BEGIN = (
    "<!-- module-map: written by `python tests/python/architecture.py --write-map`; checked by tests -->"
)
MAP_END = "<!-- /module-map -->"


def map_text(src: Path) -> str:
    """The module-map block of docs/DEVELOPING.md: stages, then every module with its stage."""
    lines = [MAP_BEGIN, "", "| stage | rank | modules | what |", "|---|---:|---|---|"]
    for st in STAGES:
        mods = ", ".join(f"`{m or '__init__'}`" for m in st.modules)
        lines.append(f"| {st.name}{' (isolated)' if st.isolated else ''} | {st.rank} | {mods} | {st.what} |")
    lines += ["", "| stage | module | what it is for |", "|---|---|---|"]
    lines += [f"| {st} | `{f}` | {what} |" for st, f, what in module_rows(src)]
    return "\n".join([*lines, "", MAP_END])


def write_map(doc: Path, src: Path) -> None:
    """Replace the module-map block of ``doc`` (or append one) with :func:`map_text`."""
    text = doc.read_text(encoding="utf-8")
    block = map_text(src)
    if MAP_BEGIN.split(":")[0] in text and MAP_END in text:
        a = text.index(MAP_BEGIN.split(":")[0])
        b = text.index(MAP_END) + len(MAP_END)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    doc.write_text(text, encoding="utf-8")


def doc_rows(text: str) -> list[tuple[str, str]]:
    """(stage, file) of each module row of the module map in docs/DEVELOPING.md."""
    rows = []
    inside = False
    for line in text.splitlines():
        if line.startswith(MAP_BEGIN.split(":")[0]):
            inside = True
        elif line.startswith(MAP_END):
            break
        elif inside and line.startswith("| ") and "`hp6glue/" in line:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            rows.append((cells[0], cells[1].strip("`")))
    return rows


if __name__ == "__main__":
    src = ROOT / "python"
    found = scan(src)
    for v in found:
        print(("whitelisted " if v in WHITELIST or v in IN_FLIGHT else "NEW ") + str(v))
    for v in stale(found, WHITELIST):
        print(f"STALE {v}")
    if "--map" in sys.argv:
        print(map_text(src))
    if "--write-map" in sys.argv:
        write_map(ROOT / "docs" / "DEVELOPING.md", src)
        print("wrote the module map into docs/DEVELOPING.md")

"""One default per option: what a cell without the key gets, what the API takes without the argument, and what
docs/skill-and-planning.md's cell table says are the same value."""

from __future__ import annotations

import inspect
import math
import re
from pathlib import Path

import pytest

from hp6glue import cad, collision, skill
from hp6glue.cad.project import GlassMesh
from hp6glue.cell import RegistrationConfig, cell_from_dict

ROOT = Path(__file__).resolve().parents[2]
MINIMAL = {"tool": {"tcp_xyz_mm": [0.0, 0.0, 452.0]}, "workpiece": {"xyz_mm": [750.0, 0.0, 800.0]}}
_UNIT_M = {"m": 1.0, "mm": 0.001, "cm": 0.01, "in": 0.0254}


def _default(func, name: str):
    return inspect.signature(func).parameters[name].default


def _docs_default(section: str, key: str) -> str:
    """The default the docs' cell table gives a key: `key` ("value") or `key` (value...)."""
    text = (ROOT / "docs" / "skill-and-planning.md").read_text(encoding="utf-8")
    row = next(ln for ln in text.splitlines() if ln.startswith(f"| `[{section}]`"))
    m = re.search(rf"`{re.escape(key)}` \(([^)]*)\)", row)
    assert m, f"docs: [{section}] {key} has no default in the table: {row}"
    return m.group(1)


@pytest.fixture(scope="module")
def minimal(tmp_path_factory):
    mesh = tmp_path_factory.mktemp("cell") / "clamp.stl"
    mesh.write_text("solid x\nendsolid x\n")
    data = {**MINIMAL, "environment": [{"name": "clamp", "mesh": str(mesh)}]}
    return cell_from_dict(data)


def test_mesh_units_are_metres_everywhere(minimal):
    # cell
    assert (
        minimal.workpiece.mesh_unit_m == minimal.tool.mesh_unit_m == minimal.environment[0].mesh_unit_m == 1.0
    )
    # API: the glass reader and the collision scene read meshes in m unless told
    assert _UNIT_M[_default(GlassMesh.load, "units")] == 1.0
    assert _default(collision.load_mesh, "scale") == 1.0
    assert _default(collision.Scene.add_mesh, "scale") == 1.0
    assert '`mesh_units` (default "m")' in (ROOT / "docs" / "cad.md").read_text(encoding="utf-8")
    # docs
    assert _docs_default("tool", "mesh_unit") == '"m"'
    assert _docs_default("workpiece", "mesh_unit") == '"m"'
    text = (ROOT / "docs" / "skill-and-planning.md").read_text(encoding="utf-8")
    assert '`mesh` + `mesh_unit` ("m")' in text  # [[environment]]


def test_bead_layer(minimal):
    assert minimal.workpiece.bead_layer == _default(cad.read_bead_path, "layer") == "BEAD"
    assert _docs_default("workpiece", "bead_layer") == '"BEAD"'


def test_tracker_units_default_is_the_readers(minimal):
    """No unit in the cell: as the recording declares, else inferred -- what read_recording does unasked."""
    from hp6glue.cli import build_parser, subcommand_parsers

    assert minimal.tracker.units is None
    run = subcommand_parsers(build_parser())["run"]
    assert run.get_default("units") is None
    assert _docs_default("tracker", "units").startswith("none: as each recording declares")


def test_z_bias_model_options_match_the_registration(minimal):
    d = RegistrationConfig()
    assert minimal.registration == d
    assert d.z_bias_powers == tuple(_default(skill.register_demonstration, "bias_powers"))
    assert d.z_bias_saturation == tuple(_default(skill.register_demonstration, "bias_saturation"))
    assert d.z_weight == _default(skill.register_demonstration, "z_weight")
    docs = _docs_default("registration", "z_bias_saturation_mm")
    values = [
        math.inf if v.strip() == "inf" else float(v) * 1e-3 for v in docs.split("]")[0].strip("[").split(",")
    ]
    assert tuple(values) == d.z_bias_saturation
    assert _docs_default("registration", "z_bias_powers").startswith(str(list(d.z_bias_powers)))
    assert _docs_default("registration", "z_weight").startswith(str(d.z_weight))


def test_z_bias_model_options_are_read_from_the_cell():
    data = {**MINIMAL, "registration": {"z_bias_powers": [1, 2], "z_bias_saturation_mm": [900, math.inf],
                                        "z_weight": 0.25}}  # fmt: skip
    reg = cell_from_dict(data).registration
    assert reg.z_bias_powers == (1, 2) and reg.z_bias_saturation == (0.9, math.inf) and reg.z_weight == 0.25
    from hp6glue.errors import InputError

    with pytest.raises(InputError, match=r"registration\.z_bias_powers"):
        cell_from_dict({**MINIMAL, "registration": {"z_bias_powers": [0.5]}})


# Fields that no stage reads, and why (a new one must be used by a stage, or listed here with its reason).
DOCUMENTATION_ONLY = {
    "ToolConfig.nozzle_radius": "shown in the cell's documentation; the gun mesh is what is checked"
}


def test_every_cell_field_is_read_by_some_stage():
    """A cell key that parses but changes nothing is a trap ([tracker] units and pivot were): each field of
    the cell's sections is read (``.field``) somewhere in the package outside the cell package."""
    import dataclasses

    import hp6glue.cell as cell_module

    package = ROOT / "python" / "hp6glue"
    cell_dir = package / "cell"
    sources = "\n".join(
        p.read_text(encoding="utf-8") for p in package.rglob("*.py") if cell_dir not in p.parents
    )
    cell_source = (cell_dir / "model.py").read_text(encoding="utf-8")  # a section's own methods count too
    unread = []
    for name in cell_module.__all__:
        cls = getattr(cell_module, name)
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)) or name == "Cell":
            continue
        for f in dataclasses.fields(cls):
            key = f"{name}.{f.name}"
            used = re.search(rf"\.{f.name}\b", sources) or re.search(rf"self\.{f.name}\b", cell_source)
            if key not in DOCUMENTATION_ONLY and not used:
                unread.append(key)
    assert not unread, f"cell fields that no stage reads: {unread}"

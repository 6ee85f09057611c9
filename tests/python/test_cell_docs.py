"""docs/cell.md is the cell file's complete reference: it lists exactly the keys the loader accepts, each with
the loader's unit, and the default it gives is the API's (the data class default, and writing it loads the
same cell as leaving the key out)."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hp6glue.cell import (
    Adjustments,
    ControllerConfig,
    IoConfig,
    LimitsConfig,
    ProcessConfig,
    RangeAdjustment,
    RegistrationConfig,
    ToolConfig,
    WorkpieceConfig,
    cell_from_dict,
)
from hp6glue.cell.load import KEYS
from hp6glue.cell.values import settings_of

ROOT = Path(__file__).resolve().parents[2]
CLASSES: dict[str, type] = {
    "tool": ToolConfig,
    "workpiece": WorkpieceConfig,
    "io": IoConfig,
    "controller": ControllerConfig,
    "limits": LimitsConfig,
    "process": ProcessConfig,
    "registration": RegistrationConfig,
    "adjustments": Adjustments,
    "adjustments.range": RangeAdjustment,
}
BASE: dict[str, Any] = {
    "tool": {"tcp_xyz_mm": [0.0, 0.0, 452.0]},
    "workpiece": {"xyz_mm": [750.0, 0.0, 800.0]},
    "environment": [{"name": "box", "kind": "box", "size_mm": [100.0, 100.0, 100.0]}],
    "adjustments": {"range": [{}]},
}
NOT_A_VALUE = ("*none*", "*required*")


def _documented() -> dict[str, dict[str, tuple[str, str]]]:
    """section -> key -> (unit, default) from docs/cell.md's tables."""
    out: dict[str, dict[str, tuple[str, str]]] = {}
    section = None
    for line in (ROOT / "docs" / "cell.md").read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            m = re.fullmatch(r"## `\[+([a-z.]+)\]+`", line)
            section = "" if line == "## Top level" else (m.group(1) if m else None)
            if section is not None:
                out[section] = {}
        elif section is not None and line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            out[section][cells[0].strip("`")] = (cells[1], cells[2].strip("`"))
    return out


DOCS = _documented()


def _same(a: Any, b: Any, where: str = "cell") -> None:
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15, err_msg=where)
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-15), where
    else:
        assert a == b, where


def test_docs_list_exactly_the_keys_the_loader_accepts():
    assert set(DOCS) == set(KEYS)
    for section, keys in KEYS.items():
        documented = set(DOCS[section])
        assert documented == set(keys), (
            f"docs/cell.md [{section}]: undocumented {sorted(keys - documented)}, "
            f"not accepted {sorted(documented - keys)}"
        )


@pytest.mark.parametrize("section", sorted(CLASSES))
def test_settings_have_the_loaders_unit_and_the_api_default(section):
    cls = CLASSES[section]
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    for name, s in settings_of(cls).items():
        unit, default = DOCS[section][s.key]
        assert unit == (s.unit or "—") or (not s.unit and s.key.endswith("_pct") and unit == "%"), s.key
        assert default not in NOT_A_VALUE, f"[{section}] {s.key}: the API has a default"
        value = tomllib.loads(f"v = {default}")["v"]
        expected = s.to_file(defaults[name])
        if isinstance(expected, float):
            assert math.isclose(value, expected, rel_tol=1e-12, abs_tol=1e-12), s.key
        else:
            assert value == expected and type(value) is type(expected), s.key


def _with(section: str, key: str, value: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    if section == "":
        data[key] = value
    elif section == "environment":
        data["environment"][0][key] = value
    elif section == "adjustments.range":
        data["adjustments"]["range"][0][key] = value
    else:
        data.setdefault(section, {})[key] = value
    return data


CASES = [
    (section, key, default)
    for section, rows in DOCS.items()
    for key, (_unit, default) in rows.items()
    if default not in NOT_A_VALUE
]


@pytest.mark.parametrize(("section", "key", "default"), CASES, ids=[f"{s}.{k}" for s, k, _ in CASES])
def test_writing_the_documented_default_changes_nothing(section, key, default):
    value = tomllib.loads(f"v = {default}")["v"]
    _same(cell_from_dict(BASE), cell_from_dict(_with(section, key, value)))


def test_a_changed_value_is_seen():
    """The comparison can fail: a value other than the default gives another cell."""
    with pytest.raises(AssertionError):
        _same(cell_from_dict(BASE), cell_from_dict(_with("limits", "clearance_mm", 6.0)))

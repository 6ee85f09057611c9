"""Values of a cell file: units, bounded numbers, strings, files and poses, each checked with a message that
names the file and the key (``[section].key``).

A scalar option of a section data class declares its TOML key, unit and allowed range with :func:`setting`;
:func:`read_settings` reads every such option of a section at once (one helper for what each section
parser used to write out key by key), and docs/cell.md documents the same keys and defaults.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import frames
from ..errors import InputError
from ..io import check_input_file

Array = NDArray[np.float64]

#: Length units of mesh files and recordings: metres per unit.
LENGTH_UNITS = {"in": 0.0254, "cm": 0.01, "mm": 0.001, "m": 1.0}
#: The units written in the cell's key names, as SI per file unit (m, m/s, rad, s, fraction).
UNITS: dict[str, float] = {
    "": 1.0,
    "mm": 1e-3,
    "mm/s": 1e-3,
    "deg": math.pi / 180.0,
    "ms": 1e-3,
    "s": 1.0,
    "%": 0.01,
}

# Ranges of the values that set where things are and how much work a check does (docs/robustness.md):
# a cell is at most 100 m across; joint limits at most two turns either way (the path IK tries every
# turn inside them); angles in a pose within one turn.
MAX_POSITION_MM = 1e5
MAX_ANGLE_DEG = 360.0
MAX_JOINT_DEG = 720.0


@dataclass(frozen=True)
class Setting:
    """How a scalar option is written in the cell file.

    Attributes
    ----------
    key : str
        The TOML key (its unit in the name: ``clearance_mm``).
    unit : str
        One of :data:`UNITS` (``""``: the value as written, e.g. a count, a flag or a ratio).
    lo, hi : float
        Allowed range in file units; ``lo_open``: ``lo`` itself is refused.
    choices : tuple of str or None
        The allowed strings of a string option.
    """

    key: str
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    choices: tuple[str, ...] | None = None

    def to_file(self, value: Any) -> Any:
        """An SI value in the file's unit (numbers only; others as they are)."""
        if isinstance(value, bool) or not isinstance(value, float):
            return value
        return value / UNITS[self.unit]


def setting(
    key: str,
    default: Any,
    unit: str = "",
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A data-class field with an SI ``default`` that the cell file sets with ``key`` (in ``unit``)."""
    return field(default=default, metadata={"toml": Setting(key, unit, lo, hi, lo_open, choices)})


def settings_of(cls: type) -> dict[str, Setting]:
    """The file settings of a section class: field name -> :class:`Setting`."""
    return {f.name: f.metadata["toml"] for f in fields(cls) if "toml" in f.metadata}


class Context:
    """Where a value came from (the cell file; relative file names are resolved against its folder)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.base = path.parent if path is not None else Path.cwd()

    def fail(self, key: str, message: str) -> InputError:
        return InputError(message, path=self.path, field=key)


def short(v: Any) -> str:
    """A value for a one-line message: its repr, cut to 60 characters."""
    s = (
        repr(v)
        if not isinstance(v, int) or abs(v) < 10**30
        else f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    )
    return s if len(s) <= 60 else s[:57] + "..."


def number(
    ctx: Context, key: str, v: Any, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False
) -> float:
    """A finite number inside ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ctx.fail(key, f"expected a number, got {type(v).__name__} {short(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise ctx.fail(key, f"{short(v)} is too large") from None
    if not math.isfinite(x):
        raise ctx.fail(key, f"expected a finite number, got {short(v)}")
    if x < lo or x > hi or (lo_open and x == lo):
        lo_s = "(" if lo_open else "["
        raise ctx.fail(key, f"{short(v)} is outside the allowed range {lo_s}{lo}, {hi}]")
    return x


def integer(ctx: Context, key: str, v: Any, lo: int, hi: int) -> int:
    """An integer inside ``[lo, hi]``."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.fail(key, f"expected an integer, got {type(v).__name__} {short(v)}")
    if not lo <= v <= hi:
        raise ctx.fail(key, f"{short(v)} is outside the allowed range [{lo}, {hi}]")
    return int(v)


def flag(ctx: Context, key: str, v: Any) -> bool:
    """``true`` or ``false``."""
    if not isinstance(v, bool):
        raise ctx.fail(key, f"expected true or false, got {short(v)}")
    return v


def vector(
    ctx: Context,
    key: str,
    v: Any,
    n: int,
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
) -> Array:
    """A list of ``n`` numbers, each as :func:`number`; shape (n,)."""
    if not isinstance(v, list) or len(v) != n:
        raise ctx.fail(key, f"expected a list of {n} numbers, got {short(v)}")
    return np.array([number(ctx, f"{key}[{i}]", x, lo=lo, hi=hi, lo_open=lo_open) for i, x in enumerate(v)])


def string(ctx: Context, key: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
    """A non-empty string (one of ``choices`` when given)."""
    if not isinstance(v, str) or not v:
        raise ctx.fail(key, f"expected a non-empty string, got {short(v)}")
    if choices is not None and v not in choices:
        raise ctx.fail(key, f"{short(v)} is not one of {', '.join(repr(c) for c in choices)}")
    return v


def input_file(ctx: Context, key: str, v: Any, kind: str) -> Path:
    """A file the cell names: a regular file within the size limit of its ``kind`` (see hp6glue.io)."""
    s = string(ctx, key, v)
    p = Path(os.path.expanduser(s))
    if not p.is_absolute():
        p = Path(os.path.abspath(ctx.base / p))  # no resolve(): a symlink loop must not raise here
    try:
        check_input_file(p, kind)
    except InputError as exc:
        raise ctx.fail(key, exc.message + (f": {exc.path}" if exc.path else "")) from None
    return p


def table(ctx: Context, key: str, v: Any) -> Mapping[str, Any]:
    """A TOML table."""
    if not isinstance(v, dict):
        raise ctx.fail(key, f"expected a table, got {type(v).__name__}")
    return v


def check_keys(ctx: Context, section: str, t: Mapping[str, Any], allowed: set[str] | frozenset[str]) -> None:
    """Refuse a key of ``t`` that is not ``allowed``, naming the allowed ones."""
    for k in t:
        if k not in allowed:
            raise ctx.fail(
                f"{section}.{k}" if section else k,
                f"unknown key (allowed in [{section or 'top level'}]: {', '.join(sorted(allowed))})",
            )


def read_settings(ctx: Context, section: str, t: Mapping[str, Any], cls: type) -> dict[str, Any]:
    """Every :func:`setting` of ``cls`` from the table ``t``, in SI: field name -> value (the field's default
    where the key is absent)."""
    defaults = {f.name: f.default for f in fields(cls)}
    out: dict[str, Any] = {}
    for name, s in settings_of(cls).items():
        if s.key not in t:
            out[name] = defaults[name]
            continue
        key, v, default = f"{section}.{s.key}", t[s.key], defaults[name]
        if isinstance(default, bool):
            out[name] = flag(ctx, key, v)
        elif isinstance(default, int):
            out[name] = integer(ctx, key, v, int(s.lo), int(s.hi))
        elif isinstance(default, str):
            out[name] = string(ctx, key, v, s.choices)
        else:
            out[name] = number(ctx, key, v, lo=s.lo, hi=s.hi, lo_open=s.lo_open) * UNITS[s.unit]
    return out


def pose_matrix(xyz_m: ArrayLike, rpy_rad: ArrayLike) -> Array:
    """4x4 transform from a translation (m) and Motoman fixed-axis angles ``[rx, ry, rz]`` (rad).

    ``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (:func:`hp6glue.frames.motoman_pose`).
    """
    return frames.motoman_pose(
        np.asarray(xyz_m, dtype=np.float64), np.rad2deg(np.asarray(rpy_rad, dtype=np.float64))
    )


def pose(
    ctx: Context, section: str, t: Mapping[str, Any], prefix: str, required: bool = False
) -> Array | None:
    """The pose written as ``<prefix>xyz_mm`` and ``<prefix>rpy_deg`` (either may be left out: zeros), as a
    4x4 transform in m; None when both are absent (refused when ``required``)."""
    kx, kr = f"{prefix}xyz_mm", f"{prefix}rpy_deg"
    if kx not in t and kr not in t:
        if required:
            raise ctx.fail(f"{section}.{kx}", "missing (the pose is required)")
        return None
    m, a = MAX_POSITION_MM, MAX_ANGLE_DEG
    xyz = vector(ctx, f"{section}.{kx}", t.get(kx, [0.0, 0.0, 0.0]), 3, lo=-m, hi=m) * 1e-3
    rpy = np.deg2rad(vector(ctx, f"{section}.{kr}", t.get(kr, [0.0, 0.0, 0.0]), 3, lo=-a, hi=a))
    return pose_matrix(xyz, rpy)

"""The calibration the later stages use: ``T_marker_tip`` (pivot) and ``T_work_source`` (registration), saved
as JSON (metres, 4x4 matrices)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..errors import InputError
from ..io import atomic_write, read_input_text

__all__ = ["Calibration"]

Array = NDArray[np.float64]


def write_json(path: str | os.PathLike[str], data: dict[str, Any], indent: int = 2) -> None:
    """``data`` as JSON at ``path``, atomically (never half-written)."""
    with atomic_write(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=indent)


def read_json_object(path: Path, kind: str = "calibration") -> dict[str, Any]:
    """The JSON object in a calibration file: a regular UTF-8 file within the size limit, else InputError."""
    text = read_input_text(path, kind)
    try:
        d = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError; nesting too deep
        raise InputError(f"cannot read {kind}: {type(exc).__name__}: {exc}", path=path) from None
    if not isinstance(d, dict):
        raise InputError(f"a {kind} file holds a JSON object", path=path)
    return d


@dataclass
class Calibration:
    """The calibration the later stages use (metres; either part may be missing)."""

    T_marker_tip: Array | None = None
    T_work_source: Array | None = None
    pivot: dict[str, Any] | None = None
    registration: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "what": "hp6glue calibration (metres; T_a_b maps points in b into a)",
            "T_marker_tip": None if self.T_marker_tip is None else np.asarray(self.T_marker_tip).tolist(),
            "T_work_source": None if self.T_work_source is None else np.asarray(self.T_work_source).tolist(),
            "pivot": self.pivot,
            "registration": self.registration,
            "notes": self.notes,
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write JSON atomically."""
        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        """Read a calibration JSON (missing file or bad content -> InputError)."""
        p = Path(path)
        d = read_json_object(p)
        for key, kind in (("pivot", dict), ("registration", dict), ("notes", list)):
            if d.get(key) is not None and not isinstance(d[key], kind):
                raise InputError(f"expected a JSON {kind.__name__}", path=p, field=key)

        def mat(key: str) -> Array | None:
            v = d.get(key)
            if v is None:
                return None
            try:
                a = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                raise InputError("expected a 4x4 matrix of numbers", path=p, field=key) from None
            if a.shape != (4, 4):
                raise InputError(f"expected a 4x4 matrix, got shape {a.shape}", path=p, field=key)
            if not np.isfinite(a).all():
                raise InputError("the matrix is not finite", path=p, field=key)
            try:
                frames.check_rotation(a[:3, :3], key)
            except ValueError as exc:
                raise InputError(str(exc), path=p, field=key) from None
            return a

        return cls(
            mat("T_marker_tip"),
            mat("T_work_source"),
            d.get("pivot"),
            d.get("registration"),
            [str(n) for n in d.get("notes") or []],
        )

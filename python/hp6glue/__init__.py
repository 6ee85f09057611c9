"""hp6glue: one glue-bead demonstration plus the window's CAD -> a validated INFORM job for a
Motoman HP6 on an NX100 controller.

The stages live in their own modules (``capture``, ``calibrate``, ``cad``, ``skill``, ``plan``,
``inform``, ``transfer``, ``report``); they are imported on first use so that ``import hp6glue``
stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import (
    Hp6glueError,
    InputError,
    TransferError,
    UnreachableError,
    ValidationError,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "Hp6glueError",
    "InputError",
    "TransferError",
    "UnreachableError",
    "ValidationError",
    "Robot",
    "BeadPath",
    "read_bead_path",
    "Scene",
]

# Public names provided by submodules, resolved lazily (PEP 562).
_LAZY = {
    "Robot": ("hp6glue.robot", "Robot"),
    "read_recording": ("hp6glue.capture", "read_recording"),
    "Demonstration": ("hp6glue.capture", "Demonstration"),
    "BeadPath": ("hp6glue.cad", "BeadPath"),
    "read_bead_path": ("hp6glue.cad", "read_bead_path"),
    "Scene": ("hp6glue.collision", "Scene"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hp6glue' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))

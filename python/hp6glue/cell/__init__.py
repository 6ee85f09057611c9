"""Cell configuration: the robot, tool, work piece, tracker, I/O, controller, limits and adjustments.

A cell is described by a TOML file with human-facing units written in the key names (``_mm``, ``_deg``,
``_mm_s``, ``_ms``, ``_pct``). :func:`load_cell` validates every key (an unknown key or a bad value is an
:class:`~hp6glue.errors.InputError` naming the key and the file) and returns a frozen :class:`Cell` whose
values are SI (m, rad, s) and whose poses are 4x4 transforms following ``T_a_b`` (``p_a = T_a_b @ p_b``).
docs/cell.md is the reference of every key, its unit and its default.

Frames (see ``docs/conventions.md``): world F, robot base R, flange E, tool tip T, work piece W, tracker
source S, tracker marker M. Orientations in the file are Motoman fixed-axis angles ``rpy_deg = [rx, ry, rz]``
(``R = Rz @ Ry @ Rx``), the convention of the pendant and of INFORM RECTAN positions.

Relative file names (meshes, DXF, calibration) are resolved against the folder of the TOML file.

Modules: :mod:`~hp6glue.cell.model` (the data classes), :mod:`~hp6glue.cell.load` (TOML -> Cell, one parser
per section), :mod:`~hp6glue.cell.values` (units, bounded values, poses).
"""

from __future__ import annotations

from .load import cell_from_dict, load_cell
from .model import *  # noqa: F403  (the data classes and example_cell_path, as model.__all__ lists them)
from .model import __all__ as _model_all
from .values import pose_matrix

__all__ = [*_model_all, "cell_from_dict", "load_cell", "pose_matrix"]

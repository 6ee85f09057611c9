"""Capture stage: LIBERTY recordings (binary, ASCII, CSV) -> :class:`Demonstration` per sensor.

``read_recording(path, **options)`` detects the format, decodes it and cleans it (duplicates, bursty host
time, gaps, hemisphere flips, error bytes, units), reporting every repair in ``Demonstration.issues``.
The demonstration simulator is :mod:`hp6glue.capture.simulate`.
"""

from __future__ import annotations

from . import model as _model
from .clean import NOMINAL_RATES_HZ, ReadOptions, infer_units
from .csvfmt import ColumnMap, SensorColumns
from .model import *  # noqa: F403  (the sample flags, Demonstration, Issue: model.__all__)
from .reader import read_bytes, read_recording

__all__ = [
    "NOMINAL_RATES_HZ",
    "ColumnMap",
    "ReadOptions",
    "SensorColumns",
    "infer_units",
    "read_bytes",
    "read_recording",
]
__all__ += _model.__all__

"""Capture stage: LIBERTY recordings (binary, ASCII, CSV) -> :class:`Demonstration` per sensor.

``read_recording(path, **options)`` detects the format, decodes it and cleans it (duplicates, bursty host
time, gaps, hemisphere flips, error bytes, units), reporting every repair in ``Demonstration.issues``.
The demonstration simulator is :mod:`hp6glue.capture.simulate`.
"""

from __future__ import annotations

from .clean import NOMINAL_RATES_HZ, ReadOptions, infer_units
from .csvfmt import ColumnMap, SensorColumns
from .model import (
    FLAG_DEVICE_ERROR,
    FLAG_FLIP_REPAIRED,
    FLAG_GAP_BEFORE,
    FLAG_NAMES,
    FLAG_OUT_OF_MAP,
    Demonstration,
    Issue,
)
from .reader import read_bytes, read_recording

__all__ = [
    "FLAG_DEVICE_ERROR",
    "FLAG_FLIP_REPAIRED",
    "FLAG_GAP_BEFORE",
    "FLAG_NAMES",
    "FLAG_OUT_OF_MAP",
    "NOMINAL_RATES_HZ",
    "ColumnMap",
    "Demonstration",
    "Issue",
    "ReadOptions",
    "SensorColumns",
    "infer_units",
    "read_bytes",
    "read_recording",
]

"""The reader's options and the device facts they default to (nominal rates, out-of-map error bytes)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .csvfmt import ColumnMap

__all__ = ["NOMINAL_RATES_HZ", "OUT_OF_MAP_CODES", "ReadOptions"]

#: Device sample rates per sensor a measured rate is snapped to (LIBERTY 240 Hz or half rate 120 Hz;
#: PATRIOT 60 Hz; LATUS [U] 188 Hz). The first entry is used when a file has no timing at all.
NOMINAL_RATES_HZ = {
    "LIBERTY": (240.0, 120.0),
    "PATRIOT": (60.0,),
    "LATUS": (188.0,),
    "unknown": (240.0, 120.0, 60.0),
}
#: Error bytes meaning "out of map". [U] the reference quotes code 49 and the letter 'u' (117) for it;
#: both are treated as out of map, any other non-zero byte as a generic device error.
OUT_OF_MAP_CODES = (49, 117)


@dataclass
class ReadOptions:
    """Options of :func:`hp6glue.capture.read_recording` (all optional).

    Attributes
    ----------
    units : str, optional
        Position unit of the file (``in``, ``cm``, ``mm``, ``m``); inferred when omitted.
    rate_hz : float, optional
        The tracker's sample rate; recovered from the file when omitted.
    strict : bool
        Turn every warning (duplicates, gaps, flips, bad lines ...) into an InputError.
    format : str, optional
        ``binary``, ``ascii`` or ``csv``; detected from the content when omitted.
    output_list : sequence of int, optional
        LIBERTY output-list item codes of a binary or ASCII file; inferred when omitted.
    column_map : ColumnMap or dict, optional
        Columns of a CSV in another layout (see :class:`hp6glue.capture.csvfmt.ColumnMap`).
    sensors : sequence of int, optional
        Keep only these stations.
    device : str, optional
        ``LIBERTY``, ``PATRIOT`` or ``LATUS`` when the file does not say (CSV).
    max_host_gap_s : float
        A gap in host timestamps longer than this is a dropout (shorter ones are write bursts).
    flip_min_jump_m : float
        Smallest position jump considered a hemisphere flip.
    snap_tolerance : float
        Relative distance within which a measured rate is snapped to a nominal device rate.
    repair_flips : bool
        Negate positions in the mirrored hemisphere back (True) or only flag them (False).
    """

    units: str | None = None
    rate_hz: float | None = None
    strict: bool = False
    format: str | None = None
    output_list: tuple[int, ...] | None = None
    column_map: ColumnMap | dict[str, Any] | None = None
    sensors: tuple[int, ...] | None = None
    device: str | None = None
    max_host_gap_s: float = 1.0
    flip_min_jump_m: float = 0.02
    snap_tolerance: float = 0.02
    repair_flips: bool = True
    out_of_map_codes: tuple[int, ...] = field(default=OUT_OF_MAP_CODES)

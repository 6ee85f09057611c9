"""CSV recordings: the FieldTrip layout, the layout of the corpus files, and any layout via a column map.

- FieldTrip: one row per sensor per sample; columns ``sensor``, ``sample`` (frame count), ``timestamp``
  (device ms), three ``position*`` and three (Euler az, el, roll in degrees) or four (quaternion w, x, y, z)
  ``orientation*`` columns; optional ``marker``/``sync``.
- Corpus (HelicalAxisProject): ``Time`` (host Unix s), ``w1,x1,y1,z1,...`` quaternions and
  ``loc1_x,loc1_y,loc1_z,...`` positions, one row per host write holding every sensor.
- Anything else: a :class:`ColumnMap` naming the columns.

Optional ``# key: value`` comment lines before the header declare ``units``, ``rate_hz`` and ``device``; a
position column ending in ``_in``, ``_cm``, ``_mm`` or ``_m`` (or ``[cm]``...) also declares the unit.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from .model import Issue
from .raw import (
    RawFile,
    RawStream,
    iter_lines,
    orientation_to_quat,
    parse_numeric_lines,
    parse_numeric_text,
    parse_units,
    same_as_previous,
)

__all__ = ["ColumnMap", "SensorColumns", "detect_layout", "parse_csv"]

Col = str | int


@dataclass
class SensorColumns:
    """Columns of one sensor (names or 0-based indices). Exactly one orientation form is given.

    Attributes
    ----------
    position : (x, y, z)
    quaternion : (w, x, y, z), optional
    euler : (azimuth, elevation, roll) in degrees, optional
    dcm : 9 columns, the sensor's x, y, z axes in source coordinates, optional
    error : the error-byte column, optional
    """

    position: tuple[Col, Col, Col]
    quaternion: tuple[Col, Col, Col, Col] | None = None
    euler: tuple[Col, Col, Col] | None = None
    dcm: tuple[Col, ...] | None = None
    error: Col | None = None


@dataclass
class ColumnMap:
    """Where the data are in a CSV of any layout.

    Attributes
    ----------
    sensors : dict int -> SensorColumns
        Wide layout: one entry per station. Long layout (``sensor`` set): one entry, used for every row.
    time : column, optional
        Time column; ``time_scale`` seconds per unit (0.001 for ms).
    time_is_device : bool
        True for a device clock (regular), False for host timestamps (bursty, not trusted).
    frame : column, optional
        Device frame counter.
    sensor : column, optional
        Station column of a long layout.
    units : str, optional
        Position unit.
    """

    sensors: dict[int, SensorColumns]
    time: Col | None = None
    time_scale: float = 1.0
    time_is_device: bool = False
    frame: Col | None = None
    sensor: Col | None = None
    units: str | None = None
    layout: str = "csv-map"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ColumnMap:
        """Build from plain data, e.g. ``{"time": "t", "sensors": {1: {"position": [...], "quaternion": [...]}}}``."""
        try:
            sensors = {}
            for k, v in dict(d["sensors"]).items():
                sensors[int(k)] = (
                    v
                    if isinstance(v, SensorColumns)
                    else SensorColumns(
                        position=tuple(v["position"]),
                        quaternion=None if v.get("quaternion") is None else tuple(v["quaternion"]),
                        euler=None if v.get("euler") is None else tuple(v["euler"]),
                        dcm=None if v.get("dcm") is None else tuple(v["dcm"]),
                        error=v.get("error"),
                    )
                )
            extra = {
                k: d[k]
                for k in ("time", "time_scale", "time_is_device", "frame", "sensor", "units")
                if k in d
            }
            return cls(sensors=sensors, **extra)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"bad column map: {exc}", field="column_map") from None


_UNIT_SUFFIX = re.compile(r"(?:[_\s]|\[|\()(in|inch|inches|cm|mm|m)[\])]?$", re.IGNORECASE)


def _clean_name(s: str) -> str:
    return s.strip().strip('"').strip("'").strip()


def detect_layout(header: list[str]) -> ColumnMap | None:
    """A ColumnMap for a known header (FieldTrip or corpus), else None."""
    low = [h.lower() for h in header]
    if "sensor" in low and any(h.startswith("position") for h in low):
        pos = [header[i] for i, h in enumerate(low) if h.startswith("position")]
        ori = [header[i] for i, h in enumerate(low) if h.startswith("orientation")]
        if len(pos) != 3 or len(ori) not in (3, 4, 9):
            return None
        if len(ori) == 4:
            # order by the axis letter if the names carry one, else as written (w, x, y, z)
            def key(name: str) -> int:
                m = re.search(r"([wxyz])\W*$", name.lower().split("[")[0].rstrip("_ "))
                return "wxyz".index(m.group(1)) if m else 0

            if len({key(o) for o in ori}) == 4:
                ori = sorted(ori, key=key)
        sc = SensorColumns(
            position=(pos[0], pos[1], pos[2]),
            quaternion=(ori[0], ori[1], ori[2], ori[3]) if len(ori) == 4 else None,
            euler=(ori[0], ori[1], ori[2]) if len(ori) == 3 else None,
            dcm=tuple(ori) if len(ori) == 9 else None,
            error=next((header[i] for i, h in enumerate(low) if h in ("error", "err")), None),
        )
        time = next((header[i] for i, h in enumerate(low) if h.startswith("timestamp")), None)
        frame = next((header[i] for i, h in enumerate(low) if h == "sample"), None)
        return ColumnMap(
            sensors={0: sc},
            time=time,
            time_scale=0.001,
            time_is_device=True,
            frame=frame,
            sensor=header[low.index("sensor")],
            layout="csv-fieldtrip",
        )
    ids = sorted({int(m.group(1)) for h in low if (m := re.fullmatch(r"loc(\d+)_x", h))})
    if ids and all(f"w{i}" in low for i in ids):
        sensors = {}
        for i in ids:
            need = [f"loc{i}_x", f"loc{i}_y", f"loc{i}_z", f"w{i}", f"x{i}", f"y{i}", f"z{i}"]
            if not all(n in low for n in need):
                return None
            h = [header[low.index(n)] for n in need]
            err = f"err{i}" if f"err{i}" in low else None
            sensors[i] = SensorColumns(
                position=(h[0], h[1], h[2]),
                quaternion=(h[3], h[4], h[5], h[6]),
                error=header[low.index(err)] if err else None,
            )
        time = next((header[i] for i, h in enumerate(low) if h == "time"), None)
        return ColumnMap(
            sensors=sensors, time=time, time_scale=1.0, time_is_device=False, layout="csv-corpus"
        )
    return None


def _index(header: list[str], col: Col, path, line: int) -> int:
    if isinstance(col, (int, np.integer)) and not isinstance(col, bool):
        if 0 <= int(col) < len(header):
            return int(col)
        raise InputError(
            f"column index {col} out of range (the header has {len(header)})", path=path, line=line
        )
    low = [h.lower() for h in header]
    name = str(col).strip().lower()
    if name in low:
        return low.index(name)
    raise InputError(f"column {col!r} not in the header", path=path, line=line, field=str(col))


@dataclass
class _Header:
    """The lines before the data: ``# key: value`` comments, the header's fields and where the data start."""

    meta: dict[str, str]
    index: int  # 0-based line of the header
    fields: list[str]
    delimiter: str | None
    body_start: int  # offset of the first data line in the text


def _read_header(text: str, path) -> _Header:
    meta: dict[str, str] = {}
    h = 0
    for line, nxt in iter_lines(text):
        if line.strip() and not line.lstrip().startswith("#"):
            delim = next((d for d in (",", ";", "\t") if d in line), None)
            fields = [_clean_name(x) for x in (line.split(delim) if delim else line.split())]
            return _Header(meta, h, fields, delim, nxt)
        m = re.match(r"\s*#\s*([A-Za-z_]+)\s*[:=]\s*(.*?)\s*$", line)
        if m:
            meta[m.group(1).lower()] = m.group(2)
        h += 1
    raise InputError("no header line: not a recording", path=path, line=max(1, h))


def _column_map(header: _Header, column_map: ColumnMap | dict | None, path) -> ColumnMap:
    if column_map is not None:
        return column_map if isinstance(column_map, ColumnMap) else ColumnMap.from_dict(column_map)
    cmap = detect_layout(header.fields)
    if cmap is None:
        raise InputError(
            "not a recording: the header is not a known CSV layout (FieldTrip: sensor, sample, timestamp, "
            "position*, orientation*; corpus: Time, w1.., loc1_x..); for another layout give a column map "
            "(column_map= / --columns)",
            path=path,
            line=header.index + 1,
        )
    return cmap


def _sensor_columns(header: list[str], sid: int, sc: SensorColumns, path, hl: int) -> dict[str, list[int]]:
    """Header indices of one sensor's columns: ``position`` and one orientation form (``error``)."""
    d: dict[str, list[int]] = {"position": [_index(header, c, path, hl) for c in sc.position]}
    forms = [(k, v) for k, v in (("quaternion", sc.quaternion), ("euler", sc.euler), ("dcm", sc.dcm)) if v]
    if len(forms) != 1:
        raise InputError(
            f"sensor {sid}: give exactly one of quaternion, euler, dcm columns", path=path, field="column_map"
        )
    kind, cols = forms[0]
    want = {"quaternion": 4, "euler": 3, "dcm": 9}[kind]
    if len(cols) != want or len(sc.position) != 3:
        raise InputError(
            f"sensor {sid}: {kind} needs {want} columns and position 3", path=path, field="column_map"
        )
    d[kind] = [_index(header, c, path, hl) for c in cols]
    if sc.error is not None:
        d["error"] = [_index(header, sc.error, path, hl)]
    return d


def _declared(
    header: _Header, cmap: ColumnMap, first_position: int, device: str, path
) -> tuple[str | None, str, float | None, str]:
    """What the file declares: (units, how, rate_hz, device)."""
    meta = header.meta
    units, reason = None, ""
    if cmap.units is not None:
        units, reason = parse_units(cmap.units, path=path, field="column_map.units"), "declared (column map)"
    elif "units" in meta:
        units = parse_units(meta["units"], path=path, field="# units")
        reason = "declared (file comment '# units')"
    else:
        name = header.fields[first_position]
        m = _UNIT_SUFFIX.search(name)
        if m:
            units, reason = parse_units(m.group(1), path=path, field=name), f"declared (column name {name!r})"
    rate = None
    if "rate_hz" in meta:
        try:
            rate = float(meta["rate_hz"])
        except ValueError:
            raise InputError(f"bad rate_hz {meta['rate_hz']!r}", path=path, field="# rate_hz") from None
    dev = meta.get("device", device).upper() if "device" in meta else device
    return units, reason, rate, dev


def _data_rows(
    text: str, header: _Header, used: list[int], path, data: bytes | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values of the data lines' used columns, which lines parsed, and their 1-based line numbers."""
    ncols, delim, first = len(header.fields), header.delimiter, header.index + 2
    usecols = None if used == list(range(ncols)) else used
    vals = parse_numeric_text(text, header.body_start, ncols, delim, usecols, data=data)
    if vals is not None:  # every line a row of numbers: no list of lines needed
        return vals, np.ones(len(vals), dtype=bool), np.arange(len(vals), dtype=np.int64) + first
    data_lines = text[header.body_start :].splitlines()
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    if "" in data_lines:  # blank lines inside the data are skipped silently (as CSV readers do)
        keep_idx = [i for i, ln in enumerate(data_lines) if ln]
        data_lines = [data_lines[i] for i in keep_idx]
        line_no = np.asarray(keep_idx, dtype=np.int64) + first
    else:
        line_no = np.arange(len(data_lines), dtype=np.int64) + first
    if not data_lines:
        raise InputError("header but no data rows: not a recording", path=path, line=header.index + 1)
    vals, ok = parse_numeric_lines(data_lines, ncols, delim, usecols)
    if ok.sum() == 0 or ok.sum() < 0.5 * ok.size:
        raise InputError(
            f"not a recording: most rows are not {ncols} numbers",
            path=path,
            line=int(line_no[np.flatnonzero(~ok)[0]]),
        )
    return vals, ok, line_no


def _rows_issue(kind: str, mask: np.ndarray, message: str, lines: np.ndarray, action: str) -> Issue:
    n = int(mask.sum())
    return Issue(kind, n, action, f"{n} {message}", [int(w) for w in lines[mask][:20]], "line")


def parse_csv(
    text: str,
    *,
    path=None,
    column_map: ColumnMap | dict | None = None,
    device: str = "unknown",
    data: bytes | None = None,
) -> RawFile:
    """Decode a CSV recording (see the module docstring for the layouts).

    ``data``, optional: the bytes ``text`` was decoded from (spares encoding it again for the parser).

    Returns
    -------
    RawFile
        One stream per sensor; locations are 1-based line numbers.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    header = _read_header(text, path)
    cmap = _column_map(header, column_map, path)
    fields, hl = header.fields, header.index + 1
    need = {
        k: _index(fields, c, path, hl)
        for k, c in (("time", cmap.time), ("frame", cmap.frame), ("sensor", cmap.sensor))
        if c is not None
    }
    sensor_cols = {sid: _sensor_columns(fields, sid, sc, path, hl) for sid, sc in cmap.sensors.items()}
    used = sorted(set(need.values()) | {i for d in sensor_cols.values() for v in d.values() for i in v})
    first_position = next(iter(sensor_cols.values()))["position"][0]
    units, reason, rate, dev = _declared(header, cmap, first_position, device, path)
    vals, ok, line_no = _data_rows(text, header, used, path, data)
    ncols = len(fields)
    issues: list[Issue] = []
    bad = ~ok
    if bad.any():
        issues.append(
            _rows_issue(
                "bad_line",
                bad,
                f"lines are not {ncols} numeric fields (truncated or garbled)",
                line_no,
                "skipped",
            )
        )
    table = _Table(vals, {c: j for j, c in enumerate(used)}, line_no[ok])
    if cmap.sensor is None and len(sensor_cols) > 0 and vals.shape[0] > 1:
        v = table.get([i for d in sensor_cols.values() for v in d.values() for i in v])
        same = same_as_previous(v)
        if same.any():
            msg = "rows repeat the previous row exactly (except time)"
            issues.append(_rows_issue("duplicate_rows", same, msg, table.lines[1:], "removed"))
    streams = _streams(table, cmap, need, sensor_cols, issues)
    return RawFile(
        path=None if path is None else str(path),
        format=cmap.layout,
        device=dev,
        where_unit="line",
        streams=streams,
        issues=issues,
        declared_units=units,
        declared_units_reason=reason,
        declared_rate_hz=rate,
        first_bad=int(line_no[bad][0]) if bad.any() else None,
    )


@dataclass
class _Table:
    """The parsed rows: values of the used columns, header index -> value column, line of each row."""

    vals: np.ndarray
    col: dict[int, int]
    lines: np.ndarray

    def get(self, idxs: list[int], rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        cols = [self.col[i] for i in idxs]
        if isinstance(rows, slice):
            return self.vals[:, cols]
        return np.column_stack([self.vals[:, c].take(rows) for c in cols])  # a column at a time: contiguous


def _streams(
    table: _Table,
    cmap: ColumnMap,
    need: dict[str, int],
    sensor_cols: dict[int, dict[str, list[int]]],
    issues: list[Issue],
) -> list[RawStream]:
    """One RawStream per sensor (long layout: by the sensor column; wide: by the column map)."""
    t = table.get([need["time"]])[:, 0] * cmap.time_scale if "time" in need else None
    frame_i = None
    if "frame" in need:
        fr = table.get([need["frame"]])[:, 0]
        fine = np.isfinite(fr) & (fr >= 0) & (fr < 2**53)
        frame_i = np.where(fine, fr, -1).astype(np.int64)

    def make(sid: int, rows: np.ndarray | slice, d: dict[str, list[int]]) -> RawStream:
        pos = table.get(d["position"], rows)
        kind = next(k for k in ("quaternion", "euler", "dcm") if k in d)
        q = orientation_to_quat(kind, table.get(d[kind], rows))
        err = np.zeros(pos.shape[0], dtype=np.uint8)
        if "error" in d:
            e = table.get(d["error"], rows)[:, 0]
            err = np.where(np.isfinite(e) & (e >= 0) & (e <= 255), e, 0).astype(np.uint8)
        fi = None if frame_i is None else frame_i[rows]
        if fi is not None and (fi < 0).any():
            pos = pos.copy()
            pos[fi < 0] = np.nan
        tt = None if t is None else t[rows]
        return RawStream(
            sensor=sid,
            position=pos,
            quaternion=q,
            error_code=err,
            where=table.lines[rows],
            frame=fi,
            device_ms=(tt * 1000.0) if (tt is not None and cmap.time_is_device) else None,
            host_time=tt if (tt is not None and not cmap.time_is_device) else None,
        )

    if cmap.sensor is None:
        return [make(sid, slice(None), d) for sid, d in sensor_cols.items()]
    d = next(iter(sensor_cols.values()))
    sv = table.get([need["sensor"]])[:, 0]
    sgood = np.isfinite(sv) & (sv >= 0) & (sv < 1e6) & (sv == np.round(sv))
    if (~sgood).any():
        issues.append(
            _rows_issue("bad_line", ~sgood, "rows have no integer sensor number", table.lines, "skipped")
        )
    sid_all = np.where(sgood, sv, -1).astype(np.int64)
    present = np.flatnonzero(np.bincount(sid_all[sgood]))  # sorted, as np.unique (numbers < 1e6), in O(n)
    return [make(int(sid), np.flatnonzero(sid_all == sid), d) for sid in present]

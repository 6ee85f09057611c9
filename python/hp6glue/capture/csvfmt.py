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
from .raw import RawFile, RawStream, orientation_to_quat, parse_numeric_lines, parse_units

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
            position=tuple(pos),
            quaternion=tuple(ori) if len(ori) == 4 else None,
            euler=tuple(ori) if len(ori) == 3 else None,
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
                position=tuple(h[:3]), quaternion=tuple(h[3:]), error=header[low.index(err)] if err else None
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


def parse_csv(
    text: str, *, path=None, column_map: ColumnMap | dict | None = None, device: str = "unknown"
) -> RawFile:
    """Decode a CSV recording (see the module docstring for the layouts).

    Returns
    -------
    RawFile
        One stream per sensor; locations are 1-based line numbers.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.splitlines()
    meta: dict[str, str] = {}
    h = 0
    while h < len(lines) and (not lines[h].strip() or lines[h].lstrip().startswith("#")):
        m = re.match(r"\s*#\s*([A-Za-z_]+)\s*[:=]\s*(.*?)\s*$", lines[h])
        if m:
            meta[m.group(1).lower()] = m.group(2)
        h += 1
    if h >= len(lines):
        raise InputError("no header line: not a recording", path=path, line=max(1, h))
    header_line = lines[h]
    delim = next((d for d in (",", ";", "\t") if d in header_line), None)
    header = [_clean_name(x) for x in (header_line.split(delim) if delim else header_line.split())]
    if column_map is None:
        cmap = detect_layout(header)
        if cmap is None:
            raise InputError(
                "not a recording: the header is not a known CSV layout (FieldTrip: sensor, sample, timestamp, "
                "position*, orientation*; corpus: Time, w1.., loc1_x..); for another layout give a column map "
                "(column_map= / --columns)",
                path=path,
                line=h + 1,
            )
    else:
        cmap = column_map if isinstance(column_map, ColumnMap) else ColumnMap.from_dict(column_map)
    # column indices
    hl = h + 1
    need: dict[str, int] = {}
    if cmap.time is not None:
        need["time"] = _index(header, cmap.time, path, hl)
    if cmap.frame is not None:
        need["frame"] = _index(header, cmap.frame, path, hl)
    if cmap.sensor is not None:
        need["sensor"] = _index(header, cmap.sensor, path, hl)
    sensor_cols: dict[int, dict[str, list[int]]] = {}
    for sid, sc in cmap.sensors.items():
        d: dict[str, list[int]] = {"position": [_index(header, c, path, hl) for c in sc.position]}
        forms = [
            (k, v) for k, v in (("quaternion", sc.quaternion), ("euler", sc.euler), ("dcm", sc.dcm)) if v
        ]
        if len(forms) != 1:
            raise InputError(
                f"sensor {sid}: give exactly one of quaternion, euler, dcm columns",
                path=path,
                field="column_map",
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
        sensor_cols[sid] = d
    used = sorted(
        {i for v in need.values() for i in [v]}
        | {i for d in sensor_cols.values() for v in d.values() for i in v}
    )
    # units
    units, reason = None, ""
    if cmap.units is not None:
        units, reason = parse_units(cmap.units, path=path, field="column_map.units"), "declared (column map)"
    elif "units" in meta:
        units, reason = (
            parse_units(meta["units"], path=path, field="# units"),
            "declared (file comment '# units')",
        )
    else:
        first_sensor = next(iter(sensor_cols.values()))
        m = _UNIT_SUFFIX.search(header[first_sensor["position"][0]])
        if m:
            units = parse_units(m.group(1), path=path, field=header[first_sensor["position"][0]])
            reason = f"declared (column name {header[first_sensor['position'][0]]!r})"
    rate = None
    if "rate_hz" in meta:
        try:
            rate = float(meta["rate_hz"])
        except ValueError:
            raise InputError(f"bad rate_hz {meta['rate_hz']!r}", path=path, field="# rate_hz") from None
    dev = meta.get("device", device).upper() if "device" in meta else device

    data_lines = lines[h + 1 :]
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    if "" in data_lines:  # blank lines inside the data are skipped silently (as CSV readers do)
        keep_idx = [i for i, ln in enumerate(data_lines) if ln]
        data_lines = [data_lines[i] for i in keep_idx]
        line_no = np.asarray(keep_idx, dtype=np.int64) + h + 2
    else:
        line_no = np.arange(len(data_lines), dtype=np.int64) + h + 2
    if not data_lines:
        raise InputError("header but no data rows: not a recording", path=path, line=h + 1)
    ncols = len(header)
    full = used == list(range(ncols))
    vals, ok = parse_numeric_lines(data_lines, ncols, delim, None if full else used)
    issues: list[Issue] = []
    bad = ~ok
    if ok.sum() == 0 or ok.sum() < 0.5 * ok.size:
        raise InputError(
            f"not a recording: most rows are not {ncols} numbers",
            path=path,
            line=int(line_no[np.flatnonzero(bad)[0]]),
        )
    if bad.any():
        issues.append(
            Issue(
                "bad_line",
                int(bad.sum()),
                "skipped",
                f"{int(bad.sum())} lines are not {ncols} numeric fields (truncated or garbled)",
                [int(w) for w in line_no[bad][:20]],
                "line",
            )
        )
    lno = line_no[ok]
    col = {c: j for j, c in enumerate(used)} if not full else {c: c for c in range(ncols)}

    def get(idxs: list[int]) -> np.ndarray:
        return vals[:, [col[i] for i in idxs]]

    t = get([need["time"]])[:, 0] * cmap.time_scale if "time" in need else None
    fr = get([need["frame"]])[:, 0] if "frame" in need else None
    frame_i = None
    if fr is not None:
        fine = np.isfinite(fr) & (fr >= 0) & (fr < 2**53)
        frame_i = np.where(fine, fr, -1).astype(np.int64)
    if cmap.sensor is None and len(sensor_cols) > 0 and vals.shape[0] > 1:
        value_cols = [col[i] for d in sensor_cols.values() for v in d.values() for i in v]
        v = vals[:, value_cols]
        same = np.all(v[1:] == v[:-1], axis=1)
        if same.any():
            issues.append(
                Issue(
                    "duplicate_rows",
                    int(same.sum()),
                    "removed",
                    f"{int(same.sum())} rows repeat the previous row exactly (except time)",
                    [int(w) for w in lno[1:][same][:20]],
                    "line",
                )
            )
    streams: list[RawStream] = []

    def make(sid: int, rows: np.ndarray | slice, d: dict[str, list[int]]) -> RawStream:
        pos = get(d["position"])[rows]
        kind = next(k for k in ("quaternion", "euler", "dcm") if k in d)
        q = orientation_to_quat(kind, get(d[kind])[rows])
        n = pos.shape[0]
        err = np.zeros(n, dtype=np.uint8)
        if "error" in d:
            e = get(d["error"])[rows][:, 0]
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
            where=lno[rows],
            frame=fi,
            device_ms=(tt * 1000.0) if (tt is not None and cmap.time_is_device) else None,
            host_time=tt if (tt is not None and not cmap.time_is_device) else None,
        )

    if cmap.sensor is not None:
        d = next(iter(sensor_cols.values()))
        sv = get([need["sensor"]])[:, 0]
        sgood = np.isfinite(sv) & (sv >= 0) & (sv < 1e6) & (sv == np.round(sv))
        if (~sgood).any():
            issues.append(
                Issue(
                    "bad_line",
                    int((~sgood).sum()),
                    "skipped",
                    f"{int((~sgood).sum())} rows have no integer sensor number",
                    [int(w) for w in lno[~sgood][:20]],
                    "line",
                )
            )
        sid_all = np.where(sgood, sv, -1).astype(np.int64)
        for sid in np.unique(sid_all[sgood]):
            streams.append(make(int(sid), np.flatnonzero(sid_all == sid), d))
    else:
        for sid, d in sensor_cols.items():
            streams.append(make(sid, slice(None), d))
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

"""Checks on a demonstration while it is recorded: what the worker must hear about at once.

:class:`LiveChecks` reads each batch of records as they arrive (numpy over the batch, no per-record Python)
and returns :class:`Alert` objects when a condition starts (and when it clears): distortion level above a
threshold, a station lost, a hemisphere flip, frame gaps, the tip outside the volume the field calibration
covers, and a sampling rate off the nominal one. The recorder prints them and the live page shows them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .binary import record_dtype
from .raw import UNIT_SCALE

__all__ = ["Alert", "CheckSettings", "LiveChecks", "decode_records"]


@dataclass(frozen=True)
class CheckSettings:
    """Thresholds of the live checks.

    Attributes
    ----------
    distortion_max : int
        [U] Item 11 above this warns (the scale of the LIBERTY's distortion level is not documented in the
        sources found; 0 means none).
    station_lost_s : float
        A station silent this long while the others report is lost.
    rate_tolerance : float
        Relative deviation of the measured rate (device timestamps over ``rate_window_s``) that warns.
    rate_window_s : float
    volume_min, volume_max : (3,) m or None
        Box in the source frame the field calibration covers; the tip outside it warns.
    T_marker_tip : (4, 4) or None
        Tip in the marker frame (for the volume check; the marker position is used when None).
    hemisphere : (3,) or None
        Zenith of the tracked hemisphere; a position on the other side is a flip (default: the first one's).
    """

    distortion_max: int = 0
    station_lost_s: float = 0.25
    rate_tolerance: float = 0.02
    rate_window_s: float = 2.0
    volume_min: tuple[float, float, float] | None = None
    volume_max: tuple[float, float, float] | None = None
    T_marker_tip: Any = None
    hemisphere: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Alert:
    """One live finding: ``kind`` (distortion, station_lost, hemisphere_flip, frame_gap, out_of_volume,
    rate_off), on (started) or not (cleared), the station, device time (s from the first record), the host
    time the bytes were received and the human message."""

    kind: str
    on: bool
    station: int | None
    t: float
    received: float
    message: str

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "on": self.on, "station": self.station, "t": round(self.t, 3),
                "message": self.message}  # fmt: skip


def decode_records(records: bytes, output_list, units: str) -> dict[str, NDArray[Any]]:
    """Columns of a batch of whole records: station, frame, ms, position (m), quaternion, distortion, trigger."""
    rec = np.frombuffer(records, dtype=record_dtype(output_list))
    names = rec.dtype.names
    assert names is not None  # a structured record dtype
    pos_name = "position_ext" if "position_ext" in names else "position"
    out: dict[str, NDArray[Any]] = {
        "station": rec["station"].astype(np.int64),
        "err": rec["err"],
        "frame": rec["frame"].astype(np.int64),
        "position": rec[pos_name].astype(np.float64) * UNIT_SCALE[units],
        "quaternion": rec["quaternion"].astype(np.float64),
    }
    if "timestamp_ms" in names:
        out["ms"] = rec["timestamp_ms"].astype(np.int64)
    if "distortion" in names:
        out["distortion"] = rec["distortion"].astype(np.int64)
    if "stylus" in names:
        out["trigger"] = rec["stylus"] != 0
    return out


@dataclass
class _Station:
    last_host: float = 0.0
    last_frame: int | None = None
    first_frame: int | None = None
    window: list[tuple[int, int]] = field(default_factory=list)  # (frame, ms) at window start
    records: int = 0
    missing: int = 0


class LiveChecks:
    """Stateful checks over the record stream (see the module docstring)."""

    def __init__(self, settings: CheckSettings, *, output_list, units: str, stations, rate_hz: float):
        self.s = settings
        self.output_list, self.units, self.rate = tuple(output_list), units, float(rate_hz)
        self.stations = {int(k): _Station() for k in stations}
        self.active: dict[tuple[str, int | None], bool] = {}
        self.alerts: list[Alert] = []
        self.frame0: int | None = None
        self.last: dict[str, Any] = {}  # the latest batch's columns
        self._h0: dict[int, NDArray[np.float64]] = {}  # per station: the first position's direction

    def _t(self, frame: int) -> float:
        return (frame - (self.frame0 or 0)) / self.rate

    def _set(
        self, out: list[Alert], kind: str, station: int | None, on: bool, t: float, now: float, msg: str
    ):
        key = (kind, station)
        if self.active.get(key, False) == on:
            return
        self.active[key] = on
        a = Alert(kind, on, station, t, now, msg)
        out.append(a)
        self.alerts.append(a)

    def update(self, records: bytes, now: float | None = None) -> list[Alert]:
        """Check a batch of whole records received at host time ``now``; returns the alerts it raised."""
        now = time.monotonic() if now is None else now
        out: list[Alert] = []
        if records:
            c = decode_records(records, self.output_list, self.units)
            if self.frame0 is None:
                self.frame0 = int(c["frame"][0])
            self.last = c
            for st in np.unique(c["station"]):
                m = c["station"] == st
                self._station(out, int(st), {k: v[m] for k, v in c.items()}, now)
        return out + self.tick(now)

    def tick(self, now: float) -> list[Alert]:
        """Time-based checks (a station that stopped reporting) when no records arrive."""
        out: list[Alert] = []
        newest = max((s.last_host for s in self.stations.values()), default=0.0)
        for k, st in self.stations.items():
            if st.records and newest - st.last_host > self.s.station_lost_s:
                t = self._t(st.last_frame or 0)
                self._set(out, "station_lost", k, True, t, now,
                          f"station {k} lost: no record for {newest - st.last_host:.2f} s (sensor unplugged?)")  # fmt: skip
        return out

    def _station(self, out: list[Alert], k: int, c: dict[str, NDArray[Any]], now: float) -> None:
        st = self.stations.setdefault(k, _Station())
        fr = c["frame"]
        t_last = self._t(int(fr[-1]))
        if self.active.get(("station_lost", k)):
            self._set(out, "station_lost", k, False, self._t(int(fr[0])), now, f"station {k} back")
        prev = st.last_frame
        d = np.diff(np.concatenate([[prev], fr])) if prev is not None else np.diff(fr)
        gaps = d[d > 1] - 1
        if gaps.size:
            st.missing += int(gaps.sum())
            a = Alert("frame_gap", True, k, t_last, now,
                      f"station {k}: {int(gaps.sum())} frames missing ({st.missing} in all)")  # fmt: skip
            out.append(a)
            self.alerts.append(a)
        st.last_frame, st.last_host = int(fr[-1]), now
        st.records += int(fr.size)
        t_s = (fr - (self.frame0 or 0)) / self.rate
        if "distortion" in c:
            lvl = c["distortion"]
            self._edges(out, "distortion", k, lvl > self.s.distortion_max, t_s, now,
                        lambda i: f"station {k}: distortion level {int(lvl[i])} (metal near the gun?)",
                        lambda i: f"station {k}: distortion back to normal")  # fmt: skip
        self._flip(out, k, c, t_s, now)
        self._volume(out, k, c, t_s, now)
        self._rate(out, k, st, c, t_last, now)

    def _edges(self, out, kind, k, cond, t_s, now, on_msg, off_msg) -> None:
        """Alerts at each change of a per-record condition within the batch (its first 10 changes)."""
        prev = np.concatenate([[self.active.get((kind, k), False)], cond[:-1]])
        for i in np.flatnonzero(cond != prev)[:10]:
            self._set(out, kind, k, bool(cond[i]), float(t_s[i]), now, on_msg(i) if cond[i] else off_msg(i))

    def _flip(self, out, k, c, t_s, now) -> None:
        h: ArrayLike | None = self.s.hemisphere
        if h is None:
            if k not in self._h0:
                self._h0[k] = c["position"][0] / max(np.linalg.norm(c["position"][0]), 1e-9)
            h = self._h0[k]
        side = c["position"] @ np.asarray(h, dtype=np.float64) < 0
        self._edges(out, "hemisphere_flip", k, side, t_s, now,
                    lambda i: f"station {k}: position on the other hemisphere (x, y, z mirrored)",
                    lambda i: f"station {k}: back in the tracked hemisphere")  # fmt: skip

    def _volume(self, out, k, c, t_s, now) -> None:
        if self.s.volume_min is None or self.s.volume_max is None:
            return
        p = c["position"]
        if self.s.T_marker_tip is not None:
            from .. import frames

            R = frames.quat_to_matrix(c["quaternion"])
            p = p + R @ np.asarray(self.s.T_marker_tip, dtype=np.float64)[:3, 3]
        lo, hi = np.asarray(self.s.volume_min), np.asarray(self.s.volume_max)
        outside = ((p < lo) | (p > hi)).any(axis=1)
        self._edges(out, "out_of_volume", k, outside, t_s, now,
                    lambda i: f"station {k}: tip outside the calibrated volume at {np.round(p[i] * 1e3).tolist()} mm",
                    lambda i: f"station {k}: tip back inside the calibrated volume")  # fmt: skip

    def _rate(self, out, k, st: _Station, c, t, now) -> None:
        if "ms" not in c:
            return
        fr, ms = int(c["frame"][-1]), int(c["ms"][-1])
        if not st.window:
            st.window.append((int(c["frame"][0]), int(c["ms"][0])))
            return
        f0, m0 = st.window[0]
        span = (ms - m0) / 1000.0
        if span < self.s.rate_window_s:
            return
        measured = (fr - f0) / span
        off = abs(measured / self.rate - 1.0) > self.s.rate_tolerance
        self._set(out, "rate_off", k, off, t, now,
                  f"station {k}: {measured:.1f} Hz measured, {self.rate:g} Hz expected" if off
                  else f"station {k}: rate back to {measured:.1f} Hz")  # fmt: skip
        st.window[0] = (fr, ms)

"""Cleaning step: the true sample rate of a recording and the device frame index of every sample.

Frame counters, device timestamps and host timestamps are tried in that order; a measured rate is snapped
to the device's nominal rate when it is within ``snap_tolerance``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .options import NOMINAL_RATES_HZ, ReadOptions
from .raw import RawStream

__all__ = ["frame_index", "recover_rate"]

# Plausible measured sample rates (Hz): every LIBERTY-family tracker samples between these.
_MIN_RATE_HZ, _MAX_RATE_HZ = 1.0, 10000.0


def _slope(x: NDArray[np.float64], y: NDArray[np.float64]) -> float | None:
    """Least-squares slope of y over x, or None when it does not exist or is not finite.

    Centred sums instead of np.polyfit: no SVD that can fail to converge (LinAlgError) on extreme
    timestamps, and overflow gives None instead of a warning and a NaN.
    """
    with np.errstate(all="ignore"):
        xc = x - x.mean()
        yc = y - y.mean()
        sxx = float(np.dot(xc, xc))
        if not (np.isfinite(sxx) and sxx > 0):
            return None
        slope = float(np.dot(xc, yc)) / sxx
    return slope if np.isfinite(slope) else None


def recover_rate(
    streams: list[RawStream], keep: list[NDArray[np.bool_]], device: str, opts: ReadOptions, path
) -> tuple[float, float | None, str, str]:
    """The sample rate, the measured value, how it was obtained and which time base indexes frames.

    Returns (rate_hz, measured_hz or None, method sentence, basis) with basis one of
    ``frame``, ``device_ms``, ``host``, ``sequence``.
    """
    s0 = streams[0]
    basis = (
        "frame"
        if s0.frame is not None
        else "device_ms"
        if s0.device_ms is not None
        else "host"
        if s0.host_time is not None
        else "sequence"
    )
    if opts.rate_hz is not None:
        if not (np.isfinite(opts.rate_hz) and opts.rate_hz > 0):
            raise InputError(f"rate_hz must be positive, got {opts.rate_hz}", path=path, field="rate_hz")
        return float(opts.rate_hz), None, "declared (rate_hz option)", basis
    nominal = NOMINAL_RATES_HZ.get(device, NOMINAL_RATES_HZ["unknown"])
    device = device if device in NOMINAL_RATES_HZ and device != "unknown" else "LIBERTY-family"
    measured: list[float] = []
    how = ""
    for s, k in zip(streams, keep, strict=True):
        if k.sum() < 3:
            continue
        if s.device_ms is not None:
            ms = s.device_ms[k]
            if s.frame is not None:
                fr = s.frame[k].astype(np.float64)
                slope = _slope(ms, fr)
                if slope is not None:
                    measured.append(1000.0 * slope)
                    how = "frame counts against device timestamps"
            else:
                m = min(12, ms.size - 1)
                with np.errstate(all="ignore"):  # extreme timestamps: inf differences are dropped below
                    win = (ms[m:] - ms[:-m]) / m
                win = win[(win > 0) & np.isfinite(win)]
                if win.size:
                    measured.append(1000.0 / float(np.median(win)))
                    how = "device timestamps (median spacing over 12-sample windows)"
        elif s.host_time is not None:
            ht = s.host_time[k]
            idx = np.arange(ht.size, dtype=np.float64)
            # Host stamps come in bursts with up to a burst of latency: a least-squares line through all
            # unique samples averages that latency out (the sample count is the clock).
            slope = _slope(idx, ht)
            if slope is not None:
                if slope > 0:
                    measured.append(1.0 / slope)
                    how = (
                        "the duplicate structure: distinct samples counted against host time (least squares)"
                    )
    # A measured rate outside any tracker's (timestamps that are no clock) is no measurement.
    measured = [r for r in measured if _MIN_RATE_HZ <= r <= _MAX_RATE_HZ]
    if not measured:
        return nominal[0], None, f"nominal {device} rate (the file has no usable timing)", basis
    r = float(np.median(measured))
    for cand in nominal:
        if abs(r - cand) / cand <= opts.snap_tolerance:
            return (
                cand,
                r,
                f"{how}: measured {r:.3f} Hz, snapped to the nominal {device} rate {cand:g} Hz",
                basis,
            )
    return (
        r,
        r,
        f"{how}: measured {r:.3f} Hz (no nominal {device} rate within {opts.snap_tolerance:.0%})",
        basis,
    )


def frame_index(
    s: RawStream, k: NDArray[np.bool_], basis: str, rate: float, origin: float, opts: ReadOptions, path=None
) -> NDArray[np.int64]:
    """Device frame index of each kept sample (0 at the file's first frame)."""
    if basis == "frame":
        assert s.frame is not None  # the basis is the file's first stream's; every stream has it
        return s.frame[k].astype(np.int64) - int(origin)
    if basis == "device_ms":
        assert s.device_ms is not None
        with np.errstate(all="ignore"):
            f = np.rint((s.device_ms[k] - origin) * rate / 1000.0)
        if not (np.isfinite(f).all() and np.abs(f).max(initial=0) < 2.0**53):
            raise InputError("device timestamps out of range (not a clock)", path=path)
        return f.astype(np.int64)
    n = int(k.sum())
    if basis == "host":
        assert s.host_time is not None
        ht = s.host_time[k]
        step = np.ones(n, dtype=np.int64)
        if n:
            step[0] = 0
        if n > 1:
            dt = np.diff(ht)
            big = dt > opts.max_host_gap_s
            if big.any():
                # A host gap longer than a write burst: frames were lost. The usual burst gap is subtracted
                # (dropouts shorter than one burst cannot be seen in host time; documented limitation).
                usual = float(np.median(dt[dt > 0.25 / rate])) if (dt > 0.25 / rate).any() else 0.0
                step[1:][big] = np.maximum(1, np.rint((dt[big] - usual) * rate)).astype(np.int64)
        return np.cumsum(step)
    return np.arange(n, dtype=np.int64)

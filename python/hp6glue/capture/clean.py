"""Raw streams -> Demonstrations: duplicates, true rate, gaps, hemisphere flips, error bytes, units.

The steps, in order (each a function below, plain arrays between them):

1. :func:`_readable` per stream: NaN rows, non-unit quaternions, frame counts going back, repeated samples;
2. :func:`_host_bursts`: bursty or backward host time (noted once per file);
3. :func:`~hp6glue.capture.timing.recover_rate` and the common frame origin;
4. :func:`_units`: declared or inferred position unit;
5. per stream, on :class:`_Samples`: :func:`_drop_earlier` (time never goes back), :func:`_flag_gaps`,
   :func:`_repair_flips` (:mod:`hp6glue.capture.flips`), :func:`_flag_errors`; then the Demonstration.

Every repair is recorded as an :class:`~hp6glue.capture.model.Issue` with its count and locations;
with ``strict=True`` the first one becomes an :class:`~hp6glue.errors.InputError` instead.
All steps are vectorised over samples.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..errors import InputError
from .flips import find_flips
from .model import (
    FLAG_DEVICE_ERROR,
    FLAG_FLIP_REPAIRED,
    FLAG_GAP_BEFORE,
    FLAG_OUT_OF_MAP,
    Demonstration,
    Issue,
)
from .options import NOMINAL_RATES_HZ, OUT_OF_MAP_CODES, ReadOptions
from .raw import UNIT_SCALE, RawFile, RawStream, parse_units, row_norm, same_as_previous
from .timing import _slope as _slope  # re-exported: tests and older callers import it from here
from .timing import frame_index, recover_rate

_log = logging.getLogger("hp6glue.capture")

__all__ = ["NOMINAL_RATES_HZ", "OUT_OF_MAP_CODES", "ReadOptions", "clean_file", "infer_units"]


def _first(where: NDArray[np.int64], mask: NDArray[np.bool_], k: int = 20) -> list[int]:
    return [int(w) for w in where[mask][:k]]


def infer_units(max_distance: float, device: str) -> tuple[str, str]:
    """Guess the position unit from the largest source-sensor distance in file units.

    The LIBERTY powers up in inches (``U0``); the tracked volume ends well within 3 m of the source and a
    sensor cannot sit closer than a few cm to it, so the first unit (in, cm, mm) giving 5 cm .. 3 m wins.
    Values below 1.97 can only be metres (in inches they would put the sensor within 5 cm of the source).
    """
    for unit in ("in", "cm", "mm"):
        d = max_distance * UNIT_SCALE[unit]
        if 0.05 <= d <= 3.0:
            why = "the LIBERTY power-up default (U0)" if unit == "in" else "in inches it would exceed 3 m"
            return unit, (
                f"inferred: no unit declared; largest distance {max_distance:.4g} {unit} = {d:.3g} m from the "
                f"source is plausible and {unit} is the first candidate that fits ({why})"
            )
    if max_distance * UNIT_SCALE["m"] <= 3.0:
        return "m", (
            f"inferred: no unit declared; largest distance {max_distance:.4g} would be < 5 cm from the source in "
            "inches or cm, so the values are metres"
        )
    raise InputError(
        f"cannot infer the position unit (largest distance {max_distance:.4g} is implausible in in, cm, mm "
        "and m); pass units="
    )


@dataclass
class _Report:
    """Where a file's issues go: appended, or in strict mode the first one raised."""

    strict: bool
    path: str | None
    where_unit: str

    def add(
        self,
        issues: list[Issue],
        kind: str,
        mask: NDArray[np.bool_],
        action: str,
        message: str,
        where: NDArray[np.int64],
        sensor: int | None = None,
        k: int = 20,
        counted: bool = True,
    ) -> None:
        """One issue counting ``mask``'s samples at ``where[mask]`` (the message follows the count unless
        ``counted`` is False)."""
        n = int(mask.sum())
        text = f"{n} {message}" if counted else message
        issue = Issue(kind, n, action, text, _first(where, mask, k), self.where_unit, sensor)
        _issue(issues, self.strict, self.path, issue)


def _issue(issues: list[Issue], strict: bool, path, issue: Issue) -> None:
    if strict:
        line = issue.where[0] if issue.where else None
        where = f" (byte {line})" if (issue.where_unit == "byte" and line is not None) else ""
        raise InputError(
            f"strict mode: {issue.message}{where}",
            path=path,
            line=line if issue.where_unit == "line" else None,
        )
    issues.append(issue)


def _repeated(s: RawStream, k: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Among the kept samples ``k``: those repeating the previous kept one (same frame count, or identical
    values without one)."""
    n = int(k.sum())
    rep = np.zeros(n, dtype=bool)
    if n < 2:
        return rep
    every = n == k.size  # usually: no copies

    def kept(a: np.ndarray) -> np.ndarray:
        return a if every else a[k]

    if s.frame is not None:
        f = kept(s.frame)
        rep[1:] = f[1:] == f[:-1]
        return rep
    p, q = kept(s.position), kept(s.quaternion)
    same_val = same_as_previous(p) & same_as_previous(q)
    if s.device_ms is not None:
        ms = kept(s.device_ms)
        same_val &= ms[1:] == ms[:-1]
    rep[1:] = same_val
    return rep


def _readable(s: RawStream, report: _Report) -> tuple[NDArray[np.bool_], list[Issue]]:
    """Step 1: which samples of a stream are usable (finite, unit quaternion, frame count not going back,
    not a repeat of the previous one), and the issues found."""
    iss: list[Issue] = []
    if np.isfinite(s.position).all() and np.isfinite(s.quaternion).all():  # the usual case, no copies
        finite, q = np.ones(s.position.shape[0], dtype=bool), s.quaternion
    else:
        finite = np.all(np.isfinite(s.position), axis=1) & np.all(np.isfinite(s.quaternion), axis=1)
        q = np.where(finite[:, None], s.quaternion, 0.0)
    norm = row_norm(q)
    unit_q = finite & (np.abs(norm - 1.0) < 1e-2)
    if not finite.all():
        report.add(iss, "nan_row", ~finite, "removed", "samples with NaN/unreadable values removed",
                   s.where, s.sensor)  # fmt: skip
    bad_q = finite & ~unit_q
    if bad_q.any():
        msg = "samples with a non-unit orientation (|q| off by > 1%) removed"
        report.add(iss, "non_unit_quaternion", bad_q, "removed", msg, s.where, s.sensor)
    k = unit_q
    in_order = s.frame is not None and bool(k.all()) and bool((s.frame[1:] >= s.frame[:-1]).all())
    if s.frame is not None and k.any() and not in_order:
        # frame counters never go backwards in one recording: drop records that do
        fr = np.where(k, s.frame, np.iinfo(np.int64).min)
        prev_max = np.maximum.accumulate(np.concatenate([[np.iinfo(np.int64).min], fr[:-1]]))
        back = k & (s.frame < prev_max)
        if back.any():
            msg = "records with a frame count below an earlier one removed"
            report.add(iss, "time_backwards", back, "removed", msg, s.where, s.sensor)
            k &= ~back
    rep = _repeated(s, k)
    if rep.any():
        msg = "samples repeating the previous one exactly removed"
        report.add(iss, "repeated_samples", rep, "removed", msg, s.where[k], s.sensor)
        k[np.flatnonzero(k)[rep]] = False
    return k, iss


def _host_bursts(s0: RawStream, report: _Report, file_issues: list[Issue]) -> None:
    """Step 2: host time that goes back or comes in write bursts (noted once per file)."""
    if s0.host_time is None or s0.host_time.size <= 2 or s0.frame is not None or s0.device_ms is not None:
        return
    dt = np.diff(s0.host_time)
    tiny = dt < 1e-3
    back = dt < 0
    if back.any():
        msg = f"host time goes backwards {int(back.sum())} times (not used for timing)"
        report.add(file_issues, "time_backwards", back, "noted", msg, s0.where[1:], counted=False)
    if tiny.mean() > 0.1:
        msg = (
            f"host timestamps are written in bursts ({tiny.mean():.0%} of rows < 1 ms apart, "
            f"{int((dt > 0.02).sum())} pauses > 20 ms): replaced by the recovered sample clock"
        )
        report.add(file_issues, "bursty_host_time", tiny, "repaired", msg, s0.where[1:], k=5, counted=False)


def _frame_origin(streams: list[RawStream], keep: list[NDArray[np.bool_]], basis: str) -> float:
    """Step 3b: the first frame (or device ms) of the file, the origin of every stream's frame index."""
    origins = []
    for s, k in zip(streams, keep, strict=True):
        if not k.any():
            continue
        if basis == "frame":
            assert s.frame is not None  # the basis is chosen among the columns every stream has
            origins.append(float(s.frame[np.argmax(k)]))
        elif basis == "device_ms":
            assert s.device_ms is not None
            origins.append(float(s.device_ms[np.argmax(k)]))
    return min(origins) if origins else 0.0


def _units(
    raw: RawFile, streams: list[RawStream], keep: list[NDArray[np.bool_]], opts: ReadOptions, device: str
) -> tuple[str, str, str]:
    """Step 4: the position unit, how it was decided (``declared`` / ``inferred``) and why."""
    path = raw.path
    if opts.units is not None:
        return parse_units(opts.units, path=path), "declared", "declared (units option)"
    if raw.declared_units is not None:
        return raw.declared_units, "declared", raw.declared_units_reason
    dmax = max(
        (
            float(row_norm(p).max())
            for s, k in zip(streams, keep, strict=True)
            if k.any()
            for p in [s.position[k]]
        ),
        default=0.0,
    )
    try:
        units, units_reason = infer_units(dmax, device)
    except InputError as exc:
        raise InputError(exc.message, path=path) from None
    return units, "inferred", units_reason


@dataclass
class _Samples:
    """One stream's kept samples between the per-stream steps: frame index, position (file units), where,
    error byte, flags, and ``index`` into the raw stream."""

    frame: NDArray[np.int64]
    pos: NDArray[np.float64]
    where: NDArray[np.int64]
    err: NDArray[np.uint8]
    flags: NDArray[np.uint8]
    index: NDArray[np.int64]

    def take(self, sel: NDArray[np.bool_]) -> _Samples:
        return _Samples(self.frame[sel], self.pos[sel], self.where[sel], self.err[sel], self.flags[sel],
                        self.index[sel])  # fmt: skip


def _drop_earlier(x: _Samples, report: _Report, iss: list[Issue], sensor: int) -> _Samples:
    """Time never goes backwards in a Demonstration: a sample on or before the latest frame so far is
    removed (device timestamps rounding onto the same frame, or a block of the recording repeated)."""
    if x.frame.size < 2:
        return x
    latest = np.maximum.accumulate(x.frame)[:-1]
    dup = np.concatenate([[False], x.frame[1:] <= latest])
    if not dup.any():
        return x
    back = np.concatenate([[False], x.frame[1:] < latest])
    if back.any():
        msg = ("samples dated before an earlier one removed (a repeated block of the recording, or a device "
               "clock going back)")  # fmt: skip
        report.add(iss, "time_backwards", back, "removed", msg, x.where, sensor)
    same = dup & ~back
    if same.any():
        msg = "samples falling on an already used frame removed"
        report.add(iss, "repeated_samples", same, "removed", msg, x.where, sensor)
    return x.take(~dup)


def _flag_gaps(x: _Samples, rate: float, report: _Report, iss: list[Issue], sensor: int) -> None:
    """Dropouts: the sample after each missing stretch of frames is flagged ``gap_before``."""
    d = np.diff(x.frame)
    gap = np.concatenate([[False], d > 1])
    if gap.any():
        missing = int((d[d > 1] - 1).sum())
        x.flags[gap] |= FLAG_GAP_BEFORE
        msg = (f"dropouts, {missing} samples missing ({missing / rate:.3f} s); the sample after each gap is "
               "flagged gap_before")  # fmt: skip
        report.add(iss, "gap", gap, "flagged", msg, x.where, sensor)


def _repair_flips(
    x: _Samples, scale: float, opts: ReadOptions, report: _Report, iss: list[Issue], sensor: int
) -> _Samples:
    """Hemisphere flips negated back (or only flagged), the filter transients between the sides removed."""
    mirrored, transient, starts = find_flips(x.pos, scale, opts)
    if not starts:
        return x
    nt = int(transient.sum())
    if opts.repair_flips:
        x.pos[mirrored] *= -1.0
    x.flags[mirrored] |= FLAG_FLIP_REPAIRED
    if nt:
        after = np.flatnonzero(transient) + 1
        after = after[after < x.flags.size]
        x.flags[after] |= FLAG_GAP_BEFORE
    issue = Issue(
        "hemisphere_flip",
        len(starts),
        "repaired" if opts.repair_flips else "flagged",
        f"{len(starts)} hemisphere flips: {int(mirrored.sum())} samples with x, y, z mirrored"
        f"{' negated back' if opts.repair_flips else ''} (the first sample's hemisphere is trusted), "
        f"{nt} filter-transient samples between the sides removed",
        [int(w) for w in x.where[starts][:20]],
        report.where_unit,
        sensor,
    )
    _issue(iss, report.strict, report.path, issue)
    return x.take(~transient)


def _flag_errors(x: _Samples, opts: ReadOptions, report: _Report, iss: list[Issue], sensor: int) -> None:
    """Error bytes: out of map (the codes of ``opts.out_of_map_codes``) or another device error, flagged."""
    err = x.err
    oom = np.zeros(err.shape, dtype=bool)
    for code in opts.out_of_map_codes:
        oom |= err == code
    other = (err != 0) & ~oom
    if oom.any():
        x.flags[oom] |= FLAG_OUT_OF_MAP
        msg = "samples reported out of map (kept, flagged out_of_map)"
        report.add(iss, "out_of_map", oom, "flagged", msg, x.where, sensor)
    if other.any():
        x.flags[other] |= FLAG_DEVICE_ERROR
        codes = sorted({int(c) for c in np.unique(err[other])})
        msg = f"samples with device error bytes {codes} (kept, flagged device_error)"
        report.add(iss, "device_error", other, "flagged", msg, x.where, sensor)


@dataclass
class _FileFacts:
    """What the file-wide steps decided, shared by every stream's steps."""

    rate: float
    measured: float | None
    method: str
    basis: str
    origin: float
    units: str
    units_method: str
    units_reason: str
    device: str


def _demonstration(
    raw: RawFile,
    s: RawStream,
    k: NDArray[np.bool_],
    iss: list[Issue],
    facts: _FileFacts,
    file_issues: list[Issue],
    opts: ReadOptions,
    report: _Report,
) -> Demonstration:
    """Step 5: one stream's kept samples through the per-stream steps into a Demonstration."""
    frame = frame_index(s, k, facts.basis, facts.rate, facts.origin, opts, raw.path)
    idx = np.flatnonzero(k)
    x = _Samples(frame, s.position[idx], s.where[idx], s.error_code[idx],
                 np.zeros(frame.size, dtype=np.uint8), idx)  # fmt: skip
    x = _drop_earlier(x, report, iss, s.sensor)
    _flag_gaps(x, facts.rate, report, iss, s.sensor)
    x = _repair_flips(x, UNIT_SCALE[facts.units], opts, report, iss, s.sensor)
    _flag_errors(x, opts, report, iss, s.sensor)
    q = frames.quat_continuous(s.quaternion[x.index])
    if q[0, 0] < 0:
        q = -q
    return Demonstration(
        sensor=int(s.sensor),
        t=x.frame.astype(np.float64) / facts.rate,
        position=x.pos * UNIT_SCALE[facts.units],
        quaternion=q,
        flags=x.flags,
        frame=x.frame,
        rate_hz=facts.rate,
        rate_method=facts.method,
        rate_measured_hz=facts.measured,
        units=facts.units,
        units_method=facts.units_method,
        units_reason=facts.units_reason,
        error_code=x.err.astype(np.uint8, copy=False),
        host_time=None if s.host_time is None else s.host_time[x.index],
        line=x.where.astype(np.int64, copy=False),
        issues=file_issues + iss,
        path=raw.path,
        format=raw.format,
        device=facts.device,
        trigger=None if s.trigger is None else s.trigger[x.index],
    )


def clean_file(raw: RawFile, opts: ReadOptions) -> list[Demonstration]:
    """Clean every stream of a decoded file into one Demonstration per sensor."""
    path = raw.path
    file_issues = list(raw.issues)
    if opts.strict and file_issues:
        _issue([], True, path, file_issues[0])
    streams = [s for s in raw.streams if opts.sensors is None or s.sensor in opts.sensors]
    if not streams or all(s.position.shape[0] == 0 for s in streams):
        raise InputError("no tracker samples found: not a recording", path=path, line=raw.first_bad)
    device = opts.device or raw.device
    report = _Report(opts.strict, path, raw.where_unit)
    checked = [_readable(s, report) for s in streams]
    keep = [k for k, _ in checked]
    _host_bursts(streams[0], report, file_issues)
    rate, measured, method, basis = recover_rate(streams, keep, device, opts, path)
    origin = _frame_origin(streams, keep, basis)
    units, units_method, units_reason = _units(raw, streams, keep, opts, device)
    facts = _FileFacts(rate, measured, method, basis, origin, units, units_method, units_reason, device)
    demos = [
        _demonstration(raw, s, k, iss, facts, file_issues, opts, report)
        for s, (k, iss) in zip(streams, checked, strict=True)
        if k.any()
    ]
    if not demos:
        raise InputError("no usable tracker samples: not a recording", path=path, line=raw.first_bad)
    seen: set[int] = set()
    for d in demos:
        for i in d.issues:
            if id(i) not in seen:
                seen.add(id(i))
                _log.info("%s: %s", path or "recording", i)
    return demos

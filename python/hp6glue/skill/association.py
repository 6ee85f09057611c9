"""Association: every demonstration sample -> arclength on a bead, monotone in time, and each bead's start
and end (from the motion along the path, or from the gun's trigger)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from .model import Array, BeadAssociation, DensePath
from .paths import _lateral


def _robust_rate(t: Array, y: Array, half_window: float) -> Array:
    """dy/dt by local linear least squares over +-half_window seconds (irregular times allowed)."""
    lo = np.searchsorted(t, t - half_window, side="left")
    hi = np.searchsorted(t, t + half_window, side="right")
    tc = t - t[0]
    c1 = np.concatenate([[0.0], np.cumsum(tc)])
    c2 = np.concatenate([[0.0], np.cumsum(tc * tc)])
    cy = np.concatenate([[0.0], np.cumsum(y)])
    cty = np.concatenate([[0.0], np.cumsum(tc * y)])
    m = (hi - lo).astype(np.float64)
    st, stt, sy, sty = c1[hi] - c1[lo], c2[hi] - c2[lo], cy[hi] - cy[lo], cty[hi] - cty[lo]
    den = m * stt - st * st
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = (m * sty - st * sy) / den
    rate[~np.isfinite(rate)] = 0.0
    return rate


def associate(
    t: Array,
    p_work: Array,
    paths: Sequence[DensePath],
    *,
    lateral_tol: float = 0.015,
    height_tol: float = 0.04,
    min_speed: float = 0.005,
    rate_window: float = 0.1,
    min_travel: float = 0.002,
) -> list[BeadAssociation]:
    """Map samples to arclength, monotonically, and find each bead's start and end.

    A sample is on the path when it lies within ``lateral_tol`` across and ``height_tol`` above/below it.
    For each bead the longest stretch of on-path samples is taken; its arclength is unwrapped (closed
    paths), made monotone, and trimmed to where the gun moves along the path faster than ``min_speed``
    (pauses at start and end, approach and lead-out are excluded). A stretch travelled against the path's
    direction is reported as ``reversed`` (its arclength is measured on the reversed path).

    Returns
    -------
    list of BeadAssociation, in the order the beads were demonstrated.
    """
    t = np.asarray(t, dtype=np.float64)
    bead, s, lat, hgt = _lateral(paths, p_work)
    on = (np.abs(lat) < lateral_tol) & (np.abs(hgt) < height_tol)
    dt_med = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    out = []
    for b, dp in enumerate(paths):
        m = on & (bead == b)
        if m.sum() < 10:
            continue
        run = _longest_run(np.flatnonzero(m), t, dt_med)
        sr, s_raw, rate, reversed_ = _progress(t[run], s[run], dp, rate_window)
        moving = rate > min_speed
        span = _advancing_span(t[run], moving, sr, min_travel) if moving.any() else None
        if span is None:
            continue
        first, last = span
        sel = run[first : last + 1]
        ss, ss_raw = sr[first : last + 1], s_raw[first : last + 1]
        if dp.closed:
            # start within [-10 mm, L - 10 mm): a worker starting "at" the path start may be just before it
            shift = math.floor((ss[0] + 0.01) / dp.length) * dp.length
            ss, ss_raw = ss - shift, ss_raw - shift
        pauses = _pauses(t[sel], ~moving[first : last + 1])
        out.append(
            BeadAssociation(
                b, reversed_, sel, ss, float(t[sel[0]]), float(t[sel[-1]]), float(ss[0]), float(ss[-1]), pauses,
                ss_raw,
            )
        )  # fmt: skip
    out.sort(key=lambda a: a.t_start)
    return out


def _longest_run(idx: NDArray[np.intp], t: Array, dt_med: float) -> NDArray[np.intp]:
    """The longest run (in time) of the on-path samples ``idx``, tolerating gaps shorter than 0.25 s (or five
    sample intervals)."""
    breaks = np.flatnonzero(np.diff(t[idx]) > max(0.25, 5 * dt_med))
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(idx) - 1]])
    k = int(np.argmax(t[idx[ends]] - t[idx[starts]]))
    return idx[starts[k] : ends[k] + 1]


def _progress(t: Array, s: Array, dp: DensePath, rate_window: float) -> tuple[Array, Array, Array, bool]:
    """A run's progress along the path: its arclength unwrapped (closed paths), median-filtered, measured on the
    reversed path when the run goes against the path, and made monotone; the arclength before that, its rate
    (m/s) and whether the run was reversed."""
    sr = s
    if dp.closed:
        sr = np.unwrap(sr, period=dp.length)
    sr = median_filter(sr, size=5, mode="nearest")
    rate = _robust_rate(t, sr, rate_window)
    reversed_ = bool(np.sum(rate * np.gradient(t)) < 0)
    if reversed_:
        sr = dp.length - sr if not dp.closed else -sr
        rate = -rate
    s_raw = sr.copy()
    return np.maximum.accumulate(sr), s_raw, rate, reversed_


def _advancing_span(
    t: Array, moving: NDArray[np.bool_], sr: Array, min_travel: float
) -> tuple[int, int] | None:
    """From the first to the last stretch of motion along the path (stops shorter than 0.2 s merged) that
    advances at least ``4 * min_travel`` (noise in a pause, or the lift of the lead-in and lead-out, moves the
    projected arclength a little and briefly, never that far); stops between them are pauses. None: no such
    stretch."""
    mv = np.flatnonzero(moving)
    gaps = np.flatnonzero(np.diff(t[mv]) > 0.2)
    a_idx = mv[np.concatenate([[0], gaps + 1])]
    z_idx = mv[np.concatenate([gaps, [len(mv) - 1]])]
    adv = sr[z_idx] - sr[a_idx]
    big = np.flatnonzero(adv >= 4 * min_travel)
    if not len(big):
        return None
    return int(a_idx[big[0]]), int(z_idx[big[-1]])


def _pauses(t: Array, still: NDArray[np.bool_]) -> tuple[tuple[float, float], ...]:
    """Pauses inside a bead: stretches of >= 0.3 s of the samples (times ``t``) below the speed threshold."""
    pauses = []
    if still.any():
        d = np.diff(np.concatenate([[0], still.astype(int), [0]]))
        for a, z in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True):
            if t[z] - t[a] >= 0.3:
                pauses.append((float(t[a]), float(t[z])))
    return tuple(pauses)


#: half width (s) of the local fit that reads the worker's progress at a trigger instant
TRIGGER_FIT_HALF_WINDOW = 0.1


def _progress_at(
    tq: Array, ts: Array, s: Array, half_window: float = TRIGGER_FIT_HALF_WINDOW
) -> tuple[float, float]:
    """The worker's progress (m) at the instants ``tq`` = (start, end): a local straight-line fit of the
    arclength ``s`` (N,) at times ``ts`` over +-``half_window`` s (the samples of the bead only), evaluated at
    the instant itself, not at the nearest sample. Not the monotone arclength's nearest sample: the tip's
    white noise along the path (~0.6 mm per sample at the datasheet level through a 160 mm lever) makes its
    running maximum run ahead by up to a millimetre where the gun moves slowly, and a sample is up to 0.25 mm
    of path at 60 mm/s. The end is kept at or after the start."""
    out = []
    for tc in tq:
        m = np.abs(ts - tc) <= half_window
        if m.sum() < 3:
            out.append(float(np.interp(tc, ts, s)))
            continue
        c = np.polyfit(ts[m] - tc, s[m], 1)
        out.append(float(c[1]))
    return out[0], max(out[0], out[1])


def bead_span_from_trigger(
    assocs: Sequence[BeadAssociation],
    t: Array,
    events: Sequence[tuple[float, bool]],
    on_lead: float,
    off_lag: float,
) -> list[BeadAssociation]:
    """Bead start and end from the gun's trigger instead of the motion.

    The worker's trigger press switches the gun on, like the robot's gun-on output: glue reaches the nozzle
    ``on_lead`` s later (``[io] on_lead_ms``), so the bead starts where the tip is at ``t_on + on_lead``; it
    ends where the tip is at ``t_off - off_lag`` (``off_lag`` < 0: glue still flows after the release). Each
    association is trimmed to the trigger interval overlapping it (within the samples moving along the
    path); a bead the trigger never overlapped laid no glue and is dropped.

    Parameters
    ----------
    assocs : sequence of BeadAssociation
        From :func:`associate`.
    t : ndarray (N,)
        Sample times (s), the time base of ``events`` and of the associations' ``sample_index``.
    events : sequence of (t, on)
        Trigger edges, as ``Demonstration.trigger_events()`` gives them.
    on_lead, off_lag : float
        s, from the cell's ``[io]``.
    """
    spans, t_on = [], None
    for te, on in events:
        if on and t_on is None:
            t_on = te
        elif not on and t_on is not None:
            spans.append((t_on + on_lead, te - off_lag))
            t_on = None
    if t_on is not None:
        spans.append((t_on + on_lead, math.inf))
    out = []
    for a in assocs:
        ts = t[a.sample_index]
        hit = [(max(lo, ts[0]), min(hi, ts[-1])) for lo, hi in spans if lo < ts[-1] and hi > ts[0]]
        if not hit:
            continue
        lo, hi = hit[0][0], hit[-1][1]
        m = (ts >= lo) & (ts <= hi)
        if m.sum() < 2:
            continue
        sel, ss = a.sample_index[m], a.s[m]
        s_lo, s_hi = _progress_at(np.array([lo, hi]), ts, a.s if a.s_raw is None else a.s_raw)
        out.append(
            dataclasses.replace(
                a,
                sample_index=sel,
                s=ss,
                t_start=float(lo),
                t_end=float(hi),
                s_start=s_lo,
                s_end=s_hi,
                pauses=tuple(p for p in a.pauses if p[1] > lo and p[0] < hi),
                s_raw=None if a.s_raw is None else a.s_raw[m],
            )
        )
    return out

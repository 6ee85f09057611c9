"""Holds of a robot calibration recording: where the sensor stood still, matched to the planned poses.

:func:`find_holds` finds the still stretches of one sensor's recording (device-flagged samples left out,
a median filter against outlier samples) and :func:`hold_means` their robust mean poses; :func:`match_holds`
matches them in order to the poses of ``poses.json`` by dynamic programming that may skip planned poses (a
missed hold) and found stops (an extra stop), from the hold lengths (the controller's exact TIMER) and the
steps between consecutive holds (distance and rotation, which neither the source pose, the sensor mount nor
the field change much; the moves' times are only estimated, so they are not used). :func:`hold_poses` names
what is wrong with each pose (missed, taken while moving, device-flagged).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from .. import frames

__all__ = ["Hold", "HoldPose", "MatchCosts", "find_holds", "hold_means", "hold_poses", "match_holds"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Hold:
    """A still stretch of the recording: sample indices ``[first, last]`` and times (s)."""

    first: int
    last: int
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass
class HoldPose:
    """One planned pose and what the recording shows of it.

    Attributes
    ----------
    pose : int
        Index of the planned pose (``poses.json``).
    hold : Hold or None
        The matched still stretch (None: missed).
    position : (3,) m
        Robust mean sensor position over the hold's settled samples, source frame.
    quaternion : (4,)
        Mean orientation.
    samples : int
        Samples used.
    spread : float
        How far the sensor drifted over the hold (m, its position's linear trend times the duration): a pose
        taken while the robot still moves drifts.
    problems : list of str
        What is wrong with this pose (empty: good).
    notes : list of str
        What was repaired (outlier samples removed).
    """

    pose: int
    hold: Hold | None
    position: Array = field(default_factory=lambda: np.full(3, np.nan))
    quaternion: Array = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    samples: int = 0
    spread: float = np.nan
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    flagged: int = 0

    @property
    def usable(self) -> bool:
        return self.hold is not None and not self.problems


def find_holds(
    t: Array,
    position: Array,
    good: NDArray[np.bool_],
    *,
    speed_limit: float = 0.004,
    min_duration: float = 0.5,
    window: float = 0.15,
) -> list[Hold]:
    """Still stretches: median-filtered position moving slower than ``speed_limit`` (m/s) for at least
    ``min_duration`` s. ``good`` (N,) marks samples without device flags; the others are bridged."""
    idx = np.flatnonzero(good)
    if len(idx) < 10:
        return []
    tt, pp = t[idx], position[idx]
    dt = float(np.median(np.diff(tt))) if len(tt) > 1 else 1.0
    k = max(3, round(window / dt) | 1)
    pf = median_filter(pp, size=(k, 1), mode="nearest")
    lag = max(1, k // 2)
    v = np.full(len(tt), np.inf)
    v[lag:-lag] = np.linalg.norm(pf[2 * lag :] - pf[: -2 * lag], axis=1) / np.maximum(
        tt[2 * lag :] - tt[: -2 * lag], 1e-9
    )
    still = v < speed_limit
    # a gap of flagged samples longer than the window splits a hold
    gap = np.diff(tt) > max(window, 5 * dt)
    holds: list[Hold] = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2] - 1, strict=True):
        cuts = [a] + [int(c) + 1 for c in np.flatnonzero(gap[a:b]) + a] + [b + 1]
        for lo, hi in itertools.pairwise(cuts):
            if hi - 1 > lo and tt[hi - 1] - tt[lo] >= min_duration:
                holds.append(Hold(int(idx[lo]), int(idx[hi - 1]), float(tt[lo]), float(tt[hi - 1])))
    return holds


def hold_means(
    t: Array,
    position: Array,
    quaternion: Array,
    good: NDArray[np.bool_],
    holds: list[Hold],
    *,
    settle: float = 0.25,
    outlier_distance: float = 0.003,
) -> list[HoldPose]:
    """Each found hold's robust mean pose over its settled samples (``settle`` s left out at both ends):
    the median position, then the mean of the samples within ``outlier_distance`` of it. ``pose`` is -1
    until :func:`match_holds` assigns one."""
    out = []
    for h in holds:
        sel = np.arange(h.first, h.last + 1)
        sel = sel[(t[sel] >= h.t_start + settle) & (t[sel] <= h.t_end - settle)]
        hp = HoldPose(-1, h)
        ok = sel[good[sel]]
        hp.samples = len(ok)
        hp.flagged = len(sel) - len(ok)
        if len(ok) >= 5:
            p = position[ok]
            inl = np.linalg.norm(p - np.median(p, axis=0), axis=1) < outlier_distance
            if (~inl).any():
                hp.notes.append(f"{int((~inl).sum())} outlier samples removed")
            p, q = p[inl], quaternion[ok][inl]
            hp.position = p.mean(axis=0)
            hp.quaternion = frames.quat_average(q)
            hp.samples = len(p)
            # how far the sensor moved over the hold: the linear trend of its position times the duration
            tt = t[ok][inl] - t[ok][inl].mean()
            slope = (tt[:, None] * (p - hp.position)).sum(0) / max(float((tt**2).sum()), 1e-12)
            hp.spread = float(np.linalg.norm(slope) * (tt.max() - tt.min()))
        out.append(hp)
    return out


def _steps(p: Array, q: Array, k: int) -> tuple[Array, Array]:
    """Distances (N, k) and rotation angles (N, k) from pose i - d to pose i, d = 1..k (NaN before 0)."""
    n = len(p)
    dist = np.full((n, k), np.nan)
    ang = np.full((n, k), np.nan)
    for d in range(1, k + 1):
        if d >= n:
            break
        dist[d:, d - 1] = np.linalg.norm(p[d:] - p[:-d], axis=1)
        dot = np.abs(np.sum(q[d:] * q[:-d], axis=1))
        ang[d:, d - 1] = 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
    return dist, ang


@dataclass(frozen=True)
class MatchCosts:
    """The costs and limits of :func:`match_holds`.

    Attributes
    ----------
    max_skip, max_extra : int
        Most consecutive planned poses, and found stops, skipped between two matches.
    band : int
        Most found stops minus planned poses (or the reverse) before any match.
    skip_cost, skip_extra : float
        Cost of skipping a planned pose (missed, out of range) and of a found hold matching none (an extra
        stop), against the squared, tolerance-scaled mismatches of a match.
    """

    max_skip: int = 16
    max_extra: int = 3
    band: int = 30
    skip_cost: float = 4.0
    skip_extra: float = 9.0


def _hold_of(found: HoldPose) -> Hold:
    """The still stretch of a found hold (``hold_means`` gives each its hold)."""
    if found.hold is None:
        raise ValueError(f"pose {found.pose}: a found hold without its still stretch")
    return found.hold


def match_holds(
    found: list[HoldPose],
    hold_s: Array,
    plan_position: Array,
    plan_rotation: Array,
    costs: MatchCosts = MatchCosts(),
) -> tuple[list[int | None], list[int]]:
    """Match found holds to planned poses in order (dynamic programming).

    A match costs the mismatch of the hold's length with its TIMER, and of the step from the previous match
    (distance and rotation angle between the two sensor poses, found vs planned); skipping a planned pose or
    a found hold costs as :class:`MatchCosts` says.

    Parameters
    ----------
    found : list of HoldPose
        From :func:`hold_means`.
    hold_s : (M,) s
        Planned hold (TIMER) per pose.
    plan_position : (M, 3) m
        Planned sensor positions (any frame: only distances between them are used).
    plan_rotation : (M, 3, 3)
        Planned sensor (or flange) orientations (only relative rotations are used).
    costs : MatchCosts

    Returns
    -------
    (match, extra)
        ``match[j]``: index into ``found`` of pose j's hold, or None (missed); ``extra``: found holds
        matched to no pose.
    """
    n, m = len(found), len(hold_s)
    if n == 0 or m == 0:
        return [None] * m, list(range(n))
    kf, kp = costs.max_extra + 1, costs.max_skip + 1
    fd, fa = _steps(np.array([h.position for h in found]), np.array([h.quaternion for h in found]), kf)
    pd, pa = _steps(plan_position, frames.matrix_to_quat(plan_rotation), kp)
    # the step between two poses: distance (nearly independent of the source pose, the mount and the field)
    # and rotation angle (independent of the source pose and the mount), found vs planned
    dur = np.array([_hold_of(h).duration for h in found])
    c_dur = ((dur[:, None] - hold_s[None, :]) / (0.15 * hold_s[None, :] + 0.3)) ** 2  # (n, m)
    cost = np.full((n, m), _INF)
    back = np.full((n, m, 2), -1, dtype=np.int64)
    dj = np.arange(1, kp + 1)
    tol_d = 0.1 * pd + 0.004  # (m, kp)
    tol_a = 0.05 * pa + np.radians(1.0)
    for i in range(n):
        J = np.arange(max(0, i - costs.band), min(m, i + costs.band + 1))
        best = costs.skip_extra * i + costs.skip_cost * J + c_dur[i, J]  # the first match: all before skipped
        arg = np.full((len(J), 2), -1, dtype=np.int64)
        PJ = J[:, None] - dj[None, :]  # (J, kp) previous planned pose
        ok = PJ >= 0
        PJc = np.where(ok, PJ, 0)
        for di in range(1, min(kf, i) + 1):
            pi = i - di
            step = (fd[i, di - 1] - pd[J]) / tol_d[J]
            turn = (fa[i, di - 1] - pa[J]) / tol_a[J]
            pen = step * step + turn * turn
            c = cost[pi, PJc] + costs.skip_extra * (di - 1) + costs.skip_cost * (dj[None, :] - 1)
            c = c + np.where(np.isfinite(pen), pen, 0.0) + c_dur[i, J][:, None]
            c = np.where(ok, c, _INF)
            k = np.argmin(c, axis=1)
            cb = c[np.arange(len(J)), k]
            better = cb < best
            best = np.where(better, cb, best)
            arg[better, 0] = pi
            arg[better, 1] = PJ[better, k[better]]
        cost[i, J] = best
        back[i, J] = arg
    left = (
        costs.skip_extra * (n - 1 - np.arange(n))[:, None] + costs.skip_cost * (m - 1 - np.arange(m))[None, :]
    )
    return _backtrack(cost + left, back)


_INF = 1e18


def _backtrack(total: Array, back: NDArray[np.int64]) -> tuple[list[int | None], list[int]]:
    """The cheapest match's chain, from the best final cell (found hold, pose) back to its first match."""
    n, m = total.shape
    i, j = np.unravel_index(int(np.argmin(total)), total.shape)
    match: list[int | None] = [None] * m
    while i >= 0 and j >= 0:
        match[int(j)] = int(i)
        i, j = back[i, j]
    used = {k for k in match if k is not None}
    return match, [k for k in range(n) if k not in used]


def _flagged_between(t: Array, good: NDArray[np.bool_], ends: list, j: int) -> float:
    """Fraction of device-flagged samples between the matched holds before and after pose j."""
    t0 = next((h.t_end for h in reversed(ends[:j]) if h is not None), t[0])
    t1 = next((h.t_start for h in ends[j + 1 :] if h is not None), t[-1])
    sel = (t > t0) & (t < t1)
    return float((~good[sel]).mean()) if sel.any() else 0.0


def hold_poses(
    found: list[HoldPose],
    match: list[int | None],
    hold_s: Array,
    *,
    max_spread: float = 0.0003,
    min_fraction: float = 0.5,
    t: Array | None = None,
    good: NDArray[np.bool_] | None = None,
) -> list[HoldPose]:
    """The planned poses with their matched holds and what is wrong with each named: missed, mostly
    device-flagged (out of range), taken while moving (drifting by more than ``max_spread`` m over the hold,
    or still for much less than its TIMER)."""
    out = []
    ends = [None if k is None else found[k].hold for k in match]
    for j, k in enumerate(match):
        if k is None:
            why = "missed: no still stretch found for it (a skipped hold, or the robot never settled there)"
            if t is not None and good is not None and _flagged_between(t, good, ends, j) > 0.3:
                why = "not seen: the samples around it are device-flagged (sensor out of range?)"
            out.append(HoldPose(j, None, problems=[why]))
            continue
        f = found[k]
        hp = HoldPose(j, f.hold, f.position, f.quaternion, f.samples, f.spread, [], list(f.notes), f.flagged)
        n_all = f.samples + f.flagged
        if n_all == 0 or f.samples < max(5, min_fraction * n_all):
            hp.problems.append(f"{f.flagged} of {n_all} samples device-flagged (sensor out of range?)")
        elif hp.spread > max_spread:
            hp.problems.append(
                f"taken while moving: the sensor drifted {hp.spread * 1e3:.2f} mm over the hold"
            )
        elif _hold_of(f).duration < 0.6 * hold_s[j]:
            hp.problems.append(
                f"taken while moving: still for {_hold_of(f).duration:.2f} s of its {hold_s[j]:.2f} s hold"
            )
        out.append(hp)
    return out

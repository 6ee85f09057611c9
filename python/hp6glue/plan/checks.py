"""The per-configuration checks, shared by the planner and ``validate``: how far joint solutions are from
their limits, from the wrist singularity and from the joint speed limits. One formula each, batched over
solutions; angles in rad, results in the margin's unit of the check records (deg, %).

A margin is the distance to failing: positive passes, negative fails (:func:`margin_check`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import Check

__all__ = [
    "CONTACT_MARGIN_MM",
    "joint_limit_distance",
    "joint_speed_margin_pct",
    "joint_speed_ratio",
    "margin_check",
    "wrist_singularity_distance",
]

Array = NDArray[np.float64]

#: The margin recorded for a contact (mm): a collision has no measured depth, only "inside by some".
CONTACT_MARGIN_MM = -1e-3
#: Shortest duration (s) and smallest speed (m/s) a move is measured with (no division by zero).
TINY = 1e-9


def margin_check(name: str, margin: float, unit: str, where: str = "", detail: str = "") -> Check:
    """A check that passes when its ``margin`` (in ``unit``) is not negative."""
    return Check.result(name, margin >= 0, margin=margin, unit=unit, where=where, detail=detail)


def joint_limit_distance(
    q: ArrayLike, lower: ArrayLike, upper: ArrayLike, margin: float
) -> tuple[Array, NDArray[np.intp]]:
    """Distance (rad) of each solution's closest joint to its limit, beyond ``margin`` rad, and that joint.

    Parameters
    ----------
    q : array_like (K, 6), rad
    lower, upper : array_like (6,), rad

    Returns
    -------
    (distance (K,) rad, joint index (K,))
        Negative where a joint is within ``margin`` of (or beyond) its limit.
    """
    qa = np.atleast_2d(np.asarray(q, dtype=np.float64))
    d = np.minimum(qa - np.asarray(lower), np.asarray(upper) - qa)
    j = np.argmin(d, axis=1)
    return d[np.arange(len(qa)), j] - margin, j.astype(np.intp)


def wrist_singularity_distance(b: ArrayLike, margin: float) -> Array:
    """Distance (rad) of the wrist angle B (joint 5, any winding) from the wrist singularity (B = 0 or
    +-pi: joints 4 and 6 aligned), beyond ``margin`` rad: (K,) -> (K,), negative inside the margin."""
    w = np.abs(np.remainder(np.asarray(b, dtype=np.float64) + math.pi, 2 * math.pi) - math.pi)
    return np.minimum(w, math.pi - w) - margin


def joint_speed_ratio(dq: ArrayLike, duration: float, velocity: ArrayLike) -> tuple[float, int]:
    """The largest joint speed a move of joint steps ``dq`` (6,) rad in ``duration`` s needs, as a fraction
    of that joint's ``velocity`` limit (6,) rad/s, and that joint (a ratio over 1 is too fast)."""
    rate = np.abs(np.asarray(dq, dtype=np.float64)) / max(duration, TINY)
    ratio = rate / np.maximum(np.asarray(velocity, dtype=np.float64), 1e-12)
    j = int(np.argmax(ratio))
    return float(ratio[j]), j


def joint_speed_margin_pct(ratio: float) -> float:
    """The joint-speed margin (%) of a speed ratio: 100 % left at rest, negative when too fast."""
    return (1.0 - ratio) * 100.0

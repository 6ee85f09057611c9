"""Collisions and clearance of a planned program, on the collision stage's scene: contacts along every
motion (continuous), clearance to the environment and the nozzle's stand-off at the waypoints, and one
record per clear segment, each with its margin (mm)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..checks import Check
from ..collision import Scene
from .checks import CONTACT_MARGIN_MM, margin_check
from .model import MOVJ, Motions, where_segment

if TYPE_CHECKING:
    from ..cell import Cell
    from ..skill import ToolPath

__all__ = ["collision_checks"]

Array = NDArray[np.float64]

#: Largest joint step (rad) between the states a continuous collision check joins.
MOTION_CHECK_STEP = 1e-3


def _contact(where: str, detail: str) -> Check:
    return Check.result("collision", False, margin=CONTACT_MARGIN_MM, unit="mm", where=where, detail=detail)


def collision_checks(scene: Scene, cell: Cell, tp: ToolPath, motions: Motions) -> list[Check]:
    """Contacts along every motion (continuous), clearance to the environment and nozzle stand-off at the
    waypoints, each with its margin.

    ``motions``: the waypoints' solutions and the solved states along each MOVL stretch."""
    q, good = motions.q, motions.good
    names = scene.body_names
    nozzle = next((n for n in names if n.endswith("_nozzle")), None)
    out, clear_at = _waypoint_checks(scene, cell, tp, q, good, nozzle)
    # along the moves the stand-off is a distance query, too slow for every state: plain contacts only (the
    # path checks bound the nozzle's height instead)
    over_glass = nozzle if "glass" in names else None
    if over_glass is not None:
        scene.set_clearance(over_glass, "glass", 0.0)
    try:
        hits, hit_segments = _motion_contacts(scene, tp, motions)
    finally:
        if over_glass is not None:
            scene.set_clearance(over_glass, "glass", cell.limits.nozzle_standoff)
    out += hits
    # one record per clear segment too; its margin is the smaller clearance at its two ends
    for k in range(len(motions.motion) - 1):
        if k in hit_segments or not (good[k] and good[k + 1]):
            continue
        ends = clear_at[k : k + 2]
        m = float(np.nanmin(ends)) * 1e3 if np.isfinite(ends).any() else math.nan
        out.append(Check.result("collision", True, margin=m, unit="mm", where=where_segment(tp, k),
                                detail="no contact along the move"))  # fmt: skip
    return out


def _waypoint_checks(
    scene: Scene, cell: Cell, tp: ToolPath, q: Array, good: NDArray[np.bool_], nozzle: str | None
) -> tuple[list[Check], Array]:
    """Contact, clearance and nozzle stand-off at each solved waypoint, and the clearance (m) at each."""
    out: list[Check] = []
    lim = cell.limits
    names = scene.body_names
    clear_at = np.full(len(q), np.nan)
    rows = np.flatnonzero(good)
    if not len(rows):
        return out, clear_at
    res = scene.check(q[rows])
    # clearance of the arm and the gun body to the environment; the nozzle works millimetres above the
    # glass (and so near whatever holds it) by design: its contacts are checked, its height is the
    # stand-off check
    off = [n for n in ("glass", nozzle) if n is not None and n in names]
    for n in off:
        scene.set_enabled(n, False)
    try:
        dist = scene.distance(q[rows])
    finally:
        for n in off:
            scene.set_enabled(n, True)
    stand = scene.distance(q[rows], pair=(nozzle, "glass")) if ("glass" in names and nozzle) else None
    for r, k in enumerate(rows):
        where = tp.where(int(k))
        d = float(dist.distance[r])
        clear_at[k] = d
        near = dist.pair[r]
        if bool(res.collision[r]) and not bool(res.clearance_violation[r]):
            pair = res.pair[r] or ("?", "?")
            out.append(_contact(where, f"contact: {pair[0]} - {pair[1]}"))
        else:
            detail = f"nearest: {near[0]} - {near[1]} at {d * 1e3:.1f} mm" if near else ""
            out.append(margin_check("clearance", (d - lim.clearance) * 1e3, "mm", where, detail))
        if stand is not None:
            ds = float(stand.distance[r])
            out.append(margin_check("nozzle_standoff", (ds - lim.nozzle_standoff) * 1e3, "mm", where,
                                    f"nozzle - glass {ds * 1e3:.2f} mm"))  # fmt: skip
    return out, clear_at


def _motion_contacts(scene: Scene, tp: ToolPath, motions: Motions) -> tuple[list[Check], set[int]]:
    """Contacts along the MOVL stretches (their dense IK states joined continuously, one record per
    segment) and along the MOVJ moves (joint-linear), and the segments that have one."""
    out: list[Check] = []
    hit_segments: set[int] = set()
    motion, q, good = motions.motion, motions.q, motions.good
    for qd, seg in zip(motions.dense_q, motions.dense_seg, strict=True):
        if len(qd) < 2:
            continue
        r = scene.check_path(qd, max_step=MOTION_CHECK_STEP, first_only=False)
        if not r.collision:
            continue
        for i in np.flatnonzero(r.segment_collision):
            kk = int(seg[i])
            if kk in hit_segments:
                continue
            hit_segments.add(kk)
            pair = r.segment_pair[i]
            what = f"contact along the move: {pair[0]} - {pair[1]}" if pair else "contact along the move"
            out.append(_contact(where_segment(tp, kk), what))
    for k in range(1, len(motion)):
        if motion[k] == MOVJ and good[k] and good[k - 1]:
            rj = scene.check_motion(q[k - 1 : k + 1], max_step=MOTION_CHECK_STEP)
            if rj.collision:
                hit_segments.add(k - 1)
                what = f"contact along the joint move: {rj.pair[0]} - {rj.pair[1]}" if rj.pair else ""
                out.append(_contact(where_segment(tp, k - 1), what))
    return out, hit_segments

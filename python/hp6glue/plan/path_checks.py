"""The TCP path as executed (FK of the joint solutions, interpolated as MOVL) against the CAD path and the
demonstrated orientation profile: ``path_position`` and ``path_angle`` per segment, ``path_coverage`` per
bead (every CAD point near the executed path)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..checks import Check
from ..motion import interpolate_movl, relative_angle, segment_fraction, slerp_along, spin_about_tool_z
from .checks import margin_check
from .model import where_segment

if TYPE_CHECKING:
    from ..cell import Cell
    from ..skill import ToolPath

__all__ = ["EXECUTED_PATH_STEP", "executed_bead_path", "path_checks", "polyline_distance"]

Array = NDArray[np.float64]

#: Position step (m) at which the executed path is interpolated to be measured against the CAD path.
EXECUTED_PATH_STEP = 0.0005
#: Vertices of a polyline whose neighbouring segments are searched for a point's distance (a closed
#: bead's two ends meet at one place, so two pairs of segments can be nearest).
_NEAREST_VERTICES = 4


def polyline_distance(p: Array, poly: Array, tree: cKDTree | None = None) -> Array:
    """Distance (m) of points ``p`` (N, 3) to the polyline ``poly`` (P, 3): the segments next to its nearest
    vertices (``tree``: a KD-tree of ``poly``, built when not given)."""
    tree = cKDTree(poly) if tree is None else tree
    _, ii = tree.query(p, k=min(_NEAREST_VERTICES, len(poly)))
    ii = ii.reshape(len(p), -1)
    best = np.full(len(p), np.inf)
    for c in range(ii.shape[1]):
        best = np.minimum(best, _near_segments(p, poly, ii[:, c]))
    return best


def _near_segments(p: Array, poly: Array, i: NDArray[np.intp]) -> Array:
    best = np.linalg.norm(p - poly[i], axis=1)
    for j0 in (i - 1, i):
        j0 = np.clip(j0, 0, len(poly) - 2)
        a, b = poly[j0], poly[j0 + 1]
        u = segment_fraction(p, a, b)
        best = np.minimum(best, np.linalg.norm(p - (a + u[:, None] * (b - a)), axis=1))
    return best


def executed_bead_path(
    T_work_tcp: Array, spin: Array, step: float = EXECUTED_PATH_STEP
) -> tuple[Array, NDArray[np.intp]]:
    """A bead's executed TCP poses in the work frame (M, 4, 4), with the planner's ``spin`` (M,) rad about
    the nozzle undone (so the orientation compares with the demonstrated one), interpolated as MOVL:
    (poses (Q, 4, 4), segment of each (Q,))."""
    return interpolate_movl(spin_about_tool_z(T_work_tcp, -spin), step=step)


def path_checks(
    tp: ToolPath, cell: Cell, T_fk: Array, good: NDArray[np.bool_], spin_used: Array
) -> list[Check]:
    """TCP path (FK, MOVL-interpolated) vs the CAD path; orientation vs the demonstrated profile.

    ``T_fk`` (M, 4, 4) are the FK TCP poses in the robot base, ``good`` (M,) where solved, ``spin_used``
    (M,) rad the spin planning added."""
    out: list[Check] = []
    T_W_R = np.linalg.inv(cell.T_base_work)
    for info, (_dp, prof, T_dense) in zip(tp.beads, tp.profiles, strict=True):
        a, b = info.first, info.last
        if not good[a : b + 1].all():
            continue
        Tw = spin_about_tool_z(T_W_R @ T_fk[a : b + 1], -spin_used[a : b + 1])
        Ti, seg = interpolate_movl(Tw, step=EXECUTED_PATH_STEP)
        out += _position_checks(tp, cell, a, b, Ti, seg, T_dense[:, :3, 3], info.bead)
        # orientation: interpolated vs the profile at the same arclength
        s_wp = tp.s[a : b + 1]
        u = segment_fraction(Ti[:, :3, 3], Tw[seg, :3, 3], Tw[seg + 1, :3, 3])
        s_i = s_wp[seg] * (1 - u) + s_wp[seg + 1] * u
        err = relative_angle(slerp_along(prof.s, T_dense[:, :3, :3], s_i), Ti[:, :3, :3])
        for kk in range(b - a):
            m = seg == kk
            if m.any():
                e = float(err[m].max())
                out.append(margin_check("path_angle", math.degrees(cell.limits.path_angle_tol - e), "deg",
                                        where_segment(tp, a + kk), f"deviation {math.degrees(e):.3f} deg"))  # fmt: skip
    return out


def _position_checks(
    tp: ToolPath, cell: Cell, a: int, b: int, Ti: Array, seg: NDArray[np.intp], target: Array, bead: int
) -> list[Check]:
    """Per segment the largest distance of the executed path from the dense CAD polyline; per bead the
    other way round: every CAD point near the executed path (no shortcut skipping a corner)."""
    tol = cell.limits.path_position_tol
    dev = polyline_distance(Ti[:, :3, 3], target)
    back = polyline_distance(target, Ti[:, :3, 3])
    out = []
    for kk in range(b - a):
        m = seg == kk
        if m.any():
            d = float(dev[m].max())
            out.append(margin_check("path_position", (tol - d) * 1e3, "mm", where_segment(tp, a + kk),
                                    f"deviation {d * 1e3:.3f} mm"))  # fmt: skip
    d = float(back.max())
    out.append(margin_check("path_coverage", (tol - d) * 1e3, "mm", f"bead {bead}",
                            f"farthest CAD point from the executed path {d * 1e3:.3f} mm"))  # fmt: skip
    return out

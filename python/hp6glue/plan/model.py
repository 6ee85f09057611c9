"""The planner's data: :class:`RobotProgram` (joint solutions, motions and every check of one program) and the
motion names."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..checks import Check

if TYPE_CHECKING:
    from ..cell import Cell
    from ..skill import GunEvent, ToolPath

__all__ = ["MOVJ", "MOVL", "Motions", "RobotProgram", "where_segment"]

Array = NDArray[np.float64]

MOVJ = "MOVJ"
MOVL = "MOVL"


@dataclass(frozen=True)
class RobotProgram:
    """Joint solutions and motions of one gluing program, with every check.

    Attributes
    ----------
    q : ndarray (M, 6)
        Joint solution per waypoint (rad); NaN where none was found.
    T_base_tcp : ndarray (M, 4, 4)
        Commanded TCP poses in the robot base frame (spin changes included).
    T_work_tcp : ndarray (M, 4, 4)
        The same in the work frame (what a USER-frame job holds).
    motion : tuple of str
        ``"MOVJ"`` or ``"MOVL"`` for the move arriving at each waypoint.
    speed : ndarray (M,)
        TCP speed (m/s) of each MOVL; NaN for MOVJ.
    vj_pct : ndarray (M,)
        Joint speed (% of maximum) of each MOVJ; NaN for MOVL.
    rconf : ndarray (M, 6) int
        NX100 configuration flags of each solution (-1 where unknown).
    spin : ndarray (M,)
        Spin about the nozzle axis added by planning (rad), 0 where the demonstration's was kept.
    kind, bead, s : per waypoint, from the tool path.
    events : tuple of GunEvent
    checks : tuple of Check
    changes : tuple of str
        What planning changed (spin about the nozzle) and why.
    timings : dict
        Seconds per planning step.
    tool_path : ToolPath
    cell : Cell
    """

    q: Array
    T_base_tcp: Array
    T_work_tcp: Array
    motion: tuple[str, ...]
    speed: Array
    vj_pct: Array
    rconf: NDArray[np.int8]
    spin: Array
    kind: tuple[str, ...]
    bead: NDArray[np.intp]
    s: Array
    events: tuple[GunEvent, ...]
    checks: tuple[Check, ...]
    tool_path: ToolPath
    cell: Cell
    changes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Whether every check ran and passed (a check that did not run is no pass)."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        """The checks that failed (those that did not run are :attr:`not_run`)."""
        return [c for c in self.checks if c.failed]

    @property
    def not_run(self) -> list[Check]:
        """The checks that could not run (e.g. collisions switched off)."""
        return [c for c in self.checks if not c.ran]

    def __len__(self) -> int:
        return len(self.motion)

    def summary(self) -> str:
        """One line per check name: how many passed, the smallest margin and where."""
        lines = []
        names = dict.fromkeys(c.name for c in self.checks)
        for n in names:
            cs = [c for c in self.checks if c.name == n]
            worst = min(cs, key=lambda c: (c.passed, -math.inf if c.margin is None else c.margin))
            bad = sum(not c.passed for c in cs)
            lines.append(
                f"{n}: {len(cs) - bad}/{len(cs)} ok, smallest margin {worst.margin_text()} at {worst.where}"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class Motions:
    """The motions of a program being planned, as the collision checks take them.

    Attributes
    ----------
    motion : tuple of str
        ``"MOVJ"`` or ``"MOVL"`` arriving at each of the M waypoints.
    q : ndarray (M, 6), rad
        The waypoints' joint solutions; ``good`` (M,) bool where solved.
    dense_q, dense_seg : list of ndarray
        Per MOVL stretch, its densely interpolated solved states (Q, 6) rad and the segment of each (Q,).
    """

    motion: tuple[str, ...]
    q: Array
    good: NDArray[np.bool_]
    dense_q: list[Array]
    dense_seg: list[NDArray[np.intp]]


def where_segment(tp: ToolPath, k: int) -> str:
    """Where segment ``k`` (waypoint k to k + 1) of a tool path is, for check records."""
    a, b = k, k + 1
    if tp.kind[b] == "bead" and tp.kind[a] == "bead":
        return f"segment {a}-{b} (bead {int(tp.bead[b])}, s = {tp.s[a] * 1e3:.1f}-{tp.s[b] * 1e3:.1f} mm)"
    return f"segment {a}-{b} ({tp.kind[a]} -> {tp.kind[b]}, bead {int(tp.bead[b])})"

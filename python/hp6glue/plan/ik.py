"""Path IK of the planner: the kinematics stage's ``Robot.path_ik`` on one configuration, with the cell's
steps and margins and the free spin about the nozzle axis within a range."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..robot import PATH_STATUS, Robot

if TYPE_CHECKING:
    from ..cell import Cell

__all__ = ["IkResult", "path_ik"]

Array = NDArray[np.float64]


@dataclass
class IkResult:
    """Joint solutions (N, 6) rad, the spin used (N,) rad, which poses are solved, each pose's status
    (a ``PATH_STATUS`` name), the first failing pose (-1: none) and the solver's message."""

    q: Array
    spin: Array
    ok: NDArray[np.bool_]
    status: list[str]
    first_failure: int
    message: str


def path_ik(
    robot: Robot, T_base_tcp: Array, cell: Cell, spin_range: float, q_start: Array | None = None
) -> IkResult:
    """Path IK through the kinematics stage (one configuration, free spin within +- spin_range rad)."""
    lim = cell.limits
    r = robot.path_ik(
        T_base_tcp,
        tool=cell.tool.T_flange_tcp,
        spin_range=(-spin_range, spin_range),
        spin_step=lim.spin_step,
        max_step=lim.max_joint_step,
        wrist_singularity=lim.singularity_margin,
        q_start=q_start,
    )
    q = np.asarray(r.q, dtype=np.float64)
    status = [PATH_STATUS[int(k)] for k in np.asarray(r.status)]
    ok = np.array([st == "ok" for st in status], dtype=bool) & np.isfinite(q).all(axis=1)
    first = -1 if r.first_failure is None else int(r.first_failure)
    return IkResult(q, np.asarray(r.spin, dtype=np.float64), ok, status, first, str(r.message))

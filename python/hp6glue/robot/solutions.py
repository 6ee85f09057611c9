"""What the kinematics return, as plain data: joint limits, the RCONF convention, every IK solution of a batch
of poses (:class:`IkSolutions`), the numeric solver's result and the path IK's (:class:`PathIkResult`).

Units: rad, rad/s (m, m/s for prismatic joints). The arrays come from the C++ core (``hp6glue._core``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from . import Robot

__all__ = ["IkSolutions", "JointLimits", "NumericIk", "PathIkResult", "RconfConvention"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class JointLimits:
    """Joint limits, one entry per movable joint (rad, rad/s; m, m/s for prismatic joints).

    Attributes
    ----------
    lower, upper, velocity : ndarray, shape (dof,)
    """

    lower: Array
    upper: Array
    velocity: Array


@dataclass(frozen=True)
class RconfConvention:
    """How the NX100 ``RCONF l,m,n,o,p,q`` flags are computed (every choice is [U]; see docs/kinematics.md).

    Attributes
    ----------
    flip_rule : {"b_sign", "r_range"}
        ``l`` (0 Flip, 1 No-flip). "b_sign" (default): Flip when B >= 0, so the natural tool-down teach pose
        (R = 0, B = -90 deg) is No-flip as in Yaskawa's "1,0,0" sample. "r_range": Flip when
        -90 < R <= 90 deg (the NX100 manual's sentence read literally).
    invert_flip, invert_elbow, invert_front : bool
        Swap the meaning of ``l``, ``m`` (default Upper = elbow on the zero-pose side of the shoulder to
        wrist-centre line) or ``n`` (default Front = wrist centre on the reach side of the S axis).
    turn_threshold : float
        rad; ``o, p, q`` (R, T, S) are 1 when ``|angle| >= turn_threshold`` (default 180 deg).
    turn_signed : bool
        If True the turn flags use ``angle >= turn_threshold`` instead of the absolute value.
    """

    flip_rule: str = "b_sign"
    invert_flip: bool = False
    invert_elbow: bool = False
    invert_front: bool = False
    turn_threshold: float = np.pi
    turn_signed: bool = False

    def kwargs(self) -> dict:
        return {
            "flip_rule": self.flip_rule,
            "invert_flip": self.invert_flip,
            "invert_elbow": self.invert_elbow,
            "invert_front": self.invert_front,
            "turn_threshold": self.turn_threshold,
            "turn_signed": self.turn_signed,
        }


@dataclass
class IkSolutions:
    """Every IK solution of N poses in K slots (8 branches x turn alternatives).

    Attributes
    ----------
    q : ndarray (N, K, 6), rad
        NaN where the slot's branch does not reach the pose.
    valid : ndarray (N, K) bool
        The branch reaches the pose and the solution is inside the joint limits.
    exists : ndarray (N, K) bool
        The branch reaches the pose (limits not checked).
    limit_margin : ndarray (N, K), rad
        Distance of the nearest joint to its nearest limit (< 0 outside).
    wrist_singularity, elbow_singularity : ndarray (N, K), rad
        |B| from 0/180 deg; angle of the elbow from stretched/folded.
    shoulder_singularity : ndarray (N, K), m
        Distance of the wrist centre from the S axis.
    solver : ndarray (N, K) uint8
        Index into ``IK_SOLVER`` ("closed_form", "kdl_lma", ...): which solver produced each solution.
    status : ndarray (N,) uint8
        Index into ``IK_STATUS``: "ok", "unreachable" or "out_of_limits".
    slots : ndarray (K, 4) int
        Per slot: shoulder (0 front, 1 rear), elbow (0 upper, 1 lower), wrist (0: theta_B >= 0), turn mask
        (bit j: the other turn of ``turn_joints[j]``).
    turn_joints : list of int
        Joints with more than 360 deg of range (HP6: U and T).
    """

    q: Array
    valid: NDArray[np.bool_]
    exists: NDArray[np.bool_]
    limit_margin: Array
    wrist_singularity: Array
    shoulder_singularity: Array
    elbow_singularity: Array
    solver: NDArray[np.uint8]
    status: NDArray[np.uint8]
    slots: NDArray[np.int32]
    turn_joints: list[int]
    _robot: Robot = field(repr=False)

    @property
    def reachable(self) -> NDArray[np.bool_]:
        """(N,) at least one branch reaches the pose."""
        return self.status != 1

    @property
    def ok(self) -> NDArray[np.bool_]:
        """(N,) at least one valid solution."""
        return self.status == 0

    @property
    def branch(self) -> NDArray[np.int_]:
        """(K,) branch index 4 * shoulder + 2 * elbow + wrist of each slot."""
        return 4 * self.slots[:, 0] + 2 * self.slots[:, 1] + self.slots[:, 2]

    @cached_property
    def rconf(self) -> NDArray[np.int8]:
        """(N, K, 6) RCONF l, m, n, o, p, q of each solution (-1 where the slot has no solution)."""
        N, K = self.valid.shape
        flags = self._robot.rconf(np.nan_to_num(self.q.reshape(-1, 6))).reshape(N, K, 6)
        flags[~self.exists] = -1
        return flags

    def select_rconf(self, flags: ArrayLike) -> tuple[Array, NDArray[np.bool_]]:
        """Pick, per pose, the valid solution whose RCONF equals ``flags`` (the reverse of :meth:`Robot.rconf`).

        Parameters
        ----------
        flags : array_like (6,) or (N, 6)
            l, m, n, o, p, q. Several solutions can match (RCONF has no flag for U's second turn):
            the one with the largest limit margin wins.

        Returns
        -------
        q : ndarray (N, 6), NaN where no valid solution has these flags
        found : ndarray (N,) bool
        """
        f = np.broadcast_to(np.asarray(flags, dtype=np.int8), (len(self.q), 6))
        match = self.valid & np.all(self.rconf == f[:, None, :], axis=2)
        return self._pick(match, np.where(match, self.limit_margin, -np.inf))

    def nearest(self, q_ref: ArrayLike) -> tuple[Array, NDArray[np.bool_]]:
        """Per pose, the valid solution nearest (max-norm, rad) to ``q_ref`` (6,) or (N, 6)."""
        ref = np.broadcast_to(np.asarray(q_ref, dtype=np.float64), (len(self.q), 6))
        d = np.max(np.abs(self.q - ref[:, None, :]), axis=2)
        return self._pick(self.valid, np.where(self.valid, -d, -np.inf))

    def _pick(self, mask: NDArray[np.bool_], score: Array) -> tuple[Array, NDArray[np.bool_]]:
        k = np.argmax(score, axis=1)
        found = mask[np.arange(len(k)), k]
        q = self.q[np.arange(len(k)), k].copy()
        q[~found] = np.nan
        return q, found


@dataclass
class NumericIk:
    """Result of the KDL numeric solver: one solution per pose.

    Attributes
    ----------
    q : ndarray (N, 6), rad (NaN where it did not converge)
    converged : ndarray (N,) bool -- FK of ``q`` reproduces the pose within the tolerance
    in_limits : ndarray (N,) bool -- converged and inside the joint limits
    seed : ndarray (N, 6) -- where each solve started
    solver : str -- "kdl_lma" or "kdl_nr_jl"
    """

    q: Array
    converged: NDArray[np.bool_]
    in_limits: NDArray[np.bool_]
    seed: Array
    solver: str


@dataclass
class PathIkResult:
    """Joint solutions along a path of N poses.

    Attributes
    ----------
    q : ndarray (N, 6), rad (NaN at poses with no solution at all)
    spin : ndarray (N,), rad -- rotation about the tool z axis that was used
    status : ndarray (N,) uint8 -- index into ``PATH_STATUS`` per pose
    branch : ndarray (N,) int -- closed-form branch (4 * shoulder + 2 * elbow + wrist), -1 none
    step : ndarray (N,), rad -- largest joint change from the previous pose
    first_failure : int or None -- index of the first pose that is not "ok"
    reason : str -- ``PATH_STATUS`` name of that failure ("ok" if none)
    message : str -- names the index and the reason
    """

    q: Array
    spin: Array
    status: NDArray[np.uint8]
    branch: NDArray[np.int_]
    step: Array
    first_failure: int | None
    reason: str
    message: str

    @property
    def ok(self) -> bool:
        return self.first_failure is None

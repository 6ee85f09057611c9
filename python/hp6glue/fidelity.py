"""Fidelity: how faithfully a planned program reproduces a demonstration, scored against the simulator's
ground truth (the executed TCP path by FK, interpolated with the one MOVL model of :mod:`hp6glue.motion`).

:func:`score_fidelity` -> :class:`Fidelity` (mm, deg, %); the pipeline reports it and ``summary.json`` holds
:meth:`Fidelity.to_json`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from . import frames
from .motion import relative_angle

if TYPE_CHECKING:
    from .plan.model import RobotProgram
    from .robot import Robot
    from .skill import BeadInfo

__all__ = ["Fidelity", "score_fidelity"]

Array = NDArray[np.float64]

#: The figures every report shows first; the others follow in :meth:`Fidelity.to_json`.
MAIN_FIGURES = ("position_max_mm", "orientation_rms_deg", "orientation_max_deg", "speed_rms_pct")
#: Nearest executed-path candidates searched for each true sample (a closed bead's ends meet).
_CANDIDATES = 16
#: A true sample farther than this (m) from the executed path is not on this bead.
_NEAR = 0.02
#: The stretch (m) at each end of a bead left out of the interior speed figure.
BEAD_END_STRETCH = 0.01
#: True speeds below this (m/s) have no relative error.
_STILL = 1e-6


@dataclass(frozen=True)
class Fidelity:
    """How faithfully a program reproduces a demonstration (scored against the simulator's ground truth).

    Attributes
    ----------
    position_max_mm : float
        Largest distance of the executed TCP path (FK, MOVL-interpolated) from the CAD path (+ standoff).
    position_rms_mm : float
    orientation_rms_deg, orientation_max_deg : float
        Angle between the executed and the true gun orientation at the same arclength (planner's spin
        changes removed: the nozzle is round).
    axis_rms_deg, axis_max_deg : float
        Angle between the executed and the true nozzle axes only.
    speed_rms_pct : float
        RMS relative error of the commanded TCP speed against the true speed along the bead.
    speed_rms_interior_pct : float
        The same without the first and last 10 mm of each bead (where the worker accelerates from and
        decelerates to a stop, faster than MOVL segments at constant speeds can follow).
    registration_mm, registration_deg : float or NaN
        Error of the registration against the true ``T_work_source`` when given.
    """

    position_max_mm: float
    position_rms_mm: float
    orientation_rms_deg: float
    orientation_max_deg: float
    axis_rms_deg: float
    axis_max_deg: float
    speed_rms_pct: float
    speed_rms_interior_pct: float = math.nan
    registration_mm: float = math.nan
    registration_deg: float = math.nan

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @property
    def extra(self) -> dict[str, float]:
        """The figures beyond :data:`MAIN_FIGURES`."""
        return {k: v for k, v in self.as_dict().items() if k not in MAIN_FIGURES}

    def to_json(self) -> dict[str, float | None]:
        """The main figures first, then the others; NaN as None."""
        d = self.as_dict()
        order = [*MAIN_FIGURES, *(k for k in d if k not in MAIN_FIGURES)]
        return {k: (float(d[k]) if math.isfinite(d[k]) else None) for k in order}


@dataclass
class _Truth:
    """The ground truth's samples laying the bead: positions (N, 3) m and orientations (N, 3, 3) in the work
    frame, speeds (N,) m/s."""

    p: Array
    R: Array
    speed: Array


def _nearest_in_time(Ti: Array, pt: Array) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """For each true sample the nearest executed pose; on a closed bead its start and end meet, so among
    the nearby candidates the one whose place along the path fits the sample's place in time. Returns the
    pose index of each and whether it is near enough to be on this bead."""
    _dist, jj = cKDTree(Ti[:, :3, 3]).query(pt, k=min(_CANDIDATES, len(Ti)))
    jj = jj.reshape(len(pt), -1)
    late = (np.arange(len(pt)) >= len(pt) / 2)[:, None]
    fits = np.where(late, jj > 0.25 * len(Ti), jj < 0.75 * len(Ti))
    pick = np.argmax(fits, axis=1)  # nearest candidate in the right half (candidates sorted by distance)
    pick[~fits.any(axis=1)] = 0
    j = jj[np.arange(len(pt)), pick]
    return j, np.linalg.norm(Ti[j, :3, 3] - pt, axis=1) < _NEAR


def _bead_errors(
    program: RobotProgram, info: BeadInfo, Ti: Array, seg: NDArray[np.intp], truth: _Truth
) -> tuple[Array, Array, Array, Array]:
    """One bead's orientation and nozzle-axis errors (rad) and relative speed errors (all, interior)."""
    a, b = info.first, info.last
    j, near = _nearest_in_time(Ti, truth.p)
    j = j[near]
    R_true = truth.R[near]
    ori = relative_angle(Ti[j, :3, :3], R_true)
    axis = np.arccos(np.clip(np.sum(R_true[:, :, 2] * Ti[j, :3, 2], axis=1), -1.0, 1.0))
    segj = np.clip(seg[j], 0, b - a - 1)
    v_cmd = program.speed[a + 1 : b + 1][segj]
    v_true = truth.speed[near]
    okv = v_true > _STILL
    rel = (v_cmd[okv] - v_true[okv]) / v_true[okv]
    s_exec = program.tool_path.s[a : b + 1][segj][okv]
    inner = (s_exec > info.s_start + BEAD_END_STRETCH) & (s_exec < info.s_end - BEAD_END_STRETCH)
    return ori, axis, rel, rel[inner]


def _rms(x: Array) -> float:
    return float(np.sqrt(np.mean(x**2)))


def score_fidelity(
    program: RobotProgram,
    true_p_work: Array,
    true_R_work_tcp: Array,
    true_speed: Array,
    on_bead: NDArray[np.bool_],
    *,
    T_work_source_true: Array | None = None,
    robot: Robot | None = None,
    true_path_work: tuple[Array, Array] | None = None,
) -> Fidelity:
    """Score a program against the demonstration's ground truth.

    Parameters
    ----------
    program : RobotProgram
    true_p_work : ndarray (N, 3)
        True tip positions in the work frame (m).
    true_R_work_tcp : ndarray (N, 3, 3)
        True gun orientations in the work frame.
    true_speed : ndarray (N,)
        True tip speed (m/s).
    on_bead : ndarray (N,) bool
        Samples laying the bead (the gun moving along the path).
    T_work_source_true : ndarray (4, 4), optional
        True registration, to score the program's.
    robot : optional
        The robot used (default: the cell's).
    true_path_work : (points (P, 3), normals (P, 3)), optional
        The bead line as the ground truth knows it (on the glass, m, unit surface normals): the position
        deviation is then measured from it, raised by the program's stand-off, rather than from the tool
        path's own dense target.
    """
    # the planner's modules import this one (hp6glue.plan re-exports it): theirs are imported here
    from .plan.path_checks import executed_bead_path, polyline_distance
    from .plan.setup import robot_for_cell

    tp, cell = program.tool_path, program.cell
    nominal = None
    if true_path_work is not None:
        pts, nrm = (np.asarray(x, dtype=np.float64) for x in true_path_work)
        nominal = pts + tp.standoff * nrm
    nominal_tree = None if nominal is None else cKDTree(nominal)
    robot = robot or robot_for_cell(cell)
    T_W_R = np.linalg.inv(cell.T_base_work)
    m = np.asarray(on_bead, bool)
    truth = _Truth(np.asarray(true_p_work)[m], np.asarray(true_R_work_tcp)[m], np.asarray(true_speed)[m])
    parts: list[tuple[Array, ...]] = []
    for info, (_dp, _prof, T_dense) in zip(tp.beads, tp.profiles, strict=True):
        a, b = info.first, info.last
        Tw = T_W_R @ robot.fk(program.q[a : b + 1]) @ cell.tool.T_flange_tcp
        Ti, seg = executed_bead_path(Tw, program.spin[a : b + 1])
        target = T_dense[:, :3, 3] if nominal is None else nominal
        pos = polyline_distance(Ti[:, :3, 3], target, nominal_tree)
        parts.append((pos, *_bead_errors(program, info, Ti, seg, truth)))
    P, Oe, A, V, Vi = (
        np.concatenate([x[i] for x in parts]) if parts else np.array([np.nan]) for i in range(5)
    )
    reg_mm = reg_deg = math.nan
    if T_work_source_true is not None:
        T_est = tp.registration.T_work_source
        reg_mm = float(np.linalg.norm(T_est[:3, 3] - T_work_source_true[:3, 3]) * 1e3)
        E = np.linalg.inv(T_work_source_true) @ T_est
        reg_deg = float(np.rad2deg(np.linalg.norm(frames.matrix_to_rotvec(E[:3, :3]))))
    return Fidelity(
        position_max_mm=float(P.max() * 1e3), position_rms_mm=_rms(P) * 1e3,
        orientation_rms_deg=float(np.rad2deg(_rms(Oe))), orientation_max_deg=float(np.rad2deg(Oe.max())),
        axis_rms_deg=float(np.rad2deg(_rms(A))), axis_max_deg=float(np.rad2deg(A.max())),
        speed_rms_pct=_rms(V) * 100, speed_rms_interior_pct=_rms(Vi) * 100,
        registration_mm=reg_mm, registration_deg=reg_deg,
    )  # fmt: skip

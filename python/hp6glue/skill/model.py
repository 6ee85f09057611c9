"""The skill stage's data: the dense CAD path, the registration, the bead association, the profile and the
:class:`ToolPath` it hands to planning (plain data; the steps that make them are the sibling modules)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..calibrate import Calibration

Array = NDArray[np.float64]


KIND_APPROACH = "approach"


KIND_BEAD = "bead"


KIND_RETRACT = "retract"


#: the shapes of the tracker's z error the automatic registration compares (:func:`z_basis`): a square law of
#: the source-sensor distance (optionally saturating), a cubic polynomial of it, and one that is not radial
Z_MODELS = ("distance^2", "distance^2-3", "distance^2+direction")

#: a registration is flagged when this many standard deviations of its uncertainty exceed the bound. Two were
#: tried (worlds 0 and 11 of the shared simulator, 0.61 and 0.53 deg off with 0.36 and 0.45 stated, are then
#: flagged), but they flag the default simulator's automatic registrations too (0.10 deg off, 0.38 stated): no
#: threshold on the stated figure tells those apart (docs/sim.md)
FLAG_SIGMAS = 1.0

#: the bound (m) on the source position (issue 14: 2 mm) that :attr:`Registration.position_ill_conditioned`
#: states against
POSITION_TOL = 0.002


def z_basis(model: str, p_sensor: Array, saturation: float = math.inf) -> Array:
    """The basis (N, Q) of a z-error model at source-frame sensor positions (N, 3) (m): the error is
    ``basis @ coefficients``. No constant term: the error vanishes at the source.

    ``"distance^2"``: ``min(d, saturation)**2``; ``"distance^2-3"``: ``d**2, d**3``;
    ``"distance^2+direction"``: ``d**2`` and ``d * x, d * y`` (a field stronger on one side of the source). No
    term is linear in ``d`` or ``z``: over the glass ``d`` varies little, so such a term would pass for a shift
    of the source along its z.
    """
    p = np.asarray(p_sensor, dtype=np.float64)
    d = np.linalg.norm(p, axis=1)
    if model == "none":
        return np.zeros((len(p), 0))
    if model == "distance^2":
        return np.minimum(d, saturation)[:, None] ** 2
    if model == "distance^2-3":
        return np.stack([d**2, d**3], axis=1)
    if model == "distance^2+direction":
        return np.column_stack([d**2, d[:, None] * p[:, :2]])
    raise ValueError(f"unknown z model {model!r}; choose from {Z_MODELS}")


@dataclass(frozen=True)
class DensePath:
    """A bead path resampled at a fine, near-uniform arclength step (the CAD's own vertices kept).

    Attributes
    ----------
    bead : int
        Bead index.
    s : ndarray (K,)
        Arclength (m), increasing from 0.
    points, tangents, normals : ndarray (K, 3)
        On the glass surface, in the work frame.
    length : float
    closed : bool
    """

    bead: int
    s: Array
    points: Array
    tangents: Array
    normals: Array
    length: float
    closed: bool

    def at(self, s_query: Array) -> tuple[Array, Array, Array]:
        """Points, unit tangents, unit normals at arclengths (wrapped for closed paths): (Q,) -> 3 x (Q, 3)."""
        s = np.asarray(s_query, dtype=np.float64)
        if self.closed:
            s = np.mod(s, self.length)
        s = np.clip(s, 0.0, self.length)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        ds = self.s[i + 1] - self.s[i]
        u = np.where(ds > 0, (s - self.s[i]) / np.where(ds > 0, ds, 1.0), 0.0)[:, None]
        p = self.points[i] * (1 - u) + self.points[i + 1] * u
        t = self.tangents[i] * (1 - u) + self.tangents[i + 1] * u
        n = self.normals[i] * (1 - u) + self.normals[i + 1] * u
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return p, t, n

    def reversed(self) -> DensePath:
        """The same path travelled the other way."""
        s = self.length - self.s[::-1]
        return DensePath(
            self.bead,
            s,
            self.points[::-1].copy(),
            -self.tangents[::-1],
            self.normals[::-1].copy(),
            self.length,
            self.closed,
        )


@dataclass(frozen=True)
class Registration:
    """Pose of the tracker source in the work frame, how well the demonstration fits the path, and how well the
    pose is known.

    Attributes
    ----------
    T_work_source : ndarray (4, 4)
    method : str
        ``"calibration"`` or ``"automatic"``.
    residual_xy_rms : float
        RMS distance (m), across the path in the tracker's trusted x/y, of the samples on the path.
    residual_z_rms : float
        RMS of the remaining z residual (m) after the z-bias model.
    inlier_fraction : float
        Fraction of the moving samples within the association distance of the path.
    coverage : float
        Fraction of the path's length that the demonstration passes over.
    z_model : str
        The z-error model used (:data:`Z_MODELS`): the medoid of the models' poses.
    z_coefficients : tuple of float
        Its coefficients (m per basis unit, :func:`z_basis`).
    samples : int
        Samples used.
    z_bias_saturation : float
        Distance (m) beyond which a ``"distance^2"`` model stops growing (``inf``: never).
    covariance : ndarray (6, 6) or None
        Covariance of ``xi = (rotation vector (rad), translation (m))`` with ``T_work_source = exp(xi) T``,
        both in the work frame: the demonstration's own statistics (cluster-robust: residuals are correlated
        along the path), with the prior's when one was given.
    axis_uncertainty : float
        How far (rad) an error of the registration could tilt the nozzle axis: the largest standard deviation
        of the rotation about an axis in the glass plane (work x/y), combined in quadrature with the largest
        such difference between the z models. NaN when not assessed.
    weak_direction : ndarray (3,) or None
        Unit rotation axis in the glass plane (work x/y) the covariance is weakest about (the one that tilts
        the nozzle axis most).
    translation_uncertainty : float
        Standard deviation (m) of the source position: statistics, z-model spread and the unmodelled x/y
        distortion (``unmodelled_xy`` of :func:`register_demonstration`) in quadrature.
    z_models : tuple of dict
        Per z model compared: ``name``, ``residual_mm`` (robust residual RMS), ``tilt_deg`` (its rotation about
        a glass-plane axis relative to the chosen one, signed along the weak direction), ``shift_mm``.
    axis_tol : float
        The bound (rad): flagged when ``axis_uncertainty`` exceeds it.
    z_structure : float
        RMS (m) of the smooth structure over the glass that the z model left in the z residual (the residual
        structure test of ``skill.uncertainty._residual_structure``); NaN when not assessed.
    """

    T_work_source: Array
    method: str
    residual_xy_rms: float = math.nan
    residual_z_rms: float = math.nan
    inlier_fraction: float = math.nan
    coverage: float = math.nan
    z_model: str = "distance^2"
    z_coefficients: tuple[float, ...] = ()
    samples: int = 0
    z_bias_saturation: float = math.inf
    covariance: Array | None = None
    axis_uncertainty: float = math.nan
    weak_direction: Array | None = None
    translation_uncertainty: float = math.nan
    z_models: tuple[dict[str, Any], ...] = ()
    axis_tol: float = math.radians(0.5)
    z_structure: float = math.nan

    @property
    def flagged(self) -> bool:
        """True when the registration's uncertainty could tilt the nozzle axis by more than ``axis_tol``:
        :data:`FLAG_SIGMAS` standard deviations (with the z models' spread) beyond it."""
        return bool(np.isfinite(self.axis_uncertainty) and self.flag_margin < 0)

    @property
    def flag_margin(self) -> float:
        """``axis_tol`` less :data:`FLAG_SIGMAS` axis standard deviations (rad; negative: flagged)."""
        return self.axis_tol - FLAG_SIGMAS * self.axis_uncertainty

    @property
    def position_ill_conditioned(self) -> bool:
        """True when :data:`FLAG_SIGMAS` standard deviations of the source position exceed
        :data:`POSITION_TOL` (stated in the summary; it moves the demonstration, not the robot, so the program's
        check is the axis's)."""
        u = self.translation_uncertainty
        return bool(np.isfinite(u) and FLAG_SIGMAS * u > POSITION_TOL)

    def z_basis(self, p_sensor: Array) -> Array:
        """The z model's basis (N, Q) at source-frame sensor positions (N, 3)."""
        return z_basis(self.z_model, p_sensor, self.z_bias_saturation)

    def z_bias_at(self, p_sensor: Array) -> Array:
        """The estimated source-z bias (m) at source-frame sensor positions (N, 3) -> (N,)."""
        if not self.z_coefficients:
            return np.zeros(len(p_sensor))
        return self.z_basis(p_sensor) @ np.asarray(self.z_coefficients)

    def tip_in_work(self, p_source: Array, p_sensor: Array | None = None) -> Array:
        """Source-frame tip positions (N, 3) -> work frame, with the z bias removed.

        ``p_sensor``: the sensor (marker) positions the bias depends on (default: the tip positions).
        """
        p = np.array(p_source, dtype=np.float64, copy=True)
        p[:, 2] -= self.z_bias_at(p if p_sensor is None else p_sensor)
        T = self.T_work_source
        return p @ T[:3, :3].T + T[:3, 3]

    def summary(self) -> dict[str, Any]:
        """Plain data for summary.json and the report (mm, deg)."""

        def fin(v: float, scale: float = 1.0) -> float | None:
            return float(v) * scale if np.isfinite(v) else None

        return {
            "method": self.method,
            "T_work_source": np.asarray(self.T_work_source).tolist(),
            "flagged": self.flagged,
            "axis_uncertainty_deg": fin(self.axis_uncertainty, 180 / math.pi),
            "axis_tol_deg": math.degrees(self.axis_tol),
            "weak_direction": None
            if self.weak_direction is None
            else np.asarray(self.weak_direction).tolist(),
            "translation_uncertainty_mm": fin(self.translation_uncertainty, 1e3),
            "flag_sigmas": FLAG_SIGMAS,
            "position_ill_conditioned": self.position_ill_conditioned,
            "covariance_rad_m": None if self.covariance is None else np.asarray(self.covariance).tolist(),
            "z_model": self.z_model,
            "z_coefficients": list(self.z_coefficients),
            "z_bias_saturation_m": fin(self.z_bias_saturation),
            "z_models": [dict(m) for m in self.z_models],
            "z_structure_mm": fin(self.z_structure, 1e3),
            "residual_xy_rms_mm": fin(self.residual_xy_rms, 1e3),
            "residual_z_rms_mm": fin(self.residual_z_rms, 1e3),
            "inlier_fraction": fin(self.inlier_fraction),
            "coverage": fin(self.coverage),
        }

    def describe(self) -> str:
        """One line for the report: the pose's uncertainty and the z model."""
        if not np.isfinite(self.axis_uncertainty):
            return f"{self.method} registration: uncertainty not assessed"
        models = ", ".join(
            f"{m['name']} {m['residual_mm']:.2f} mm / {m['tilt_deg']:+.2f} deg" for m in self.z_models
        )
        return (
            f"{self.method} registration: the nozzle axis could be tilted by {math.degrees(self.axis_uncertainty):.2f}"
            f" deg (1 sigma with the z models' spread and the unseen z error, flagged beyond {FLAG_SIGMAS:g} sigma; about "
            f"{np.round(self.weak_direction, 2).tolist() if self.weak_direction is not None else '?'}"
            f" in the work frame; bound {math.degrees(self.axis_tol):.2f} deg), source position "
            f"+-{self.translation_uncertainty * 1e3:.1f} mm; z model {self.z_model}"
            + (f" (residual / tilt vs chosen: {models})" if models else "")
        )

    def to_calibration(self, T_marker_tip: Array | None = None) -> Calibration:
        """This registration as a :class:`hp6glue.calibrate.Calibration`, to reuse for later demonstrations in
        the same cell (its uncertainty travels with it)."""
        from ..calibrate import Calibration

        return Calibration(
            T_marker_tip=T_marker_tip,
            T_work_source=np.asarray(self.T_work_source),
            registration={"from": "demonstration", **self.summary()},
            notes=[self.describe()],
        )


@dataclass(frozen=True)
class BeadAssociation:
    """Which demonstration samples lay the bead, and where along the path.

    Attributes
    ----------
    bead : int
    reversed : bool
        True when the worker went against the CAD path's direction (the path is then travelled reversed).
    sample_index : ndarray (M,) int
        Indices (into the demonstration) of the samples between bead start and end.
    s : ndarray (M,)
        Monotone arclength (m) of those samples, unwrapped (may exceed the length on a closed path).
    t_start, t_end : float
        Times (s) of the bead's start (the gun starts moving along the path) and end.
    s_start, s_end : float
        Arclength at start and end (unwrapped, ``s_end > s_start``).
    pauses : tuple of (t0, t1)
        Stops of the gun on the path inside the bead.
    s_raw : ndarray (M,) or None
        The arclength before it was made monotone (unbiased, for the speed derivative).
    """

    bead: int
    reversed: bool
    sample_index: NDArray[np.intp]
    s: Array
    t_start: float
    t_end: float
    s_start: float
    s_end: float
    pauses: tuple[tuple[float, float], ...] = ()
    s_raw: Array | None = None


@dataclass(frozen=True)
class PathProfile:
    """Demonstrated skill along one bead, on a uniform arclength grid.

    Attributes
    ----------
    s : ndarray (K,)
        Unwrapped arclength (m) from the bead start to its end.
    work, travel, spin : ndarray (K,)
        Gun angles relative to the path frame (rad), zero-phase smoothed.
    speed : ndarray (K,)
        Demonstrated speed along the path (m/s), zero-phase smoothed.
    """

    s: Array
    work: Array
    travel: Array
    spin: Array
    speed: Array


@dataclass(frozen=True)
class GunEvent:
    """Switch the gun at a waypoint.

    Attributes
    ----------
    index : int
        Waypoint index: the event happens when the robot reaches it (before the next move).
    on : bool
    wait : float
        Dwell (s) after switching (``on``: the on-lead, letting the glue flow) or before switching
        (``off`` with a positive lag: the robot waits at the end point, then switches off).
    """

    index: int
    on: bool
    wait: float = 0.0


@dataclass(frozen=True)
class BeadInfo:
    """Where a bead lies in the tool path and what the demonstration showed for it.

    Attributes
    ----------
    bead : int
    first, last : int
        Waypoint indices of the bead's start and end.
    s_start, s_end : float
        Arclength range (m, unwrapped) laid by the robot.
    t_start, t_end : float
        Demonstration times (s) of the bead start and end.
    reversed : bool
        The demonstration went against the CAD direction.
    pauses : tuple of (t0, t1)
    """

    bead: int
    first: int
    last: int
    s_start: float
    s_end: float
    t_start: float
    t_end: float
    reversed: bool
    pauses: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class ToolPath:
    """Tool poses and speeds in the work frame: the skill, ready to plan.

    Attributes
    ----------
    T_work_tcp : ndarray (M, 4, 4)
        Waypoint poses of the TCP (nozzle tip) in the work frame.
    speed : ndarray (M,)
        TCP speed (m/s) of the move that arrives at each waypoint (``speed[0]``: the approach speed).
    kind : tuple of str
        ``"approach"``, ``"bead"`` or ``"retract"`` per waypoint.
    bead : ndarray (M,) int
        Bead index per waypoint.
    s : ndarray (M,)
        Arclength (m, unwrapped) per waypoint; NaN for approach and retract.
    angles : ndarray (M, 3)
        (work, travel, spin) per waypoint (rad).
    spin_free : ndarray (M,) bool
        Whether planning may change the spin (no spin override there).
    events : tuple of GunEvent
    beads : tuple of BeadInfo
    profiles : tuple of (DensePath, PathProfile, ndarray (K, 4, 4))
        Per bead: the dense path (reversed when demonstrated reversed), the skill profile and the dense
        target TCP poses (for checks and scoring).
    registration : Registration
    notes : tuple of str
        What skill transfer decided that a person should know.
    """

    T_work_tcp: Array
    speed: Array
    kind: tuple[str, ...]
    bead: NDArray[np.intp]
    s: Array
    angles: Array
    spin_free: NDArray[np.bool_]
    events: tuple[GunEvent, ...]
    beads: tuple[BeadInfo, ...]
    profiles: tuple[tuple[DensePath, PathProfile, Array], ...]
    registration: Registration
    notes: tuple[str, ...] = ()
    standoff: float = 0.0

    def __len__(self) -> int:
        return len(self.speed)

    def where(self, i: int) -> str:
        """A human description of waypoint i, e.g. ``"waypoint 12 (bead 0, s = 123.4 mm)"``."""
        k = self.kind[i]
        if k == KIND_BEAD:
            return f"waypoint {i} (bead {int(self.bead[i])}, s = {self.s[i] * 1e3:.1f} mm)"
        return f"waypoint {i} ({k} of bead {int(self.bead[i])})"


@dataclass(frozen=True)
class WorkSamples:
    """The demonstration in the work frame, after registration and the tracker-error corrections.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times (s).
    p_work : ndarray (N, 3)
        Tip positions (m, work frame).
    R_work : ndarray (N, 3, 3)
        Tip orientations in the work frame.
    assocs : tuple of BeadAssociation
        The demonstrated beads, in the order they were demonstrated.
    """

    t: Array
    p_work: Array
    R_work: Array
    assocs: tuple[BeadAssociation, ...]

"""Skill transfer: one demonstration + the CAD bead paths + the cell -> a :class:`ToolPath`.

Positions come from the CAD (the tracker's z error reaches 60 mm); the gun's orientation relative to the
path (work, travel and spin angles) and the speed along the path come from the worker.

Steps (each a public function, composed by :func:`transfer_skill`):

1. :func:`register_demonstration` -- ``T_work_source``: from a calibration when given, otherwise estimated
   from the demonstration by a robust point-to-curve alignment of the tip trajectory to the CAD path that
   trusts the tracker's x/y and discounts its z (a smooth z bias growing with the source-sensor distance is
   estimated with the pose). Fails clearly when the demonstration does not follow the path.
2. :func:`associate` -- every sample -> arclength on a bead, monotone in time; the bead's start and end
   (the gun moving along the path) are told apart from the approach, pauses and lead-out.
3. :func:`orientation_profile` / :func:`speed_profile` -- the demonstrated gun orientation in the path frame
   as (work, travel, spin) and the speed along the path, as functions of arclength, smoothed with zero phase.
4. :func:`reduce_waypoints` -- the fewest waypoints such that MOVL interpolation between them stays within
   the position tolerance of the CAD path, the angle tolerance of the orientation profile and the speed
   tolerance of the speed profile.
5. Approach and retract along the tool axis, gun on/off events with the configured lead and lag.

Frames and angles follow ``docs/conventions.md``: path frame P = (t, -n x t, -n); ``R_P_T = Ry(travel) @
Rx(work) @ Rz(spin)``. This module never imports :mod:`hp6glue.plan`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from .errors import InputError, ValidationError

__all__ = [
    "BeadAssociation",
    "BeadInfo",
    "DensePath",
    "GunEvent",
    "PathProfile",
    "Registration",
    "ToolPath",
    "angles_to_matrix",
    "apply_adjustments",
    "associate",
    "bead_span_from_trigger",
    "dense_path",
    "matrix_to_angles",
    "orientation_profile",
    "path_frames",
    "reduce_waypoints",
    "register_demonstration",
    "speed_profile",
    "transfer_skill",
]

Array = NDArray[np.float64]

KIND_APPROACH = "approach"
KIND_BEAD = "bead"
KIND_RETRACT = "retract"


# ---- angle conventions ----------------------------------------------------------------------------


def path_frames(tangents: Array, normals: Array) -> Array:
    """Rotation of the path frame P in the work frame for each point.

    Parameters
    ----------
    tangents, normals : ndarray (N, 3)
        Unit tangent (direction of travel) and unit surface normal (out of the glass, bead side).

    Returns
    -------
    ndarray (N, 3, 3)
        ``R_W_P`` with columns ``x = t``, ``y = z x x``, ``z = -n`` (the tangent is made orthogonal to n).
    """
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t = np.asarray(tangents, dtype=np.float64)
    t = t - np.sum(t * n, axis=1, keepdims=True) * n
    t = t / np.linalg.norm(t, axis=1, keepdims=True)
    z = -n
    y = np.cross(z, t)
    return np.stack([t, y, z], axis=2)


def angles_to_matrix(work: Any, travel: Any, spin: Any) -> Array:
    """``R_P_T = Ry(travel) @ Rx(work) @ Rz(spin)`` for arrays of angles (rad): (N,) -> (N, 3, 3)."""
    w, tr, sp = (np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (work, travel, spin))
    w, tr, sp = np.broadcast_arrays(w, tr, sp)
    cw, sw, ct, st, cs, ss = np.cos(w), np.sin(w), np.cos(tr), np.sin(tr), np.cos(sp), np.sin(sp)
    one, zero = np.ones_like(w), np.zeros_like(w)
    Ry = np.stack(
        [np.stack([ct, zero, st], -1), np.stack([zero, one, zero], -1), np.stack([-st, zero, ct], -1)], -2
    )
    Rx = np.stack(
        [np.stack([one, zero, zero], -1), np.stack([zero, cw, -sw], -1), np.stack([zero, sw, cw], -1)], -2
    )
    Rz = np.stack(
        [np.stack([cs, -ss, zero], -1), np.stack([ss, cs, zero], -1), np.stack([zero, zero, one], -1)], -2
    )
    return Ry @ Rx @ Rz


def matrix_to_angles(R_P_T: Array) -> tuple[Array, Array, Array]:
    """Inverse of :func:`angles_to_matrix`: (N, 3, 3) -> work, travel, spin (rad), each (N,).

    The tool axis ``z = R e_z = (cos w sin a, -sin w, cos w cos a)`` gives work ``w`` and travel ``a``;
    spin follows from ``Rz(spin) = (Ry(a) Rx(w))^T R``.
    """
    R = np.asarray(R_P_T, dtype=np.float64).reshape(-1, 3, 3)
    z = R[:, :, 2]
    work = -np.arcsin(np.clip(z[:, 1], -1.0, 1.0))
    travel = np.arctan2(z[:, 0], z[:, 2])
    # Rz(spin) = Rx(w)^T Ry(a)^T R; its first column is (cos s, sin s, 0).
    M = np.swapaxes(angles_to_matrix(work, travel, np.zeros_like(work)), 1, 2) @ R
    spin = np.arctan2(M[:, 1, 0], M[:, 0, 0])
    return work, travel, spin


# ---- the CAD path, densely sampled -----------------------------------------------------------------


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


def dense_path(bead_path: Any, step: float = 0.001, bead: int | None = None) -> DensePath:
    """Resample a :class:`hp6glue.cad.BeadPath` (or any object with ``points``, ``tangents``, ``normals``,
    optional ``s`` and ``closed``) at ``step`` metres, keeping its own vertices so the polyline is exact.

    Parameters
    ----------
    bead_path : BeadPath-like
    step : float
        Largest arclength step (m).
    bead : int, optional
        Index to record (default: ``bead_path.bead`` or 0).
    """
    P = np.ascontiguousarray(bead_path.points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
        raise InputError(
            f"bead path: expected at least 2 points of shape (N, 3), got {P.shape}", field="points"
        )
    T = np.ascontiguousarray(bead_path.tangents, dtype=np.float64)
    N = np.ascontiguousarray(bead_path.normals, dtype=np.float64)
    closed = bool(getattr(bead_path, "closed", False))
    if closed and np.linalg.norm(P[-1] - P[0]) > 1e-9:
        P, T, N = np.vstack([P, P[:1]]), np.vstack([T, T[:1]]), np.vstack([N, N[:1]])
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    P, T, N = P[keep], T[keep], N[keep]
    s0 = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    length = float(s0[-1])
    n_sub = np.maximum(1, np.ceil(np.diff(s0) / step).astype(int))
    idx = np.repeat(np.arange(len(s0) - 1), n_sub)
    frac = np.concatenate([np.arange(k) / k for k in n_sub])
    s = np.concatenate([s0[idx] + frac * np.diff(s0)[idx], [length]])
    i = np.concatenate([idx, [len(s0) - 2]])
    u = np.concatenate([frac, [1.0]])[:, None]
    pts = P[i] * (1 - u) + P[i + 1] * u
    tan = T[i] * (1 - u) + T[i + 1] * u
    nor = N[i] * (1 - u) + N[i + 1] * u
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    nor /= np.linalg.norm(nor, axis=1, keepdims=True)
    b = int(getattr(bead_path, "bead_index", getattr(bead_path, "bead", 0)) if bead is None else bead)
    return DensePath(b, s, pts, tan, nor, length, closed)


# ---- registration ----------------------------------------------------------------------------------


#: the shapes of the tracker's z error the automatic registration compares (:func:`z_basis`): a square law of
#: the source-sensor distance (optionally saturating), a cubic polynomial of it, and one that is not radial
Z_MODELS = ("distance^2", "distance^2-3", "distance^2+direction")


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
        Unit rotation axis (work frame) the covariance is weakest about.
    translation_uncertainty : float
        Standard deviation (m) of the source position: statistics, z-model spread and the unmodelled x/y
        distortion (``unmodelled_xy`` of :func:`register_demonstration`) in quadrature.
    z_models : tuple of dict
        Per z model compared: ``name``, ``residual_mm`` (robust residual RMS), ``tilt_deg`` (its rotation about
        a glass-plane axis relative to the chosen one, signed along the weak direction), ``shift_mm``.
    axis_tol : float
        The bound (rad): flagged when ``axis_uncertainty`` exceeds it.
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

    @property
    def flagged(self) -> bool:
        """True when the registration's uncertainty (one standard deviation with the z models' spread) could
        tilt the nozzle axis by more than ``axis_tol``."""
        return bool(np.isfinite(self.axis_uncertainty) and self.axis_uncertainty > self.axis_tol)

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
            "covariance_rad_m": None if self.covariance is None else np.asarray(self.covariance).tolist(),
            "z_model": self.z_model,
            "z_coefficients": list(self.z_coefficients),
            "z_bias_saturation_m": fin(self.z_bias_saturation),
            "z_models": [dict(m) for m in self.z_models],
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
            f" deg (1 sigma with the z models' spread, about "
            f"{np.round(self.weak_direction, 2).tolist() if self.weak_direction is not None else '?'}"
            f" in the work frame; bound {math.degrees(self.axis_tol):.2f} deg), source position "
            f"+-{self.translation_uncertainty * 1e3:.1f} mm; z model {self.z_model}"
            + (f" (residual / tilt vs chosen: {models})" if models else "")
        )

    def to_calibration(self, T_marker_tip: Array | None = None) -> Any:
        """This registration as a :class:`hp6glue.calibrate.Calibration`, to reuse for later demonstrations in
        the same cell (its uncertainty travels with it)."""
        from .calibrate import Calibration

        return Calibration(
            T_marker_tip=T_marker_tip,
            T_work_source=np.asarray(self.T_work_source),
            registration={"from": "demonstration", **self.summary()},
            notes=[self.describe()],
        )


def _rotvec_matrix(w: Array) -> Array:
    """Rodrigues: one rotation vector (3,) -> (3, 3) (small and fast: no SciPy object per call)."""
    a = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(a) / a * K + (1.0 - math.cos(a)) / (a * a) * (K @ K)


def _matrix_rotvec(R: Array) -> Array:
    """One rotation matrix -> rotation vector (3,), robust near 0 and pi."""
    c = max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))
    a = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if a < 1e-6:
        return 0.5 * v
    if a > math.pi - 1e-4:
        return Rotation.from_matrix(R).as_rotvec()
    return a / (2.0 * math.sin(a)) * v


def _moving_subsample(t: Array, p: Array, spacing: float, max_samples: int) -> NDArray[np.intp]:
    """Indices of samples spaced by travelled distance (so pauses do not dominate), at most max_samples."""
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    step = np.minimum(step, 0.05)  # a jump (dropout, glitch) does not count as travel
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    total = travelled[-1]
    if total <= 0:
        return np.arange(0, len(t), max(1, len(t) // max_samples))
    n = int(min(max_samples, max(50, total / spacing)))
    marks = np.linspace(0.0, total, n)
    idx = np.searchsorted(travelled, marks).clip(0, len(t) - 1)
    return np.unique(idx)


def _path_cloud(paths: Sequence[DensePath], step: float, standoff: float = 0.0) -> tuple[Array, Array]:
    pts, tans = [], []
    for dp in paths:
        k = max(1, round(step / max(np.median(np.diff(dp.s)), 1e-6)))
        pts.append(dp.points[::k] + standoff * dp.normals[::k])
        tans.append(dp.tangents[::k])
    return np.vstack(pts), np.vstack(tans)


def _pca_frame(x: Array) -> tuple[Array, Array]:
    c = x.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((x - c).T))
    E = vecs[:, ::-1]  # largest first
    if np.linalg.det(E) < 0:
        E[:, 2] *= -1
    return c, E


def _initial_candidates(p_src: Array, cloud: Array) -> list[Array]:
    """Candidate ``T_source_work`` from principal axes, every sign choice and yaw steps about the normal."""
    cs, Es = _pca_frame(p_src)
    cw, Ew = _pca_frame(cloud)
    out = []
    for flip in (1.0, -1.0):
        for yaw in np.deg2rad(np.arange(0.0, 360.0, 45.0)):
            c, s = math.cos(yaw), math.sin(yaw)
            Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            F = np.diag([1.0, flip, flip])
            R = Es @ Rz @ F @ Ew.T
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = cs - R @ cw
            out.append(T)
    return out


def _skew(v: Array) -> Array:
    """Cross-product matrices of (N, 3) vectors: (N, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], 1),
            np.stack([v[:, 2], z, -v[:, 0]], 1),
            np.stack([-v[:, 1], v[:, 0], z], 1),
        ],
        1,
    )


class _Aligner:
    """Robust point-to-curve alignment of source-frame samples to the work-frame path (z discounted).

    Gauss-Newton ICP with Huber weights (IRLS) and an analytic Jacobian. Parameters ``x = (rotvec, t, k)``
    of ``T_source_work`` and the z-bias coefficients ``k`` of the basis (``basis`` (N, Q), or the powers of
    ``distance``). ``prior``: a function ``x -> (r (6,), G (6, 6))`` of a Gaussian prior on the pose, whitened
    (cost ``|r|**2 / 2``).
    """

    def __init__(
        self,
        p_src: Array,
        cloud: Array,
        cloud_t: Array,
        z_weight: float,
        bias_powers: Sequence[int],
        f_scale: float,
        bias_prior: float,
        distance: Array | None = None,
        basis: Array | None = None,
        prior: Any = None,
    ) -> None:
        self.p = p_src
        self.d = np.linalg.norm(p_src, axis=1) if distance is None else distance
        self.cloud = cloud
        self.cloud_t = cloud_t
        self.tree = cKDTree(cloud)
        self.z_weight = z_weight
        self.powers = tuple(bias_powers)
        self.f_scale = f_scale
        self.bias_prior = bias_prior
        self.prior = prior
        if basis is not None:
            self.D = np.asarray(basis, dtype=np.float64).reshape(len(p_src), -1)
        elif self.powers:
            self.D = np.stack([self.d**k for k in self.powers], axis=1)
        else:
            self.D = np.zeros((len(self.d), 0))

    def unpack(self, x: Array) -> tuple[Array, Array, Array]:
        return _rotvec_matrix(x[:3]), x[3:6], x[6:]

    def corrected(self, bias: Array) -> Array:
        q = self.p.copy()
        q[:, 2] -= self.D @ bias
        return q

    def linearize(self, x: Array) -> tuple[Array, Array, Array, float]:
        """Residuals (N, 3), their Jacobian (N, 3, 6 + Q), the Huber weights (N,) and the robust cost at x."""
        R, t, bias = self.unpack(x)
        q = self.corrected(bias)
        _, i = self.tree.query((q - t) @ R)
        c, tau = self.cloud[i], self.cloud_t[i]
        Rc = c @ R.T
        tr = tau @ R.T
        P = np.eye(3)[None] - tr[:, :, None] * tr[:, None, :]
        P[:, 2, :] *= self.z_weight
        e = np.einsum("nij,nj->ni", P, q - Rc - t)
        nb = len(bias)
        J = np.empty((len(q), 3, 6 + nb))
        J[:, :, :3] = P @ _skew(Rc)
        J[:, :, 3:6] = -P
        if nb:
            J[:, :, 6:] = -P[:, :, 2:3] * self.D[:, None, :]
        norm = np.linalg.norm(e, axis=1)
        f = self.f_scale
        w = np.where(norm <= f, 1.0, f / np.maximum(norm, 1e-300))
        cost = float(np.sum(np.where(norm <= f, 0.5 * norm**2, f * norm - 0.5 * f * f)))
        return e, J, w, cost

    def normal_equations(self, x: Array) -> tuple[Array, Array, float]:
        """Gauss-Newton ``H``, gradient ``g`` (with the priors) and the robust data cost at x."""
        e, J, w, cost = self.linearize(x)
        nb = J.shape[2] - 6
        Jw = J * w[:, None, None]
        H = np.einsum("nki,nkj->ij", Jw, J)
        g = np.einsum("nki,nk->i", Jw, e)
        if nb:
            H[6:, 6:] += self.bias_prior * np.eye(nb)
            g[6:] += self.bias_prior * x[6:]
        if self.prior is not None:
            r, G = self.prior(x)
            H[:6, :6] += G.T @ G
            g[:6] += G.T @ r
        return H, g, cost

    def step(self, x: Array) -> tuple[Array, float]:
        """One re-association and Gauss-Newton step; returns the new x and the robust cost before it."""
        H, g, cost = self.normal_equations(x)
        n = len(x)
        H[np.diag_indices(n)] *= 1.0 + 1e-9
        delta = -np.linalg.solve(H + 1e-12 * np.eye(n), g)
        R, t, bias = self.unpack(x)
        R_new = _rotvec_matrix(delta[:3]) @ R
        x_new = np.concatenate([_matrix_rotvec(R_new), t + delta[3:6], bias + delta[6:]])
        return x_new, cost

    def solve(self, x0: Array, iterations: int) -> tuple[Array, float]:
        x = x0.copy()
        cost = math.inf
        for _ in range(iterations * 4):
            x_new, cost = self.step(x)
            moved = np.linalg.norm(x_new[:3] - x[:3]) + np.linalg.norm(x_new[3:6] - x[3:6])
            x = x_new
            if moved < 1e-7:
                break
        return x, cost


def _x_from_T(T_source_work: Array, n_bias: int) -> Array:
    return np.concatenate(
        [Rotation.from_matrix(T_source_work[:3, :3]).as_rotvec(), T_source_work[:3, 3], np.zeros(n_bias)]
    )


def register_demonstration(
    t: Array,
    p_source: Array,
    paths: Sequence[DensePath],
    *,
    T_work_source_init: Array | None = None,
    z_weight: float = 0.5,
    bias_powers: Sequence[int] = (2,),
    max_samples: int = 3000,
    inlier_distance: float = 0.015,
    max_residual_xy: float = 0.010,
    min_coverage: float = 0.8,
    standoff: float = 0.0,
    p_sensor: Array | None = None,
    bias_saturation: Sequence[float] = (math.inf, 1.2, 1.0, 0.8),
    z_models: Sequence[str] = Z_MODELS,
    prior_T_work_source: Array | None = None,
    prior_covariance: Array | None = None,
    axis_tol: float = math.radians(0.5),
    unmodelled_xy: float = 0.003,
) -> Registration:
    """Estimate ``T_work_source`` from the tip trajectory alone (automatic registration), with its uncertainty.

    The model is ``p_source = T_source_work @ c + e_z * b(|p_source|)``: the tip lies on the CAD path
    ``c`` (with the worker's lateral wander as noise), and the tracker adds a smooth bias ``b`` along its
    z axis that grows with the source-sensor distance (``b(d) = sum c_k d**k``, no constant term: the error
    vanishes at the source). The pose and the bias are found by iteratively re-associated point-to-curve
    least squares with a soft-L1 loss; the z residual is weighted by ``z_weight`` (the tracker's z is
    trusted far less than its x/y).

    Parameters
    ----------
    t : ndarray (N,)
        Sample times (s).
    p_source : ndarray (N, 3)
        Tip positions in the source frame (m).
    paths : sequence of DensePath
        The bead paths in the work frame.
    T_work_source_init : ndarray (4, 4), optional
        An initial guess (e.g. from the cell's nominal source pose); a global search otherwise.
    z_weight : float
        Weight of the source-z residual relative to x/y.
    bias_powers : sequence of int
        ``(2,)``: the z models below; ``()``: no z-bias model at all (``"none"``).
    max_samples : int
        Samples used (spread evenly over the travelled distance).
    inlier_distance : float
        Lateral distance (m) within which a sample counts as following the path.
    max_residual_xy : float
        Largest accepted RMS lateral residual (m) of the inliers.
    min_coverage : float
        Smallest accepted fraction of the path covered by inliers.
    standoff : float
        Height (m) of the nozzle tip above the bead line while gluing.
    p_sensor : ndarray (N, 3), optional
        Sensor (marker) positions in the source frame: the z error grows with their distance from the
        source (default: the tip positions).
    bias_saturation : sequence of float
        Candidate distances (m) beyond which the z bias stops growing (``inf``: never); the best fit wins.
    z_models : sequence of str
        The z-error shapes compared (:data:`Z_MODELS`): the medoid of their poses is used; the tilt between
        it and the others is part of the reported uncertainty. A tilt of the source about an
        axis in the glass plane and a z error that varies across the glass look alike, so the tilt is only as
        well known as the z error's shape.
    prior_T_work_source, prior_covariance : ndarray (4, 4) and (6, 6), optional
        A Gaussian prior on the pose, e.g. from a tracker field calibration: ``T_work_source = exp(xi) T``
        with ``xi`` (work-frame rotation vector rad, translation m) of that covariance. The registration then
        only refines within it, and its covariance includes it.
    axis_tol : float
        Bound (rad) on how far the registration's uncertainty may tilt the nozzle axis before it is flagged
        (:attr:`Registration.flagged`).
    unmodelled_xy : float
        Standard deviation (m) of the tracker's x/y distortion averaged over the glass, which no fit can tell
        from a shifted source (a model: issue 14's fields reach 5 mm); part of the translation uncertainty.

    Raises
    ------
    ValidationError
        When the demonstration does not follow the path (residual, inliers or coverage out of bounds).
    """
    if tuple(bias_powers) not in ((), (2,)):
        raise ValueError(
            f"bias_powers must be (2,) or (), got {tuple(bias_powers)}: use z_models for other shapes"
        )
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(p_source, dtype=np.float64)
    ps = p if p_sensor is None else np.asarray(p_sensor, dtype=np.float64)
    ok = np.isfinite(p).all(axis=1) & np.isfinite(ps).all(axis=1)
    t, p, ps = t[ok], p[ok], ps[ok]
    dist = np.linalg.norm(ps, axis=1)
    if len(p) < 20:
        raise ValidationError(f"registration: only {len(p)} valid samples in the demonstration")
    cloud, cloud_t = _path_cloud(paths, 0.002, standoff)
    idx = _moving_subsample(t, p, 0.001, max_samples)
    nb = len(tuple(bias_powers))
    rigid = _Aligner(p[idx], cloud, cloud_t, 0.3, (), f_scale=0.01, bias_prior=0.0)
    # Global search: a rigid fit (no bias) from each principal-axes candidate (and the initial guess, when
    # given: a nominal source pose may be wrong) on a small subsample.
    coarse_idx = idx[:: max(1, len(idx) // 200)]
    coarse = _Aligner(p[coarse_idx], cloud, cloud_t, 0.3, (), f_scale=0.02, bias_prior=0.0)
    guesses = _initial_candidates(p[idx], cloud)
    if T_work_source_init is not None:
        guesses.insert(0, np.linalg.inv(T_work_source_init))
    found = sorted((coarse.solve(_x_from_T(T0, 0), iterations=3)[::-1] for T0 in guesses), key=lambda r: r[0])
    starts: list[Array] = []
    for cost, x in found:
        if cost > 2.0 * found[0][0] + 1e-12:
            break
        if all(
            (Rotation.from_rotvec(x[:3]).inv() * Rotation.from_rotvec(y[:3])).magnitude() > 0.2
            for y in starts
        ):
            starts.append(x)
    # Refine each start rigidly with a moderate z weight; keep the best (with a symmetry tie-break).
    refined = []
    for x0 in starts[:3]:
        x, cost = rigid.solve(x0, iterations=8)
        refined.append((cost, x))
    refined.sort(key=lambda r: r[0])
    # A symmetric outline fits equally well after a half turn: among near-equal fits, take the one where
    # the demonstration starts nearest the path's start (the bead start the CAD stage chose).
    near = [r for r in refined if r[0] <= 1.2 * refined[0][0] + 1e-12]
    if len(near) > 1:
        near.sort(key=lambda r: _start_distance(rigid, r[1], p[idx], paths))
    x = np.concatenate([near[0][1], np.zeros(nb)])
    # Then with the z-bias model and the small z weight, on the samples that lie on the path (the approach
    # and lead-out above the glass would pull the height): trimmed, twice. The bias may saturate with the
    # distance (the paper: "reaching 60 mm"): each saturation distance is fitted, the best robust fit on a
    # common set of samples wins.
    everything = slice(None)

    def aligner(samples, distance: Array, bias_prior: float = 1e-6) -> _Aligner:
        """The z-bias aligner on the selected samples, with the sensor distances ``distance`` (saturated)."""
        return _Aligner(
            p[idx][samples],
            cloud,
            cloud_t,
            z_weight,
            bias_powers,
            f_scale=0.005,
            bias_prior=bias_prior,
            distance=distance[idx][samples],
        )

    x_rigid = x
    best: tuple[float, Array, float] | None = None
    common: NDArray[np.bool_] | None = None
    x_first = x_rigid
    for sat in bias_saturation:
        d_sat = np.minimum(dist, sat)
        if common is None:
            al = aligner(everything, d_sat)
            xs = x_rigid
            inl = np.ones(len(idx), bool)
            for _ in range(2):
                R, tr, bias = al.unpack(xs)
                pw = (al.corrected(bias) - tr) @ R
                _, _, lat, hgt = _lateral(paths, pw)
                h0 = np.median(hgt)
                mad = 1.4826 * np.median(np.abs(hgt - h0)) + 1e-4
                inl = (np.abs(lat) < inlier_distance) & (np.abs(hgt - h0) < max(3 * mad, 0.005))
                if inl.sum() < 20:
                    break
                sub = aligner(inl, d_sat)
                xs, _ = sub.solve(xs, iterations=10)
            common = inl
            x_first = xs
        else:
            # the other saturation distances: on the same trimmed samples, from the first fit
            sub = aligner(common, d_sat)
            xs, _ = sub.solve(x_first, iterations=6)
        judge = aligner(common, d_sat, bias_prior=0.0)
        score = judge.step(xs)[1]
        if best is None or score < best[0]:
            best = (score, xs, float(sat))
    assert best is not None and common is not None
    saturation = best[2]
    if len(p[idx][common]) < 6:  # nothing left near the path: refuse, rather than fit an empty set
        raise ValidationError(
            f"the demonstration does not follow the bead path: {len(p[idx][common])} of {len(idx)} samples "
            "lie near it after the rigid fit"
        )
    # No single shape of the z error is assumed: each model of z_models is fitted on the trimmed samples. Their
    # fits differ too little to choose among them (the hand's wander dominates the residual), so the pose is
    # the medoid of theirs (robust to one shape that trades z for tilt) and how far the others tilt it is part
    # of its uncertainty.
    if not tuple(bias_powers):
        z_models = ("none",)  # no bias model, as asked
    prior_fn = _pose_prior(prior_T_work_source, prior_covariance)
    fits = []
    for name in z_models:
        basis = z_basis(name, ps, saturation)
        al = _Aligner(p[idx][common], cloud, cloud_t, z_weight, (), 0.005, 1e-6, basis=basis[idx][common],
                      prior=prior_fn)  # fmt: skip
        x0 = np.concatenate([best[1][:6], np.zeros(basis.shape[1])])
        xm, _ = al.solve(x0, iterations=6)
        e = al.linearize(xm)[0]
        rms = float(np.sqrt(np.mean(np.minimum(np.sum(e**2, axis=1), (3 * al.f_scale) ** 2))))
        fits.append((name, xm, al, rms, basis))
    T_fits = [_T_ws_of(f[1]) for f in fits]
    spread = [sum(np.linalg.norm(_xi(Ta, Tb)[:3]) for Tb in T_fits) for Ta in T_fits]
    name, x, al, _, basis = fits[int(np.argmin(spread))]
    R, tr, bias = al.unpack(x)
    T_sw = np.eye(4)
    T_sw[:3, :3] = R
    T_sw[:3, 3] = tr
    T_ws = np.linalg.inv(T_sw)
    cov = _pose_covariance(al, x)
    reg = Registration(
        T_ws,
        "automatic",
        z_model=name,
        z_coefficients=tuple(map(float, bias)),
        z_bias_saturation=saturation,
        samples=len(idx),
        axis_tol=axis_tol,
    )
    reg = _with_uncertainty(reg, cov, [(f[0], _T_ws_of(f[1]), f[3]) for f in fits], unmodelled_xy)
    return _score_registration(
        reg, p, paths, inlier_distance, max_residual_xy, min_coverage, check=True, p_sensor=ps
    )


def _T_ws_of(x: Array) -> Array:
    T_sw = np.eye(4)
    T_sw[:3, :3] = _rotvec_matrix(x[:3])
    T_sw[:3, 3] = x[3:6]
    return np.linalg.inv(T_sw)


def _xi(T_ws: Array, T_ref: Array) -> Array:
    """``xi`` (6,) with ``T_ws = exp(xi) T_ref`` to first order: work-frame rotation vector, translation."""
    return np.concatenate([_matrix_rotvec(T_ws[:3, :3] @ T_ref[:3, :3].T), T_ws[:3, 3] - T_ref[:3, 3]])


def _perturbed(x: Array, d: Array) -> Array:
    """x moved by the aligner's step ``d`` (6,): rotation ``exp(d[:3]) R``, translation ``t + d[3:]``."""
    return np.concatenate([_matrix_rotvec(_rotvec_matrix(d[:3]) @ _rotvec_matrix(x[:3])), x[3:6] + d[3:6]])


def _xi_jacobian(x: Array) -> Array:
    """d xi / d step (6, 6) at x: how the aligner's step (:meth:`_Aligner.step`) moves ``xi``, by central
    differences."""
    T0 = _T_ws_of(x)
    G = np.empty((6, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1e-6
        G[:, k] = (_xi(_T_ws_of(_perturbed(x, d)), T0) - _xi(_T_ws_of(_perturbed(x, -d)), T0)) / 2e-6
    return G


def _pose_prior(T_work_source: Array | None, covariance: Array | None) -> Any:
    """The whitened Gaussian prior ``x -> (r, G)`` on the pose (None without one)."""
    if T_work_source is None:
        return None
    if covariance is None:
        raise ValueError("a registration prior needs its covariance (6, 6)")
    T0 = np.asarray(T_work_source, dtype=np.float64)
    C = np.asarray(covariance, dtype=np.float64)
    if C.shape != (6, 6):
        raise InputError(
            f"registration prior: expected a (6, 6) covariance, got {C.shape}", field="covariance"
        )
    L = np.linalg.cholesky(np.linalg.inv(C))  # inv(C) = L L^T: whitened residual L^T xi

    def prior(x: Array) -> tuple[Array, Array]:
        return L.T @ _xi(_T_ws_of(x), T0), L.T @ _xi_jacobian(x)

    return prior


def _pose_covariance(al: _Aligner, x: Array, blocks: int = 20) -> Array:
    """Covariance (6, 6) of ``xi`` (work frame) at the solution: the cluster-robust sandwich ``H^-1 M H^-1``
    with the scores summed over ``blocks`` contiguous stretches (the hand's wander and the field's misfit are
    correlated along the path, so samples are not independent), the prior's information added."""
    e, J, w, _ = al.linearize(x)
    n, m = len(e), J.shape[2]
    Jw = J * w[:, None, None]
    H = np.einsum("nki,nkj->ij", Jw, J)
    if m > 6:
        H[6:, 6:] += al.bias_prior * np.eye(m - 6)
    score = np.einsum("nki,nk->ni", Jw, e)
    edges = np.linspace(0, n, blocks + 1).astype(int)
    S = np.stack([score[a:b].sum(axis=0) for a, b in itertools.pairwise(edges)])
    S -= S.mean(axis=0)
    M = S.T @ S * blocks / max(blocks - 1, 1)
    Hi = np.linalg.pinv(H)
    C = (Hi @ M @ Hi)[:6, :6]
    G = _xi_jacobian(x)
    C = G @ C @ G.T
    if al.prior is not None:
        Gp = al.prior(x)[1] @ np.linalg.inv(G)  # whitened prior Jacobian in xi
        C = np.linalg.inv(np.linalg.inv(C + 1e-18 * np.eye(6)) + Gp.T @ Gp)
    return 0.5 * (C + C.T)


def _with_uncertainty(
    reg: Registration, cov: Array, models: Sequence[tuple[str, Array, float]], unmodelled_xy: float
) -> Registration:
    """The registration with its covariance, weak direction, the z models' spread and the axis uncertainty."""
    T = reg.T_work_source
    Cr = cov[:3, :3]
    _vals, vecs = np.linalg.eigh(Cr)
    weak = vecs[:, -1] * (1.0 if vecs[2, -1] >= 0 else -1.0)
    sig_plane = math.sqrt(max(float(np.linalg.eigvalsh(Cr[:2, :2])[-1]), 0.0))
    rows, spread, shift = [], 0.0, 0.0
    for name, T_m, resid in models:
        xi = _xi(T_m, T)
        tilt = float(np.linalg.norm(xi[:2]))
        sign = 1.0 if float(xi[:2] @ weak[:2]) >= 0 else -1.0
        rows.append({"name": name, "residual_mm": resid * 1e3, "tilt_deg": sign * math.degrees(tilt),
                     "shift_mm": float(np.linalg.norm(xi[3:])) * 1e3})  # fmt: skip
        spread, shift = max(spread, tilt), max(shift, float(np.linalg.norm(xi[3:])))
    sig_t = math.sqrt(max(float(np.trace(cov[3:, 3:])), 0.0))
    return dataclasses.replace(
        reg,
        covariance=cov,
        weak_direction=weak,
        axis_uncertainty=math.hypot(sig_plane, spread),
        translation_uncertainty=math.sqrt(sig_t**2 + shift**2 + unmodelled_xy**2),
        z_models=tuple(rows),
    )


def _bias_for_calibration(
    T_work_source: Array,
    p_source: Array,
    paths: Sequence[DensePath],
    standoff: float,
    bias_powers: Sequence[int] = (2,),
    p_sensor: Array | None = None,
    z_models: Sequence[str] = Z_MODELS,
) -> Registration:
    """The tracker's z-bias model with the pose fixed by a calibration (robust linear least squares).

    The pose is not changed; the bias only serves to tell the approach above the glass from the bead, so each
    model of ``z_models`` is fitted and the one with the smallest robust residual is kept (``bias_powers=()``:
    none).
    """
    idx = _moving_subsample(np.arange(len(p_source), dtype=float), p_source, 0.001, 5000)
    p = p_source[idx]
    T_sw = np.linalg.inv(T_work_source)
    ps = p if p_sensor is None else p_sensor[idx]
    best: tuple[float, str, Array] = (math.inf, "none", np.zeros(0))
    for name in z_models if tuple(bias_powers) else ("none",):
        D = z_basis(name, ps)
        bias = np.zeros(D.shape[1])
        cost = math.inf
        for _ in range(3):
            q = p.copy()
            q[:, 2] -= D @ bias
            pw = q @ T_work_source[:3, :3].T + T_work_source[:3, 3]
            bead, s, lat, _ = _lateral(paths, pw)
            c = np.empty_like(pw)
            for b, dp in enumerate(paths):
                m = bead == b
                if m.any():
                    cc, _, nn = dp.at(s[m])
                    c[m] = cc + standoff * nn
            dz = p[:, 2] - (c @ T_sw[:3, :3].T + T_sw[:3, 3])[:, 2]
            inl = np.abs(lat) < 0.015
            if inl.sum() < 20:
                break
            r = dz[inl] - D[inl] @ bias
            cost = float(np.mean(np.minimum(np.abs(r), 0.01)))
            if not D.shape[1]:
                break
            w = 1.0 / np.maximum(
                np.abs(r - np.median(r)), 0.005
            )  # IRLS toward L1: the approach is an outlier
            bias = np.linalg.lstsq(D[inl] * w[:, None], dz[inl] * w, rcond=None)[0]
        if cost < best[0]:
            best = (cost, name, bias)
    return Registration(
        T_work_source,
        "calibration",
        z_model=best[1],
        z_coefficients=tuple(map(float, best[2])),
        samples=len(idx),
    )


def _start_distance(al: _Aligner, x: Array, p_src: Array, paths: Sequence[DensePath]) -> float:
    """Arclength distance (m) from the first on-path sample of the demonstration to its bead's start."""
    R, t, bias = al.unpack(x)
    pw = (al.corrected(bias) - t) @ R
    bead, s, lat, _ = _lateral(paths, pw)
    on = np.flatnonzero(np.abs(lat) < 0.015)
    if not len(on):
        return math.inf
    dp = paths[int(bead[on[0]])]
    s0 = float(s[on[0]])
    return min(s0, dp.length - s0)


def _lateral(paths: Sequence[DensePath], p_work: Array) -> tuple[Array, Array, Array, Array]:
    """Nearest bead, arclength, lateral (across, in the surface) and height offsets of work-frame points.

    The nearest point is searched in the work x/y (the tracker's height is the least trusted coordinate).
    """
    offs = np.cumsum([0] + [len(dp.s) for dp in paths])
    allp = np.vstack([dp.points for dp in paths])
    tree = cKDTree(allp[:, :2])
    _, k = tree.query(p_work[:, :2])
    bead = np.searchsorted(offs, k, side="right") - 1
    s = np.empty(len(k))
    lat = np.empty(len(k))
    hgt = np.empty(len(k))
    for b, dp in enumerate(paths):
        m = bead == b
        if not m.any():
            continue
        kk = k[m] - offs[b]
        d = p_work[m] - dp.points[kk]
        along = np.sum(d * dp.tangents[kk], axis=1)
        sb = dp.s[kk] + along
        sb = np.mod(sb, dp.length) if dp.closed else np.clip(sb, 0.0, dp.length)
        c, tt, nn = dp.at(sb)
        d = p_work[m] - c
        side = np.cross(nn, tt)
        s[m] = sb
        lat[m] = np.sum(d * side, axis=1)
        hgt[m] = np.sum(d * nn, axis=1)
    return bead, s, lat, hgt


def _score_registration(
    reg: Registration,
    p_source: Array,
    paths: Sequence[DensePath],
    inlier_distance: float,
    max_residual_xy: float,
    min_coverage: float,
    check: bool,
    p_sensor: Array | None = None,
) -> Registration:
    idx = _moving_subsample(np.arange(len(p_source), dtype=float), p_source, 0.001, 20000)
    pw = reg.tip_in_work(p_source[idx], None if p_sensor is None else p_sensor[idx])
    bead, s, lat, hgt = _lateral(paths, pw)
    inl = np.abs(lat) < inlier_distance
    frac = float(inl.mean()) if len(inl) else 0.0
    cov_total, len_total = 0.0, 0.0
    for b, dp in enumerate(paths):
        bins = np.zeros(max(1, int(dp.length / 0.005)), bool)
        sb = s[inl & (bead == b)]
        bins[np.clip((sb / dp.length * len(bins)).astype(int), 0, len(bins) - 1)] = True
        cov_total += bins.mean() * dp.length
        len_total += dp.length
    coverage = cov_total / len_total
    rms_xy = float(np.sqrt(np.mean(lat[inl] ** 2))) if inl.any() else math.inf
    rms_z = float(np.sqrt(np.mean(hgt[inl] ** 2))) if inl.any() else math.inf
    out = dataclasses.replace(
        reg, residual_xy_rms=rms_xy, residual_z_rms=rms_z, inlier_fraction=frac, coverage=coverage
    )
    if check and (rms_xy > max_residual_xy or coverage < min_coverage):
        raise ValidationError(
            f"the demonstration does not follow the bead path: after {reg.method} registration the lateral "
            f"residual is {rms_xy * 1e3:.1f} mm RMS (limit {max_residual_xy * 1e3:.1f} mm), "
            f"{frac * 100:.0f} % of the moving samples lie within {inlier_distance * 1e3:.0f} mm of the path, "
            f"and they cover {coverage * 100:.0f} % of its length (at least {min_coverage * 100:.0f} % needed)"
        )
    return out


# ---- association -----------------------------------------------------------------------------------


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
    out = []
    dt_med = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    for b, dp in enumerate(paths):
        m = on & (bead == b)
        if m.sum() < 10:
            continue
        # longest run of on-path samples, tolerating gaps shorter than 0.25 s
        idx = np.flatnonzero(m)
        breaks = np.flatnonzero(np.diff(t[idx]) > max(0.25, 5 * dt_med))
        starts = np.concatenate([[0], breaks + 1])
        ends = np.concatenate([breaks, [len(idx) - 1]])
        k = int(np.argmax(t[idx[ends]] - t[idx[starts]]))
        run = idx[starts[k] : ends[k] + 1]
        sr = s[run]
        if dp.closed:
            sr = np.unwrap(sr, period=dp.length)
        sr = median_filter(sr, size=5, mode="nearest")
        rate = _robust_rate(t[run], sr, rate_window)
        reversed_ = bool(np.sum(rate * np.gradient(t[run])) < 0)
        if reversed_:
            sr = dp.length - sr if not dp.closed else -sr
            rate = -rate
        s_raw = sr.copy()
        sr = np.maximum.accumulate(sr)
        moving = rate > min_speed
        if not moving.any():
            continue
        # The bead spans the stretches of motion along the path (stops shorter than 0.2 s merged) that
        # advance at least 4 * min_travel: noise in a pause, or the lift of the lead-in and lead-out, moves
        # the projected arclength a little and briefly, never that far.
        tr_ = t[run]
        mv = np.flatnonzero(moving)
        gaps = np.flatnonzero(np.diff(tr_[mv]) > 0.2)
        a_idx = mv[np.concatenate([[0], gaps + 1])]
        z_idx = mv[np.concatenate([gaps, [len(mv) - 1]])]
        adv = sr[z_idx] - sr[a_idx]
        big = np.flatnonzero(adv >= 4 * min_travel)
        if not len(big):
            continue
        # from the first to the last stretch that really advances; stops between them are pauses
        first, last = int(a_idx[big[0]]), int(z_idx[big[-1]])
        sel = run[first : last + 1]
        ss = sr[first : last + 1]
        ss_raw = s_raw[first : last + 1]
        if dp.closed:
            # start within [-10 mm, L - 10 mm): a worker starting "at" the path start may be just before it
            shift = math.floor((ss[0] + 0.01) / dp.length) * dp.length
            ss, ss_raw = ss - shift, ss_raw - shift
        # pauses inside the bead: stretches of >= 0.3 s below the speed threshold
        pauses = []
        still = ~moving[first : last + 1]
        if still.any():
            d = np.diff(np.concatenate([[0], still.astype(int), [0]]))
            for a, z in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True):
                if t[sel[z]] - t[sel[a]] >= 0.3:
                    pauses.append((float(t[sel[a]]), float(t[sel[z]])))
        out.append(
            BeadAssociation(
                b,
                reversed_,
                sel,
                ss,
                float(t[sel[0]]),
                float(t[sel[-1]]),
                float(ss[0]),
                float(ss[-1]),
                tuple(pauses),
                ss_raw,
            )
        )
    out.sort(key=lambda a: a.t_start)
    return out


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
        out.append(
            dataclasses.replace(
                a,
                sample_index=sel,
                s=ss,
                t_start=float(t[sel[0]]),
                t_end=float(t[sel[-1]]),
                s_start=float(ss[0]),
                s_end=float(ss[-1]),
                pauses=tuple(p for p in a.pauses if p[1] > t[sel[0]] and p[0] < t[sel[-1]]),
                s_raw=None if a.s_raw is None else a.s_raw[m],
            )
        )
    return out


def _bspline_basis(t: Array, t0: float, spacing: float, n: int) -> tuple[NDArray[np.intp], Array]:
    """Uniform cubic B-spline basis on knots ``t0 + k * spacing`` (k = -1 .. n - 2): for each time, the first of
    its 4 non-zero basis functions (N,) and their values (N, 4). Times outside are clamped."""
    x = np.clip((np.asarray(t, dtype=np.float64) - t0) / spacing, 0.0, n - 3 - 1e-9)
    k = np.floor(x).astype(np.intp)
    u = x - k
    B = np.stack(
        [(1 - u) ** 3 / 6, (3 * u**3 - 6 * u**2 + 4) / 6, (-3 * u**3 + 3 * u**2 + 3 * u + 1) / 6, u**3 / 6],
        axis=1,
    )
    return k, B


@dataclass(frozen=True)
class TiltEstimate:
    """The tracker's slow orientation error seen through the tip's height above the glass, over one bead.

    Attributes
    ----------
    t0, spacing : float
        First knot time and knot spacing (s) of the cubic B-spline.
    coefficients : ndarray (K, 3)
        Spline coefficients of the error rotation vector (rad, work frame): ``R_measured = exp(e(t)) R_true``.
    offset : float
        Constant height (m) fitted with it and not attributed to the tracker's tilt (a stand-off or tip length
        not as configured).
    residual_rms : float
        RMS (m) of the height left after the model, over the ``bin_time`` means the fit used.
    explained_rms : float
        RMS (m) over the same means of the height the model attributes to the orientation error.
    samples : int
        Samples the fit used (before binning).
    """

    t0: float
    spacing: float
    coefficients: Array
    offset: float
    residual_rms: float
    explained_rms: float
    samples: int

    def at(self, t: Array) -> Array:
        """Error rotation vectors (N, 3), rad, work frame, at times (N,) s (held beyond the fitted span)."""
        k, B = _bspline_basis(t, self.t0, self.spacing, len(self.coefficients))
        return np.einsum("nj,njc->nc", B, self.coefficients[k[:, None] + np.arange(4)])


def estimate_tilt_error(
    t: Array,
    height: Array,
    lever_x_normal: Array,
    *,
    spacing: float = 2.0,
    prior: float = math.radians(1.0),
    noise: float = 0.001,
    iterations: int = 3,
    bin_time: float = 0.25,
    nuisance: Array | None = None,
) -> TiltEstimate:
    """Fit the tracker's slow orientation error to the nozzle tip's height above the glass (one bead).

    The worker's nozzle rides at a steady height over the bead line, so what the measured tip height does
    beyond that comes mostly from the tracker: an orientation error ``e`` swings the tip about the sensor by
    ``e x r`` (``r`` the sensor-to-tip lever), i.e. a height ``e . (r x n)``. Each sample sees only the
    component of ``e`` along ``r x n``; as the gun turns with the path that direction turns too, so over the
    corners of a bead a smooth ``e(t)`` is seen in more than one direction of the glass plane, but never about
    the normal. Fitted: ``height = offset + e(t) . (r x n)``, ``e`` a cubic B-spline in time with a ridge and a
    second-difference penalty, both scaled by ``prior``; the offset and the ``nuisance`` terms are free.

    Parameters
    ----------
    t : ndarray (N,)
        Sample times (s), increasing.
    height : ndarray (N,)
        Measured tip height above the bead line minus the worker's stand-off (m).
    lever_x_normal : ndarray (N, 3)
        ``r x n`` per sample: lever (m, work frame) crossed with the unit surface normal.
    spacing : float
        Knot spacing of the error's cubic B-spline (s): the shortest time scale the error is allowed to have.
    prior : float
        Scale (rad) of the error per component: the ridge on the spline coefficients and on their second
        differences is ``1 / prior**2`` each, so where the data say little the error stays well inside it.
    noise : float
        RMS (m) of what else moves the tip's height (the hand, the z-error model's residual), per
        ``bin_time`` mean: with ``prior`` it sets the balance of data and prior, and the Huber threshold
        (2 noise, IRLS) against outliers.
    iterations : int
        IRLS passes.
    bin_time : float
        The samples are averaged over bins this long (s) and each bin counts as one observation.
    nuisance : ndarray (N, Q), optional
        Other height terms fitted freely and not attributed to the tracker, e.g. the z-error model's own
        basis (a misfit of that model is then not read as tilt).

    Returns
    -------
    TiltEstimate
    """
    t = np.asarray(t, dtype=np.float64)
    h = np.asarray(height, dtype=np.float64)
    J = np.asarray(lever_x_normal, dtype=np.float64)
    n_samples = len(t)
    # What else moves the height (the hand, the z model) is correlated over a fraction of a second, not white:
    # one observation per bin, so many samples of one slow wobble do not outvote the prior.
    b = np.floor((t - t[0]) / bin_time).astype(np.intp)
    cnt = np.bincount(b)
    ok = cnt > 0
    t = (np.bincount(b, t) / np.maximum(cnt, 1))[ok]
    h = (np.bincount(b, h) / np.maximum(cnt, 1))[ok]
    J = np.stack([np.bincount(b, J[:, c]) / np.maximum(cnt, 1) for c in range(3)], axis=1)[ok]
    Z = np.ones((n_samples, 1)) if nuisance is None else np.column_stack([np.ones(n_samples), nuisance])
    Z = np.stack([np.bincount(b, Z[:, c]) / np.maximum(cnt, 1) for c in range(Z.shape[1])], axis=1)[ok]
    nz = Z.shape[1]
    t0 = float(t[0]) - spacing
    n = math.ceil((float(t[-1]) - t0) / spacing) + 3
    k, B = _bspline_basis(t, t0, spacing, n)
    m = 3 * n + nz  # spline coefficients, then the offset and the nuisance terms
    cols = np.concatenate([((k[:, None] + np.arange(4))[:, :, None] * 3 + np.arange(3)).reshape(len(t), 12),
                           np.broadcast_to(3 * n + np.arange(nz), (len(t), nz))], axis=1)  # fmt: skip
    A = np.concatenate([(B[:, :, None] * J[:, None, :]).reshape(len(t), 12), Z], axis=1)
    D = np.diff(np.eye(n), 2, axis=0)
    P = np.zeros((m, m))
    P[: 3 * n, : 3 * n] = np.kron(D.T @ D + np.eye(n), np.eye(3)) / prior**2
    P[3 * n :, 3 * n :] = 1e-12 * np.eye(nz)  # free; a term the data do not vary stays 0
    w = np.ones(len(t))
    x = np.zeros(m)
    for _ in range(iterations):
        wa = A * (w / noise**2)[:, None]
        H = P.copy()
        g = np.zeros(m)
        np.add.at(H, (cols[:, :, None], cols[:, None, :]), wa[:, :, None] * A[:, None, :])
        np.add.at(g, cols, wa * h[:, None])
        x = np.linalg.solve(H, g)
        r = h - np.sum(A * x[cols], axis=1)
        c = 2.0 * noise
        w = np.where(np.abs(r) <= c, 1.0, c / np.maximum(np.abs(r), 1e-300))
    tilt = np.sum(A[:, :12] * x[cols[:, :12]], axis=1)
    other = Z @ x[3 * n :]
    return TiltEstimate(
        t0,
        spacing,
        x[: 3 * n].reshape(n, 3),
        float(x[3 * n]),
        float(np.sqrt(np.mean((h - other - tilt) ** 2))),
        float(np.sqrt(np.mean(tilt**2))),
        n_samples,
    )


# ---- profiles --------------------------------------------------------------------------------------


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


def _bin_mean(s_samples: Array, values: Array, grid: Array, use_median: bool = False) -> Array:
    """Average of the samples falling in each grid cell (centred on grid points); empty cells interpolated."""
    h = grid[1] - grid[0] if len(grid) > 1 else 1.0
    k = np.clip(np.round((s_samples - grid[0]) / h).astype(int), 0, len(grid) - 1)
    out = np.full(len(grid), np.nan)
    if use_median:
        order = np.argsort(k, kind="stable")
        ks, vs = k[order], values[order]
        uniq, first = np.unique(ks, return_index=True)
        bounds = np.append(first, len(ks))
        for j, u in enumerate(uniq):
            out[u] = np.median(vs[bounds[j] : bounds[j + 1]])
    else:
        cnt = np.bincount(k, minlength=len(grid))
        tot = np.bincount(k, weights=values, minlength=len(grid))
        with np.errstate(invalid="ignore"):
            out = tot / cnt
    good = np.isfinite(out)
    if not good.any():
        return np.zeros(len(grid))
    return np.interp(grid, grid[good], out[good])


def orientation_profile(
    R_work_tcp: Array, assoc: BeadAssociation, path: DensePath, grid: Array, sigma: float
) -> tuple[Array, Array, Array]:
    """Demonstrated (work, travel, spin) on ``grid`` (unwrapped arclength), zero-phase Gaussian smoothed.

    Parameters
    ----------
    R_work_tcp : ndarray (M, 3, 3)
        Gun orientation of the bead samples in the work frame.
    assoc : BeadAssociation
    path : DensePath
        Already reversed when ``assoc.reversed``.
    grid : ndarray (K,)
        Uniform arclength grid.
    sigma : float
        Smoothing standard deviation along the path (m).
    """
    _, tt, nn = path.at(assoc.s)
    R_P_T = np.swapaxes(path_frames(tt, nn), 1, 2) @ R_work_tcp
    work, travel, spin = matrix_to_angles(R_P_T)
    spin = np.unwrap(spin)
    h = grid[1] - grid[0] if len(grid) > 1 else 1.0
    sig = max(sigma / h, 1e-6)
    out = []
    for a in (work, travel, spin):
        g = _bin_mean(assoc.s, a, grid)
        out.append(gaussian_filter1d(g, sig, mode="nearest") if sigma > 0 else g)
    return out[0], out[1], out[2]


def speed_profile(
    t: Array,
    assoc: BeadAssociation,
    grid: Array,
    sigma: float,
    rate_window: float = 0.06,
    p_work: Array | None = None,
    time_scale: float = 0.15,
) -> Array:
    """Demonstrated speed (m/s) on ``grid``: a robust local-line derivative, the median per arclength cell,
    then a zero-phase Gaussian along the path.

    With ``p_work`` (the tip positions, (N, 3)), the speed is that of the tip itself (the bead is laid at the
    tip's speed, including the hand's small lateral motion); otherwise the rate of the arclength.
    The smoothing width along the path is ``speed * time_scale``, at most ``sigma``.
    """
    ts = t[assoc.sample_index]
    if p_work is not None:
        # the derivative of the whole recording, then the bead's samples: at the bead's start and end the
        # window stays centred (a one-sided fit would extrapolate the acceleration)
        i0, i1 = int(assoc.sample_index[0]), int(assoc.sample_index[-1])
        pad = np.searchsorted(t, [t[i0] - 2 * rate_window, t[i1] + 2 * rate_window])
        lo, hi = int(pad[0]), int(min(pad[1] + 1, len(t)))
        vel = np.stack([_robust_rate(t[lo:hi], p_work[lo:hi, k], rate_window) for k in range(3)], axis=1)
        v = np.linalg.norm(vel, axis=1)[assoc.sample_index - lo]
    else:
        v = _robust_rate(ts, assoc.s if assoc.s_raw is None else assoc.s_raw, rate_window)
    g = _bin_mean(assoc.s, v, grid, use_median=True)
    h = grid[1] - grid[0] if len(grid) > 1 else 1.0
    if sigma <= 0:
        return g
    # Smooth over a fixed *time* (the hand's dynamics), i.e. a width along the path proportional to the speed:
    # slow stretches (the start ramp, tight corners) keep their detail. Blend of a few Gaussian widths.
    widths = np.geomspace(min(h, sigma), sigma, 5)
    # At the bead's ends the worker accelerates from and decelerates to a stop: padded by point reflection
    # (linear extrapolation), the smoothing keeps that ramp instead of pulling the end toward its neighbours.
    pad = min(len(g) - 1, math.ceil(4 * sigma / h))
    gp = np.concatenate([2 * g[0] - g[pad:0:-1], g, 2 * g[-1] - g[-2 : -pad - 2 : -1]]) if pad > 0 else g
    sm = np.stack([gaussian_filter1d(gp, w / h, mode="nearest")[pad : pad + len(g)] for w in widths])
    want = np.clip(sm[0] * time_scale, widths[0], widths[-1])
    k = np.clip(np.searchsorted(widths, want) - 1, 0, len(widths) - 2)
    u = (np.log(want) - np.log(widths[k])) / (np.log(widths[k + 1]) - np.log(widths[k]))
    cols = np.arange(len(g))
    return sm[k, cols] * (1 - u) + sm[k + 1, cols] * u


# ---- waypoints -------------------------------------------------------------------------------------


def _quat_of(R: Array) -> Array:
    """(K, 3, 3) -> unit quaternions (K, 4) ``(x, y, z, w)``, sign-continuous along the sequence."""
    q = Rotation.from_matrix(R).as_quat()
    flip = np.concatenate([[False], np.sum(q[1:] * q[:-1], axis=1) < 0])
    sign = np.where(np.logical_xor.accumulate(flip), -1.0, 1.0)
    return q * sign[:, None]


def _qmul(a: Array, b: Array) -> Array:
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def _slerp_error(Q: Array, i: int, j: int, u: Array) -> Array:
    """Angle (rad) between slerp(Q[i], Q[j], u) and Q[i+1 : j] (quaternions x, y, z, w)."""
    qi, qj = Q[i], Q[j]
    if np.dot(qi, qj) < 0:
        qj = -qj
    inv_i = qi * np.array([-1.0, -1.0, -1.0, 1.0])
    rel = _qmul(inv_i, qj)
    ang = 2.0 * math.atan2(float(np.linalg.norm(rel[:3])), float(rel[3]))
    axis = rel[:3] / max(float(np.linalg.norm(rel[:3])), 1e-300)
    half = 0.5 * ang * u
    step = np.concatenate([axis[None] * np.sin(half)[:, None], np.cos(half)[:, None]], axis=1)
    interp = _qmul(np.broadcast_to(qi, step.shape), step)
    dots = np.abs(np.sum(interp * Q[i + 1 : j], axis=1))
    return 2.0 * np.arccos(np.clip(dots, -1.0, 1.0))


def _segment_ok(
    P: Array, Q: Array, V: Array, i: int, j: int, pos_tol: float, ang_tol: float, speed_tol: float
) -> bool:
    """Whether the MOVL from dense point i to j stays within the tolerances at every dense point between."""
    if j <= i + 1:
        return True
    a, b = P[i], P[j]
    d = b - a
    L2 = float(d @ d)
    q = P[i + 1 : j]
    u = np.clip(((q - a) @ d) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(q))
    dev = np.linalg.norm(q - (a + u[:, None] * d), axis=1)
    if dev.max() > pos_tol:
        return False
    # MOVL interpolates the orientation in proportion to the travelled fraction
    if _slerp_error(Q, i, j, u).max() > ang_tol:
        return False
    seg_v = _segment_speed(P, V, i, j)
    return bool(np.max(np.abs(V[i : j + 1] - seg_v)) <= speed_tol * seg_v)


def _segment_speed(P: Array, V: Array, i: int, j: int) -> float:
    """The constant speed that takes the same time as the profile over dense points i..j."""
    ds = np.linalg.norm(np.diff(P[i : j + 1], axis=0), axis=1)
    vm = 0.5 * (V[i:j] + V[i + 1 : j + 1])
    time = float(np.sum(ds / np.maximum(vm, 1e-9)))
    return float(ds.sum() / time) if time > 0 else float(V[i])


def reduce_waypoints(
    P: Array,
    R_work_tcp: Array,
    V: Array,
    *,
    pos_tol: float,
    ang_tol: float,
    speed_tol: float = 0.03,
    must_keep: Sequence[int] = (),
) -> NDArray[np.intp]:
    """The fewest dense-point indices whose MOVL segments stay within the tolerances.

    Greedy farthest reach (exponential then binary search) from each kept point: optimal when a segment
    that fits implies its sub-segments fit, which holds for the chord, slerp and speed criteria up to
    rounding.

    Parameters
    ----------
    P : ndarray (K, 3)
        Dense target TCP positions (m).
    R_work_tcp : ndarray (K, 3, 3)
        Dense target orientations.
    V : ndarray (K,)
        Dense target speeds (m/s).
    pos_tol, ang_tol : float
        Position (m) and angle (rad) tolerances.
    speed_tol : float
        Relative speed tolerance of a segment's constant speed against the profile.
    must_keep : sequence of int
        Dense indices that must be waypoints (gun events, adjustment boundaries).

    Returns
    -------
    ndarray (M,) int, increasing, starting at 0 and ending at K - 1.
    """
    K = len(P)
    R = _quat_of(np.asarray(R_work_tcp, dtype=np.float64))
    keep = sorted({int(k) for k in must_keep if 0 < k < K - 1})
    stops = [*keep, K - 1]
    out = [0]
    i = 0
    guess = 1
    for stop in stops:
        while i < stop:
            # gallop from the previous segment's length (neighbouring segments are alike)
            step = max(1, guess)
            good = i + 1
            if not _segment_ok(P, R, V, i, min(i + step, stop), pos_tol, ang_tol, speed_tol):
                step = max(1, step // 4)
            while True:
                j = min(i + step, stop)
                if _segment_ok(P, R, V, i, j, pos_tol, ang_tol, speed_tol):
                    good = j
                    if j == stop:
                        break
                    step *= 2
                else:
                    break
            if good < stop:
                lo, hi = good, min(i + step, stop)  # lo fits, hi does not
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if _segment_ok(P, R, V, i, mid, pos_tol, ang_tol, speed_tol):
                        lo = mid
                    else:
                        hi = mid
                good = lo
            out.append(good)
            guess = good - i
            i = good
    return np.array(out, dtype=np.intp)


def _chord_fractions(P: Array, keep: NDArray[np.intp]) -> tuple[NDArray[np.intp], Array]:
    """Segment and travelled fraction of every dense point on the MOVL chords between kept points:
    (K,) segment index k (from ``keep[k]`` to ``keep[k + 1]``) and (K,) fraction in [0, 1]."""
    K = len(P)
    seg = np.clip(np.searchsorted(keep, np.arange(K), side="right") - 1, 0, len(keep) - 2)
    a, b = P[keep[seg]], P[keep[seg + 1]]
    d = b - a
    L2 = np.sum(d * d, axis=1)
    u = np.where(L2 > 0, np.sum((P - a) * d, axis=1) / np.where(L2 > 0, L2, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    u[keep[-1]] = 1.0  # the last kept point ends the last segment
    return seg.astype(np.intp), u


def _movl_deviation(R_dense: Rotation, R_wp: Rotation, seg: NDArray[np.intp], u: Array) -> Array:
    """Rotation vectors (K, 3) of ``R_dense * inv(slerp of R_wp)``: what the MOVL misses at each dense point
    (in the work frame)."""
    rel = (R_wp[:-1].inv() * R_wp[1:]).as_rotvec()
    interp = R_wp[seg] * Rotation.from_rotvec(rel[seg] * u[:, None])
    return (R_dense * interp.inv()).as_rotvec()


def fit_waypoint_orientations(
    P: Array, R_work_tcp: Array, keep: Sequence[int], ang_tol: float, iterations: int = 2
) -> Array:
    """Waypoint orientations that bring the MOVL slerp closest (least squares) to the dense profile.

    The kept points' own orientations make the slerp a chord of the profile: its error has one sign along a
    segment and reaches the tolerance at the bulge. Letting each waypoint's orientation move (positions stay
    on the CAD path) so that the error alternates halves it for the same points. The fit is linear in the
    small corrections (a tridiagonal system per component), refined ``iterations`` times; corrections are
    scaled back until no dense point is farther than ``ang_tol`` from the MOVL, so the result is never worse
    than the chord by the criterion the waypoints were chosen with.

    Parameters
    ----------
    P : ndarray (K, 3)
        Dense target TCP positions (m).
    R_work_tcp : ndarray (K, 3, 3)
        Dense target orientations.
    keep : sequence of int (M,)
        Kept dense indices, increasing, from 0 to K - 1 (:func:`reduce_waypoints`).
    ang_tol : float
        Largest allowed angle (rad) between the MOVL and the profile.
    iterations : int
        Linearised least-squares passes (the first is exact for small corrections; the second refines).

    Returns
    -------
    ndarray (M, 3, 3)
        Waypoint orientations.
    """
    from scipy.linalg import solveh_banded

    keep = np.asarray(keep, dtype=np.intp)
    R_dense = Rotation.from_matrix(np.asarray(R_work_tcp, dtype=np.float64))
    R_chord = R_dense[keep]
    M = len(keep)
    if M < 2:
        return R_chord.as_matrix()
    seg, u = _chord_fractions(np.asarray(P, dtype=np.float64), keep)
    w0, w1 = 1.0 - u, u
    # normal equations of sum_m |e_m - w0 d_seg - w1 d_seg+1|^2 (banded, upper form), a tiny ridge for
    # waypoints that no dense point constrains
    diag = np.bincount(seg, w0 * w0, M) + np.bincount(seg + 1, w1 * w1, M) + 1e-9
    off = np.bincount(seg, w0 * w1, M - 1)
    ab = np.zeros((2, M))
    ab[0, 1:] = off
    ab[1] = diag
    R_wp = R_chord
    for _ in range(iterations):
        e = _movl_deviation(R_dense, R_wp, seg, u)
        rhs = np.zeros((M, 3))
        for c in range(3):
            rhs[:, c] = np.bincount(seg, w0 * e[:, c], M) + np.bincount(seg + 1, w1 * e[:, c], M)
        delta = solveh_banded(ab, rhs)
        R_wp = Rotation.from_rotvec(delta) * R_wp
    # keep within the tolerance: scale the total correction back if needed
    total = (R_wp * R_chord.inv()).as_rotvec()
    for scale in (1.0, 0.5, 0.25, 0.0):
        cand = Rotation.from_rotvec(total * scale) * R_chord
        if np.linalg.norm(_movl_deviation(R_dense, cand, seg, u), axis=1).max() <= ang_tol:
            return cand.as_matrix()
    return R_chord.as_matrix()


# ---- the tool path ---------------------------------------------------------------------------------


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


def apply_adjustments(
    profile: PathProfile, bead: int, adjustments: Any, length: float, closed: bool
) -> tuple[PathProfile, NDArray[np.bool_], list[float]]:
    """Apply a cell's :class:`~hp6glue.cell.Adjustments` to a bead's profile.

    Returns
    -------
    (PathProfile, spin_free (K,) bool, boundaries)
        The adjusted profile, where the spin stays free, and the arclengths where adjustments start or
        end (waypoints are kept there).
    """
    work = profile.work + adjustments.work_offset
    travel = profile.travel + adjustments.travel_offset
    spin = profile.spin.copy()
    speed = profile.speed * adjustments.speed_scale
    free = np.ones(len(profile.s), bool)
    bounds: list[float] = []
    s_rel = profile.s - (np.floor(profile.s[0] / length) * length if closed else 0.0)
    for r in adjustments.ranges:
        if r.bead is not None and r.bead != bead:
            continue
        m = (s_rel >= r.s_from) & (s_rel <= r.s_to)
        if closed:
            s_mod = np.mod(profile.s, length)
            m = (s_mod >= r.s_from) & (s_mod <= r.s_to)
        if not m.any():
            continue
        work[m] += r.work_offset
        travel[m] += r.travel_offset
        speed[m] *= r.speed_scale
        if r.spin is not None:
            spin[m] = r.spin
            free[m] = False
        edges = np.flatnonzero(np.diff(m.astype(int)) != 0)
        bounds.extend(float(profile.s[e]) for e in edges)
    return PathProfile(profile.s, work, travel, spin, speed), free, bounds


def _demo_arrays(demonstration: Any, T_marker_tip: Array | None) -> tuple[Array, Array, Array, Array]:
    """Time, tip position, tip orientation and sensor position (for the distance-dependent error), cleaned."""
    t = np.asarray(demonstration.t, dtype=np.float64)
    p = np.asarray(demonstration.position, dtype=np.float64)
    q = np.asarray(demonstration.quaternion, dtype=np.float64)
    if t.ndim != 1 or p.shape != (len(t), 3) or q.shape != (len(t), 4):
        raise InputError(
            f"demonstration: expected t (N,), position (N, 3), quaternion (N, 4); got {t.shape}, {p.shape}, {q.shape}",
            field="demonstration",
        )
    good = np.isfinite(t) & np.isfinite(p).all(axis=1) & np.isfinite(q).all(axis=1)
    good &= np.linalg.norm(q, axis=1) > 0.5
    flags = getattr(demonstration, "flags", None)
    if flags is not None and np.shape(flags) == t.shape:
        # out of the tracker's map or a device error: the pose is not trusted
        good &= (np.asarray(flags).astype(np.int64) & (4 | 8)) == 0
    t, p, q = t[good], p[good], q[good]
    order = np.argsort(t, kind="stable")
    t, p, q = t[order], p[order], q[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, p, q = t[keep], p[keep], q[keep]
    if len(t) < 20:
        raise InputError(f"demonstration: only {len(t)} usable samples", field="demonstration")
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    sensor = p.copy()
    if T_marker_tip is not None:
        p = p + R @ T_marker_tip[:3, 3]
        R = R @ T_marker_tip[:3, :3]
    return t, p, R, sensor


def _tilt_from_height(
    t: Array,
    p_work: Array,
    lever: Array,
    assocs: Sequence[BeadAssociation],
    paths: Sequence[DensePath],
    proc: Any,
    z_basis: Array | None = None,
) -> list[TiltEstimate | None]:
    """:func:`estimate_tilt_error` on each bead's samples (None for a bead too short or without a lever arm),
    refitted with the noise it finds when that is larger than configured; ``z_basis`` (N, Q): the z-error
    model's terms per sample, fitted as nuisance."""
    out: list[TiltEstimate | None] = []
    for a in assocs:
        i = a.sample_index
        if len(i) < 50 or float(np.median(np.linalg.norm(lever[i], axis=1))) < 0.01:
            out.append(None)
            continue
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        pts, _, nn = dp.at(a.s)
        args = (t[i], np.sum((p_work[i] - pts) * nn, axis=1) - proc.demo_standoff, np.cross(lever[i], nn))
        kw = {
            "spacing": proc.tilt_error_time_scale,
            "prior": proc.tilt_error_prior,
            "nuisance": None if z_basis is None else z_basis[i],
        }
        est = estimate_tilt_error(*args, noise=proc.demo_height_noise, **kw)
        if est.residual_rms > proc.demo_height_noise:
            # the height moves more than configured: weigh the data by what is seen, so the prior holds more
            est = estimate_tilt_error(*args, noise=est.residual_rms, **kw)
        out.append(est)
    return out


def _remove_tilt_error(
    t: Array,
    p_work: Array,
    R_work: Array,
    sensor_work: Array,
    assocs: list[BeadAssociation],
    paths: Sequence[DensePath],
    proc: Any,
    notes: list[str],
    z_basis: Array | None = None,
) -> tuple[Array, Array, list[BeadAssociation]]:
    """Estimate the tilt error per bead (:func:`estimate_tilt_error`), correct the beads where it explains more
    of the tip's height than remains, and associate those beads again. Returns (tip positions, orientations,
    associations) and appends what was done to ``notes``; unchanged when nothing is applied or when a bead
    would be lost."""
    lever = p_work - sensor_work
    ests = _tilt_from_height(t, p_work, lever, assocs, paths, proc, z_basis)
    use = []
    for a, est in zip(assocs, ests, strict=True):
        if est is None:
            continue
        if est.explained_rms > est.residual_rms:
            use.append((a, est))
        else:
            notes.append(
                f"bead {a.bead}: tracker tilt error not removed: the tip's height over the glass varies by "
                f"{est.residual_rms * 1e3:.2f} mm RMS beyond the {est.explained_rms * 1e3:.2f} mm a tilt error "
                f"would explain (the worker's own height changes dominate)"
            )
    if not use:
        return p_work, R_work, assocs
    # each bead and a second either side; a sample between two beads takes the nearer bead's estimate
    lo = np.array([a.t_start - 1.0 for a, _ in use])
    hi = np.array([a.t_end + 1.0 for a, _ in use])
    inside = (t[:, None] >= lo) & (t[:, None] <= hi)
    w = np.flatnonzero(inside.any(axis=1))
    gap = np.maximum(lo[None] - t[w, None], t[w, None] - hi[None])
    which = np.argmin(gap, axis=1)
    e = np.zeros((len(w), 3))
    for k, (_, est) in enumerate(use):
        m = which == k
        e[m] = est.at(t[w][m])
    # correct only the component each sample sees (about r x n): the rest is the prior's guess
    _, nn = _nearest_normals(paths, p_work[w])
    u = np.cross(lever[w], nn)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    e = np.sum(e * u, axis=1, keepdims=True) * u
    fix = Rotation.from_rotvec(-e)
    p_new, R_new = p_work.copy(), R_work.copy()
    R_new[w] = fix.as_matrix() @ R_work[w]
    p_new[w] = sensor_work[w] + fix.apply(lever[w])
    again = {
        a.bead: dataclasses.replace(a, sample_index=w[a.sample_index])
        for a in associate(t[w], p_new[w], paths, min_speed=proc.min_bead_speed)
    }
    if any(a.bead not in again for a, _ in use):
        notes.append("tracker tilt error not removed: a bead was no longer found after the correction")
        return p_work, R_work, assocs
    fixed = {a.bead for a, _ in use}
    out = [again[a.bead] if a.bead in fixed else a for a in assocs]
    for a, est in use:
        on = np.searchsorted(w, again[a.bead].sample_index)
        ed = np.degrees(np.linalg.norm(e[on], axis=1))
        notes.append(
            f"bead {a.bead}: tracker tilt error estimated from the tip's height over the glass and removed: "
            f"{np.sqrt(np.mean(ed**2)):.2f} deg RMS (max {ed.max():.2f}); it explains "
            f"{est.explained_rms * 1e3:.2f} mm RMS of the height, {est.residual_rms * 1e3:.2f} mm remain"
            + (f" (constant offset {est.offset * 1e3:+.1f} mm)" if abs(est.offset) > 5e-4 else "")
        )
    return p_new, R_new, sorted(out, key=lambda a: a.t_start)


def estimate_path_offset(
    s: Array,
    lateral: Array,
    side: Array,
    *,
    spacing: float = 0.2,
    prior: float = 0.004,
    noise: float = 0.004,
    bin_length: float = 0.01,
) -> tuple[Array, Array]:
    """A smooth offset of the measured tip from the path, as a function of arclength, from the lateral residual.

    The tracker's x/y distortion (and its orientation error times the sensor's lever) moves the measured tip by
    a vector ``c(s)`` that changes slowly along the path. Each sample sees only its component across the path,
    ``lateral = c(s) . side``; where the path turns, the side direction turns with it, so around a corner both
    components are seen, including the one along the path that shifts where the samples land (and, in the
    corner, becomes spin). Fitted: ``c`` a cubic B-spline in arclength (3 components, work frame) with a ridge
    ``1 / prior**2`` on its coefficients and their second differences, data averaged over ``bin_length`` bins,
    each weighed as ``noise`` (the hand's own sideways wander).

    Parameters
    ----------
    s : ndarray (N,)
        Arclength (m) of the samples (increasing).
    lateral : ndarray (N,)
        Their lateral residual (m).
    side : ndarray (N, 3)
        Unit side direction of the path at each sample (work frame).
    spacing, prior, noise, bin_length : float
        Knot spacing (m), the offset's scale (m), the lateral noise per bin (m), the bin length (m). The
        defaults were chosen on the shared simulated worlds (hp6glue.sim.worlds 0-6, a model): the hand's
        sideways wander (2 mm, 0.1-0.8 Hz) is what limits the estimate.

    Returns
    -------
    (offset (N, 3) m, spline coefficients (K, 3))
    """
    s = np.asarray(s, dtype=np.float64)
    b = np.floor((s - s[0]) / bin_length).astype(np.intp)
    cnt = np.bincount(b)
    ok = cnt > 0
    sb = (np.bincount(b, s) / np.maximum(cnt, 1))[ok]
    lb = (np.bincount(b, lateral) / np.maximum(cnt, 1))[ok]
    Jb = np.stack([np.bincount(b, side[:, c]) / np.maximum(cnt, 1) for c in range(3)], axis=1)[ok]
    t0 = float(sb[0]) - spacing
    n = math.ceil((float(sb[-1]) - t0) / spacing) + 3
    k, B = _bspline_basis(sb, t0, spacing, n)
    cols = ((k[:, None] + np.arange(4))[:, :, None] * 3 + np.arange(3)).reshape(len(sb), 12)
    A = (B[:, :, None] * Jb[:, None, :]).reshape(len(sb), 12)
    D = np.diff(np.eye(n), 2, axis=0)
    H = np.kron(D.T @ D + np.eye(n), np.eye(3)) / prior**2
    g = np.zeros(3 * n)
    np.add.at(H, (cols[:, :, None], cols[:, None, :]), A[:, :, None] * A[:, None, :] / noise**2)
    np.add.at(g, cols, A * (lb / noise**2)[:, None])
    x = np.linalg.solve(H, g).reshape(n, 3)
    kk, BB = _bspline_basis(s, t0, spacing, n)
    off = np.einsum("nj,njc->nc", BB, x[kk[:, None] + np.arange(4)])
    return off, x


def _remove_path_offset(
    t: Array,
    p_work: Array,
    assocs: list[BeadAssociation],
    paths: Sequence[DensePath],
    proc: Any,
    notes: list[str],
) -> tuple[Array, list[BeadAssociation]]:
    """:func:`estimate_path_offset` per bead, subtracted from its samples (a second either side too), then the
    beads associated again. Unchanged when a bead would be lost."""
    p_new = p_work.copy()
    done = []
    for a in assocs:
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        i = a.sample_index
        if len(i) < 50:
            continue
        c, tt, nn = dp.at(a.s)
        side = np.cross(nn, tt)
        lat = np.sum((p_work[i] - c) * side, axis=1)
        off, _ = estimate_path_offset(a.s, lat, side)
        # the samples between bead start and end, and a second either side (held at the ends' offsets)
        w = np.flatnonzero((t >= a.t_start - 1.0) & (t <= a.t_end + 1.0))
        ti = t[i]
        full = np.stack([np.interp(t[w], ti, off[:, k]) for k in range(3)], axis=1)
        p_new[w] = p_work[w] - full
        along = np.sum(off * tt, axis=1)
        done.append((a.bead, float(np.sqrt(np.mean(along**2))), float(np.abs(along).max())))
    if not done:
        return p_work, assocs
    again = {a.bead: a for a in associate(t, p_new, paths, min_speed=proc.min_bead_speed)}
    if any(b not in again for b, _, _ in done):
        notes.append("the tracker's offset along the path was not removed: a bead was no longer found")
        return p_work, assocs
    for b, rms, mx in done:
        notes.append(
            f"bead {b}: the measured tip's offset from the path (the tracker's x/y distortion) estimated from the "
            f"lateral residual and removed: along the path {rms * 1e3:.2f} mm RMS, max {mx * 1e3:.2f} mm"
        )
    fixed = {b for b, _, _ in done}
    out = [again[a.bead] if a.bead in fixed else a for a in assocs]
    return p_new, sorted(out, key=lambda a: a.t_start)


def _nearest_normals(paths: Sequence[DensePath], p_work: Array) -> tuple[Array, Array]:
    """Nearest dense path point of any bead to each position (N, 3): (distances (N,), normals (N, 3))."""
    pts = np.concatenate([dp.points for dp in paths])
    nrm = np.concatenate([dp.normals for dp in paths])
    d, j = cKDTree(pts).query(p_work)
    return d, nrm[j]


def _reused_uncertainty(reg: Registration, saved: Any, axis_tol: float) -> Registration:
    """A calibration saved from an automatic registration (:meth:`Registration.to_calibration`) keeps its
    uncertainty: reusing it does not make it better known."""
    if not isinstance(saved, dict) or saved.get("axis_uncertainty_deg") is None:
        return reg
    cov = saved.get("covariance_rad_m")
    weak = saved.get("weak_direction")
    return dataclasses.replace(
        reg,
        axis_uncertainty=math.radians(float(saved["axis_uncertainty_deg"])),
        translation_uncertainty=float(saved.get("translation_uncertainty_mm") or math.nan) * 1e-3,
        covariance=None if cov is None else np.asarray(cov, dtype=np.float64),
        weak_direction=None if weak is None else np.asarray(weak, dtype=np.float64),
        z_models=tuple(saved.get("z_models", ())),
        axis_tol=axis_tol,
    )


def _calibration_T(calibration: Any) -> Array:
    if calibration is None:
        raise ValueError("no calibration")
    T = getattr(calibration, "T_work_source", calibration)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(
            f"calibration: expected a 4x4 T_work_source, got shape {T.shape}", field="calibration"
        )
    return T


def transfer_skill(
    demonstration: Any,
    bead_paths: Sequence[Any],
    cell: Any,
    calibration: Any = None,
    *,
    speed_tol: float = 0.02,
    dense_step: float = 0.0005,
    registration_prior: tuple[Array, Array] | None = None,
) -> ToolPath:
    """Demonstration + CAD bead paths + cell -> :class:`ToolPath` (poses in the work frame).

    Parameters
    ----------
    demonstration : hp6glue.capture.Demonstration
        ``t (N,)`` s, ``position (N, 3)`` m and ``quaternion (N, 4)`` (w first) in the source frame; tip
        poses, or marker poses when the cell gives ``tracker.tip_offset_mm``.
    bead_paths : sequence of hp6glue.cad.BeadPath
        In the work frame.
    cell : hp6glue.cell.Cell
    calibration : optional
        ``T_work_source`` (4x4) or an object with that attribute; automatic registration otherwise.
    speed_tol : float
        Relative tolerance of a MOVL segment's constant speed against the demonstrated profile.
    dense_step : float
        Arclength step (m) of the dense target profile.
    registration_prior : (T_work_source (4, 4), covariance (6, 6)), optional
        What a tracker field calibration knows of the source pose (:func:`register_demonstration`'s
        ``prior_T_work_source`` and ``prior_covariance``): the automatic registration only refines within it.

    Raises
    ------
    ValidationError
        The demonstration does not follow the path, or no bead was demonstrated.
    """
    if not bead_paths:
        raise InputError("no bead path given", field="bead_paths")
    if calibration is None and cell.tracker.calibration is not None:
        from .calibrate import Calibration

        calibration = Calibration.load(cell.tracker.calibration)
    T_M_T = getattr(calibration, "T_marker_tip", None)
    if T_M_T is None:
        T_M_T = cell.tracker.T_marker_tip
    t, p_src, R_src, p_sensor = _demo_arrays(demonstration, T_M_T)
    paths = [dense_path(bp, dense_step, bead=i) for i, bp in enumerate(bead_paths)]
    lim, proc, io = cell.limits, cell.process, cell.io
    notes: list[str] = []

    if calibration is not None and getattr(calibration, "T_work_source", calibration) is not None:
        reg = _bias_for_calibration(
            _calibration_T(calibration), p_src, paths, proc.demo_standoff,
            bias_powers=cell.registration.z_bias_powers, p_sensor=p_sensor,
        )  # fmt: skip
        reg = _reused_uncertainty(reg, getattr(calibration, "registration", None), proc.registration_axis_tol)
        reg = _score_registration(reg, p_src, paths, 0.015, 0.010, 0.8, check=True, p_sensor=p_sensor)
    else:
        init = None
        T_F_S = cell.tracker.T_world_source
        if T_F_S is not None:
            init = np.linalg.inv(cell.workpiece.T_world_work) @ T_F_S
        prior_T, prior_C = (None, None) if registration_prior is None else registration_prior
        reg = register_demonstration(
            t,
            p_src,
            paths,
            T_work_source_init=init if prior_T is None else prior_T,
            standoff=proc.demo_standoff,
            p_sensor=p_sensor,
            prior_T_work_source=prior_T,
            prior_covariance=prior_C,
            axis_tol=proc.registration_axis_tol,
            z_weight=cell.registration.z_weight,  # the cell's z-error model options
            bias_powers=cell.registration.z_bias_powers,
            bias_saturation=cell.registration.z_bias_saturation,
        )
        notes.append(
            f"automatic registration: lateral residual {reg.residual_xy_rms * 1e3:.2f} mm RMS, "
            f"z residual {reg.residual_z_rms * 1e3:.1f} mm RMS after the z-bias model, "
            f"coverage {reg.coverage * 100:.0f} %"
        )
        notes.append(reg.describe())
    p_work = reg.tip_in_work(p_src, p_sensor)
    R_work = reg.T_work_source[:3, :3] @ R_src

    assocs = associate(t, p_work, paths, min_speed=proc.min_bead_speed)
    if not assocs:
        raise ValidationError("no bead was demonstrated: the gun never moved along a bead path")
    if proc.estimate_path_offset:
        p_work, assocs = _remove_path_offset(t, p_work, assocs, paths, proc, notes)
    if proc.estimate_tilt_error:
        # the z-error model's own terms are fitted with the tilt: its misfit is not the tracker's tilt
        zb = reg.z_basis(p_sensor)
        z_terms = zb if zb.shape[1] else None
        p_work, R_work, assocs = _remove_tilt_error(
            t, p_work, R_work, reg.tip_in_work(p_sensor, p_sensor), assocs, paths, proc, notes, z_terms
        )

    # the worker's trigger, when recorded, says where the glue ran (after any re-association above)
    if getattr(demonstration, "trigger", None) is not None:
        assocs = bead_span_from_trigger(assocs, t, demonstration.trigger_events(), io.on_lead, io.off_lag)
        notes.append("bead start and end from the gun's trigger (with [io] on_lead_ms / off_lag_ms)")
        if not assocs:
            raise ValidationError(
                "no bead: the gun's trigger was never pressed while it moved along a bead path"
            )
    poses, speeds, kinds, beads_idx, s_list, ang_list, free_list = [], [], [], [], [], [], []
    events: list[GunEvent] = []
    infos: list[BeadInfo] = []
    profiles = []
    for a in assocs:
        dp = paths[a.bead].reversed() if a.reversed else paths[a.bead]
        if a.reversed:
            notes.append(
                f"bead {a.bead}: demonstrated against the CAD direction; the robot follows the worker"
            )
        s0, s1 = a.s_start, a.s_end
        if dp.closed and s1 - s0 > dp.length * 1.05:
            s1 = s0 + dp.length * 1.05
            notes.append(f"bead {a.bead}: the demonstration overlaps its start by more than 5 %; trimmed")
        if not dp.closed:
            s0, s1 = max(0.0, s0), min(dp.length, s1)
        n = max(2, math.ceil((s1 - s0) / dense_step) + 1)
        grid = np.linspace(s0, s1, n)
        sel = (a.s >= s0) & (a.s <= s1)
        a_sel = BeadAssociation(
            a.bead,
            a.reversed,
            a.sample_index[sel],
            a.s[sel],
            a.t_start,
            a.t_end,
            s0,
            s1,
            a.pauses,
            None if a.s_raw is None else a.s_raw[sel],
        )
        sigma = proc.smoothing_length / 2
        work, travel, spin = orientation_profile(
            R_work[a_sel.sample_index], a_sel, dp, grid, proc.orientation_smoothing_length / 2
        )
        speed = speed_profile(t, a_sel, grid, sigma, rate_window=0.06)
        prof = PathProfile(grid, work, travel, spin, speed)
        prof, free, bounds = apply_adjustments(prof, a.bead, cell.adjustments, dp.length, dp.closed)
        v = np.clip(prof.speed, proc.min_bead_speed, lim.max_tcp_speed)
        if np.any(prof.speed > lim.max_tcp_speed):
            notes.append(
                f"bead {a.bead}: demonstrated speed up to {prof.speed.max() * 1e3:.0f} mm/s clipped to "
                f"{lim.max_tcp_speed * 1e3:.0f} mm/s"
            )
        pts, tt, nn = dp.at(grid)
        P = pts + proc.standoff * nn
        R = path_frames(tt, nn) @ angles_to_matrix(prof.work, prof.travel, prof.spin)
        T_dense = np.tile(np.eye(4), (n, 1, 1))
        T_dense[:, :3, :3] = R
        T_dense[:, :3, 3] = P
        profiles.append((dp, PathProfile(grid, prof.work, prof.travel, prof.spin, v), T_dense))

        # gun events at exact times along the profile: time from the start at each dense point
        dts = np.diff(grid) / (0.5 * (v[1:] + v[:-1]))
        time = np.concatenate([[0.0], np.cumsum(dts)])
        must = [int(np.argmin(np.abs(grid - b))) for b in bounds]
        on_k = 0
        if io.on_lead < 0:
            on_k = int(np.searchsorted(time, -io.on_lead))
            must.append(on_k)
        off_k = n - 1
        if io.off_lag < 0:
            off_k = int(np.searchsorted(time, time[-1] + io.off_lag))
            must.append(off_k)
        keep = reduce_waypoints(
            P,
            R,
            v,
            pos_tol=lim.path_position_tol * 0.9,
            ang_tol=lim.path_angle_tol * 0.9,
            speed_tol=speed_tol,
            must_keep=must,
        )
        base = sum(len(x) for x in speeds) + 1  # +1: the approach waypoint
        # segment speeds: time-preserving constant speed over each kept segment
        seg_v = [_segment_speed(P, v, int(i), int(j)) for i, j in itertools.pairwise(keep)]
        T_bead = T_dense[keep].copy()
        if proc.fit_waypoint_orientations:
            T_bead[:, :3, :3] = fit_waypoint_orientations(P, R, keep, lim.path_angle_tol * 0.9)
        # approach and retract: back along the first and last waypoints' tool axis (tool z into the glass)
        T_app, T_ret = T_bead[0].copy(), T_bead[-1].copy()
        T_app[:3, 3] -= proc.approach_height * T_app[:3, 2]
        T_ret[:3, 3] -= proc.approach_height * T_ret[:3, 2]
        wp_T = np.concatenate([T_app[None], T_bead, T_ret[None]])
        wp_v = np.concatenate([[proc.approach_speed], [proc.approach_speed], seg_v, [proc.approach_speed]])
        wp_kind = [KIND_APPROACH] + [KIND_BEAD] * len(keep) + [KIND_RETRACT]
        wp_s = np.concatenate([[np.nan], grid[keep], [np.nan]])
        # the angles of the waypoints as written (after the orientation fit), relative to the path frame
        wp_ang = np.stack(
            matrix_to_angles(np.swapaxes(path_frames(tt[keep], nn[keep]), 1, 2) @ wp_T[1:-1, :3, :3]), axis=1
        )
        wp_ang = np.concatenate([wp_ang[:1], wp_ang, wp_ang[-1:]])
        wp_free = np.concatenate([free[keep][:1], free[keep], free[keep][-1:]])
        first, last = base, base + len(keep) - 1
        on_wp = first + int(np.searchsorted(keep, on_k))
        off_wp = first + int(np.searchsorted(keep, off_k))
        events.append(GunEvent(on_wp, True, max(io.on_lead, 0.0)))
        events.append(GunEvent(off_wp, False, max(io.off_lag, 0.0)))
        poses.append(wp_T)
        speeds.append(wp_v)
        kinds.extend(wp_kind)
        beads_idx.append(np.full(len(wp_v), a.bead))
        s_list.append(wp_s)
        ang_list.append(wp_ang)
        free_list.append(wp_free)
        infos.append(BeadInfo(a.bead, first, last, s0, s1, a.t_start, a.t_end, a.reversed, a.pauses))
        if a.pauses:
            notes.append(f"bead {a.bead}: {len(a.pauses)} pause(s) inside the bead were not reproduced")
    return ToolPath(
        T_work_tcp=np.concatenate(poses),
        speed=np.concatenate(speeds),
        kind=tuple(kinds),
        bead=np.concatenate(beads_idx).astype(np.intp),
        s=np.concatenate(s_list),
        angles=np.concatenate(ang_list),
        spin_free=np.concatenate(free_list),
        events=tuple(events),
        beads=tuple(infos),
        profiles=tuple(profiles),
        registration=reg,
        notes=tuple(notes),
        standoff=proc.standoff,
    )

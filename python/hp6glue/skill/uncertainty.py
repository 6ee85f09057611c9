"""How well a registration's pose is known: the Gaussian prior of a field calibration, the cluster-robust
covariance of the alignment, the spread of the z-error models, and the uncertainty a saved calibration carries."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .. import frames
from ..errors import InputError
from .aligner import PosePrior, _Aligner, _T_ws_of, _xi
from .model import Array, Registration


def _perturbed(x: Array, d: Array) -> Array:
    """x moved by the aligner's step ``d`` (6,): rotation ``exp(d[:3]) R``, translation ``t + d[3:]``."""
    R = frames.rotvec_to_matrix(d[:3]) @ frames.rotvec_to_matrix(x[:3])
    return np.concatenate([frames.matrix_to_rotvec(R), x[3:6] + d[3:6]])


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


def _pose_prior(T_work_source: Array | None, covariance: Array | None) -> PosePrior | None:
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


def _reused_uncertainty(reg: Registration, saved: Mapping[str, Any] | None, axis_tol: float) -> Registration:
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

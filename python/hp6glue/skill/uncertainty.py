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


def _pose_covariance(al: _Aligner, x: Array, blocks: int = 20, unseen: Array | None = None) -> Array:
    """Covariance (6, 6) of ``xi`` (work frame) at the solution: the cluster-robust sandwich ``H^-1 M H^-1``
    with the scores summed over ``blocks`` contiguous stretches (the hand's wander and the field's misfit are
    correlated along the path, so samples are not independent), plus ``unseen`` (6, 6: what the samples cannot
    tell, :func:`_unseen_covariance`), the prior's information added."""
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
    if unseen is not None:
        C = C + unseen
    if al.prior is not None:
        Gp = al.prior(x)[1] @ np.linalg.inv(G)  # whitened prior Jacobian in xi
        C = np.linalg.inv(np.linalg.inv(C + 1e-18 * np.eye(6)) + Gp.T @ Gp)
    return 0.5 * (C + C.T)


def _glass_frame(pw: Array) -> tuple[Array, Array, Array]:
    """Centroid (3,), principal axes (3, 3: columns, the longest first, the normal last) and the RMS extent (2,)
    (m) along the first two of work-frame sample positions (N, 3)."""
    c0 = pw.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((pw - c0).T))
    E = vecs[:, ::-1].copy()
    uv = (pw - c0) @ E[:, :2]
    return c0, E, np.sqrt(np.mean(uv**2, axis=0))


def _residual_structure(al: _Aligner, x: Array) -> tuple[Array, Array, float]:
    """The smooth structure over the glass that the z model left in the z residual (a residual-structure test).

    The samples' source-z residual (after the fitted z model and pose) is fitted, robustly (the hand's lifts and
    the tracker's glitches are not the field), with the quadratic and cubic terms of the position in the glass
    plane, made orthogonal to a constant and a plane (which the pose has absorbed). Returns that fit at the
    samples (N,) (m), the glass's two axes and the samples' centroid in the work frame (3, 3: two axes,
    centroid) and the samples' RMS radius about it (m)."""
    R, t, bias = al.unpack(x)
    q = al.corrected(bias)
    pw = (q - t) @ R
    _, i = al.tree.query(pw)
    r = (q - al.cloud[i] @ R.T - t)[:, 2]
    c0, E, ext = _glass_frame(pw)
    a, b = (((pw - c0) @ E[:, :2]) / np.maximum(ext, 1e-6)).T
    low = np.column_stack([np.ones_like(a), a, b])
    high = np.column_stack([a * a, a * b, b * b, a**3, a * a * b, a * b * b, b**3])
    high -= low @ np.linalg.lstsq(low, high, rcond=None)[0]
    A = np.column_stack([low, high])
    keep = np.ones(len(r), bool)
    fit = np.zeros(len(r))
    for _ in range(3):
        beta = np.linalg.lstsq(A[keep], r[keep], rcond=None)[0]
        fit = high @ beta[3:]
        dev = r - A @ beta
        mad = 1.4826 * float(np.median(np.abs(dev[keep] - np.median(dev[keep])))) + 1e-5
        keep = np.abs(dev) < 3 * mad
    return (
        fit * _field_share(A[keep], dev[keep], fit[keep]),
        np.column_stack([E[:, :2], c0]),
        float(np.hypot(*ext)),
    )


def _field_share(A: Array, dev: Array, fit: Array, blocks: int = 20, draws: int = 32) -> float:
    """The share (0-1, of the amplitude) of the fitted structure ``fit`` that is more than the hand's height
    wander and the tracker's slow drift would fit by chance: a wild block bootstrap (the residual ``dev`` (N,)
    in time order, each of ``blocks`` contiguous stretches multiplied by a random sign, which keeps the noise's
    correlation along the path and breaks a field's structure over the glass), fitted with the same basis ``A``
    (N, 3 + K); the mean energy of those fits is taken off the fit's."""
    rng = np.random.default_rng(0)  # deterministic: the same demonstration states the same uncertainty
    edges = np.linspace(0, len(dev), blocks + 1).astype(int)
    block = np.searchsorted(edges, np.arange(len(dev)), side="right") - 1
    chance = 0.0
    for _ in range(draws):
        b = np.linalg.lstsq(A, dev * rng.choice([-1.0, 1.0], blocks)[block], rcond=None)[0]
        chance += float(np.sum((A[:, 3:] @ b[3:]) ** 2)) / draws
    seen = float(np.sum(fit**2))
    return math.sqrt(max(seen - chance, 0.0) / seen) if seen > 0 else 0.0


def _information(al: _Aligner, x: Array) -> tuple[Array, Array]:
    """The Gauss-Newton information ``H`` (with the bias prior) and the Huber weights at x."""
    _e, J, w, _ = al.linearize(x)
    H = np.einsum("nki,nkj->ij", J * w[:, None, None], J)
    if J.shape[2] > 6:
        H[6:, 6:] += al.bias_prior * np.eye(J.shape[2] - 6)
    return H, w


def _unseen_covariance(
    al: _Aligner, x: Array, structure: Array, axes: Array, yaw_sigma: float, z_sigma: float
) -> Array:  # fmt: skip
    """Covariance (6, 6) of ``xi`` of what the samples cannot tell: the tilt an unmodelled z error allows and
    the yaw an unmodelled x/y distortion allows (``yaw_sigma`` rad about the glass normal).

    The tilt: an error ``u`` the model does not contain moves the solution by ``H^-1 J^T W u``, at most
    ``sqrt(u^T W u)`` times the square root of ``H^-1`` along any direction. The part of ``u`` that looks exactly
    like a pose or z-model change leaves no residual at all; assumed (a model, not a measurement) is that it is
    no larger than the part that does: the seen z structure ``structure`` (N,) (m; :func:`_residual_structure`).
    A static field is one error, correlated over every sample, so unlike noise it does not average down with
    their number. Both rotations are about the samples' centroid ``axes[:, 2]`` (the point they pin): in ``xi``
    (rotation about the work origin) they move the source origin by ``delta x (t - c0)``.

    And the source's position along its own z: a z error that is constant over the glass is exactly such a
    shift, and only the z models' "no error at the source" tells them apart: a fit can absorb a whole field of
    tens of mm as a shift and a tilt and leave a z model of ~0. Its standard deviation is ``z_sigma`` (m, a
    model: :func:`register_demonstration`'s ``unmodelled_z``), or the fitted z error's RMS over the samples
    when larger. It shifts the demonstration only, never the robot."""
    H, w = _information(al, x)
    G = _xi_jacobian(x)
    energy = float(np.sum(w * (al.z_weight * structure) ** 2))
    Cr = energy * (G @ np.linalg.pinv(H)[:6, :6] @ G.T)[:3, :3]
    E2, c0 = axes[:, :2], axes[:, 2]
    n = np.cross(E2[:, 0], E2[:, 1])
    P = np.eye(3) - np.outer(n, n)
    Cd = P @ Cr @ P + yaw_sigma**2 * np.outer(n, n)  # the tilt from the z error, the yaw from the x/y one
    T_ws = _T_ws_of(x)
    v = T_ws[:3, 3] - c0
    A = np.vstack([np.eye(3), -np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])])
    C = A @ Cd @ A.T
    bias = al.D @ al.unpack(x)[2]
    C[3:, 3:] += max(z_sigma**2, float(np.mean(bias**2))) * np.outer(T_ws[:3, 2], T_ws[:3, 2])
    return C


def _with_uncertainty(
    reg: Registration,
    cov: Array,
    models: Sequence[tuple[str, Array, float]],
    unmodelled_xy: float,
    z_structure: float = math.nan,
) -> Registration:
    """The registration with its covariance, weak direction, the z models' spread and the axis uncertainty
    (``z_structure``: the residual structure's RMS, m, for the record)."""
    T = reg.T_work_source
    Cr = cov[:3, :3]
    _vals, vecs = np.linalg.eigh(Cr[:2, :2])  # the glass-plane axes: what tilts the nozzle axis
    weak = np.array([vecs[0, -1], vecs[1, -1], 0.0]) * (1.0 if vecs[0, -1] >= 0 else -1.0)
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
        z_structure=z_structure,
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

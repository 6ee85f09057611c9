"""Registration of the demonstration on the CAD path: ``T_work_source`` estimated from the tip trajectory
alone (:func:`register_demonstration`, the automatic registration) or given by a calibration (its z-bias model
fitted), and the fit scored against the path.

The automatic registration's model is ``p_source = T_source_work @ c + e_z * b(p_sensor)``: the tip lies on
the CAD path ``c`` (with the worker's lateral wander as noise), and the tracker adds a smooth bias ``b`` along
its z axis that grows with the source-sensor distance (no constant term: the error vanishes at the source). It
runs in steps: the valid samples (:func:`_samples`); a global rigid search from principal-axes candidates
(:func:`_global_starts`) and its refinement (:func:`_refine_rigid`); the z bias on the samples on the path,
for each saturation distance (:func:`_fit_saturation`); every z-error shape of :data:`Z_MODELS`
(:func:`_fit_z_models`), whose medoid pose is kept with the spread as uncertainty
(:func:`_medoid_registration`); and the score against the path (:func:`_score_registration`). The fits are
iteratively re-associated point-to-curve least squares with a robust loss; the z residual is weighted by
``z_weight`` (the tracker's z is trusted far less than its x/y).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..errors import ValidationError
from .aligner import PosePrior, _Aligner, _T_ws_of, _x_from_T, _xi
from .model import Z_MODELS, Array, DensePath, Registration, z_basis
from .paths import _lateral, _path_cloud
from .uncertainty import (
    _pose_covariance,
    _pose_prior,
    _residual_structure,
    _unseen_covariance,
    _with_uncertainty,
)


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
            Rz = frames.rotvec_to_matrix([0.0, 0.0, yaw])
            F = np.diag([1.0, flip, flip])
            R = Es @ Rz @ F @ Ew.T
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = cs - R @ cw
            out.append(T)
    return out


@dataclass(frozen=True)
class _Samples:
    """The demonstration's valid samples, the moving subsample the fits use, and the path as a point cloud.

    ``t`` (N,) s; ``p``, ``ps`` (N, 3) tip and sensor positions (m, source frame); ``dist`` (N,) the sensor's
    distance from the source; ``idx`` (M,) the subsample; ``cloud``, ``cloud_t`` (K, 3) path points (with the
    stand-off) and unit tangents (work frame)."""

    t: Array
    p: Array
    ps: Array
    dist: Array
    idx: NDArray[np.intp]
    cloud: Array
    cloud_t: Array


def _samples(
    t: Array,
    p_source: Array,
    p_sensor: Array | None,
    paths: Sequence[DensePath],
    standoff: float,
    max_samples: int,
) -> _Samples:
    """The finite samples (at least 20), subsampled by travelled distance, and the path cloud."""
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
    return _Samples(t, p, ps, dist, idx, cloud, cloud_t)


def _global_starts(S: _Samples, T_work_source_init: Array | None) -> list[Array]:
    """Global search: a rigid fit (no bias) from each principal-axes candidate (and the initial guess, when
    given: a nominal source pose may be wrong) on a small subsample; the distinct poses (0.2 rad apart) that
    fit within twice the best cost, best first."""
    coarse_idx = S.idx[:: max(1, len(S.idx) // 200)]
    coarse = _Aligner(S.p[coarse_idx], S.cloud, S.cloud_t, 0.3, (), f_scale=0.02, bias_prior=0.0)
    guesses = _initial_candidates(S.p[S.idx], S.cloud)
    if T_work_source_init is not None:
        guesses.insert(0, np.asarray(np.linalg.inv(T_work_source_init), dtype=np.float64))
    found = sorted((coarse.solve(_x_from_T(T0, 0), iterations=3)[::-1] for T0 in guesses), key=lambda r: r[0])
    starts: list[Array] = []
    for cost, x in found:
        if cost > 2.0 * found[0][0] + 1e-12:
            break
        if all(
            frames.quat_angle(frames.rotvec_to_quat(x[:3]), frames.rotvec_to_quat(y[:3])) > 0.2
            for y in starts
        ):
            starts.append(x)
    return starts


def _refine_rigid(S: _Samples, starts: Sequence[Array], paths: Sequence[DensePath]) -> Array:
    """Each start (at most 3) refined rigidly with a moderate z weight; the best, with a symmetry tie-break: a
    symmetric outline fits equally well after a half turn, so among near-equal fits the one where the
    demonstration starts nearest the path's start (the bead start the CAD stage chose)."""
    rigid = _Aligner(S.p[S.idx], S.cloud, S.cloud_t, 0.3, (), f_scale=0.01, bias_prior=0.0)
    refined = []
    for x0 in starts[:3]:
        x, cost = rigid.solve(x0, iterations=8)
        refined.append((cost, x))
    refined.sort(key=lambda r: r[0])
    near = [r for r in refined if r[0] <= 1.2 * refined[0][0] + 1e-12]
    if len(near) > 1:
        near.sort(key=lambda r: _start_distance(rigid, r[1], S.p[S.idx], paths))
    return near[0][1]


@dataclass(frozen=True)
class _BiasOptions:
    """How the z bias is fitted: the z residual's weight, the bias powers, the inlier distance (m)."""

    z_weight: float
    bias_powers: tuple[int, ...]
    inlier_distance: float


def _bias_aligner(
    S: _Samples,
    samples: slice | NDArray[np.bool_],
    distance: Array,
    o: _BiasOptions,
    bias_prior: float = 1e-6,
) -> _Aligner:
    """The z-bias aligner on the selected samples, with the sensor distances ``distance`` (saturated)."""
    return _Aligner(
        S.p[S.idx][samples],
        S.cloud,
        S.cloud_t,
        o.z_weight,
        o.bias_powers,
        f_scale=0.005,
        bias_prior=bias_prior,
        distance=distance[S.idx][samples],
    )


def _trimmed_fit(
    S: _Samples, paths: Sequence[DensePath], x_rigid: Array, d_sat: Array, o: _BiasOptions
) -> tuple[Array, NDArray[np.bool_]]:
    """The pose and bias fitted on the samples that lie on the path (the approach and lead-out above the glass
    would pull the height): trimmed by lateral distance and height, twice. Returns x and the samples kept."""
    al = _bias_aligner(S, slice(None), d_sat, o)
    xs = x_rigid
    inl = np.ones(len(S.idx), bool)
    for _ in range(2):
        R, tr, bias = al.unpack(xs)
        pw = (al.corrected(bias) - tr) @ R
        _, _, lat, hgt = _lateral(paths, pw)
        h0 = np.median(hgt)
        mad = 1.4826 * np.median(np.abs(hgt - h0)) + 1e-4
        inl = (np.abs(lat) < o.inlier_distance) & (np.abs(hgt - h0) < max(3 * mad, 0.005))
        if inl.sum() < 20:
            break
        sub = _bias_aligner(S, inl, d_sat, o)
        xs, _ = sub.solve(xs, iterations=10)
    return xs, inl


def _fit_saturation(
    S: _Samples, paths: Sequence[DensePath], x_rigid: Array, bias_saturation: Sequence[float], o: _BiasOptions
) -> tuple[Array, float, NDArray[np.bool_]]:
    """The bias may saturate with the distance (the paper: "reaching 60 mm"): each saturation distance is
    fitted, and the best robust fit on a common set of samples (the first one's trimmed samples) wins.
    Returns its x, its saturation distance (m) and the common samples; refuses fewer than 6 of them."""
    best: tuple[float, Array, float] | None = None
    common: NDArray[np.bool_] | None = None
    x_first = x_rigid
    for sat in bias_saturation:
        d_sat = np.minimum(S.dist, sat)
        if common is None:
            x_first, common = _trimmed_fit(S, paths, x_rigid, d_sat, o)
            xs = x_first
        else:
            # the other saturation distances: on the same trimmed samples, from the first fit
            xs, _ = _bias_aligner(S, common, d_sat, o).solve(x_first, iterations=6)
        score = _bias_aligner(S, common, d_sat, o, bias_prior=0.0).step(xs)[1]
        if best is None or score < best[0]:
            best = (score, xs, float(sat))
    assert best is not None and common is not None
    if common.sum() < 6:  # nothing left near the path: refuse, rather than fit an empty set
        raise ValidationError(
            f"the demonstration does not follow the bead path: {common.sum()} of {len(S.idx)} samples "
            "lie near it after the rigid fit"
        )
    return best[1], best[2], common


@dataclass(frozen=True)
class _ZFit:
    """One z-error model fitted: its name, the solution x, its aligner and robust residual RMS (m)."""

    name: str
    x: Array
    aligner: _Aligner
    rms: float


def _fit_z_models(
    S: _Samples, common: NDArray[np.bool_], x_start: Array, z_models: Sequence[str], saturation: float,
    z_weight: float, prior: PosePrior | None,
) -> list[_ZFit]:  # fmt: skip
    """Each model of ``z_models`` fitted on the trimmed samples from the saturation fit's pose, with the pose
    prior (None: none)."""
    fits = []
    for name in z_models:
        basis = z_basis(name, S.ps, saturation)
        al = _Aligner(S.p[S.idx][common], S.cloud, S.cloud_t, z_weight, (), 0.005, 1e-6, basis=basis[S.idx][common],
                      prior=prior)  # fmt: skip
        x0 = np.concatenate([x_start[:6], np.zeros(basis.shape[1])])
        xm, _ = al.solve(x0, iterations=6)
        e = al.linearize(xm)[0]
        rms = float(np.sqrt(np.mean(np.minimum(np.sum(e**2, axis=1), (3 * al.f_scale) ** 2))))
        fits.append(_ZFit(name, xm, al, rms))
    return fits


def _medoid_registration(
    fits: Sequence[_ZFit], saturation: float, samples: int, axis_tol: float, unmodelled: tuple[float, float]
) -> Registration:
    """The z models' fits differ too little to choose among them (the hand's wander dominates the residual), so
    the pose is the medoid of theirs (robust to one shape that trades z for tilt), and how far the others tilt
    it is part of its uncertainty, with what no fit can see (:func:`_unseen_covariance`; ``unmodelled``: the
    x/y and the constant z error's standard deviations, m)."""
    T_fits = [_T_ws_of(f.x) for f in fits]
    spread = [float(sum(np.linalg.norm(_xi(Ta, Tb)[:3]) for Tb in T_fits)) for Ta in T_fits]
    k = int(np.argmin(spread))
    f = fits[k]
    reg = Registration(
        T_fits[k],
        "automatic",
        z_model=f.name,
        z_coefficients=tuple(map(float, f.x[6:])),
        z_bias_saturation=saturation,
        samples=samples,
        axis_tol=axis_tol,
    )
    fit, axes, extent = _residual_structure(f.aligner, f.x)
    unseen = _unseen_covariance(f.aligner, f.x, fit, axes, unmodelled[0] / extent, unmodelled[1])
    cov = _pose_covariance(f.aligner, f.x, unseen=unseen)
    return _with_uncertainty(reg, cov, [(g.name, T_g, g.rms) for g, T_g in zip(fits, T_fits, strict=True)],
                             unmodelled[0], float(np.sqrt(np.mean(fit**2))))  # fmt: skip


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
    unmodelled_z: float = 0.030,
) -> Registration:
    """Estimate ``T_work_source`` from the tip trajectory alone (automatic registration), with its uncertainty
    (the model and its steps: this module's docstring). Raises ValidationError when the demonstration does not
    follow the path (residual, inliers or coverage out of bounds).

    Parameters
    ----------
    t, p_source : ndarray (N,) and (N, 3)
        Sample times (s) and tip positions in the source frame (m).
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
    inlier_distance, max_residual_xy, min_coverage : float
        Lateral distance (m) within which a sample follows the path; the largest accepted RMS lateral residual
        (m) of those samples; the smallest accepted fraction of the path they cover.
    standoff : float
        Height (m) of the nozzle tip above the bead line while gluing.
    p_sensor : ndarray (N, 3), optional
        Sensor positions (source frame): the z error grows with their distance (default: the tip positions).
    bias_saturation : sequence of float
        Candidate distances (m) beyond which the z bias stops growing (``inf``: never); the best fit wins.
    z_models : sequence of str
        The z-error shapes compared (:data:`Z_MODELS`): the medoid of their poses is used, the tilt between it
        and the others is part of the uncertainty (a source tilted about an axis in the glass plane and a z
        error that varies across the glass look alike: the tilt is only as well known as the error's shape).
    prior_T_work_source, prior_covariance : ndarray (4, 4) and (6, 6), optional
        A Gaussian prior on the pose (e.g. a tracker field calibration's): ``T_work_source = exp(xi) T``, ``xi``
        (work-frame rotation vector rad, translation m) of that covariance; the fit refines within it.
    axis_tol : float
        Bound (rad) on the nozzle-axis tilt the uncertainty may cause (:attr:`Registration.flagged`).
    unmodelled_xy, unmodelled_z : float
        Standard deviations (m, models): of the tracker's x/y distortion over the glass, which no fit can tell
        from a shifted source (issue 14's fields reach 5 mm; over the samples' radius, a yaw); of the part of its
        z error constant over the glass, exactly a shift of the source along its z (half the paper's ~60 mm).
    """
    if tuple(bias_powers) not in ((), (2,)):
        raise ValueError(
            f"bias_powers must be (2,) or (), got {tuple(bias_powers)}: use z_models for other shapes"
        )
    S = _samples(t, p_source, p_sensor, paths, standoff, max_samples)
    x_rigid = np.concatenate([_refine_rigid(S, _global_starts(S, T_work_source_init), paths),
                              np.zeros(len(tuple(bias_powers)))])  # fmt: skip
    o = _BiasOptions(z_weight, tuple(bias_powers), inlier_distance)
    x_bias, saturation, common = _fit_saturation(S, paths, x_rigid, bias_saturation, o)
    prior = _pose_prior(prior_T_work_source, prior_covariance)
    models = tuple(z_models) if tuple(bias_powers) else ("none",)  # no bias model, as asked
    fits = _fit_z_models(S, common, x_bias, models, saturation, z_weight, prior)
    reg = _medoid_registration(fits, saturation, len(S.idx), axis_tol, (unmodelled_xy, unmodelled_z))
    return _score_registration(
        reg, S.p, paths, inlier_distance, max_residual_xy, min_coverage, check=True, p_sensor=S.ps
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

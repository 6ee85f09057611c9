"""The tracker's slow errors seen through the demonstration's geometry: its orientation error from the tip's
height above the glass (:func:`estimate_tilt_error`) and its x/y offset from the lateral residual
(:func:`estimate_path_offset`), both smooth cubic B-splines with a ridge prior."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .model import Array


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


def _spline_at(t: Array, t0: float, spacing: float, coefficients: Array) -> Array:
    """A cubic B-spline of vectors (coefficients (K, 3)) at times (N,): (N, 3) (held beyond its span)."""
    k, B = _bspline_basis(t, t0, spacing, len(coefficients))
    return np.einsum("nj,njc->nc", B, coefficients[k[:, None] + np.arange(4)])


def _bin_means(x: Array, width: float, *values: Array) -> list[Array]:
    """Means over bins ``width`` long along ``x`` (increasing) of ``x`` and of each of ``values`` ((N,) or
    (N, C)), the bins without samples left out: the data of a fit as one observation per bin."""
    b = np.floor((x - x[0]) / width).astype(np.intp)
    cnt = np.bincount(b)
    ok = cnt > 0

    def mean(v: Array) -> Array:
        if v.ndim == 1:
            return (np.bincount(b, v) / np.maximum(cnt, 1))[ok]
        return np.stack([np.bincount(b, v[:, c]) / np.maximum(cnt, 1) for c in range(v.shape[1])], axis=1)[ok]

    return [mean(v) for v in (x, *values)]


@dataclass(frozen=True)
class _VectorSpline:
    """The design of ``y = e(x) . J``, ``e`` a cubic B-spline of 3 components on knots ``t0 + k spacing`` (n of
    them): per observation the 12 columns of its coefficients it touches (M, 12) and their factors (M, 12)."""

    t0: float
    n: int
    cols: NDArray[np.intp]
    A: Array


def _vector_spline(x: Array, J: Array, spacing: float) -> _VectorSpline:
    """The design of a vector spline observed along ``J`` (M, 3) at ``x`` (M,), its knots covering x."""
    t0 = float(x[0]) - spacing
    n = math.ceil((float(x[-1]) - t0) / spacing) + 3
    k, B = _bspline_basis(x, t0, spacing, n)
    cols = ((k[:, None] + np.arange(4))[:, :, None] * 3 + np.arange(3)).reshape(len(x), 12)
    A = (B[:, :, None] * J[:, None, :]).reshape(len(x), 12)
    return _VectorSpline(t0, n, cols, A)


def _spline_ridge(n: int, prior: float) -> Array:
    """The prior of a vector spline's coefficients (3 n, 3 n): a ridge on them and on their second
    differences, ``1 / prior**2`` each."""
    D = np.diff(np.eye(n), 2, axis=0)
    return np.asarray(np.kron(D.T @ D + np.eye(n), np.eye(3)) / prior**2, dtype=np.float64)


def _huber_fit(A: Array, cols: NDArray[np.intp], y: Array, P: Array, noise: float, iterations: int) -> Array:
    """Sparse regularised least squares ``y ~ sum A * x[cols]`` with the prior ``P``, each observation of
    standard deviation ``noise``, reweighted ``iterations`` times with Huber weights (threshold 2 noise)."""
    m = len(P)
    w = np.ones(len(y))
    x: Array = np.zeros(m)
    for _ in range(iterations):
        wa = A * (w / noise**2)[:, None]
        H = P.copy()
        g = np.zeros(m)
        np.add.at(H, (cols[:, :, None], cols[:, None, :]), wa[:, :, None] * A[:, None, :])
        np.add.at(g, cols, wa * y[:, None])
        x = np.asarray(np.linalg.solve(H, g), dtype=np.float64)
        r = y - np.sum(A * x[cols], axis=1)
        c = 2.0 * noise
        w = np.where(np.abs(r) <= c, 1.0, c / np.maximum(np.abs(r), 1e-300))
    return x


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
        return _spline_at(t, self.t0, self.spacing, self.coefficients)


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
    n_samples = len(t)
    Z = np.ones((n_samples, 1)) if nuisance is None else np.column_stack([np.ones(n_samples), nuisance])
    # What else moves the height (the hand, the z model) is correlated over a fraction of a second, not white:
    # one observation per bin, so many samples of one slow wobble do not outvote the prior.
    tb, h, J, Z = _bin_means(t, bin_time, np.asarray(height, dtype=np.float64),
                             np.asarray(lever_x_normal, dtype=np.float64), Z)  # fmt: skip
    d = _vector_spline(tb, J, spacing)
    # spline coefficients, then the offset and the nuisance terms (free; a term the data do not vary stays 0)
    nz, n = Z.shape[1], d.n
    cols = np.concatenate([d.cols, np.broadcast_to(3 * n + np.arange(nz), (len(tb), nz))], axis=1)
    A = np.concatenate([d.A, Z], axis=1)
    P = np.zeros((3 * n + nz, 3 * n + nz))
    P[: 3 * n, : 3 * n] = _spline_ridge(n, prior)
    P[3 * n :, 3 * n :] = 1e-12 * np.eye(nz)
    x = _huber_fit(A, cols, h, P, noise, iterations)
    tilt = np.sum(A[:, :12] * x[cols[:, :12]], axis=1)
    other = Z @ x[3 * n :]
    return TiltEstimate(
        d.t0,
        spacing,
        x[: 3 * n].reshape(n, 3),
        float(x[3 * n]),
        float(np.sqrt(np.mean((h - other - tilt) ** 2))),
        float(np.sqrt(np.mean(tilt**2))),
        n_samples,
    )


def estimate_path_offset(
    s: Array,
    lateral: Array,
    side: Array,
    *,
    spacing: float = 0.2,
    prior: float = 0.004,
    noise: float = 0.004,
    bin_length: float = 0.01,
    period: float | None = None,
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
    period : float, optional
        A closed bead's length (m): the spline is then periodic, so the offset where the bead ends is the one
        where it starts (the same place under a static field). Without it the along-path component past the
        last corner is only extrapolated: on the shared worlds that made a spurious ~1 mm shift at the bead's
        end even with a tracker of white noise only, and the speed ramp there was read 10-20 % slow.

    Returns
    -------
    (offset (N, 3) m, spline coefficients (K, 3))
    """
    s = np.asarray(s, dtype=np.float64)
    sb, lb, Jb = _bin_means(s, bin_length, np.asarray(lateral, dtype=np.float64), side)
    if period is not None:
        return _periodic_path_offset(s, sb, lb, Jb, period, spacing, prior, noise)
    d = _vector_spline(sb, Jb, spacing)
    cols, A, n = d.cols, d.A, d.n
    H = _spline_ridge(n, prior)
    g = np.zeros(3 * n)
    np.add.at(H, (cols[:, :, None], cols[:, None, :]), A[:, :, None] * A[:, None, :] / noise**2)
    np.add.at(g, cols, A * (lb / noise**2)[:, None])
    x = np.asarray(np.linalg.solve(H, g), dtype=np.float64).reshape(n, 3)
    return _spline_at(s, d.t0, spacing, x), x


def _ring_basis(x: Array, period: float, n: int) -> tuple[NDArray[np.intp], Array]:
    """The uniform cubic B-spline basis on a ring of ``n`` knots over one ``period``: for each x (N,) the
    indices (N, 4) of its 4 non-zero basis functions (the last ones wrap onto the first) and their values."""
    k, B = _bspline_basis(np.mod(x, period), 0.0, period / n, n + 3)
    return np.mod(k[:, None] + np.arange(4), n), B


def _periodic_path_offset(
    s: Array, sb: Array, lb: Array, Jb: Array, period: float, spacing: float, prior: float, noise: float
) -> tuple[Array, Array]:
    """:func:`estimate_path_offset` on a closed bead: the same fit with a periodic spline (bins ``sb``, their
    mean lateral residuals ``lb`` and side directions ``Jb``)."""
    n = max(4, round(period / spacing))
    idx, B = _ring_basis(sb, period, n)
    cols = (idx[:, :, None] * 3 + np.arange(3)).reshape(len(sb), 12)
    A = (B[:, :, None] * Jb[:, None, :]).reshape(len(sb), 12)
    D = np.roll(np.eye(n), -1, axis=1) - 2 * np.eye(n) + np.roll(np.eye(n), 1, axis=1)  # second differences
    H = np.kron(D.T @ D + np.eye(n), np.eye(3)) / prior**2
    g = np.zeros(3 * n)
    np.add.at(H, (cols[:, :, None], cols[:, None, :]), A[:, :, None] * A[:, None, :] / noise**2)
    np.add.at(g, cols, A * (lb / noise**2)[:, None])
    x = np.asarray(np.linalg.solve(H, g), dtype=np.float64).reshape(n, 3)
    kk, BB = _ring_basis(s, period, n)
    return np.einsum("nj,njc->nc", BB, x[kk]), x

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
    b = np.floor((s - s[0]) / bin_length).astype(np.intp)
    cnt = np.bincount(b)
    ok = cnt > 0
    sb = (np.bincount(b, s) / np.maximum(cnt, 1))[ok]
    lb = (np.bincount(b, lateral) / np.maximum(cnt, 1))[ok]
    Jb = np.stack([np.bincount(b, side[:, c]) / np.maximum(cnt, 1) for c in range(3)], axis=1)[ok]
    if period is None:
        t0 = float(sb[0]) - spacing
        n = math.ceil((float(sb[-1]) - t0) / spacing) + 3

        def basis(x: Array) -> tuple[NDArray[np.intp], Array]:
            k, B = _bspline_basis(x, t0, spacing, n)
            return k[:, None] + np.arange(4), B

        D = np.diff(np.eye(n), 2, axis=0)
    else:
        n = max(4, round(period / spacing))

        def basis(x: Array) -> tuple[NDArray[np.intp], Array]:
            # the same cubic pieces on a ring of n knots: the last basis functions wrap onto the first
            k, B = _bspline_basis(np.mod(x, period), 0.0, period / n, n + 3)
            return np.mod(k[:, None] + np.arange(4), n), B

        D = np.roll(np.eye(n), -1, axis=1) - 2 * np.eye(n) + np.roll(np.eye(n), 1, axis=1)
    idx, B = basis(sb)
    cols = (idx[:, :, None] * 3 + np.arange(3)).reshape(len(sb), 12)
    A = (B[:, :, None] * Jb[:, None, :]).reshape(len(sb), 12)
    H = np.kron(D.T @ D + np.eye(n), np.eye(3)) / prior**2
    g = np.zeros(3 * n)
    np.add.at(H, (cols[:, :, None], cols[:, None, :]), A[:, :, None] * A[:, None, :] / noise**2)
    np.add.at(g, cols, A * (lb / noise**2)[:, None])
    x = np.linalg.solve(H, g).reshape(n, 3)
    kk, BB = basis(s)
    off = np.einsum("nj,njc->nc", BB, x[kk])
    return off, x

"""Smooth correction models over the sensor's position: regularised polynomials and tensor cubic B-splines.

A :class:`FieldModel` is a linear basis ``phi(p)`` (N, K) over measured source-frame positions with zero
mean over the calibration's holds (the gauge: a constant correction is a shift of the source, see
docs/sim.md), a penalty matrix and the fitted coefficients (K, 6): columns 0-2 the position correction (m),
3-5 the orientation correction (rotation vector, rad). Positions outside the calibrated box are clamped to
its edge before evaluation (no polynomial extrapolation). :func:`choose_model` picks the kind, size and
regularisation by K-fold held-out error.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations_with_replacement
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from .._arrays import as_finite

__all__ = ["CANDIDATES", "SIZE_RANGE", "FieldModel", "choose_model", "fit_coefficients"]

Array = NDArray[np.float64]

#: (kind, size, regularisation) tried by :func:`choose_model`: polynomial degree or B-spline intervals per axis
CANDIDATES: tuple[tuple[str, int, float], ...] = tuple(
    [("polynomial", d, lam) for d in (2, 3, 4) for lam in (1e-7, 1e-5, 1e-3)]
    + [("bspline", n, lam) for n in (2, 3) for lam in (1e-4, 1e-2, 1.0)]
)


#: The sizes a model may have (polynomial degree, B-spline intervals per axis), inclusive: the solver tries
#: degrees 2-4 and 2-3 intervals (:data:`CANDIDATES`); a file is refused outside these ranges, so a corrupt
#: size cannot ask for millions of basis functions (a 6-interval B-spline has 729, evaluated 8,192 samples at a
#: time: 48 MB).
SIZE_RANGE: dict[str, tuple[int, int]] = {"polynomial": (1, 6), "bspline": (1, 6)}

#: The farthest a calibrated box may reach from the tracker source (m): far beyond any tracker's range; and
#: the thinnest it may be per axis (m), as positions are scaled by its size.
MAX_BOX_M = 100.0
MIN_BOX_SPAN_M = 0.001
#: The largest coefficient a model file may hold (m, rad per unit of a basis function, whose values lie in
#: [-1, 1]): a fitted tracker correction is centimetres; this keeps every evaluation finite.
MAX_COEFFICIENT = 1000.0

_PENALTIES: dict[tuple[str, int], Array] = {}


def _exponents(degree: int) -> list[tuple[int, int, int]]:
    out = []
    for d in range(1, degree + 1):
        for combo in combinations_with_replacement(range(3), d):
            out.append(tuple(combo.count(a) for a in range(3)))
    return out


@dataclass
class FieldModel:
    """A linear correction model (see the module docstring); plain data, JSON via :meth:`to_dict`.

    Attributes
    ----------
    kind : {"polynomial", "bspline"}
    size : int
        Polynomial degree or B-spline intervals per axis.
    regularisation : float
        Weight of the penalty (relative to the data's scale).
    lo, hi : (3,) m
        The calibrated box (positions are clamped into it).
    column_mean : (K,)
        Mean of each basis column over the holds (subtracted: zero-mean gauge).
    coef : (K, 6)
    """

    kind: str
    size: int
    regularisation: float
    lo: Array
    hi: Array
    column_mean: Array | None = None
    coef: Array | None = None

    # ---- basis ----------------------------------------------------------------------------------------
    def _unit(self, p: Array) -> Array:
        """Positions clamped into the box and scaled to [0, 1] per axis."""
        span = np.maximum(self.hi - self.lo, 1e-6)
        return np.clip((np.asarray(p, dtype=np.float64) - self.lo) / span, 0.0, 1.0)

    def raw_basis(self, p: Array) -> Array:
        """The basis (N, K) before the zero-mean shift."""
        u = self._unit(p)
        if self.kind == "polynomial":
            v = 2.0 * u - 1.0
            pw = [[np.ones(len(v))] for _ in range(3)]  # integer powers by repeated products
            for a in range(3):
                for _k in range(self.size):
                    pw[a].append(pw[a][-1] * v[:, a])
            ex = _exponents(self.size)
            B = np.empty((len(v), len(ex)))
            for c, e in enumerate(ex):
                np.multiply(pw[0][e[0]], pw[1][e[1]], out=B[:, c])
                B[:, c] *= pw[2][e[2]]
            return B
        n = self.size
        t = np.concatenate([[0.0] * 3, np.linspace(0.0, 1.0, n + 1), [1.0] * 3])
        per = [BSpline.design_matrix(np.clip(u[:, a], 0.0, 1.0), t, 3).toarray() for a in range(3)]
        B = per[0][:, :, None, None] * per[1][:, None, :, None] * per[2][:, None, None, :]
        return B.reshape(len(u), -1)

    def basis(self, p: Array) -> Array:
        B = self.raw_basis(p)
        return B - self.column_mean if self.column_mean is not None else B

    def penalty(self) -> Array:
        key = (self.kind, self.size)
        if key not in _PENALTIES:
            _PENALTIES[key] = self._penalty()
        return _PENALTIES[key]

    def _penalty(self) -> Array:
        """(K, K) penalty: identity for polynomials (higher degree weighted more), second differences along
        each axis for B-splines (plus a tiny ridge: the centred constant is a null direction)."""
        if self.kind == "polynomial":
            deg = np.array([sum(e) for e in _exponents(self.size)], dtype=float)
            return np.diag(deg**2)
        m = self.size + 3
        D = np.diff(np.eye(m), 2, axis=0)
        eye = np.eye(m)
        P = np.zeros((m**3, m**3))
        for a in range(3):
            mats = [eye, eye, eye]
            mats[a] = D.T @ D
            P += np.kron(np.kron(mats[0], mats[1]), mats[2])
        return P + 1e-6 * np.eye(m**3)

    @property
    def n_basis(self) -> int:
        return len(_exponents(self.size)) if self.kind == "polynomial" else (self.size + 3) ** 3

    # ---- evaluation -----------------------------------------------------------------------------------
    def correction(self, p: Array) -> tuple[Array, Array]:
        """(position correction (N, 3) m, orientation correction (N, 3) rad) at measured positions (N, 3)."""
        if self.coef is None:
            raise ValueError("the field model is not fitted")
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        offset = (self.column_mean @ self.coef) if self.column_mean is not None else np.zeros(6)
        C = np.empty((len(p), 6))
        for a in range(0, len(p), 8192):  # in cache-sized chunks: the basis is K times the samples
            C[a : a + 8192] = self.raw_basis(p[a : a + 8192]) @ self.coef - offset
        return C[:, :3], C[:, 3:]

    def inside(self, p: Array, margin: float = 0.0) -> NDArray[np.bool_]:
        p = np.atleast_2d(p)
        return ((p >= self.lo - margin) & (p <= self.hi + margin)).all(axis=1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "size": self.size,
            "regularisation": self.regularisation,
            "box_lo_m": self.lo.tolist(),
            "box_hi_m": self.hi.tolist(),
            "column_mean": None if self.column_mean is None else self.column_mean.tolist(),
            "coefficients": None if self.coef is None else self.coef.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FieldModel:
        """The model of a tracker-cal.json's ``model`` object; ``ValueError`` naming the key for a value
        out of its range (:data:`SIZE_RANGE`: the work and memory of an evaluation are bounded) or an array
        of the wrong shape or not finite."""
        if not isinstance(d, dict):
            raise ValueError("model: not an object")
        kind = d["kind"]
        if kind not in SIZE_RANGE:
            raise ValueError(f"model.kind: unknown field model kind {kind!r}")
        size, lo_size, hi_size = d["size"], *SIZE_RANGE[kind]
        if not isinstance(size, int) or isinstance(size, bool) or not lo_size <= size <= hi_size:
            raise ValueError(
                f"model.size: a whole number from {lo_size} to {hi_size} for a {kind}, got {size!r}"
            )
        lam = float(d["regularisation"])
        if not (np.isfinite(lam) and lam >= 0.0):
            raise ValueError(f"model.regularisation: must be finite and >= 0, got {lam}")
        lo = as_finite(d["box_lo_m"], (3,), "model.box_lo_m", MAX_BOX_M)
        hi = as_finite(d["box_hi_m"], (3,), "model.box_hi_m", MAX_BOX_M)
        if not (hi - lo >= MIN_BOX_SPAN_M).all():
            raise ValueError(f"model.box_hi_m: must exceed box_lo_m by {MIN_BOX_SPAN_M:g} m on every axis")
        m = cls(kind, size, lam, lo, hi)
        if d.get("column_mean") is not None:
            # the mean of basis values, which lie in [-1, 1]
            m.column_mean = as_finite(d["column_mean"], (m.n_basis,), "model.column_mean", 1.0 + 1e-9)
        if d.get("coefficients") is not None:
            m.coef = as_finite(d["coefficients"], (m.n_basis, 6), "model.coefficients", MAX_COEFFICIENT)
        return m


def fit_coefficients(model: FieldModel, B: Array, Y: Array, w: Array) -> Array:
    """Weighted, penalised least squares ``min sum w_i |B_i c - Y_i|^2 + lam * tr(c' P c)`` -> (K, 6).

    ``lam`` is ``model.regularisation`` times the mean diagonal of ``B' W B`` (scale-free)."""
    BW = B * w[:, None]
    G = B.T @ BW
    lam = model.regularisation * max(float(np.trace(G)) / max(G.shape[0], 1), 1e-12)
    return np.linalg.solve(G + lam * model.penalty(), BW.T @ Y)


def _folds(n: int, k: int) -> list[NDArray[np.intp]]:
    return [np.arange(i, n, k) for i in range(k)]


def choose_model(
    p_meas: Array,
    Y: Array,
    w: Array,
    lo: Array,
    hi: Array,
    *,
    candidates: tuple[tuple[str, int, float], ...] = CANDIDATES,
    k_fold: int = 5,
    rotation_scale: float = 0.3,
) -> tuple[FieldModel, list[dict[str, Any]]]:
    """The candidate with the smallest K-fold held-out error, refitted on all holds.

    Parameters
    ----------
    p_meas : (N, 3) m
        Measured hold positions.
    Y : (N, 6)
        Targets: position (m) and orientation (rad) corrections.
    w : (N,)
        Hold weights (0: left out).
    rotation_scale : float
        m per rad when the held-out error adds position and orientation.

    Returns
    -------
    (model, table)
        ``table``: per candidate, its held-out position and orientation RMS (mm, deg).
    """
    n = len(p_meas)
    use = w > 0
    table = []
    best, best_err = None, np.inf
    for kind, size, lam in candidates:
        m = FieldModel(kind, size, lam, lo, hi)
        if m.n_basis >= 0.8 * use.sum():  # too many unknowns for the holds
            continue
        B = m.raw_basis(p_meas)
        sq_p, sq_r, cnt = 0.0, 0.0, 0
        for test in _folds(n, k_fold):
            train = np.ones(n, bool)
            train[test] = False
            ww = w * train
            mean = (B * ww[:, None]).sum(0) / ww.sum()
            c = fit_coefficients(m, B - mean, Y, ww)
            r = (B[test] - mean) @ c - Y[test]
            t_ok = use[test]
            sq_p += float((r[t_ok, :3] ** 2).sum())
            sq_r += float((r[t_ok, 3:] ** 2).sum())
            cnt += int(t_ok.sum())
        rms_p, rms_r = np.sqrt(sq_p / max(cnt, 1)), np.sqrt(sq_r / max(cnt, 1))
        err = rms_p**2 + (rotation_scale * rms_r) ** 2
        table.append({"kind": kind, "size": size, "regularisation": lam,
                      "held_out_position_mm": rms_p * 1e3, "held_out_rotation_deg": np.degrees(rms_r)})  # fmt: skip
        if err < best_err:
            best, best_err = m, err
    if best is None:
        raise ValueError(f"too few holds ({int(use.sum())}) for any field model")
    B = best.raw_basis(p_meas)
    best.column_mean = (B * w[:, None]).sum(0) / w.sum()
    best.coef = fit_coefficients(best, B - best.column_mean, Y, w)
    return best, table

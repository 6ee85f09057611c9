"""The automatic registration's solver: robust point-to-curve Gauss-Newton alignment of source-frame samples
to the work-frame path, its pose parameters ``x = (rotvec, t, bias)`` and the work-frame pose error ``xi``."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from .. import frames
from .model import Array

#: a whitened Gaussian prior on the pose: ``x -> (r (6,), G (6, 6))``, cost ``|r|**2 / 2``
PosePrior = Callable[[Array], tuple[Array, Array]]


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
        prior: PosePrior | None = None,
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
        return frames.rotvec_to_matrix(x[:3]), x[3:6], x[6:]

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
        delta = np.asarray(-np.linalg.solve(H + 1e-12 * np.eye(n), g), dtype=np.float64)
        R, t, bias = self.unpack(x)
        R_new = frames.rotvec_to_matrix(delta[:3]) @ R
        x_new = np.concatenate([frames.matrix_to_rotvec(R_new), t + delta[3:6], bias + delta[6:]])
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
        [frames.matrix_to_rotvec(T_source_work[:3, :3]), T_source_work[:3, 3], np.zeros(n_bias)]
    )


def _T_ws_of(x: Array) -> Array:
    T_sw = np.eye(4)
    T_sw[:3, :3] = frames.rotvec_to_matrix(x[:3])
    T_sw[:3, 3] = x[3:6]
    return np.asarray(np.linalg.inv(T_sw), dtype=np.float64)


def _xi(T_ws: Array, T_ref: Array) -> Array:
    """``xi`` (6,) with ``T_ws = exp(xi) T_ref`` to first order: work-frame rotation vector, translation."""
    return np.concatenate(
        [frames.matrix_to_rotvec(T_ws[:3, :3] @ T_ref[:3, :3].T), T_ws[:3, 3] - T_ref[:3, 3]]
    )

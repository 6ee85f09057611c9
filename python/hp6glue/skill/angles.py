"""The angle conventions of ``docs/conventions.md``: the path frame P = (t, -n x t, -n) and the gun's (work,
travel, spin) angles in it, ``R_P_T = Ry(travel) @ Rx(work) @ Rz(spin)``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import frames
from .model import Array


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


def angles_to_matrix(work: ArrayLike, travel: ArrayLike, spin: ArrayLike) -> Array:
    """``R_P_T = Ry(travel) @ Rx(work) @ Rz(spin)`` for arrays of angles (rad): (N,) -> (N, 3, 3)."""
    w, tr, sp = (np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (work, travel, spin))
    w, tr, sp = np.broadcast_arrays(w, tr, sp)
    zero = np.zeros_like(w)
    Ry = frames.rotvec_to_matrix(np.stack([zero, tr, zero], axis=-1))
    Rx = frames.rotvec_to_matrix(np.stack([w, zero, zero], axis=-1))
    Rz = frames.rotvec_to_matrix(np.stack([zero, zero, sp], axis=-1))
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

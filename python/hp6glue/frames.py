"""Rotations, rigid transforms and frame chains of the cell (computed in the C++ core).

Conventions
-----------
- Polhemus azimuth, elevation, roll: ``R = Rz(az) @ Ry(el) @ Rx(roll)``; ``v_source = R @ v_sensor``.
- Motoman RECTAN angles Rx, Ry, Rz (fixed-axis X-Y-Z): ``R = Rz(rz) @ Ry(ry) @ Rx(rx)``. The same
  matrix as Polhemus for ``(az, el, roll) == (rz, ry, rx)``.
- Euler angles are in **degrees** in this module's ``*_to_matrix`` / ``matrix_to_*`` functions, because
  they exist only at file boundaries (LIBERTY, INFORM). Everything else is SI (m, rad).
- At gimbal lock (el or ry = +-90 deg) the canonical answer has roll (rx) = 0 and puts the whole
  rotation about the vertical into az (rz); the returned angles always reproduce the matrix.
  Ranges: az, roll, rx, rz in (-180, 180]; el, ry in [-90, 90].
- Quaternions are ``(w, x, y, z)``, unit, with ``w >= 0`` unless made sign-continuous.
- ``T_a_b`` is the pose of frame b in frame a: ``p_a = T_a_b @ p_b``, ``T_a_c = T_a_b @ T_b_c``.

Every function accepts one item (``(3,)``, ``(4,)``, ``(3, 3)``, ``(4, 4)``) or a batch ``(N, ...)`` and
returns the same form. Wrong shapes, NaN/inf and non-orthonormal matrices raise ``ValueError`` naming
the argument and the offending index.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._arrays import as_batch as _batch

__all__ = [
    "polhemus_to_matrix",
    "matrix_to_polhemus",
    "motoman_to_matrix",
    "matrix_to_motoman",
    "motoman_pose",
    "quat_to_matrix",
    "matrix_to_quat",
    "rotvec_to_matrix",
    "matrix_to_rotvec",
    "quat_to_rotvec",
    "rotvec_to_quat",
    "quat_canonical",
    "quat_continuous",
    "quat_multiply",
    "quat_conjugate",
    "quat_angle",
    "quat_slerp",
    "quat_average",
    "check_rotation",
    "check_transform",
    "make_transform",
    "compose",
    "invert",
    "apply",
    "FrameGraph",
]

Array = NDArray[np.float64]


def _out(result: Array, single: bool) -> Array:
    return result[0] if single else result


def _apply(core: Callable[[Array, str], Array], x: ArrayLike, shape: tuple[int, ...], name: str) -> Array:
    """``core`` (a batched C++ conversion) on ``x``, one item or a batch of ``shape`` items."""
    a, single = _batch(x, shape, name)
    return _out(core(a, name), single)


# ---- Euler sets ---------------------------------------------------------------------------------


def polhemus_to_matrix(aer_deg: ArrayLike) -> Array:
    """Polhemus azimuth, elevation, roll (degrees) to rotation matrices.

    Parameters
    ----------
    aer_deg : array_like, shape (3,) or (N, 3)
        Azimuth, elevation, roll in degrees.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
        ``Rz(az) @ Ry(el) @ Rx(roll)``: the sensor's orientation in the source frame.
    """
    a, single = _batch(aer_deg, (3,), "aer_deg")
    return _out(_core.zyx_to_matrix(np.deg2rad(a), "aer_deg"), single)


def matrix_to_polhemus(R: ArrayLike) -> Array:
    """Rotation matrices to Polhemus azimuth, elevation, roll (degrees), shape (3,) or (N, 3)."""
    m, single = _batch(R, (3, 3), "R")
    return _out(np.rad2deg(_core.matrix_to_zyx(m, "R")), single)


def motoman_to_matrix(rxyz_deg: ArrayLike) -> Array:
    """Motoman fixed-axis X-Y-Z angles (Rx, Ry, Rz in degrees) to matrices ``Rz @ Ry @ Rx``.

    Parameters
    ----------
    rxyz_deg : array_like, shape (3,) or (N, 3)

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
    """
    a, single = _batch(rxyz_deg, (3,), "rxyz_deg")
    return _out(_core.xyz_fixed_to_matrix(np.deg2rad(a), "rxyz_deg"), single)


def matrix_to_motoman(R: ArrayLike) -> Array:
    """Rotation matrices to Motoman Rx, Ry, Rz (degrees), shape (3,) or (N, 3)."""
    m, single = _batch(R, (3, 3), "R")
    return _out(np.rad2deg(_core.matrix_to_xyz_fixed(m, "R")), single)


def motoman_pose(xyz_m: ArrayLike, rxyz_deg: ArrayLike) -> Array:
    """Rigid transforms from translations (m) and Motoman (or URDF rpy) angles Rx, Ry, Rz (degrees).

    The one place poses written as position + fixed-axis X-Y-Z angles become matrices (cell files,
    tool files, INFORM RECTAN positions after their mm are converted).

    Parameters
    ----------
    xyz_m : array_like, shape (3,) or (N, 3)
    rxyz_deg : array_like, shape (3,) or (N, 3)

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
        ``[Rz @ Ry @ Rx | xyz]``.
    """
    return make_transform(motoman_to_matrix(rxyz_deg), xyz_m)


# ---- quaternions and rotation vectors ------------------------------------------------------------


def quat_to_matrix(q: ArrayLike) -> Array:
    """Quaternions ``(w, x, y, z)`` (normalised first) to matrices: (4,) -> (3, 3), (N, 4) -> (N, 3, 3)."""
    return _apply(_core.quat_to_matrix, q, (4,), "q")


def matrix_to_quat(R: ArrayLike) -> Array:
    """Rotation matrices to unit quaternions ``(w, x, y, z)`` with ``w >= 0``: (N, 3, 3) -> (N, 4)."""
    return _apply(_core.matrix_to_quat, R, (3, 3), "R")


def rotvec_to_matrix(rotvec: ArrayLike) -> Array:
    """Rotation vectors (axis * angle, rad) to matrices: (N, 3) -> (N, 3, 3)."""
    return _apply(_core.rotvec_to_matrix, rotvec, (3,), "rotvec")


def matrix_to_rotvec(R: ArrayLike) -> Array:
    """Rotation matrices to rotation vectors (rad, angle in [0, pi]): (N, 3, 3) -> (N, 3)."""
    return _apply(_core.matrix_to_rotvec, R, (3, 3), "R")


def quat_to_rotvec(q: ArrayLike) -> Array:
    """Quaternions ``(w, x, y, z)`` to rotation vectors (rad): (N, 4) -> (N, 3)."""
    return _apply(_core.quat_to_rotvec, q, (4,), "q")


def rotvec_to_quat(rotvec: ArrayLike) -> Array:
    """Rotation vectors (rad) to quaternions ``(w, x, y, z)``, ``w >= 0``: (N, 3) -> (N, 4)."""
    return _apply(_core.rotvec_to_quat, rotvec, (3,), "rotvec")


def quat_canonical(q: ArrayLike) -> Array:
    """Normalise quaternions and flip them to ``w >= 0``: (N, 4) -> (N, 4)."""
    a, single = _batch(q, (4,), "q")
    return _out(_core.quat_canonicalize(a), single)


def quat_continuous(q: ArrayLike) -> Array:
    """Normalise a sequence of quaternions and flip signs so that neighbours have a positive dot.

    Parameters
    ----------
    q : array_like, shape (N, 4)

    Returns
    -------
    ndarray, shape (N, 4)
        The same rotations, sign-continuous along the sequence (suitable for filtering).
    """
    a, _ = _batch(q, (4,), "q")
    return _core.quat_make_continuous(a)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a * b`` (the rotation ``R(a) @ R(b)``); either may be a single (4,)."""
    qa, sa = _batch(a, (4,), "a")
    qb, sb = _batch(b, (4,), "b")
    return _out(_core.quat_multiply(qa, qb), sa and sb)


def quat_conjugate(q: ArrayLike) -> Array:
    """Conjugate (the inverse rotation) of unit quaternions."""
    a, single = _batch(q, (4,), "q")
    out = a * np.array([1.0, -1.0, -1.0, -1.0])
    return _out(out, single)


def quat_angle(a: ArrayLike, b: ArrayLike) -> Array:
    """Angle (rad, in [0, pi]) of the rotation between ``a`` and ``b``, row by row: (N,)."""
    qa, sa = _batch(a, (4,), "a")
    qb, sb = _batch(b, (4,), "b")
    if qa.shape[0] != qb.shape[0]:
        n = max(qa.shape[0], qb.shape[0])
        qa = np.ascontiguousarray(np.broadcast_to(qa, (n, 4)))
        qb = np.ascontiguousarray(np.broadcast_to(qb, (n, 4)))
    out = _core.quat_angle_between(qa, qb)
    return out[0] if (sa and sb) else out


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> Array:
    """Spherical linear interpolation along the shorter arc.

    Parameters
    ----------
    q0, q1 : array_like, shape (4,) or (N, 4)
    t : float or array_like, shape (N,)
        Interpolation parameter in [0, 1].

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
    """
    a, sa = _batch(q0, (4,), "q0")
    b, sb = _batch(q1, (4,), "q1")
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
    n = max(a.shape[0], b.shape[0], tt.shape[0])
    a = np.ascontiguousarray(np.broadcast_to(a, (n, 4)))
    b = np.ascontiguousarray(np.broadcast_to(b, (n, 4)))
    tt = np.ascontiguousarray(np.broadcast_to(tt, (n,)))
    out = _core.quat_slerp(a, b, tt)
    return out[0] if (sa and sb and np.ndim(t) == 0) else out


def quat_average(q: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Weighted average rotation (Markley et al. 2007), sign-invariant.

    Parameters
    ----------
    q : array_like, shape (N, 4)
    weights : array_like, shape (N,), optional
        Non-negative weights with a positive sum; equal weights by default.

    Returns
    -------
    ndarray, shape (4,)
        Unit quaternion with ``w >= 0``.
    """
    a, _ = _batch(q, (4,), "q")
    w = np.ones(a.shape[0]) if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
    return _core.quat_average(a, w)


def check_rotation(R: ArrayLike, name: str = "R") -> None:
    """Raise ``ValueError`` naming ``name`` and the index unless every matrix is a proper rotation."""
    m, _ = _batch(R, (3, 3), name)
    _core.check_rotation_matrices(m, name)


def check_transform(T: ArrayLike, name: str = "T") -> None:
    """Raise ``ValueError`` naming ``name`` and the index unless every (4, 4) matrix is a rigid transform:
    finite, a proper rotation block, bottom row (0, 0, 0, 1)."""
    b, _ = _batch(T, (4, 4), name)
    _core.check_transforms(b, name)


# ---- rigid transforms ---------------------------------------------------------------------------


def make_transform(R: ArrayLike | None = None, t: ArrayLike | None = None) -> Array:
    """Build 4x4 rigid transforms from rotations and translations.

    Parameters
    ----------
    R : array_like, shape (3, 3) or (N, 3, 3), optional
        Rotation (identity when omitted).
    t : array_like, shape (3,) or (N, 3), optional
        Translation in metres (zero when omitted).

    Returns
    -------
    ndarray, shape (4, 4) or (N, 4, 4)
    """
    Rm, sr = _batch(np.eye(3) if R is None else R, (3, 3), "R")
    tv, st = _batch(np.zeros(3) if t is None else t, (3,), "t")
    _core.check_rotation_matrices(Rm, "R")
    n = max(Rm.shape[0], tv.shape[0])
    if Rm.shape[0] not in (1, n) or tv.shape[0] not in (1, n):
        raise ValueError(f"R, t: batch sizes differ ({Rm.shape[0]} vs {tv.shape[0]})")
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = Rm
    T[:, :3, 3] = tv
    T[:, 3, 3] = 1.0
    if not np.isfinite(T).all():
        bad = int(np.flatnonzero(~np.isfinite(T).reshape(n, -1).all(axis=1))[0])
        raise ValueError(f"t[{bad}]: not finite")
    return _out(T, sr and st)


def compose(*transforms: ArrayLike) -> Array:
    """Compose rigid transforms left to right: ``compose(T_a_b, T_b_c) == T_a_c``.

    Each argument is (4, 4) or (N, 4, 4); single transforms broadcast over batches.
    """
    if not transforms:
        raise ValueError("compose: needs at least one transform")
    batches = [_batch(T, (4, 4), f"transforms[{k}]") for k, T in enumerate(transforms)]
    for k, (b, _) in enumerate(batches):
        _core.check_transforms(b, f"transforms[{k}]")
    acc, single = batches[0]
    for b, sb in batches[1:]:
        acc = _core.transform_compose(acc, b)
        single = single and sb
    return _out(acc, single)


def invert(T: ArrayLike) -> Array:
    """Rigid inverse: ``invert(T_a_b) == T_b_a``; (4, 4) or (N, 4, 4)."""
    a, single = _batch(T, (4, 4), "T")
    return _out(_core.transform_invert(a), single)


def apply(T: ArrayLike, points: ArrayLike) -> Array:
    """Map points: ``apply(T_a_b, p_b) == p_a``.

    Parameters
    ----------
    T : array_like, shape (4, 4) or (N, 4, 4)
    points : array_like, shape (3,) or (N, 3), metres

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
    """
    Tm, st = _batch(T, (4, 4), "T")
    p, sp = _batch(points, (3,), "points")
    return _out(_core.transform_apply(Tm, p), st and sp)


class FrameGraph:
    """Named frames joined by rigid transforms, e.g. the cell's floor F, tracker source S, robot base R.

    ``get(a, b)`` returns ``T_a_b`` composed along the unique chain, so the paper's
    ``T_E_S = T_E_R @ T_R_F @ T_F_S`` is ``graph.get("E", "S")``. Loops are rejected, since two chains
    between the same frames could disagree.

    Examples
    --------
    >>> g = FrameGraph({("F", "S"): T_F_S, ("R", "F"): T_R_F, ("E", "R"): T_E_R})
    >>> T_E_S = g.get("E", "S")
    """

    def __init__(
        self, edges: dict[tuple[str, str], ArrayLike] | Iterable[tuple[str, str, ArrayLike]] = ()
    ) -> None:
        self._g = _core.FrameGraph()
        items = ((a, b, T) for (a, b), T in edges.items()) if isinstance(edges, dict) else edges
        for a, b, T in items:
            self.set(a, b, T)

    def set(self, a: str, b: str, T_a_b: ArrayLike) -> None:
        """Add or replace the transform ``T_a_b`` (pose of frame b in frame a), shape (4, 4)."""
        T = np.ascontiguousarray(T_a_b, dtype=np.float64)
        if T.shape != (4, 4):
            raise ValueError(f"T_{a}_{b}: expected shape (4, 4), got {T.shape}")
        self._g.set(a, b, T)

    def get(self, a: str, b: str) -> Array:
        """``T_a_b``, shape (4, 4), composed along the chain of frames joining a and b."""
        return np.asarray(self._g.get(a, b))

    def path(self, a: str, b: str) -> list[str]:
        """The frames visited from a to b, both included."""
        return list(self._g.path(a, b))

    def remove(self, a: str, b: str) -> bool:
        """Remove the direct transform between a and b; returns whether there was one."""
        return bool(self._g.remove(a, b))

    @property
    def frames(self) -> list[str]:
        """Every frame name, sorted."""
        return list(self._g.frames())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and bool(self._g.has_frame(name))

    def __repr__(self) -> str:
        return f"FrameGraph(frames={self.frames})"

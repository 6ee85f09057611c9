"""The robot arm's kinematic twin: URDF loading, forward kinematics, Jacobians, closed-form and numeric
inverse kinematics (every branch), NX100 configuration flags (RCONF), path IK and joint pulses.

Everything is computed in the C++ core (``hp6glue._core``) on batched arrays with the GIL released.
Units: m, rad, rad/s. Poses are ``T_base_x`` (4x4, the pose of frame x in the robot base frame R).
The bundled HP6's default tip is ``tool0``: the flange frame E of the cell conventions (z out of the
flange face), so ``robot.fk(q)`` is ``T_R_E``. See docs/kinematics.md for every convention.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core

__all__ = ["JointLimits", "Robot", "hp6_urdf_path"]

Array = NDArray[np.float64]


def hp6_urdf_path() -> Path:
    """Path of the bundled Motoman HP6 URDF."""
    return Path(str(resources.files("hp6glue") / "data/robots/motoman_hp6/motoman_hp6.urdf"))


@dataclass(frozen=True)
class JointLimits:
    """Joint limits, one entry per movable joint (rad, rad/s; m, m/s for prismatic joints).

    Attributes
    ----------
    lower, upper, velocity : ndarray, shape (dof,)
    """

    lower: Array
    upper: Array
    velocity: Array


def _batch(a: ArrayLike, tail: tuple[int, ...], name: str) -> tuple[Array, bool]:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.shape == tail:
        return arr.reshape((1, *tail)), True
    if arr.ndim == len(tail) + 1 and arr.shape[1:] == tail:
        return arr, False
    want = ", ".join(str(d) for d in tail)
    raise ValueError(f"{name}: expected shape ({want}) or (N, {want}), got {arr.shape}")


class Robot:
    """A serial arm loaded from URDF.

    Use :meth:`hp6` for the bundled Motoman HP6 or :meth:`from_urdf` for any serial-chain URDF.
    """

    def __init__(self, model: _core.RobotModel) -> None:
        self._model = model

    # ---- construction ---------------------------------------------------------------------------
    @classmethod
    def hp6(cls) -> Robot:
        """The bundled Motoman HP6 (base ``base_link``, tip ``tool0`` = flange frame E)."""
        return cls.from_urdf(hp6_urdf_path(), base="base_link", tip="tool0")

    @classmethod
    def from_urdf(cls, path: str | Path, base: str = "base_link", tip: str = "tool0") -> Robot:
        """Load the serial chain ``base`` -> ``tip`` of a URDF file.

        Raises
        ------
        hp6glue.InputError
            Unreadable or invalid URDF, unknown links, no serial chain between them, missing meshes.
        """
        return cls(_core.RobotModel.from_urdf_file(str(path), base, tip))

    # ---- description ----------------------------------------------------------------------------
    @property
    def model(self) -> _core.RobotModel:
        """The C++ robot model (pass it to other ``_core`` functions, e.g. the collision scene)."""
        return self._model

    @property
    def name(self) -> str:
        return self._model.name

    @property
    def dof(self) -> int:
        return self._model.dof

    @property
    def joint_names(self) -> list[str]:
        return list(self._model.joint_names)

    @property
    def link_names(self) -> list[str]:
        """Every link from base to tip, in order (the rows of :meth:`link_poses`)."""
        return list(self._model.link_names)

    @property
    def frame_names(self) -> list[str]:
        """Frames accepted by ``frame=``: chain links and links fixed to them (e.g. ``flange``)."""
        return list(self._model.frame_names)

    @property
    def base(self) -> str:
        return self._model.base

    @property
    def tip(self) -> str:
        return self._model.tip

    @property
    def limits(self) -> JointLimits:
        lim = self._model.limits()
        return JointLimits(lim[:, 0].copy(), lim[:, 1].copy(), lim[:, 2].copy())

    def set_limits(
        self,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        velocity: ArrayLike | None = None,
    ) -> None:
        """Override joint limits (cell configuration); ``None`` keeps the current values.

        Parameters
        ----------
        lower, upper : array_like, shape (dof,), rad
        velocity : array_like, shape (dof,), rad/s, > 0
        """
        lim = self._model.limits()
        for col, v in enumerate((lower, upper, velocity)):
            if v is not None:
                arr = np.asarray(v, dtype=np.float64)
                if arr.shape != (self.dof,):
                    raise ValueError(f"limits: expected shape ({self.dof},), got {arr.shape}")
                lim[:, col] = arr
        self._model.set_limits(lim)

    def collision_geometry(self) -> list[dict]:
        """Collision geometry of the chain links: dicts with ``link``, ``type`` (mesh/box/cylinder/sphere),
        ``mesh_path`` (absolute), ``scale`` (3,), ``size`` (3,) and ``origin`` (4, 4) in the link frame."""
        return self._model.collision_geometry()

    # ---- forward kinematics ---------------------------------------------------------------------
    def fk(self, q: ArrayLike, frame: str | None = None) -> Array:
        """Pose of ``frame`` (default: the tip) in the base.

        Parameters
        ----------
        q : array_like, shape (N, dof) or (dof,), rad
        frame : str, optional
            Any of :attr:`frame_names`.

        Returns
        -------
        ndarray, shape (N, 4, 4) or (4, 4)
        """
        qb, single = _batch(q, (self.dof,), "q")
        T = self._model.fk(qb, frame or "")
        return T[0] if single else T

    def link_poses(self, q: ArrayLike) -> Array:
        """Pose in the base of every :attr:`link_names` entry, shape (N, L, 4, 4) (or (L, 4, 4))."""
        qb, single = _batch(q, (self.dof,), "q")
        T = self._model.link_poses(qb)
        return T[0] if single else T

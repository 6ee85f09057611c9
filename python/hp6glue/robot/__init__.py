"""The robot arm's kinematic twin: URDF loading, forward kinematics, Jacobians, closed-form and numeric
inverse kinematics (every branch), NX100 configuration flags (RCONF), path IK and joint pulses.

Everything is computed in the C++ core (``hp6glue._core``) on batched arrays with the GIL released.
Units: m, rad, rad/s. Poses are ``T_base_x`` (4x4, the pose of frame x in the robot base frame R).
The bundled HP6's default tip is ``tool0``: the flange frame E of the cell conventions (z out of the
flange face), so ``robot.fk(q)`` is ``T_R_E``. See docs/kinematics.md for every convention.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any, Generic, TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .._arrays import as_batch as _batch
from ..errors import InputError
from ..io import display_name, read_input_text
from .pulses import Pulses
from .solutions import IkSolutions, JointLimits, NumericIk, PathIkResult, RconfConvention

__all__ = [
    "PATH_STATUS",
    "IkSolutions",
    "JointLimits",
    "NumericIk",
    "PathIkResult",
    "Pulses",
    "RconfConvention",
    "Robot",
    "hp6_urdf_path",
]

#: Names of the per-pose path IK status codes.
PATH_STATUS = ("ok", "unreachable", "joint_limit", "singularity", "configuration_change", "joint_step")
#: Names of the per-pose IK status codes.
IK_STATUS = ("ok", "unreachable", "out_of_limits")
#: Names of the solver codes of IkSolutions.solver.
IK_SOLVER = ("none", "closed_form", "kdl_lma", "kdl_nr_jl")
_SOLVER_CODE = {"lma": 2, "nr_jl": 3}

Array = NDArray[np.float64]
T = TypeVar("T")


def hp6_urdf_path() -> Path:
    """Path of the bundled Motoman HP6 URDF."""
    return Path(str(resources.files("hp6glue") / "data/robots/motoman_hp6/motoman_hp6.urdf"))


#: URDF link of the controller's ROBOT coordinate frame (ROS-Industrial Yaskawa convention).
ROBOT_FRAME_LINK = "base"


def robot_frame_offset(urdf: str | Path | None = None, base: str = "base_link") -> Array:
    """``T_base_link_base``: pose of the controller's ROBOT coordinate frame (URDF link ``base``) in the
    chain base, from a URDF (default: the bundled HP6, 0.450 m up the S axis). Identity when the URDF has
    no ``base`` link (its chain base is then taken as the ROBOT frame). Shape (4, 4), metres."""
    model = Robot.from_urdf(urdf or hp6_urdf_path(), base=base)
    return model.T_base_robot_frame


def _from_core(cls: Callable[..., T], d: dict, **given: Any) -> T:
    """A result data class from the C++ core's dict: every field the dict has, except those ``given``."""
    names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    return cls(**{k: d[k] for k in names if k in d and k not in given}, **given)


class _ModelValue(Generic[T]):
    """A read-only attribute of :class:`Robot` taken from its C++ model's attribute of the same name."""

    def __init__(self, convert: Callable[[Any], T], doc: str) -> None:
        self.convert = convert
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, robot: None, owner: type | None = None) -> _ModelValue[T]: ...
    @overload
    def __get__(self, robot: Robot, owner: type | None = None) -> T: ...
    def __get__(self, robot: Robot | None, owner: type | None = None) -> T | _ModelValue[T]:
        if robot is None:
            return self
        return self.convert(getattr(robot._model, self.name))


class Robot:
    """A serial arm loaded from URDF.

    Use :meth:`hp6` for the bundled Motoman HP6 or :meth:`from_urdf` for any serial-chain URDF.
    """

    def __init__(self, model: _core.RobotModel, rconf_convention: RconfConvention | None = None) -> None:
        self._model = model
        #: The URDF file the chain was read from (its display name), for error messages; None otherwise.
        self.source: str | None = None
        #: The RCONF convention used by :meth:`rconf` and :attr:`IkSolutions.rconf`.
        self.rconf_convention = rconf_convention or RconfConvention()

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
            Not a regular file within the size limit, not UTF-8, invalid URDF, unknown links, no serial
            chain between them, missing meshes.
        """
        # Read and decoded here (hp6glue.io's checks): the C++ side gets valid UTF-8 text only, so no
        # name it returns can fail to decode.
        text = read_input_text(path, "urdf")
        base_dir = os.path.dirname(os.path.abspath(os.fspath(path)))
        try:
            model = _core.RobotModel.from_urdf_string(text, base, tip, base_dir)
        except InputError as exc:
            raise InputError(str(exc).replace("<urdf string>: ", ""), path=display_name(path)) from None
        robot = cls(model)
        robot.source = display_name(path)
        return robot

    # ---- description ----------------------------------------------------------------------------
    @property
    def model(self) -> _core.RobotModel:
        """The C++ robot model (pass it to other ``_core`` functions, e.g. the collision scene)."""
        return self._model

    # the chain's names, as the C++ model holds them
    name = _ModelValue[str](str, "The robot's name (the URDF's ``<robot name>``).")
    dof = _ModelValue[int](int, "Number of movable joints of the chain.")
    joint_names = _ModelValue[list[str]](list, "Movable joints from base to tip, in the order of ``q``.")
    link_names = _ModelValue[list[str]](
        list, "Every link from base to tip, in order (the rows of :meth:`link_poses`)."
    )
    frame_names = _ModelValue[list[str]](
        list, "Frames accepted by ``frame=``: chain links and links fixed to them (e.g. ``flange``)."
    )
    base = _ModelValue[str](str, "The chain's base link.")
    tip = _ModelValue[str](str, "The chain's tip link (``tool0`` on the bundled HP6: the flange frame E).")

    @property
    def T_base_robot_frame(self) -> Array:
        """Pose of the controller's ROBOT coordinate frame (URDF link ``base``) in this chain's base; the
        identity when the URDF has none. ROBOT/BASE RECTAN positions are ``T_robot_frame_tcp``."""
        if ROBOT_FRAME_LINK not in self.frame_names or ROBOT_FRAME_LINK == self.base:
            return np.eye(4)
        return self.fk(np.zeros(self.dof), ROBOT_FRAME_LINK)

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

    def jacobian(self, q: ArrayLike, frame: str | None = None) -> Array:
        """Geometric Jacobian (KDL) of ``frame`` (default tip), shape (N, 6, dof) (or (6, dof)).

        Rows are vx, vy, vz, wx, wy, wz in the base frame, reference point at the frame's origin.
        """
        qb, single = _batch(q, (self.dof,), "q")
        J = _core.kin_jacobian(self._model, qb, frame or "")
        return J[0] if single else J

    # ---- inverse kinematics ---------------------------------------------------------------------
    @property
    def closed_form(self) -> str:
        """ "exact" (closed-form IK reproduces the URDF), "approximate" (a calibrated URDF close to the
        layout: closed form seeds the numeric solver) or "none"."""
        g, _ = _core.kin_arm_geometry(self._model)
        return "none" if g is None else ("exact" if g["exact"] else "approximate")

    @property
    def turn_joints(self) -> list[int]:
        """Joints whose range exceeds 360 deg (they get +-360 deg alternatives)."""
        return list(_core.kin_turn_joints(self._model))

    def ik(
        self,
        T: ArrayLike,
        tool: ArrayLike | None = None,
        turns: bool = True,
        solver: str = "auto",
    ) -> IkSolutions:
        """All IK solutions of N poses.

        Parameters
        ----------
        T : array_like (N, 4, 4) or (4, 4)
            Poses in the base: of the tip (``tool=None``) or of the tool frame (TCP).
        tool : array_like (4, 4), optional
            ``T_E_T``, the tool frame in the tip frame; the tip pose is ``T @ inv(tool)``.
        turns : bool
            Include the +-360 deg alternatives of :attr:`turn_joints` (K = 8 * 2**len(turn_joints)); else K = 8.
        solver : {"auto", "closed_form", "lma", "nr_jl"}
            "auto": closed form if exact, else closed form on the approximate layout refined by KDL LMA.
            "lma"/"nr_jl": refine every closed-form branch with that KDL solver.

        Returns
        -------
        IkSolutions
            Unreachable poses get ``status == 1`` and NaN solutions; nothing is raised per pose.
        """
        Tb, _ = _batch(T, (4, 4), "T")
        tool_a = None if tool is None else np.ascontiguousarray(tool, dtype=np.float64)
        kind = self.closed_form
        if kind == "none":
            raise ValueError(
                "ik: this robot has no closed-form layout; use ik_numeric() with seeds "
                f"({_core.kin_arm_geometry(self._model)[1]})"
            )
        numeric = solver in ("lma", "nr_jl") or (solver == "auto" and kind == "approximate")
        if solver not in ("auto", "closed_form", "lma", "nr_jl"):
            raise ValueError(f"solver: expected auto, closed_form, lma or nr_jl, got {solver!r}")
        if solver == "closed_form" and kind != "exact":
            raise ValueError("ik: the closed form is only approximate for this URDF; use solver='auto'")
        d = _core.kin_ik_closed_form(self._model, Tb, tool_a, turns, kind == "approximate")
        sols = self._solutions(d, turns)
        if numeric:
            self._refine(sols, Tb, tool_a, "nr_jl" if solver == "nr_jl" else "lma")
        return sols

    def _solutions(self, d: dict, turns: bool) -> IkSolutions:
        return _from_core(
            IkSolutions,
            d,
            slots=_core.kin_ik_slots(self._model, turns),
            turn_joints=self.turn_joints if turns else [],
            _robot=self,
        )

    def _refine(self, s: IkSolutions, T: Array, tool: Array | None, solver: str) -> None:
        """Replace every existing closed-form solution by the KDL solution seeded from it (in place)."""
        K = s.valid.shape[1]
        idx = np.flatnonzero(s.exists.reshape(-1))
        seeds = s.q.reshape(-1, 6)[idx]
        res = _core.kin_ik_numeric(self._model, np.ascontiguousarray(T[idx // K]), seeds, tool, solver)
        q = s.q.reshape(-1, 6)
        q[idx] = res["q"]
        conv = res["converged"].astype(bool)
        ex = s.exists.reshape(-1)
        ex[idx] = conv
        lim = self.limits
        margin = np.minimum(q - lim.lower, lim.upper - q).min(axis=1)
        s.limit_margin.reshape(-1)[idx] = np.where(conv, margin[idx], np.nan)
        s.valid.reshape(-1)[:] = ex & (np.nan_to_num(s.limit_margin.reshape(-1), nan=-1) >= -1e-9)
        s.solver.reshape(-1)[idx] = np.where(conv, _SOLVER_CODE[solver], 0)
        s.status[:] = np.where(s.valid.any(axis=1), 0, np.where(s.exists.any(axis=1), 2, 1))

    def ik_numeric(
        self,
        T: ArrayLike,
        q_ref: ArrayLike | None = None,
        tool: ArrayLike | None = None,
        solver: str = "lma",
        seed: ArrayLike | None = None,
        max_iterations: int = 500,
        tolerance: float = 1e-9,
    ) -> NumericIk:
        """KDL numeric IK, one solution per pose.

        Seeds: ``seed`` if given; else the closed-form solution (exact or approximate layout) nearest to
        ``q_ref`` (default: mid-limits), falling back to ``q_ref`` itself where no branch is valid.

        Parameters
        ----------
        T : array_like (N, 4, 4) or (4, 4) -- tip poses, or tool poses with ``tool``
        q_ref : array_like (6,) or (N, 6), optional
        tool : array_like (4, 4), optional -- ``T_E_T``
        solver : {"lma", "nr_jl"}
        """
        Tb, _ = _batch(T, (4, 4), "T")
        n = len(Tb)
        tool_a = None if tool is None else np.ascontiguousarray(tool, dtype=np.float64)
        lim = self.limits
        mid = 0.5 * (np.clip(lim.lower, -np.pi, None) + np.clip(lim.upper, None, np.pi))
        ref = np.broadcast_to(np.asarray(mid if q_ref is None else q_ref, dtype=np.float64), (n, self.dof))
        if seed is not None:
            seeds = np.ascontiguousarray(np.broadcast_to(np.asarray(seed, dtype=np.float64), (n, self.dof)))
        elif self.closed_form != "none":
            d = _core.kin_ik_closed_form(self._model, Tb, tool_a, True, True)
            cf = self._solutions(d, True)
            seeds, found = cf.nearest(ref)
            seeds[~found] = ref[~found]
            seeds = np.ascontiguousarray(seeds)
        else:
            seeds = np.ascontiguousarray(ref)
        res = _core.kin_ik_numeric(self._model, Tb, seeds, tool_a, solver, 1e-10, max_iterations, tolerance)
        return NumericIk(
            q=res["q"],
            converged=res["converged"].astype(bool),
            in_limits=res["in_limits"].astype(bool),
            seed=seeds,
            solver="kdl_" + solver,
        )

    # ---- configuration flags --------------------------------------------------------------------
    def rconf(self, q: ArrayLike) -> NDArray[np.int8]:
        """NX100 ``RCONF l, m, n, o, p, q`` of joint solutions (see :class:`RconfConvention`).

        Parameters
        ----------
        q : array_like (N, 6) or (6,), rad

        Returns
        -------
        ndarray (N, 6) or (6,) int8 of 0/1

        Raises
        ------
        ValueError
            A non-finite joint value (a NaN has no configuration: no flags are made up for it).
        """
        qb, single = _batch(q, (6,), "q")
        if not np.isfinite(qb).all():
            raise ValueError(f"q[{int(np.flatnonzero(~np.isfinite(qb).all(axis=1))[0])}]: not finite")
        f = _core.kin_rconf(self._model, qb, **self.rconf_convention.kwargs())
        return f[0] if single else f

    def ik_rconf(
        self, T: ArrayLike, flags: ArrayLike, tool: ArrayLike | None = None
    ) -> tuple[Array, NDArray[np.bool_]]:
        """The solution with the given RCONF flags per pose (the reverse of :meth:`rconf`).

        Returns ``(q (N, 6), found (N,))``; see :meth:`IkSolutions.select_rconf`.
        """
        return self.ik(T, tool=tool).select_rconf(flags)

    # ---- path IK --------------------------------------------------------------------------------
    def path_ik(
        self,
        T: ArrayLike,
        tool: ArrayLike | None = None,
        max_step: float | ArrayLike = 0.5,
        spin_range: tuple[float, float] = (0.0, 0.0),
        spin_step: float = np.deg2rad(5.0),
        wrist_singularity: float = np.deg2rad(5.0),
        shoulder_singularity: float = 0.05,
        elbow_singularity: float = np.deg2rad(2.0),
        q_start: ArrayLike | None = None,
        start_branch: int | None = None,
    ) -> PathIkResult:
        """One joint solution per pose along a path, on one branch where possible.

        Parameters
        ----------
        T : array_like (N, 4, 4)
            Poses in order: tip poses, or tool poses with ``tool``.
        tool : array_like (4, 4), optional -- ``T_E_T``
        max_step : float or array_like (6,), rad
            Largest joint change allowed between neighbouring poses.
        spin_range : (float, float), rad
            Free rotation about the tool z axis allowed at each pose (round nozzle); (0, 0) = none.
            The spin stays where it is unless a pose needs another one; ``result.spin`` reports it.
        spin_step : float, rad -- sampling of the spin range
        wrist_singularity, elbow_singularity : float, rad; shoulder_singularity : float, m
            A solution nearer a singularity than this is reported as "singularity".
        q_start : array_like (6,), optional -- start on the solution nearest to this configuration
        start_branch : int, optional -- force the start branch (0..7, ``IkSolutions.branch``)

        Returns
        -------
        PathIkResult
            Per-pose status; ``first_failure``/``reason``/``message`` name where and why the path cannot be
            followed (unreachable, joint_limit, singularity, configuration_change, joint_step).
        """
        Tb, _ = _batch(T, (4, 4), "T")
        step = np.broadcast_to(np.asarray(max_step, dtype=np.float64), (self.dof,))
        d = _core.kin_path_ik(
            self._model,
            Tb,
            None if tool is None else np.ascontiguousarray(tool, dtype=np.float64),
            list(step),
            float(spin_range[0]),
            float(spin_range[1]),
            float(spin_step),
            float(wrist_singularity),
            float(shoulder_singularity),
            float(elbow_singularity),
            [] if q_start is None else list(np.asarray(q_start, dtype=np.float64)),
            -1 if start_branch is None else int(start_branch),
        )
        ff = d["first_failure"]
        reason = PATH_STATUS[d["reason"]]
        return _from_core(PathIkResult, d, first_failure=None if ff < 0 else int(ff), reason=reason)

    # ---- margins (for checks and the report) ----------------------------------------------------
    def margins(self, q: ArrayLike) -> dict[str, Array]:
        """Distances of joint configurations to the joint limits and to the singularities.

        Parameters
        ----------
        q : array_like (N, 6) or (6,), rad

        Returns
        -------
        dict
            ``limit`` (N, 6) rad to the nearest limit of each joint (< 0 outside); ``wrist`` (N,) rad of B
            from 0/180 deg; ``shoulder`` (N,) m of the wrist centre from the S axis; ``elbow`` (N,) rad from
            the stretched/folded elbow. Same measures as :class:`IkSolutions`.
        """
        qb, single = _batch(q, (self.dof,), "q")
        lim = self.limits
        limit = np.minimum(qb - lim.lower, lim.upper - qb)
        s = _core.kin_singularity_distances(self._model, qb)
        out = {"limit": limit, "wrist": s[:, 0], "shoulder": s[:, 1], "elbow": s[:, 2]}
        return {k: v[0] for k, v in out.items()} if single else out

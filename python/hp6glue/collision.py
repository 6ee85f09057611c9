"""Collision and clearance checks of the robot, its tool and the cell (FCL in the C++ core).

A :class:`Scene` holds the robot's links (URDF collision geometry, placed by forward kinematics for
each configuration), the tool on the flange (the bundled glue gun, :meth:`Tool.glue_gun`) and the
environment (glass, fixture, table, guards: meshes or primitives with poses). Contacts between
adjacent links are allowed; pairs can be allowed explicitly, or checked as a *clearance* (minimum
distance >= margin) as the nozzle over the glass is.

All poses are in the robot base frame R (the scene frame): place the glass with
``T_R_W = inv(T_F_R) @ T_F_W``. SI units (m, rad). Queries are batched over configurations
``q`` of shape (N, dof) and run in C++ with the GIL released.

Example
-------
>>> scene = Scene()                                  # the bundled HP6
>>> names = scene.attach_tool(Tool.glue_gun())       # ("glue_gun", "glue_gun_nozzle")
>>> scene.add_box("table", (2.0, 2.0, 0.05), pose=translation(0.9, 0, -0.025))
>>> scene.check(q).collision                         # (N,) bool
>>> scene.check_motion(q_path, max_step=0.001)       # continuous along the whole path
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core, frames
from ._arrays import as_real
from .errors import InputError
from .io import read_input_text
from .meshes import read_mesh, validate_mesh

__all__ = [
    "DEFAULT_NOZZLE_CLEARANCE",
    "CheckResult",
    "DistanceResult",
    "MotionResult",
    "Scene",
    "Tool",
    "load_mesh",
    "translation",
]

Array = NDArray[np.float64]

#: Default nozzle-to-work-piece clearance margin (m) used by :meth:`Scene.add_work_piece`: below the
#: few-millimetre stand-off of a glue bead, above the 1 mm motion-check step. [U] a cell setting.
DEFAULT_NOZZLE_CLEARANCE = 0.002


def translation(x: float, y: float, z: float) -> Array:
    """A 4x4 pose with identity rotation and translation (x, y, z) in m."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _pose(T: ArrayLike | None, name: str) -> Array:
    if T is None:
        return np.eye(4)
    arr = as_real(T, name)
    if arr.shape != (4, 4):
        raise ValueError(f"{name}: expected a (4, 4) pose, got shape {arr.shape}")
    return arr


def _scale3(scale: float | ArrayLike) -> Array:
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)).copy()
    return s


def load_mesh(path: str | os.PathLike, scale: float | ArrayLike = 1.0) -> tuple[Array, NDArray[np.int32]]:
    """Load a mesh file: STL, OBJ, PLY, OFF, glTF (trimesh) or COLLADA, 3DS, FBX (assimp, isolated in a
    child process); see :func:`hp6glue.meshes.read_mesh`.

    Parameters
    ----------
    path : path-like
        The mesh file.
    scale : float or (3,) array
        Multiplies the coordinates, e.g. 0.001 for a file in millimetres.

    Returns
    -------
    vertices : ndarray, shape (V, 3), m
    triangles : ndarray, shape (T, 3), int32

    Raises
    ------
    hp6glue.InputError
        Missing, empty, unreadable, non-finite, too large or degenerate mesh; the message names the file.
    """
    return read_mesh(path, scale)


def _rpy_pose(table: dict[str, Any], where: str) -> Array:
    try:
        xyz = np.asarray(table.get("xyz_mm", [0, 0, 0]), dtype=float) * 1e-3
        rpy_deg = np.asarray(table.get("rpy_deg", [0, 0, 0]), dtype=float)
    except (TypeError, ValueError, OverflowError) as e:
        raise InputError(f"bad pose: {e}", field=where) from None
    if xyz.shape != (3,) or rpy_deg.shape != (3,):
        raise InputError("xyz_mm and rpy_deg need 3 values each", field=where)
    if not (np.isfinite(xyz).all() and np.isfinite(rpy_deg).all()):
        raise InputError("xyz_mm and rpy_deg must be finite", field=where)
    try:
        return frames.motoman_pose(xyz, rpy_deg)  # URDF rpy: Rz(yaw) Ry(pitch) Rx(roll), fixed axes
    except ValueError as e:
        raise InputError(f"bad pose: {e}", field=where) from None


@dataclass(frozen=True)
class Tool:
    """A tool for the flange: a body mesh (plain collisions) and a nozzle mesh (checked as a
    clearance against the work piece), with its mount and tip frames.

    Attributes
    ----------
    name : str
    body_mesh, nozzle_mesh : Path
        Mesh files, in the tool frame after ``scale``.
    scale : float
        Mesh file units to m (0.001 for mm).
    T_flange_tool : ndarray, shape (4, 4)
        Mount transform: the tool frame in the flange frame E (the robot's tip link, ``tool0``).
    T_tool_tip : ndarray, shape (4, 4)
        Nozzle tip (TCP) in the tool frame; tool z along the nozzle toward the glass.
    """

    name: str
    body_mesh: Path
    nozzle_mesh: Path
    scale: float
    T_flange_tool: Array
    T_tool_tip: Array

    @property
    def T_flange_tip(self) -> Array:
        """The TCP in the flange frame, ``T_E_T`` (4, 4)."""
        return self.T_flange_tool @ self.T_tool_tip

    @classmethod
    def glue_gun(cls) -> Tool:
        """The bundled pneumatic cartridge glue gun (tools/make_glue_gun.py)."""
        return cls.from_toml(Path(str(resources.files("hp6glue") / "data/tools/glue_gun.toml")))

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Tool:
        """Read a tool description (see ``data/tools/glue_gun.toml``); mesh paths are relative to it."""
        path = Path(path)
        text = read_input_text(path, "tool")
        try:
            data = tomllib.loads(text)
        except ValueError as e:  # TOMLDecodeError, or int()'s limit on an integer of over 4300 digits
            raise InputError(f"not valid TOML: {e}", path=path) from None
        try:
            mesh = data["mesh"]
            body, nozzle = path.parent / mesh["body"], path.parent / mesh["nozzle"]
            scale = float(mesh.get("scale", 1.0))
        except (KeyError, TypeError, ValueError, OverflowError) as e:
            raise InputError(f"[mesh] needs body, nozzle and a numeric scale ({e})", path=path) from None
        try:
            mount = _rpy_pose(data.get("mount", {}), "mount")
            tip = _rpy_pose(data.get("tip", {}), "tip")
        except InputError as e:
            raise InputError(e.message, path=path, field=e.field) from None
        return cls(str(data.get("name", path.stem)), body, nozzle, scale, mount, tip)


@dataclass(frozen=True)
class CheckResult:
    """Collision check of N configurations.

    Attributes
    ----------
    collision : ndarray, shape (N,), bool
        In contact, or a clearance pair under its margin.
    clearance_violation : ndarray, shape (N,), bool
        The failing pair was a clearance pair (then ``distance`` is its distance).
    pair : list of (str, str) or None
        The first failing pair found per configuration.
    distance : ndarray, shape (N,)
        0 for a contact, the distance for a clearance violation, NaN when clear.
    """

    collision: NDArray[np.bool_]
    clearance_violation: NDArray[np.bool_]
    pair: list[tuple[str, str] | None]
    distance: Array


@dataclass(frozen=True)
class DistanceResult:
    """Minimum distance per configuration with the pair and witness points (frame R).

    Attributes
    ----------
    distance : ndarray, shape (N,), m (0 when in contact)
    pair : list of (str, str)
    point_a, point_b : ndarray, shape (N, 3), m
    """

    distance: Array
    pair: list[tuple[str, str] | None]
    point_a: Array
    point_b: Array


@dataclass(frozen=True)
class MotionResult:
    """Continuous check of a motion through N waypoints (N - 1 joint-linear segments).

    Attributes
    ----------
    collision : bool
    segment : int or None
        First colliding segment (between waypoints ``segment`` and ``segment + 1``).
    fraction : float or None
        Where in that segment the first contact starts, in [0, 1].
    pair : (str, str) or None
    clearance_violation : bool
    states_checked : int
    segment_collision : ndarray, shape (N - 1,), bool
        Per segment (all segments only with ``first_only=False``).
    segment_fraction : ndarray, shape (N - 1,)
    segment_pair : list of (str, str) or None
    """

    collision: bool
    segment: int | None
    fraction: float | None
    pair: tuple[str, str] | None
    clearance_violation: bool
    states_checked: int
    segment_collision: NDArray[np.bool_]
    segment_fraction: Array
    segment_pair: list[tuple[str, str] | None]


class Scene:
    """Robot + tool + environment collision scene (frame: robot base R).

    Parameters
    ----------
    robot : hp6glue.Robot, optional
        Default: the bundled Motoman HP6.
    q_ref : array, shape (dof,), optional
        Where the joint axes are measured for the motion bounds (default: middle of the limits).
    """

    def __init__(self, robot: Any = None, q_ref: ArrayLike | None = None) -> None:
        if robot is None:
            from .robot import Robot

            robot = Robot.hp6()
        self.robot = robot
        model = robot.model if hasattr(robot, "model") else robot
        ref = [] if q_ref is None else [float(v) for v in np.asarray(q_ref, dtype=float).ravel()]
        # Link meshes are read here (trimesh, or assimp isolated), never by assimp inside this process.
        try:
            self._core = _core.RobotScene(model, ref, mesh_loader=read_mesh)
        except ValueError as exc:
            if not str(exc).startswith("RobotScene: joint"):
                raise  # an argument of ours (q_ref), not the robot's file
            # a chain the motion check cannot bound (a prismatic joint, a joint that moves no link): the
            # URDF is the user's input
            raise InputError(
                f"this robot cannot be collision-checked: {exc}", path=getattr(robot, "source", None)
            ) from None
        self._core.allow_adjacent()

    # ---- building ---------------------------------------------------------------------------------
    @property
    def core(self) -> _core.RobotScene:
        """The C++ scene (for other stages' hot loops)."""
        return self._core

    @property
    def body_names(self) -> list[str]:
        return list(self._core.scene.body_names)

    @property
    def dof(self) -> int:
        return self._core.dof

    def _add(self, name: str, shape: _core.Shape, pose: ArrayLike | None, link: str | None) -> int:
        T = _pose(pose, f"{name}: pose")
        if link is None:
            return self._core.scene.add_body(name, 0, shape, T)
        index = self._core.add_link_body(link, name, shape, T)
        self._core.allow_adjacent()
        return index

    def add_box(
        self, name: str, size: ArrayLike, pose: ArrayLike | None = None, link: str | None = None
    ) -> int:
        """Box with edge lengths ``size`` (3,) m, centred at ``pose`` (in R, or in ``link``'s frame)."""
        return self._add(name, _core.Shape.box(as_real(size, f"{name}: size")), pose, link)

    def add_cylinder(
        self, name: str, radius: float, length: float, pose: ArrayLike | None = None, link: str | None = None
    ) -> int:
        """Cylinder along its z axis, centred at ``pose``."""
        return self._add(name, _core.Shape.cylinder(radius, length), pose, link)

    def add_sphere(
        self, name: str, radius: float, pose: ArrayLike | None = None, link: str | None = None
    ) -> int:
        return self._add(name, _core.Shape.sphere(radius), pose, link)

    def add_mesh(
        self,
        name: str,
        mesh: Any,
        pose: ArrayLike | None = None,
        link: str | None = None,
        scale: float | ArrayLike = 1.0,
    ) -> int:
        """Add a mesh body.

        Parameters
        ----------
        mesh : path-like, trimesh.Trimesh or (vertices (V, 3), triangles (T, 3))
            A file is read by :func:`hp6glue.meshes.read_mesh`; coordinates are multiplied by ``scale``.
        pose : (4, 4), optional
            ``T_R_body``, or ``T_link_body`` with ``link``.
        """
        if isinstance(mesh, (str, os.PathLike)):
            v, t = read_mesh(mesh, scale)
        else:
            if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
                v, t = mesh.vertices, mesh.faces
            else:
                v, t = mesh
            v, t = validate_mesh(np.asarray(v) * _scale3(scale), t, name)
        shape = _core.Shape.mesh(v, t, name)
        return self._add(name, shape, pose, link)

    def attach_tool(self, tool: Tool | None = None, link: str | None = None) -> tuple[str, str]:
        """Put a tool on the flange (default: the robot's tip link) with its mount transform.

        Returns the body names ``(tool.name, tool.name + "_nozzle")``. Give the nozzle its clearance
        to the work piece with :meth:`set_clearance`.
        """
        tool = tool or Tool.glue_gun()
        link = link or self._core.link_names[-1]
        body, nozzle = tool.name, f"{tool.name}_nozzle"
        self.add_mesh(body, tool.body_mesh, tool.T_flange_tool, link=link, scale=tool.scale)
        self.add_mesh(nozzle, tool.nozzle_mesh, tool.T_flange_tool, link=link, scale=tool.scale)
        self.tool = tool
        return body, nozzle

    def add_work_piece(
        self,
        name: str,
        mesh: Any,
        pose: ArrayLike | None = None,
        scale: float | ArrayLike = 1.0,
        clearance: float = DEFAULT_NOZZLE_CLEARANCE,
    ) -> int:
        """Add the work piece (the glass) as a fixed mesh and check the tool's nozzle against it as a
        clearance of ``clearance`` m (call :meth:`attach_tool` first)."""
        if not hasattr(self, "tool"):
            raise ValueError("add_work_piece: attach the tool first (its nozzle gets the clearance)")
        index = self.add_mesh(name, mesh, pose, scale=scale)
        self.set_clearance(f"{self.tool.name}_nozzle", name, clearance)
        return index

    def set_body_pose(self, name: str, pose: ArrayLike) -> None:
        """Move a body on its frame (e.g. the glass on its fixture)."""
        s = self._core.scene
        s.set_body_pose(s.body_index(name), _pose(pose, f"{name}: pose"))

    def set_enabled(self, name: str, enabled: bool) -> None:
        s = self._core.scene
        s.set_body_enabled(s.body_index(name), bool(enabled))

    def allow(self, a: str, b: str, allowed: bool = True) -> None:
        """Allow (or forbid again) contact between bodies ``a`` and ``b``."""
        s = self._core.scene
        s.allow(s.body_index(a), s.body_index(b), allowed)

    def allowed(self, a: str, b: str) -> bool:
        s = self._core.scene
        return s.allowed(s.body_index(a), s.body_index(b))

    def set_clearance(self, a: str, b: str, margin: float) -> None:
        """Check ``a``-``b`` as a clearance: fail when their distance is below ``margin`` (m).
        ``margin <= 0`` makes it a plain collision pair again."""
        s = self._core.scene
        s.set_clearance(s.body_index(a), s.body_index(b), float(margin))

    def active_pairs(self) -> list[tuple[str, str]]:
        """The pairs every query examines (not allowed, not rigidly joined, not both fixed)."""
        names = self.body_names
        return [(names[a], names[b]) for a, b in self._core.scene.active_pairs()]

    # ---- queries ----------------------------------------------------------------------------------
    def _q(self, q: ArrayLike) -> Array:
        arr = as_real(q, "q")
        if arr.ndim == 1:
            arr = arr.reshape(1, -1)
        if arr.ndim != 2 or arr.shape[1] != self.dof:
            raise ValueError(f"q: expected shape (N, {self.dof}), got {np.shape(q)}")
        return arr

    def _names(self, pairs: NDArray[np.int32]) -> list[tuple[str, str] | None]:
        names = self.body_names
        return [None if a < 0 else (names[a], names[b]) for a, b in pairs.tolist()]

    def check(self, q: ArrayLike) -> CheckResult:
        """Collision and clearance check of each configuration, q (N, dof) rad."""
        r = self._core.check(self._q(q))
        return CheckResult(r["collision"], r["clearance_violation"], self._names(r["pair"]), r["distance"])

    def distance(self, q: ArrayLike, pair: tuple[str, str] | None = None) -> DistanceResult:
        """Minimum distance per configuration over every active pair, or of one ``pair`` of bodies."""
        a = b = -1
        if pair is not None:
            s = self._core.scene
            a, b = s.body_index(pair[0]), s.body_index(pair[1])
        r = self._core.distance(self._q(q), a, b)
        return DistanceResult(r["distance"], self._names(r["pair"]), r["point_a"], r["point_b"])

    def check_motion(self, q: ArrayLike, max_step: float = 1e-3, first_only: bool = True) -> MotionResult:
        """Continuous check of the joint-linear motion through the waypoints q (N, dof).

        Each segment is checked at states close enough that no point of any link or tool moves more
        than ``max_step`` (m) between two of them (a bound from every joint's swing times the body's
        reach from that joint axis), and the first contact is bisected to ``max_step / 64``.
        """
        r = self._core.check_motion(self._q(q), float(max_step), bool(first_only))
        hit = bool(r["collision"])
        pair = self._names(np.asarray([r["pair"]], dtype=np.int32))[0] if hit else None
        return MotionResult(
            hit,
            int(r["segment"]) if hit else None,
            float(r["fraction"]) if hit else None,
            pair,
            bool(r["clearance_violation"]),
            int(r["states_checked"]),
            r["segment_collision"],
            r["segment_fraction"],
            self._names(r["segment_pair"]),
        )

    def check_path(self, q: ArrayLike, max_step: float = 1e-3, first_only: bool = True) -> MotionResult:
        """Continuous check of a dense joint sequence (N, dof) from IK along a Cartesian line (MOVL).

        Neighbouring rows are joined by joint-linear motion and checked as in :meth:`check_motion`;
        with rows from IK every few mm along the line, the joint-linear path between neighbours
        stays within a fraction of a millimetre of the controller's Cartesian-linear one.
        """
        return self.check_motion(q, max_step, first_only)

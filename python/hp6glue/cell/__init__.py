"""Cell configuration: the robot, tool, work piece, tracker, I/O, controller, limits and adjustments.

A cell is described by a TOML file with human-facing units written in the key names (``_mm``, ``_deg``,
``_mm_s``, ``_ms``, ``_pct``). :func:`load_cell` validates every key (an unknown key or a bad value is an
:class:`~hp6glue.errors.InputError` naming the key and the file) and returns a frozen :class:`Cell` whose
values are SI (m, rad, s) and whose poses are 4x4 transforms following ``T_a_b`` (``p_a = T_a_b @ p_b``).

Frames (see ``docs/conventions.md``): world F, robot base R, flange E, tool tip T, work piece W, tracker
source S, tracker marker M. Orientations in the file are Motoman fixed-axis angles ``rpy_deg = [rx, ry, rz]``
(``R = Rz @ Ry @ Rx``), the convention of the pendant and of INFORM RECTAN positions.

Relative file names (meshes, DXF, calibration) are resolved against the folder of the TOML file.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import frames
from .errors import InputError
from .io import check_input_file, read_input_text

__all__ = [
    "Adjustments",
    "Cell",
    "ControllerConfig",
    "EnvironmentObject",
    "IoConfig",
    "LimitsConfig",
    "ProcessConfig",
    "RegistrationConfig",
    "RangeAdjustment",
    "RobotConfig",
    "ToolConfig",
    "TrackerConfig",
    "WorkpieceConfig",
    "cell_from_dict",
    "example_cell_path",
    "load_cell",
    "pose_matrix",
]

Array = NDArray[np.float64]

_DATA = Path(__file__).resolve().parent / "data"


def example_cell_path() -> Path:
    """Path of the bundled example cell (``data/cells/example.toml``)."""
    return _DATA / "cells" / "example.toml"


def pose_matrix(xyz_m: Any, rpy_rad: Any) -> Array:
    """4x4 transform from a translation (m) and Motoman fixed-axis angles ``[rx, ry, rz]`` (rad).

    ``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (:func:`hp6glue.frames.motoman_pose`).
    """
    return frames.motoman_pose(
        np.asarray(xyz_m, dtype=np.float64), np.rad2deg(np.asarray(rpy_rad, dtype=np.float64))
    )


# ---- the configuration objects (SI inside) --------------------------------------------------------


@dataclass(frozen=True)
class RobotConfig:
    """The robot: model and where its base stands.

    Attributes
    ----------
    model : str
        ``"motoman_hp6"`` (the bundled HP6) or ``"urdf"`` with ``urdf`` set.
    urdf : Path or None
        URDF file when ``model == "urdf"``.
    T_world_base : ndarray (4, 4)
        Pose of the robot's chain base R (the foot, URDF ``base_link``) in the world F (``T_F_R``), metres.
        The TOML gives the pose of the controller's ROBOT frame instead (``base_xyz_mm``, ``base_rpy_deg``;
        ``base_frame = "base_link"`` gives the foot's): ``T_F_R = T_F_robot @ inv(T_base_robot_frame)``.
    T_base_robot_frame : ndarray (4, 4)
        Pose of the controller's ROBOT coordinate frame (URDF link ``base``, ROS-Industrial convention) in R,
        from the robot's URDF: ROBOT/BASE RECTAN positions are in it (0.450 m up the S axis on the HP6).
    """

    model: str = "motoman_hp6"
    urdf: Path | None = None
    # default: the world is the controller's ROBOT frame (the foot 450 mm below its origin on the HP6)
    T_world_base: Array = field(default_factory=lambda: np.linalg.inv(_robot_frame_offset(None)))
    T_base_robot_frame: Array = field(default_factory=lambda: _robot_frame_offset(None))

    @property
    def T_world_robot_frame(self) -> Array:
        """Pose of the controller's ROBOT frame in the world (what the cell's ``base_xyz_mm`` gives)."""
        return self.T_world_base @ self.T_base_robot_frame


@dataclass(frozen=True)
class ToolConfig:
    """The glue gun on the flange.

    Attributes
    ----------
    number : int
        Tool file number on the controller (``///TOOL``), 0..23.
    T_flange_tcp : ndarray (4, 4)
        Pose of the nozzle tip (TCP) in the flange frame (``T_E_T``), metres.
    mesh : Path or None
        Collision mesh of the gun, in the flange frame (None: the collision stage's bundled gun).
    mesh_unit_m : float
        Size of one mesh unit in metres (default 1: a mesh in m, as everywhere in hp6glue; 0.001 for mm).
    nozzle_radius : float
        Radius of the nozzle (m), for documentation and clearance reports.
    """

    number: int = 1
    T_flange_tcp: Array = field(default_factory=lambda: np.eye(4))
    mesh: Path | None = None
    mesh_unit_m: float = 1.0
    nozzle_radius: float = 0.003


@dataclass(frozen=True)
class WorkpieceConfig:
    """The glass: CAD files and where it lies.

    Attributes
    ----------
    mesh : Path or None
        Glass surface mesh (in the work frame W).
    dxf : Path or None
        DXF with the bead contour.
    bead_layer : str
        DXF layer holding the bead.
    mesh_unit_m : float
        Size of one mesh unit in metres.
    T_world_work : ndarray (4, 4)
        Pose of the work frame W in the world (``T_F_W``).
    user_frame : int
        User frame number on the controller (``///USER``), 0..23; 0 disables USER positions.
    """

    mesh: Path | None = None
    dxf: Path | None = None
    bead_layer: str = "BEAD"
    mesh_unit_m: float = 1.0
    T_world_work: Array = field(default_factory=lambda: np.eye(4))
    user_frame: int = 1


@dataclass(frozen=True)
class TrackerConfig:
    """The magnetic tracker.

    Attributes
    ----------
    T_world_source : ndarray (4, 4) or None
        Nominal pose of the source S in the world, when known (used only as an initial guess or a report).
    calibration : Path or None
        Registration file giving ``T_work_source`` (touch-up points); when absent, registration is automatic.
    pivot : Path or None
        Pivot-calibration file giving the tip offset in the marker frame.
    T_marker_tip : ndarray (4, 4) or None
        Tool frame at the nozzle tip in the marker frame (``T_M_T``: ``tip_offset_mm`` and ``tip_rpy_deg``),
        used when no calibration file gives it; None when the recording already gives tip poses.
    units : str or None
        Position unit of the recordings: ``"in"``, ``"cm"``, ``"mm"`` or ``"m"``; a recording that declares
        another unit is refused. None (the default): as each recording declares, else inferred from its ranges.
    field_calibration : Path or None
        Robot-measured tracker field calibration (``hp6glue calibrate tracker solve``): every sample is
        corrected with it, and it gives ``T_work_source``.
    T_flange_sensor : ndarray (4, 4) or None
        Where the sensor sits on the flange for the calibration run (``calibration_mount_xyz_mm`` /
        ``_rpy_deg``); None: on the glue gun as on the worker's gun (``T_flange_tcp @ inv(T_marker_tip)``).
    """

    T_world_source: Array | None = None
    calibration: Path | None = None
    pivot: Path | None = None
    T_marker_tip: Array | None = None
    units: str | None = None
    field_calibration: Path | None = None
    T_flange_sensor: Array | None = None


@dataclass(frozen=True)
class IoConfig:
    """Gun control output and its timing.

    Attributes
    ----------
    gun_output : int
        Output number switched by ``DOUT OT#(n)``.
    on_lead : float
        Seconds before reaching the bead start at which the gun is switched on (glue takes time to flow);
        negative: after.
    off_lag : float
        Seconds after reaching the bead end at which the gun is switched off; negative: before (pressure
        keeps pushing glue for a moment after the valve closes).
    """

    gun_output: int = 1
    on_lead: float = 0.0
    off_lag: float = 0.0


@dataclass(frozen=True)
class ControllerConfig:
    """What the controller expects in a job.

    Attributes
    ----------
    type : str
        The controller: one of :data:`hp6glue.inform.PROFILES` (NX100, DX100, DX200, FS100, YRC1000); a
        controller without a profile is refused at load.
    speed_unit : str
        Unit of ``V=``: ``"mm/s"`` or ``"cm/min"`` (a controller setting; never guessed).
    rconf_length : int
        Number of values in ``///RCONF`` (6 on the NX100, 8 or 24 elsewhere).
    position_type : str
        ``"USER"``, ``"BASE"``, ``"ROBOT"`` (RECTAN) or ``"PULSE"``.
    max_points_per_job : int
        Above it, the program is split into parts called from a main job.
    job_name : str
        Job name (NX100: at most 8 characters of A-Z, 0-9, ``-``, ``_``).
    v_min, v_max : float
        Allowed TCP speed range of ``V=`` (m/s).
    vj_travel_pct : float
        Joint speed of the free (MOVJ) moves to and from the path, % of maximum.
    pl_bead : int
        Position level (blending, 0..8) of the MOVL moves inside a bead; the bead's first and last points
        and the approach/retract use PL=0 (the robot stops exactly there, where the gun switches).
    pulses_per_deg, zero_pulses : tuple of float or None
        Pulse data (``pulse = zero + pulses_per_deg * degrees``, per axis S..T, sign included) to read and
        check PULSE jobs; from ``hp6glue calibrate pulses`` or the controller. None: PULSE positions are
        not checked (validate says NOT VALIDATED).
    pulse_parameters : Path or None
        The controller's parameter backup (ALL.PRM / RC.PRM) whose RC1G ratios give the pulse data
        (zero offsets 0), instead of ``pulses_per_deg``.
    """

    type: str = "NX100"
    speed_unit: str = "mm/s"
    rconf_length: int = 6
    position_type: str = "USER"
    max_points_per_job: int = 999
    job_name: str = "GLUE01"
    v_min: float = 0.0001
    v_max: float = 1.5
    vj_travel_pct: float = 25.0
    pl_bead: int = 1
    pulses_per_deg: tuple[float, ...] | None = None
    zero_pulses: tuple[float, ...] | None = None
    pulse_parameters: Path | None = None

    def pulses(self) -> Any:
        """The pulse data as :class:`hp6glue.robot.Pulses` (from ``pulse_parameters`` or ``pulses_per_deg``),
        None when the cell has none."""
        from .robot import Pulses

        if self.pulse_parameters is not None:
            return Pulses.from_rc1g(Path(self.pulse_parameters))
        if self.pulses_per_deg is not None:
            zero = self.zero_pulses if self.zero_pulses is not None else (0.0,) * len(self.pulses_per_deg)
            return Pulses(tuple(self.pulses_per_deg), tuple(zero))
        return None


@dataclass(frozen=True)
class LimitsConfig:
    """Limits and tolerances of the planned program (SI).

    Attributes
    ----------
    joint_min, joint_max : ndarray (6,) or None
        Joint limits (rad) replacing the robot description's when given.
    joint_speed : ndarray (6,) or None
        Maximum joint speeds (rad/s) replacing the robot description's when given.
    joint_speed_override : float
        Fraction of the maximum joint speed the program may use (0..1].
    clearance : float
        Minimum distance between the robot/gun and the environment (m).
    nozzle_standoff : float
        Minimum distance between the nozzle tip and the glass (m).
    singularity_margin : float
        Minimum |B| (wrist) distance from the singular configuration (rad).
    joint_limit_margin : float
        Minimum distance of every joint from its limits (rad).
    path_position_tol : float
        Allowed deviation of the MOVL-interpolated TCP from the CAD path (m), default 0.2 mm.
    path_angle_tol : float
        Allowed deviation of the interpolated orientation from the demonstrated profile (rad), default 1 deg.
    spin_range : float
        Free rotation about the nozzle axis that planning may use, +- (rad).
    spin_step : float
        Step at which the free spin is searched (rad).
    max_joint_step : float
        Largest joint change between neighbouring waypoints on one configuration (rad).
    max_tcp_speed : float
        Largest TCP speed the program may command (m/s).
    """

    joint_min: Array | None = None
    joint_max: Array | None = None
    joint_speed: Array | None = None
    joint_speed_override: float = 1.0
    clearance: float = 0.005
    nozzle_standoff: float = 0.001
    singularity_margin: float = math.radians(5.0)
    joint_limit_margin: float = math.radians(2.0)
    path_position_tol: float = 0.0002
    path_angle_tol: float = math.radians(1.0)
    spin_range: float = math.radians(90.0)
    spin_step: float = math.radians(5.0)
    max_joint_step: float = math.radians(30.0)
    max_tcp_speed: float = 0.5


@dataclass(frozen=True)
class ProcessConfig:
    """The gluing process.

    Attributes
    ----------
    standoff : float
        Height of the nozzle tip above the bead line along the surface normal (m).
    approach_height : float
        Distance of the approach and retract points from the path, along the tool axis (m).
    approach_speed : float
        TCP speed of the approach and retract moves (m/s).
    min_bead_speed : float
        Slowest TCP speed accepted along the bead (m/s); slower demonstrated stretches are pauses.
    smoothing_length : float
        Arclength scale of the zero-phase speed smoothing (m).
    orientation_smoothing_length : float
        Arclength scale of the zero-phase orientation smoothing (m). Short: the tracker's white orientation
        noise needs little averaging, while a longer window flattens the worker's real angle changes in
        corners (docs/skill-and-planning.md, "Orientation error budget").
    demo_standoff : float
        Height of the worker's nozzle tip above the bead line during the demonstration (m), used by the
        automatic registration (0: the nozzle on the glass, as workers usually hold it).
    fit_waypoint_orientations : bool
        Fit the waypoints' orientations so the MOVL slerp is closest to the profile in least squares
        (within the angle tolerance), instead of taking the profile's values at the waypoints.
    estimate_tilt_error : bool
        Estimate the tracker's slow orientation error (its components in the plane of the glass) from the
        nozzle tip's height above the glass, and remove it (``hp6glue.skill.estimate_tilt_error``). Off by
        default: under a position-dependent field it reads the z model's misfit as tilt (issue 14).
    tilt_error_time_scale : float
        Shortest time scale (s) of that error: the knot spacing of its spline (at least 0.5 s: twice the
        0.25 s averaging of the heights).
    tilt_error_prior : float
        RMS (rad) expected of that error, per component.
    demo_height_noise : float
        RMS (m) of the worker's own nozzle height changes (and the z-error model's residual) over the bead.
    estimate_path_offset : bool
        Estimate the measured tip's slow offset from the path (the tracker's x/y distortion) from the lateral
        residual and remove it before the samples are placed along the path (``hp6glue.skill.
        estimate_path_offset``): in tight corners a shift along the path would read as spin.
    registration_axis_tol : float
        Largest tilt (rad, 1 sigma with the z models' spread) the automatic registration's uncertainty may
        give the nozzle axis; beyond it the program's ``registration`` check fails
        (``hp6glue.skill.Registration.flagged``).
    """

    standoff: float = 0.003
    approach_height: float = 0.05
    approach_speed: float = 0.1
    min_bead_speed: float = 0.005
    smoothing_length: float = 0.01
    orientation_smoothing_length: float = 0.002
    demo_standoff: float = 0.0
    fit_waypoint_orientations: bool = True
    estimate_tilt_error: bool = False
    tilt_error_time_scale: float = 2.0
    tilt_error_prior: float = math.radians(1.0)
    demo_height_noise: float = 0.001
    estimate_path_offset: bool = True
    registration_axis_tol: float = math.radians(0.5)


@dataclass(frozen=True)
class RegistrationConfig:
    """The tracker's z-error model fitted by the automatic registration (``hp6glue.skill.register_demonstration``).

    Attributes
    ----------
    z_bias_powers : tuple of int
        Powers of the sensor's distance from the source in the z-bias model (empty: no bias model).
    z_bias_saturation : tuple of float
        Candidate distances (m) beyond which the bias stops growing (``inf``: never); the best fit wins.
    z_weight : float
        Weight of the source-z residual relative to x/y (the tracker's z is trusted less).
    """

    z_bias_powers: tuple[int, ...] = (2,)
    z_bias_saturation: tuple[float, ...] = (math.inf, 1.2, 1.0, 0.8)
    z_weight: float = 0.5


@dataclass(frozen=True)
class EnvironmentObject:
    """A fixed object of the cell (table, fixture, clamp, guard).

    Attributes
    ----------
    name : str
    kind : str
        ``"box"`` (``size``: full edge lengths), ``"cylinder"`` (``size``: radius, length along z),
        ``"sphere"`` (``size``: radius) or ``"mesh"`` (``mesh``).
    size : tuple of float
        Metres.
    mesh : Path or None
    mesh_unit_m : float
    T_world_object : ndarray (4, 4)
        Pose in the world (object centre for primitives).
    """

    name: str
    kind: str
    size: tuple[float, ...] = ()
    mesh: Path | None = None
    mesh_unit_m: float = 1.0
    T_world_object: Array = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True)
class RangeAdjustment:
    """An adjustment applied to one bead, or to an arclength range of it.

    Attributes
    ----------
    bead : int or None
        Bead index (None: every bead).
    s_from, s_to : float
        Arclength range (m); ``s_to = inf`` for the rest of the bead.
    speed_scale : float
        Multiplies the demonstrated speed.
    work_offset, travel_offset : float
        Added to the demonstrated angles (rad).
    spin : float or None
        Spin about the nozzle axis forced in this range (rad); None keeps the planner free.
    """

    bead: int | None = None
    s_from: float = 0.0
    s_to: float = math.inf
    speed_scale: float = 1.0
    work_offset: float = 0.0
    travel_offset: float = 0.0
    spin: float | None = None


@dataclass(frozen=True)
class Adjustments:
    """The iterative simulate-and-adjust knobs (paper, section 3).

    Attributes
    ----------
    speed_scale : float
        Multiplies every demonstrated speed.
    work_offset, travel_offset : float
        Added to every demonstrated work / travel angle (rad).
    ranges : tuple of RangeAdjustment
        Per-bead or per-arclength-range adjustments, applied on top of the global ones, in order.
    """

    speed_scale: float = 1.0
    work_offset: float = 0.0
    travel_offset: float = 0.0
    ranges: tuple[RangeAdjustment, ...] = ()


@dataclass(frozen=True)
class Cell:
    """A validated cell. Every length in m, angle in rad, time in s; poses are 4x4 ``T_a_b``."""

    name: str = "cell"
    path: Path | None = None
    robot: RobotConfig = field(default_factory=RobotConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    workpiece: WorkpieceConfig = field(default_factory=WorkpieceConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    io: IoConfig = field(default_factory=IoConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    process: ProcessConfig = field(default_factory=ProcessConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    environment: tuple[EnvironmentObject, ...] = ()
    adjustments: Adjustments = field(default_factory=Adjustments)

    @property
    def T_base_work(self) -> Array:
        """Pose of the work frame in the robot base frame, ``T_R_W = inv(T_F_R) @ T_F_W``."""
        return np.linalg.inv(self.robot.T_world_base) @ self.workpiece.T_world_work

    def with_adjustments(self, adjustments: Adjustments) -> Cell:
        """A copy of this cell with other adjustments (for re-planning)."""
        return dataclasses.replace(self, adjustments=adjustments)

    def replace(self, **sections: Any) -> Cell:
        """A copy with whole sections replaced, e.g. ``cell.replace(limits=...)``."""
        return dataclasses.replace(self, **sections)


# ---- validation -----------------------------------------------------------------------------------

_LENGTH_UNITS = {"in": 0.0254, "cm": 0.01, "mm": 0.001, "m": 1.0}


class _Ctx:
    """Where a value came from, for error messages."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.base = path.parent if path is not None else Path.cwd()

    def fail(self, key: str, message: str) -> InputError:
        return InputError(message, path=self.path, field=key)


def _number(
    ctx: _Ctx, key: str, v: Any, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ctx.fail(key, f"expected a number, got {type(v).__name__} {_short(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise ctx.fail(key, f"{_short(v)} is too large") from None
    if not math.isfinite(x):
        raise ctx.fail(key, f"expected a finite number, got {_short(v)}")
    if x < lo or x > hi or (lo_open and x == lo):
        lo_s = "(" if lo_open else "["
        raise ctx.fail(key, f"{_short(v)} is outside the allowed range {lo_s}{lo}, {hi}]")
    return x


def _integer(ctx: _Ctx, key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.fail(key, f"expected an integer, got {type(v).__name__} {_short(v)}")
    if not lo <= v <= hi:
        raise ctx.fail(key, f"{_short(v)} is outside the allowed range [{lo}, {hi}]")
    return int(v)


def _vector(
    ctx: _Ctx, key: str, v: Any, n: int, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False
) -> Array:
    if not isinstance(v, list) or len(v) != n:
        raise ctx.fail(key, f"expected a list of {n} numbers, got {_short(v)}")
    return np.array([_number(ctx, f"{key}[{i}]", x, lo=lo, hi=hi, lo_open=lo_open) for i, x in enumerate(v)])


def _short(v: Any) -> str:
    """A value for a one-line message: its repr, cut to 60 characters."""
    s = (
        repr(v)
        if not isinstance(v, int) or abs(v) < 10**30
        else f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    )
    return s if len(s) <= 60 else s[:57] + "..."


# Ranges of the values that set where things are and how much work a check does (docs/robustness.md):
# a cell is at most 100 m across; joint limits at most two turns either way (the path IK tries every
# turn inside them); angles in a pose within one turn.
_MAX_POSITION_MM = 1e5
_MAX_ANGLE_DEG = 360.0
_MAX_JOINT_DEG = 720.0


def _string(ctx: _Ctx, key: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(v, str) or not v:
        raise ctx.fail(key, f"expected a non-empty string, got {_short(v)}")
    if choices is not None and v not in choices:
        raise ctx.fail(key, f"{_short(v)} is not one of {', '.join(repr(c) for c in choices)}")
    return v


def _file(ctx: _Ctx, key: str, v: Any, kind: str) -> Path:
    """A file the cell names: a regular file within the size limit of its ``kind`` (see hp6glue.io)."""
    s = _string(ctx, key, v)
    p = Path(os.path.expanduser(s))
    if not p.is_absolute():
        p = Path(os.path.abspath(ctx.base / p))  # no resolve(): a symlink loop must not raise here
    try:
        check_input_file(p, kind)
    except InputError as exc:
        raise ctx.fail(key, exc.message + (f": {exc.path}" if exc.path else "")) from None
    return p


def _table(ctx: _Ctx, key: str, v: Any) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise ctx.fail(key, f"expected a table, got {type(v).__name__}")
    return v


def _check_keys(ctx: _Ctx, section: str, table: Mapping[str, Any], allowed: set[str]) -> None:
    for k in table:
        if k not in allowed:
            raise ctx.fail(
                f"{section}.{k}" if section else k,
                f"unknown key (allowed in [{section or 'top level'}]: {', '.join(sorted(allowed))})",
            )


def _pose(ctx: _Ctx, section: str, t: Mapping[str, Any], prefix: str, required: bool = False) -> Array | None:
    kx, kr = f"{prefix}xyz_mm", f"{prefix}rpy_deg"
    if kx not in t and kr not in t:
        if required:
            raise ctx.fail(f"{section}.{kx}", "missing (the pose is required)")
        return None
    m, a = _MAX_POSITION_MM, _MAX_ANGLE_DEG
    xyz = _vector(ctx, f"{section}.{kx}", t.get(kx, [0.0, 0.0, 0.0]), 3, lo=-m, hi=m) * 1e-3
    rpy = np.deg2rad(_vector(ctx, f"{section}.{kr}", t.get(kr, [0.0, 0.0, 0.0]), 3, lo=-a, hi=a))
    return pose_matrix(xyz, rpy)


_POSE_KEYS = {"xyz_mm", "rpy_deg"}


def _robot_frame_offset(urdf: Path | None) -> Array:
    from .robot import robot_frame_offset

    return _cached_robot_frame() if urdf is None else robot_frame_offset(urdf)


@functools.lru_cache(maxsize=1)
def _cached_robot_frame() -> Array:
    from .robot import robot_frame_offset

    T = robot_frame_offset()
    T.setflags(write=False)
    return T


def _parse_robot(ctx: _Ctx, t: Mapping[str, Any]) -> RobotConfig:
    s = "robot"
    _check_keys(ctx, s, t, {"model", "urdf", "base_xyz_mm", "base_rpy_deg", "base_frame"})
    model = _string(ctx, f"{s}.model", t.get("model", "motoman_hp6"), ("motoman_hp6", "urdf"))
    urdf = _file(ctx, f"{s}.urdf", t["urdf"], "urdf") if "urdf" in t else None
    if model == "urdf" and urdf is None:
        raise ctx.fail(f"{s}.urdf", "missing (required with model = 'urdf')")
    # The pose is the controller's ROBOT frame (URDF link `base`) unless the cell says it gives the foot's.
    frame = _string(ctx, f"{s}.base_frame", t.get("base_frame", "robot"), ("robot", "base_link"))
    T = _pose(ctx, s, t, "base_")
    T = np.eye(4) if T is None else T
    offset = _robot_frame_offset(urdf if model == "urdf" else None)
    T_world_base = T @ np.linalg.inv(offset) if frame == "robot" else T
    return RobotConfig(model=model, urdf=urdf, T_world_base=T_world_base, T_base_robot_frame=offset)


def _parse_tool(ctx: _Ctx, t: Mapping[str, Any]) -> ToolConfig:
    s = "tool"
    _check_keys(ctx, s, t, {"number", "tcp_xyz_mm", "tcp_rpy_deg", "mesh", "mesh_unit", "nozzle_diameter_mm"})
    T = _pose(ctx, s, t, "tcp_", required=True)
    assert T is not None
    if float(np.linalg.norm(T[:3, 3])) < 0.01:
        raise ctx.fail(f"{s}.tcp_xyz_mm", "the TCP is less than 10 mm from the flange: not a glue gun")
    return ToolConfig(
        number=_integer(ctx, f"{s}.number", t.get("number", 1), 0, 23),
        T_flange_tcp=T,
        mesh=_file(ctx, f"{s}.mesh", t["mesh"], "mesh") if "mesh" in t else None,
        mesh_unit_m=_LENGTH_UNITS[
            _string(ctx, f"{s}.mesh_unit", t.get("mesh_unit", "m"), tuple(_LENGTH_UNITS))
        ],
        nozzle_radius=_number(
            ctx, f"{s}.nozzle_diameter_mm", t.get("nozzle_diameter_mm", 6.0), lo=0.0, hi=100.0, lo_open=True
        )
        * 0.5e-3,
    )


def _parse_workpiece(ctx: _Ctx, t: Mapping[str, Any]) -> WorkpieceConfig:
    s = "workpiece"
    _check_keys(ctx, s, t, {"mesh", "dxf", "bead_layer", "mesh_unit", "xyz_mm", "rpy_deg", "user_frame"})
    T = _pose(ctx, s, t, "", required=True)
    assert T is not None
    wp = WorkpieceConfig(
        mesh=_file(ctx, f"{s}.mesh", t["mesh"], "mesh") if "mesh" in t else None,
        dxf=_file(ctx, f"{s}.dxf", t["dxf"], "dxf") if "dxf" in t else None,
        bead_layer=_string(ctx, f"{s}.bead_layer", t.get("bead_layer", "BEAD")),
        mesh_unit_m=_LENGTH_UNITS[
            _string(ctx, f"{s}.mesh_unit", t.get("mesh_unit", "m"), tuple(_LENGTH_UNITS))
        ],
        T_world_work=T,
        user_frame=_integer(ctx, f"{s}.user_frame", t.get("user_frame", 1), 0, 23),
    )
    return wp


def _parse_tracker(ctx: _Ctx, t: Mapping[str, Any]) -> TrackerConfig:
    s = "tracker"
    _check_keys(
        ctx,
        s,
        t,
        {"source_xyz_mm", "source_rpy_deg", "calibration", "pivot", "tip_offset_mm", "tip_rpy_deg", "units",
         "field_calibration", "calibration_mount_xyz_mm", "calibration_mount_rpy_deg"},
    )  # fmt: skip
    tip = None
    if "tip_offset_mm" in t or "tip_rpy_deg" in t:
        # T_marker_tip: the nozzle tip (tool frame) in the sensor frame, from the gun's design or a calibration
        tip = _pose(
            ctx,
            s,
            {
                "tip_xyz_mm": t.get("tip_offset_mm", [0.0, 0.0, 0.0]),
                "tip_rpy_deg": t.get("tip_rpy_deg", [0.0, 0.0, 0.0]),
            },
            "tip_",
        )
    return TrackerConfig(
        T_world_source=_pose(ctx, s, t, "source_"),
        calibration=_file(ctx, f"{s}.calibration", t["calibration"], "calibration")
        if "calibration" in t
        else None,
        pivot=_file(ctx, f"{s}.pivot", t["pivot"], "calibration") if "pivot" in t else None,
        T_marker_tip=tip,
        units=_string(ctx, f"{s}.units", t["units"], tuple(_LENGTH_UNITS)) if "units" in t else None,
        field_calibration=_file(ctx, f"{s}.field_calibration", t["field_calibration"], "calibration")
        if "field_calibration" in t
        else None,
        T_flange_sensor=_pose(ctx, s, t, "calibration_mount_"),
    )


def _parse_io(ctx: _Ctx, t: Mapping[str, Any]) -> IoConfig:
    s = "io"
    _check_keys(ctx, s, t, {"gun_output", "on_lead_ms", "off_lag_ms"})
    return IoConfig(
        gun_output=_integer(ctx, f"{s}.gun_output", t.get("gun_output", 1), 1, 4096),
        on_lead=_number(ctx, f"{s}.on_lead_ms", t.get("on_lead_ms", 0.0), lo=-5000.0, hi=5000.0) * 1e-3,
        off_lag=_number(ctx, f"{s}.off_lag_ms", t.get("off_lag_ms", 0.0), lo=-5000.0, hi=5000.0) * 1e-3,
    )


_JOB_NAME_CHARS = set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_")


def _parse_controller(ctx: _Ctx, t: Mapping[str, Any]) -> ControllerConfig:
    s = "controller"
    _check_keys(
        ctx,
        s,
        t,
        {
            "type",
            "speed_unit",
            "rconf_length",
            "position_type",
            "max_points_per_job",
            "job_name",
            "v_min_mm_s",
            "v_max_mm_s",
            "vj_travel_pct",
            "pl_bead",
            "pulses_per_deg",
            "zero_pulses",
            "pulse_parameters",
        },
    )
    from .inform.profiles import PROFILES

    # only a controller the INFORM writer has a profile for: its jobs follow that controller's rules
    ctype = _string(ctx, f"{s}.type", str(t.get("type", "NX100")).upper(), tuple(PROFILES))
    profile = PROFILES[ctype]
    name = _string(ctx, f"{s}.job_name", t.get("job_name", "GLUE01"))
    limit = profile.max_name_length
    if len(name) > limit or not set(name) <= _JOB_NAME_CHARS:
        raise ctx.fail(
            f"{s}.job_name", f"{_short(name)}: at most {limit} characters of A-Z, 0-9, '-', '_' on {ctype}"
        )
    rconf_length = _integer(ctx, f"{s}.rconf_length", t.get("rconf_length", profile.rconf_length), 6, 24)
    if rconf_length not in (6, 8, 24):
        raise ctx.fail(f"{s}.rconf_length", f"{rconf_length}: must be 6, 8 or 24")
    v_min = _number(ctx, f"{s}.v_min_mm_s", t.get("v_min_mm_s", 0.1), lo=0.0, hi=10000.0, lo_open=True) * 1e-3
    v_max = (
        _number(ctx, f"{s}.v_max_mm_s", t.get("v_max_mm_s", 1500.0), lo=0.0, hi=10000.0, lo_open=True) * 1e-3
    )
    if v_max <= v_min:
        raise ctx.fail(f"{s}.v_max_mm_s", f"must exceed v_min_mm_s ({v_min * 1e3:g})")
    return ControllerConfig(
        type=ctype,
        speed_unit=_string(ctx, f"{s}.speed_unit", t.get("speed_unit", "mm/s"), ("mm/s", "cm/min")),
        rconf_length=rconf_length,
        position_type=_string(
            ctx, f"{s}.position_type", t.get("position_type", "USER"), ("USER", "BASE", "ROBOT", "PULSE")
        ),
        max_points_per_job=_integer(
            ctx, f"{s}.max_points_per_job", t.get("max_points_per_job", 999), 10, 100000
        ),
        job_name=name,
        v_min=v_min,
        v_max=v_max,
        vj_travel_pct=_number(ctx, f"{s}.vj_travel_pct", t.get("vj_travel_pct", 25.0), lo=0.01, hi=100.0),
        pl_bead=_integer(ctx, f"{s}.pl_bead", t.get("pl_bead", 1), 0, 8),
        **_parse_pulse_data(ctx, s, t),
    )


def _parse_pulse_data(ctx: _Ctx, s: str, t: Mapping[str, Any]) -> dict[str, Any]:
    ratios = _vector(ctx, f"{s}.pulses_per_deg", t["pulses_per_deg"], 6) if "pulses_per_deg" in t else None
    zeros = _vector(ctx, f"{s}.zero_pulses", t["zero_pulses"], 6) if "zero_pulses" in t else None
    if ratios is not None and np.any(ratios == 0):
        raise ctx.fail(f"{s}.pulses_per_deg", "a ratio is 0 (pulses per degree, sign included)")
    if zeros is not None and ratios is None:
        raise ctx.fail(f"{s}.zero_pulses", "needs pulses_per_deg")
    prm = (
        _file(ctx, f"{s}.pulse_parameters", t["pulse_parameters"], "parameters")
        if "pulse_parameters" in t
        else None
    )
    if prm is not None and ratios is not None:
        raise ctx.fail(f"{s}.pulse_parameters", "give either pulse_parameters or pulses_per_deg, not both")
    return {
        "pulses_per_deg": None if ratios is None else tuple(float(v) for v in ratios),
        "zero_pulses": None if zeros is None else tuple(float(v) for v in zeros),
        "pulse_parameters": prm,
    }


def _parse_limits(ctx: _Ctx, t: Mapping[str, Any]) -> LimitsConfig:
    s = "limits"
    keys = {
        "joint_min_deg",
        "joint_max_deg",
        "joint_speed_deg_s",
        "joint_speed_override_pct",
        "clearance_mm",
        "nozzle_standoff_mm",
        "singularity_margin_deg",
        "joint_limit_margin_deg",
        "path_position_tol_mm",
        "path_angle_tol_deg",
        "spin_range_deg",
        "spin_step_deg",
        "max_joint_step_deg",
        "max_tcp_speed_mm_s",
    }
    _check_keys(ctx, s, t, keys)
    d = LimitsConfig()
    jmin = (
        np.deg2rad(
            _vector(ctx, f"{s}.joint_min_deg", t["joint_min_deg"], 6, lo=-_MAX_JOINT_DEG, hi=_MAX_JOINT_DEG)
        )
        if "joint_min_deg" in t
        else None
    )
    jmax = (
        np.deg2rad(
            _vector(ctx, f"{s}.joint_max_deg", t["joint_max_deg"], 6, lo=-_MAX_JOINT_DEG, hi=_MAX_JOINT_DEG)
        )
        if "joint_max_deg" in t
        else None
    )
    if jmin is not None and jmax is not None and np.any(jmin >= jmax):
        i = int(np.flatnonzero(jmin >= jmax)[0])
        raise ctx.fail(f"{s}.joint_max_deg[{i}]", "must exceed joint_min_deg")
    jspeed = None
    if "joint_speed_deg_s" in t:
        jspeed = np.deg2rad(
            _vector(ctx, f"{s}.joint_speed_deg_s", t["joint_speed_deg_s"], 6, lo=0.0, hi=3600.0, lo_open=True)
        )
        if np.any(jspeed <= 0):
            raise ctx.fail(f"{s}.joint_speed_deg_s", "every joint speed must be positive")

    def num(key: str, default: float, scale: float, lo: float, hi: float, lo_open: bool = False) -> float:
        return _number(ctx, f"{s}.{key}", t.get(key, default / scale), lo=lo, hi=hi, lo_open=lo_open) * scale

    deg = math.pi / 180
    return LimitsConfig(
        joint_min=jmin,
        joint_max=jmax,
        joint_speed=jspeed,
        joint_speed_override=num("joint_speed_override_pct", d.joint_speed_override, 0.01, 0.0, 100.0, True),
        clearance=num("clearance_mm", d.clearance, 1e-3, 0.0, 1000.0),
        nozzle_standoff=num("nozzle_standoff_mm", d.nozzle_standoff, 1e-3, 0.0, 100.0),
        singularity_margin=num("singularity_margin_deg", d.singularity_margin, deg, 0.0, 90.0),
        joint_limit_margin=num("joint_limit_margin_deg", d.joint_limit_margin, deg, 0.0, 90.0),
        path_position_tol=num("path_position_tol_mm", d.path_position_tol, 1e-3, 0.0, 100.0, True),
        path_angle_tol=num("path_angle_tol_deg", d.path_angle_tol, deg, 0.0, 45.0, True),
        spin_range=num("spin_range_deg", d.spin_range, deg, 0.0, 180.0),
        # >= 0.5 deg: at most 721 spin samples over +-180 deg (the path IK's work and memory grow with them)
        spin_step=num("spin_step_deg", d.spin_step, deg, 0.5, 90.0),
        max_joint_step=num("max_joint_step_deg", d.max_joint_step, deg, 0.0, 360.0, True),
        max_tcp_speed=num("max_tcp_speed_mm_s", d.max_tcp_speed, 1e-3, 0.0, 10000.0, True),
    )


def _parse_process(ctx: _Ctx, t: Mapping[str, Any]) -> ProcessConfig:
    s = "process"
    _check_keys(
        ctx,
        s,
        t,
        {
            "standoff_mm",
            "approach_height_mm",
            "approach_speed_mm_s",
            "min_bead_speed_mm_s",
            "smoothing_length_mm",
            "orientation_smoothing_length_mm",
            "demo_standoff_mm",
            "fit_waypoint_orientations",
            "estimate_tilt_error",
            "tilt_error_time_scale_s",
            "tilt_error_prior_deg",
            "demo_height_noise_mm",
            "estimate_path_offset",
            "registration_axis_tol_deg",
        },
    )
    d = ProcessConfig()

    def flag(key: str, default: bool) -> bool:
        v = t.get(key, default)
        if not isinstance(v, bool):
            raise ctx.fail(f"{s}.{key}", f"expected true or false, got {_short(v)}")
        return v

    def milli(key: str, default: float, hi: float, lo_open: bool = False) -> float:
        """A mm or mm/s key, in m or m/s."""
        return _number(ctx, f"{s}.{key}", t.get(key, default * 1e3), lo=0.0, hi=hi, lo_open=lo_open) * 1e-3

    return ProcessConfig(
        standoff=milli("standoff_mm", d.standoff, 100.0),
        approach_height=milli("approach_height_mm", d.approach_height, 1000.0, lo_open=True),
        approach_speed=milli("approach_speed_mm_s", d.approach_speed, 5000.0, lo_open=True),
        min_bead_speed=milli("min_bead_speed_mm_s", d.min_bead_speed, 1000.0, lo_open=True),
        smoothing_length=milli("smoothing_length_mm", d.smoothing_length, 1000.0),
        orientation_smoothing_length=milli(
            "orientation_smoothing_length_mm", d.orientation_smoothing_length, 1000.0
        ),
        demo_standoff=milli("demo_standoff_mm", d.demo_standoff, 100.0),
        fit_waypoint_orientations=flag("fit_waypoint_orientations", d.fit_waypoint_orientations),
        estimate_tilt_error=flag("estimate_tilt_error", d.estimate_tilt_error),
        tilt_error_time_scale=_number(
            ctx,
            f"{s}.tilt_error_time_scale_s",
            t.get("tilt_error_time_scale_s", d.tilt_error_time_scale),
            lo=0.5,
            hi=600.0,
        ),
        tilt_error_prior=math.radians(
            _number(
                ctx,
                f"{s}.tilt_error_prior_deg",
                t.get("tilt_error_prior_deg", math.degrees(d.tilt_error_prior)),
                lo=0.0,
                hi=30.0,
                lo_open=True,
            )
        ),
        demo_height_noise=milli("demo_height_noise_mm", d.demo_height_noise, 100.0, lo_open=True),
        estimate_path_offset=flag("estimate_path_offset", d.estimate_path_offset),
        registration_axis_tol=math.radians(
            _number(
                ctx,
                f"{s}.registration_axis_tol_deg",
                t.get("registration_axis_tol_deg", math.degrees(d.registration_axis_tol)),
                lo=0.0,
                hi=90.0,
                lo_open=True,
            )
        ),
    )


def _parse_registration(ctx: _Ctx, t: Mapping[str, Any]) -> RegistrationConfig:
    s = "registration"
    _check_keys(ctx, s, t, {"z_bias_powers", "z_bias_saturation_mm", "z_weight"})
    d = RegistrationConfig()
    powers = t.get("z_bias_powers", list(d.z_bias_powers))
    if not isinstance(powers, list) or not all(isinstance(k, int) and 1 <= k <= 4 for k in powers):
        raise ctx.fail(f"{s}.z_bias_powers", f"expected a list of integers 1..4, got {powers!r}")
    sat = t.get("z_bias_saturation_mm", [v * 1e3 for v in d.z_bias_saturation])
    if not isinstance(sat, list) or not sat:
        raise ctx.fail(f"{s}.z_bias_saturation_mm", f"expected a non-empty list (inf: never), got {sat!r}")
    saturation = tuple(
        math.inf if v == math.inf else _number(ctx, f"{s}.z_bias_saturation_mm", v, lo=1.0, hi=1e5) * 1e-3
        for v in sat
    )
    z_weight = _number(ctx, f"{s}.z_weight", t.get("z_weight", d.z_weight), lo=0.0, hi=10.0, lo_open=True)
    return RegistrationConfig(z_bias_powers=tuple(powers), z_bias_saturation=saturation, z_weight=z_weight)


def _parse_environment(ctx: _Ctx, items: Any) -> tuple[EnvironmentObject, ...]:
    if not isinstance(items, list):
        raise ctx.fail("environment", "expected an array of tables ([[environment]])")
    out = []
    names: set[str] = set()
    for i, t in enumerate(items):
        s = f"environment[{i}]"
        t = _table(ctx, s, t)
        _check_keys(
            ctx,
            s,
            t,
            {"name", "kind", "size_mm", "radius_mm", "length_mm", "mesh", "mesh_unit", "xyz_mm", "rpy_deg"},
        )
        name = _string(ctx, f"{s}.name", t.get("name", f"object{i}"))
        if name in names:
            raise ctx.fail(f"{s}.name", f"duplicate object name {_short(name)}")
        names.add(name)
        kind = _string(
            ctx,
            f"{s}.kind",
            t.get("kind", "mesh" if "mesh" in t else "box"),
            ("box", "cylinder", "sphere", "mesh"),
        )
        size: tuple[float, ...] = ()
        mesh = None

        def pos(key: str, s: str = s, t: Mapping[str, Any] = t) -> float:
            return _number(ctx, f"{s}.{key}", t.get(key), lo=0.0, hi=1e5, lo_open=True) * 1e-3

        if kind == "box":
            v = _vector(ctx, f"{s}.size_mm", t.get("size_mm"), 3, hi=_MAX_POSITION_MM)
            if np.any(v <= 0):
                raise ctx.fail(f"{s}.size_mm", "every edge must be positive")
            size = tuple(float(x) * 1e-3 for x in v)
        elif kind == "cylinder":
            size = (pos("radius_mm"), pos("length_mm"))
        elif kind == "sphere":
            size = (pos("radius_mm"),)
        else:
            if "mesh" not in t:
                raise ctx.fail(f"{s}.mesh", "missing (required with kind = 'mesh')")
            mesh = _file(ctx, f"{s}.mesh", t["mesh"], "mesh")
        unit = _LENGTH_UNITS[_string(ctx, f"{s}.mesh_unit", t.get("mesh_unit", "m"), tuple(_LENGTH_UNITS))]
        T = _pose(ctx, s, t, "")
        out.append(
            EnvironmentObject(
                name=name,
                kind=kind,
                size=size,
                mesh=mesh,
                mesh_unit_m=unit,
                T_world_object=np.eye(4) if T is None else T,
            )
        )
    return tuple(out)


def _parse_adjustments(ctx: _Ctx, t: Mapping[str, Any]) -> Adjustments:
    s = "adjustments"
    _check_keys(ctx, s, t, {"speed_scale", "work_offset_deg", "travel_offset_deg", "range"})
    ranges = []
    items = t.get("range", [])
    if not isinstance(items, list):
        raise ctx.fail(f"{s}.range", "expected an array of tables ([[adjustments.range]])")
    for i, r in enumerate(items):
        rs = f"{s}.range[{i}]"
        r = _table(ctx, rs, r)
        _check_keys(
            ctx,
            rs,
            r,
            {
                "bead",
                "s_from_mm",
                "s_to_mm",
                "speed_scale",
                "work_offset_deg",
                "travel_offset_deg",
                "spin_deg",
            },
        )
        s_from = _number(ctx, f"{rs}.s_from_mm", r.get("s_from_mm", 0.0), lo=0.0) * 1e-3
        s_to = _number(ctx, f"{rs}.s_to_mm", r["s_to_mm"], lo=0.0) * 1e-3 if "s_to_mm" in r else math.inf
        if s_to <= s_from:
            raise ctx.fail(f"{rs}.s_to_mm", "must exceed s_from_mm")
        ranges.append(
            RangeAdjustment(
                bead=_integer(ctx, f"{rs}.bead", r["bead"], 0, 10000) if "bead" in r else None,
                s_from=s_from,
                s_to=s_to,
                speed_scale=_number(
                    ctx, f"{rs}.speed_scale", r.get("speed_scale", 1.0), lo=0.0, hi=10.0, lo_open=True
                ),
                work_offset=math.radians(
                    _number(ctx, f"{rs}.work_offset_deg", r.get("work_offset_deg", 0.0), lo=-60.0, hi=60.0)
                ),
                travel_offset=math.radians(
                    _number(
                        ctx, f"{rs}.travel_offset_deg", r.get("travel_offset_deg", 0.0), lo=-60.0, hi=60.0
                    )
                ),
                spin=math.radians(_number(ctx, f"{rs}.spin_deg", r["spin_deg"], lo=-360.0, hi=360.0))
                if "spin_deg" in r
                else None,
            )
        )
    return Adjustments(
        speed_scale=_number(
            ctx, f"{s}.speed_scale", t.get("speed_scale", 1.0), lo=0.0, hi=10.0, lo_open=True
        ),
        work_offset=math.radians(
            _number(ctx, f"{s}.work_offset_deg", t.get("work_offset_deg", 0.0), lo=-60.0, hi=60.0)
        ),
        travel_offset=math.radians(
            _number(ctx, f"{s}.travel_offset_deg", t.get("travel_offset_deg", 0.0), lo=-60.0, hi=60.0)
        ),
        ranges=tuple(ranges),
    )


_SECTIONS: dict[str, Callable[[_Ctx, Any], Any]] = {
    "robot": _parse_robot,
    "tool": _parse_tool,
    "workpiece": _parse_workpiece,
    "tracker": _parse_tracker,
    "io": _parse_io,
    "controller": _parse_controller,
    "limits": _parse_limits,
    "process": _parse_process,
    "registration": _parse_registration,
    "adjustments": _parse_adjustments,
}


def cell_from_dict(data: Mapping[str, Any], path: str | os.PathLike[str] | None = None) -> Cell:
    """Validate a cell given as a dict (the parsed TOML) and convert it to SI.

    Parameters
    ----------
    data : mapping
        The TOML document as a dict.
    path : path-like, optional
        The file it came from: named in errors, and the base of relative file names.

    Raises
    ------
    InputError
        For an unknown key, a missing required section or key, or a bad value (naming the key and file).
    """
    ctx = _Ctx(None if path is None else Path(path).resolve())
    _check_keys(ctx, "", data, {"name", "environment", *_SECTIONS})
    for required in ("tool", "workpiece"):
        if required not in data:
            raise ctx.fail(required, f"missing section [{required}]")
    kwargs: dict[str, Any] = {}
    for name, parse in _SECTIONS.items():
        if name in data:
            kwargs[name] = parse(ctx, _table(ctx, name, data[name]))
    if "environment" in data:
        kwargs["environment"] = _parse_environment(ctx, data["environment"])
    cell_name = _string(ctx, "name", data.get("name", ctx.path.stem if ctx.path else "cell"))
    return Cell(name=cell_name, path=ctx.path, **kwargs)


def load_cell(
    path: str | os.PathLike[str] | None = None, *, overrides: Mapping[str, Any] | None = None
) -> Cell:
    """Read and validate a cell TOML file.

    Parameters
    ----------
    path : path-like, optional
        The TOML file; the bundled example cell when omitted.
    overrides : mapping, optional
        Sections or keys merged over the file's content before validation (e.g. from the command line:
        ``{"adjustments": {"speed_scale": 0.8}}``).

    Returns
    -------
    Cell

    Raises
    ------
    InputError
        The file is missing, not TOML, or has an unknown key or a bad value (the message names both).
    """
    p = Path(path) if path is not None else example_cell_path()
    text = read_input_text(p, "cell")
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or int()'s limit on an integer of over 4300 digits
        # Python 3.11's tomllib has no lineno attribute; its message ends with "(at line L, column C)"
        m = re.search(r"at line (\d+), column (\d+)", str(exc))
        line, col = (int(m.group(1)), int(m.group(2))) if m else (getattr(exc, "lineno", None), None)
        raise InputError(f"not valid TOML: {exc}", path=p, line=line, column=col) from None
    if overrides:
        data = _merge(data, overrides)
    return cell_from_dict(data, p)


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out

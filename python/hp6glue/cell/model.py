"""The cell's data classes: robot, tool, work piece, tracker, I/O, controller, limits, process, registration,
environment and adjustments, every value SI (m, rad, s) and every pose a 4x4 ``T_a_b``.

A scalar option is declared with :func:`~hp6glue.cell.values.setting`: its SI default here, its TOML key,
unit and range beside it, so the loader, the API and docs/cell.md share one default.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .values import Array, setting

__all__ = [
    "Adjustments",
    "Cell",
    "ControllerConfig",
    "EnvironmentObject",
    "IoConfig",
    "LimitsConfig",
    "ProcessConfig",
    "RangeAdjustment",
    "RegistrationConfig",
    "RobotConfig",
    "ToolConfig",
    "TrackerConfig",
    "WorkpieceConfig",
    "example_cell_path",
]

_DATA = Path(__file__).resolve().parents[1] / "data"

#: Position types the INFORM writer produces from a program: RECTAN in the user frame, the base or the
#: controller's ROBOT frame, or PULSE (with the cell's pulse data).
POSITION_TYPES = ("USER", "BASE", "ROBOT", "PULSE")


def example_cell_path() -> Path:
    """Path of the bundled example cell (``data/cells/example.toml``)."""
    return _DATA / "cells" / "example.toml"


def robot_frame_offset(urdf: Path | None) -> Array:
    """Pose of the controller's ROBOT frame in the chain base of the robot (the bundled HP6's when None)."""
    from ..robot import robot_frame_offset as offset

    return _cached_robot_frame() if urdf is None else offset(urdf)


def _inverse(T: Array) -> Array:
    return np.asarray(np.linalg.inv(T), dtype=np.float64)


@functools.lru_cache(maxsize=1)
def _cached_robot_frame() -> Array:
    from ..robot import robot_frame_offset as offset

    T = offset()
    T.setflags(write=False)
    return T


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
    T_world_base: Array = field(default_factory=lambda: _inverse(robot_frame_offset(None)))
    T_base_robot_frame: Array = field(default_factory=lambda: robot_frame_offset(None))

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

    number: int = setting("number", 1, lo=0, hi=23)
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
    bead_layer: str = setting("bead_layer", "BEAD")
    mesh_unit_m: float = 1.0
    T_world_work: Array = field(default_factory=lambda: np.eye(4))
    user_frame: int = setting("user_frame", 1, lo=0, hi=23)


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

    gun_output: int = setting("gun_output", 1, lo=1, hi=4096)
    on_lead: float = setting("on_lead_ms", 0.0, "ms", lo=-5000.0, hi=5000.0)
    off_lag: float = setting("off_lag_ms", 0.0, "ms", lo=-5000.0, hi=5000.0)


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
    speed_unit: str = setting("speed_unit", "mm/s", choices=("mm/s", "cm/min"))
    rconf_length: int = 6
    position_type: str = setting("position_type", "USER", choices=POSITION_TYPES)
    max_points_per_job: int = setting("max_points_per_job", 999, lo=10, hi=100000)
    job_name: str = "GLUE01"
    v_min: float = setting("v_min_mm_s", 0.0001, "mm/s", lo=0.0, hi=10000.0, lo_open=True)
    v_max: float = setting("v_max_mm_s", 1.5, "mm/s", lo=0.0, hi=10000.0, lo_open=True)
    vj_travel_pct: float = setting("vj_travel_pct", 25.0, lo=0.01, hi=100.0)
    pl_bead: int = setting("pl_bead", 1, lo=0, hi=8)
    pulses_per_deg: tuple[float, ...] | None = None
    zero_pulses: tuple[float, ...] | None = None
    pulse_parameters: Path | None = None

    def pulses(self) -> Any:
        """The pulse data as :class:`hp6glue.robot.Pulses` (from ``pulse_parameters`` or ``pulses_per_deg``),
        None when the cell has none."""
        from ..robot import Pulses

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
    joint_speed_override: float = setting(
        "joint_speed_override_pct", 1.0, "%", lo=0.0, hi=100.0, lo_open=True
    )
    clearance: float = setting("clearance_mm", 0.005, "mm", lo=0.0, hi=1000.0)
    nozzle_standoff: float = setting("nozzle_standoff_mm", 0.001, "mm", lo=0.0, hi=100.0)
    singularity_margin: float = setting("singularity_margin_deg", math.radians(5.0), "deg", lo=0.0, hi=90.0)
    joint_limit_margin: float = setting("joint_limit_margin_deg", math.radians(2.0), "deg", lo=0.0, hi=90.0)
    path_position_tol: float = setting("path_position_tol_mm", 0.0002, "mm", lo=0.0, hi=100.0, lo_open=True)
    path_angle_tol: float = setting(
        "path_angle_tol_deg", math.radians(1.0), "deg", lo=0.0, hi=45.0, lo_open=True
    )
    spin_range: float = setting("spin_range_deg", math.radians(90.0), "deg", lo=0.0, hi=180.0)
    # >= 0.5 deg: at most 721 spin samples over +-180 deg (the path IK's work and memory grow with them)
    spin_step: float = setting("spin_step_deg", math.radians(5.0), "deg", lo=0.5, hi=90.0)
    max_joint_step: float = setting(
        "max_joint_step_deg", math.radians(30.0), "deg", lo=0.0, hi=360.0, lo_open=True
    )
    max_tcp_speed: float = setting("max_tcp_speed_mm_s", 0.5, "mm/s", lo=0.0, hi=10000.0, lo_open=True)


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
        Largest tilt (rad, at 1 standard deviation: ``skill.model.FLAG_SIGMAS``) the automatic registration's
        uncertainty may give the nozzle axis; beyond it the program's ``registration`` check fails
        (``hp6glue.skill.Registration.flagged``).
    """

    standoff: float = setting("standoff_mm", 0.003, "mm", lo=0.0, hi=100.0)
    approach_height: float = setting("approach_height_mm", 0.05, "mm", lo=0.0, hi=1000.0, lo_open=True)
    approach_speed: float = setting("approach_speed_mm_s", 0.1, "mm/s", lo=0.0, hi=5000.0, lo_open=True)
    min_bead_speed: float = setting("min_bead_speed_mm_s", 0.005, "mm/s", lo=0.0, hi=1000.0, lo_open=True)
    smoothing_length: float = setting("smoothing_length_mm", 0.01, "mm", lo=0.0, hi=1000.0)
    orientation_smoothing_length: float = setting(
        "orientation_smoothing_length_mm", 0.002, "mm", lo=0.0, hi=1000.0
    )
    demo_standoff: float = setting("demo_standoff_mm", 0.0, "mm", lo=0.0, hi=100.0)
    fit_waypoint_orientations: bool = setting("fit_waypoint_orientations", True)
    estimate_tilt_error: bool = setting("estimate_tilt_error", False)
    tilt_error_time_scale: float = setting("tilt_error_time_scale_s", 2.0, "s", lo=0.5, hi=600.0)
    tilt_error_prior: float = setting(
        "tilt_error_prior_deg", math.radians(1.0), "deg", lo=0.0, hi=30.0, lo_open=True
    )
    demo_height_noise: float = setting("demo_height_noise_mm", 0.001, "mm", lo=0.0, hi=100.0, lo_open=True)
    estimate_path_offset: bool = setting("estimate_path_offset", True)
    registration_axis_tol: float = setting(
        "registration_axis_tol_deg", math.radians(0.5), "deg", lo=0.0, hi=90.0, lo_open=True
    )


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
    z_weight: float = setting("z_weight", 0.5, lo=0.0, hi=10.0, lo_open=True)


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
    s_from: float = setting("s_from_mm", 0.0, "mm", lo=0.0)
    s_to: float = math.inf
    speed_scale: float = setting("speed_scale", 1.0, lo=0.0, hi=10.0, lo_open=True)
    work_offset: float = setting("work_offset_deg", 0.0, "deg", lo=-60.0, hi=60.0)
    travel_offset: float = setting("travel_offset_deg", 0.0, "deg", lo=-60.0, hi=60.0)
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

    speed_scale: float = setting("speed_scale", 1.0, lo=0.0, hi=10.0, lo_open=True)
    work_offset: float = setting("work_offset_deg", 0.0, "deg", lo=-60.0, hi=60.0)
    travel_offset: float = setting("travel_offset_deg", 0.0, "deg", lo=-60.0, hi=60.0)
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

"""Reading a cell: the TOML file -> validated :class:`~hp6glue.cell.model.Cell` (SI), one parser per section.

Every key is checked (an unknown key or a bad value is an :class:`~hp6glue.errors.InputError` naming the
file and ``[section].key``); the scalar options come from the section classes' settings
(:func:`~hp6glue.cell.values.read_settings`), the rest (poses, files, lists, cross-checks) is read here.
What the INFORM writer cannot produce (a controller without a profile, PULSE positions without pulse data,
a user frame or tool number the controller does not have) is refused here, not when the job is written.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import PROFILES
from ..errors import InputError
from ..io import read_input_text
from .model import (
    Adjustments,
    Cell,
    ControllerConfig,
    EnvironmentObject,
    IoConfig,
    LimitsConfig,
    ProcessConfig,
    RangeAdjustment,
    RegistrationConfig,
    RobotConfig,
    ToolConfig,
    TrackerConfig,
    WorkpieceConfig,
    example_cell_path,
    robot_frame_offset,
)
from .values import (
    LENGTH_UNITS,
    MAX_JOINT_DEG,
    MAX_POSITION_MM,
    Context,
    check_keys,
    input_file,
    integer,
    number,
    pose,
    read_settings,
    settings_of,
    short,
    string,
    table,
    vector,
)

__all__ = ["KEYS", "cell_from_dict", "load_cell"]


def _keys(cls: type, *others: str) -> frozenset[str]:
    """The keys of the settings of ``cls`` (none for ``object``) and ``others``."""
    declared = settings_of(cls) if cls is not object else {}
    return frozenset({s.key for s in declared.values()} | set(others))


#: Every key the loader accepts, per section (``""``: the top level; ``environment`` and
#: ``adjustments.range``: one item of those arrays of tables). docs/cell.md documents each.
KEYS: dict[str, frozenset[str]] = {
    "": _keys(
        object,
        *"name environment robot tool workpiece tracker io controller limits process".split(),
        "registration",
        "adjustments",
    ),
    "robot": _keys(object, *"model urdf base_xyz_mm base_rpy_deg base_frame".split()),
    "tool": _keys(ToolConfig, *"tcp_xyz_mm tcp_rpy_deg mesh mesh_unit nozzle_diameter_mm".split()),
    "workpiece": _keys(WorkpieceConfig, *"mesh dxf mesh_unit xyz_mm rpy_deg".split()),
    "tracker": _keys(
        object,
        *"source_xyz_mm source_rpy_deg calibration pivot tip_offset_mm tip_rpy_deg".split(),
        *"units field_calibration calibration_mount_xyz_mm calibration_mount_rpy_deg".split(),
    ),
    "io": _keys(IoConfig),
    "controller": _keys(
        ControllerConfig, *"type rconf_length job_name pulses_per_deg zero_pulses".split(), "pulse_parameters"
    ),
    "limits": _keys(LimitsConfig, "joint_min_deg", "joint_max_deg", "joint_speed_deg_s"),
    "process": _keys(ProcessConfig),
    "registration": _keys(RegistrationConfig, "z_bias_powers", "z_bias_saturation_mm"),
    "environment": _keys(
        object, *"name kind size_mm radius_mm length_mm mesh mesh_unit xyz_mm rpy_deg".split()
    ),
    "adjustments": _keys(Adjustments, "range"),
    "adjustments.range": _keys(RangeAdjustment, "bead", "s_to_mm", "spin_deg"),
}


def _mesh_unit(ctx: Context, s: str, t: Mapping[str, Any]) -> float:
    """``mesh_unit`` (default ``"m"``) as metres per mesh unit."""
    return LENGTH_UNITS[string(ctx, f"{s}.mesh_unit", t.get("mesh_unit", "m"), tuple(LENGTH_UNITS))]


def _optional_file(ctx: Context, s: str, t: Mapping[str, Any], key: str, kind: str) -> Path | None:
    return input_file(ctx, f"{s}.{key}", t[key], kind) if key in t else None


def _parse_robot(ctx: Context, t: Mapping[str, Any]) -> RobotConfig:
    s = "robot"
    check_keys(ctx, s, t, KEYS[s])
    model = string(ctx, f"{s}.model", t.get("model", "motoman_hp6"), ("motoman_hp6", "urdf"))
    urdf = _optional_file(ctx, s, t, "urdf", "urdf")
    if model == "urdf" and urdf is None:
        raise ctx.fail(f"{s}.urdf", "missing (required with model = 'urdf')")
    # The pose is the controller's ROBOT frame (URDF link `base`) unless the cell says it gives the foot's.
    frame = string(ctx, f"{s}.base_frame", t.get("base_frame", "robot"), ("robot", "base_link"))
    T = pose(ctx, s, t, "base_")
    T = np.eye(4) if T is None else T
    offset = robot_frame_offset(urdf if model == "urdf" else None)
    T_world_base = T @ np.linalg.inv(offset) if frame == "robot" else T
    return RobotConfig(model=model, urdf=urdf, T_world_base=T_world_base, T_base_robot_frame=offset)


def _parse_tool(ctx: Context, t: Mapping[str, Any]) -> ToolConfig:
    s = "tool"
    check_keys(ctx, s, t, KEYS[s])
    T = pose(ctx, s, t, "tcp_", required=True)
    assert T is not None
    if float(np.linalg.norm(T[:3, 3])) < 0.01:
        raise ctx.fail(f"{s}.tcp_xyz_mm", "the TCP is less than 10 mm from the flange: not a glue gun")
    diameter = number(ctx, f"{s}.nozzle_diameter_mm", t.get("nozzle_diameter_mm", 6.0), lo=0.0, hi=100.0,
                      lo_open=True)  # fmt: skip
    return ToolConfig(
        **read_settings(ctx, s, t, ToolConfig),
        T_flange_tcp=T,
        mesh=_optional_file(ctx, s, t, "mesh", "mesh"),
        mesh_unit_m=_mesh_unit(ctx, s, t),
        nozzle_radius=diameter * 0.5e-3,
    )


def _parse_workpiece(ctx: Context, t: Mapping[str, Any]) -> WorkpieceConfig:
    s = "workpiece"
    check_keys(ctx, s, t, KEYS[s])
    T = pose(ctx, s, t, "", required=True)
    assert T is not None
    return WorkpieceConfig(
        **read_settings(ctx, s, t, WorkpieceConfig),
        mesh=_optional_file(ctx, s, t, "mesh", "mesh"),
        dxf=_optional_file(ctx, s, t, "dxf", "dxf"),
        mesh_unit_m=_mesh_unit(ctx, s, t),
        T_world_work=T,
    )


def _parse_tracker(ctx: Context, t: Mapping[str, Any]) -> TrackerConfig:
    s = "tracker"
    check_keys(ctx, s, t, KEYS[s])
    tip = None
    if "tip_offset_mm" in t or "tip_rpy_deg" in t:
        # T_marker_tip: the nozzle tip (tool frame) in the sensor frame, from the gun's design or a calibration
        given = {"tip_xyz_mm": t.get("tip_offset_mm", [0.0, 0.0, 0.0]),
                 "tip_rpy_deg": t.get("tip_rpy_deg", [0.0, 0.0, 0.0])}  # fmt: skip
        tip = pose(ctx, s, given, "tip_")
    return TrackerConfig(
        T_world_source=pose(ctx, s, t, "source_"),
        calibration=_optional_file(ctx, s, t, "calibration", "calibration"),
        pivot=_optional_file(ctx, s, t, "pivot", "calibration"),
        T_marker_tip=tip,
        units=string(ctx, f"{s}.units", t["units"], tuple(LENGTH_UNITS)) if "units" in t else None,
        field_calibration=_optional_file(ctx, s, t, "field_calibration", "calibration"),
        T_flange_sensor=pose(ctx, s, t, "calibration_mount_"),
    )


def _parse_io(ctx: Context, t: Mapping[str, Any]) -> IoConfig:
    check_keys(ctx, "io", t, KEYS["io"])
    return IoConfig(**read_settings(ctx, "io", t, IoConfig))


_JOB_NAME_CHARS = set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_")


def _parse_controller(ctx: Context, t: Mapping[str, Any]) -> ControllerConfig:
    s = "controller"
    check_keys(ctx, s, t, KEYS[s])
    # only a controller the INFORM writer has a profile for: its jobs follow that controller's rules
    ctype = string(ctx, f"{s}.type", str(t.get("type", "NX100")).upper(), tuple(PROFILES))
    profile = PROFILES[ctype]
    name = string(ctx, f"{s}.job_name", t.get("job_name", "GLUE01"))
    limit = profile.max_name_length
    if len(name) > limit or not set(name) <= _JOB_NAME_CHARS:
        raise ctx.fail(
            f"{s}.job_name", f"{short(name)}: at most {limit} characters of A-Z, 0-9, '-', '_' on {ctype}"
        )
    rconf_length = integer(ctx, f"{s}.rconf_length", t.get("rconf_length", profile.rconf_length), 6, 24)
    if rconf_length not in (6, 8, 24):
        raise ctx.fail(f"{s}.rconf_length", f"{rconf_length}: must be 6, 8 or 24")
    values = read_settings(ctx, s, t, ControllerConfig)
    if values["v_max"] <= values["v_min"]:
        raise ctx.fail(f"{s}.v_max_mm_s", f"must exceed v_min_mm_s ({values['v_min'] * 1e3:g})")
    cc = ControllerConfig(
        **values, type=ctype, rconf_length=rconf_length, job_name=name, **_parse_pulse_data(ctx, s, t)
    )
    if cc.position_type == "PULSE" and cc.pulses_per_deg is None and cc.pulse_parameters is None:
        raise ctx.fail(
            f"{s}.position_type",
            "PULSE positions need the controller's pulse data: set pulses_per_deg (and zero_pulses; "
            "hp6glue calibrate pulses) or pulse_parameters, or use position_type USER, ROBOT or BASE",
        )
    return cc


def _parse_pulse_data(ctx: Context, s: str, t: Mapping[str, Any]) -> dict[str, Any]:
    ratios = vector(ctx, f"{s}.pulses_per_deg", t["pulses_per_deg"], 6) if "pulses_per_deg" in t else None
    zeros = vector(ctx, f"{s}.zero_pulses", t["zero_pulses"], 6) if "zero_pulses" in t else None
    if ratios is not None and np.any(ratios == 0):
        raise ctx.fail(f"{s}.pulses_per_deg", "a ratio is 0 (pulses per degree, sign included)")
    if zeros is not None and ratios is None:
        raise ctx.fail(f"{s}.zero_pulses", "needs pulses_per_deg")
    prm = _optional_file(ctx, s, t, "pulse_parameters", "parameters")
    if prm is not None and ratios is not None:
        raise ctx.fail(f"{s}.pulse_parameters", "give either pulse_parameters or pulses_per_deg, not both")
    return {
        "pulses_per_deg": None if ratios is None else tuple(float(v) for v in ratios),
        "zero_pulses": None if zeros is None else tuple(float(v) for v in zeros),
        "pulse_parameters": prm,
    }


def _joint_vector(ctx: Context, s: str, t: Mapping[str, Any], key: str, **bounds: Any) -> Any:
    return np.deg2rad(vector(ctx, f"{s}.{key}", t[key], 6, **bounds)) if key in t else None


def _parse_limits(ctx: Context, t: Mapping[str, Any]) -> LimitsConfig:
    s = "limits"
    check_keys(ctx, s, t, KEYS[s])
    jmin = _joint_vector(ctx, s, t, "joint_min_deg", lo=-MAX_JOINT_DEG, hi=MAX_JOINT_DEG)
    jmax = _joint_vector(ctx, s, t, "joint_max_deg", lo=-MAX_JOINT_DEG, hi=MAX_JOINT_DEG)
    if jmin is not None and jmax is not None and np.any(jmin >= jmax):
        i = int(np.flatnonzero(jmin >= jmax)[0])
        raise ctx.fail(f"{s}.joint_max_deg[{i}]", "must exceed joint_min_deg")
    jspeed = _joint_vector(ctx, s, t, "joint_speed_deg_s", lo=0.0, hi=3600.0, lo_open=True)
    return LimitsConfig(
        **read_settings(ctx, s, t, LimitsConfig), joint_min=jmin, joint_max=jmax, joint_speed=jspeed
    )


def _parse_process(ctx: Context, t: Mapping[str, Any]) -> ProcessConfig:
    check_keys(ctx, "process", t, KEYS["process"])
    return ProcessConfig(**read_settings(ctx, "process", t, ProcessConfig))


def _parse_registration(ctx: Context, t: Mapping[str, Any]) -> RegistrationConfig:
    s = "registration"
    check_keys(ctx, s, t, KEYS[s])
    d = RegistrationConfig()
    powers = t.get("z_bias_powers", list(d.z_bias_powers))
    if not isinstance(powers, list) or not all(isinstance(k, int) and 1 <= k <= 4 for k in powers):
        raise ctx.fail(f"{s}.z_bias_powers", f"expected a list of integers 1..4, got {powers!r}")
    sat = t.get("z_bias_saturation_mm", [v * 1e3 for v in d.z_bias_saturation])
    if not isinstance(sat, list) or not sat:
        raise ctx.fail(f"{s}.z_bias_saturation_mm", f"expected a non-empty list (inf: never), got {sat!r}")
    saturation = tuple(
        math.inf if v == math.inf else number(ctx, f"{s}.z_bias_saturation_mm", v, lo=1.0, hi=1e5) * 1e-3
        for v in sat
    )
    return RegistrationConfig(
        **read_settings(ctx, s, t, RegistrationConfig),
        z_bias_powers=tuple(powers),
        z_bias_saturation=saturation,
    )


def _environment_shape(ctx: Context, s: str, t: Mapping[str, Any], kind: str) -> tuple[float, ...]:
    """The size of a primitive (m): a box's edges, a cylinder's radius and length, a sphere's radius."""

    def positive(key: str) -> float:
        return number(ctx, f"{s}.{key}", t.get(key), lo=0.0, hi=1e5, lo_open=True) * 1e-3

    if kind == "box":
        v = vector(ctx, f"{s}.size_mm", t.get("size_mm"), 3, hi=MAX_POSITION_MM)
        if np.any(v <= 0):
            raise ctx.fail(f"{s}.size_mm", "every edge must be positive")
        return tuple(float(x) * 1e-3 for x in v)
    if kind == "cylinder":
        return (positive("radius_mm"), positive("length_mm"))
    if kind == "sphere":
        return (positive("radius_mm"),)
    return ()


def _parse_environment(ctx: Context, items: Any) -> tuple[EnvironmentObject, ...]:
    if not isinstance(items, list):
        raise ctx.fail("environment", "expected an array of tables ([[environment]])")
    out = []
    names: set[str] = set()
    for i, item in enumerate(items):
        s = f"environment[{i}]"
        t = table(ctx, s, item)
        check_keys(ctx, s, t, KEYS["environment"])
        name = string(ctx, f"{s}.name", t.get("name", f"object{i}"))
        if name in names:
            raise ctx.fail(f"{s}.name", f"duplicate object name {short(name)}")
        names.add(name)
        kind = string(
            ctx,
            f"{s}.kind",
            t.get("kind", "mesh" if "mesh" in t else "box"),
            ("box", "cylinder", "sphere", "mesh"),
        )
        size = _environment_shape(ctx, s, t, kind)
        if kind == "mesh" and "mesh" not in t:
            raise ctx.fail(f"{s}.mesh", "missing (required with kind = 'mesh')")
        mesh = input_file(ctx, f"{s}.mesh", t["mesh"], "mesh") if kind == "mesh" else None
        unit = _mesh_unit(ctx, s, t)
        T = pose(ctx, s, t, "")
        T = np.eye(4) if T is None else T
        out.append(EnvironmentObject(name, kind, size=size, mesh=mesh, mesh_unit_m=unit, T_world_object=T))
    return tuple(out)


def _parse_range(ctx: Context, rs: str, item: Any) -> RangeAdjustment:
    r = table(ctx, rs, item)
    check_keys(ctx, rs, r, KEYS["adjustments.range"])
    values = read_settings(ctx, rs, r, RangeAdjustment)
    s_to = number(ctx, f"{rs}.s_to_mm", r["s_to_mm"], lo=0.0) * 1e-3 if "s_to_mm" in r else math.inf
    if s_to <= values["s_from"]:
        raise ctx.fail(f"{rs}.s_to_mm", "must exceed s_from_mm")
    return RangeAdjustment(
        **values,
        bead=integer(ctx, f"{rs}.bead", r["bead"], 0, 10000) if "bead" in r else None,
        s_to=s_to,
        spin=math.radians(number(ctx, f"{rs}.spin_deg", r["spin_deg"], lo=-360.0, hi=360.0))
        if "spin_deg" in r
        else None,
    )


def _parse_adjustments(ctx: Context, t: Mapping[str, Any]) -> Adjustments:
    s = "adjustments"
    check_keys(ctx, s, t, KEYS[s])
    items = t.get("range", [])
    if not isinstance(items, list):
        raise ctx.fail(f"{s}.range", "expected an array of tables ([[adjustments.range]])")
    ranges = tuple(_parse_range(ctx, f"{s}.range[{i}]", r) for i, r in enumerate(items))
    return Adjustments(**read_settings(ctx, s, t, Adjustments), ranges=ranges)


_SECTIONS: dict[str, Callable[[Context, Any], Any]] = {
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


def _check_controller_numbers(ctx: Context, cell: Cell) -> None:
    """The tool number and the user frame of USER positions must exist on the cell's controller."""
    profile = PROFILES[cell.controller.type]
    lo, hi = profile.tool_range
    if not lo <= cell.tool.number <= hi:
        raise ctx.fail("tool.number", f"{cell.tool.number}: {profile.name} has tool files {lo}..{hi}")
    lo, hi = profile.user_range
    if cell.controller.position_type == "USER" and not lo <= cell.workpiece.user_frame <= hi:
        raise ctx.fail(
            "workpiece.user_frame",
            f"{cell.workpiece.user_frame}: {profile.name} has user frames {lo}..{hi} (USER positions need one; "
            "or set [controller] position_type to ROBOT or BASE)",
        )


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
        For an unknown key, a missing required section or key, a bad value, or a controller set-up the
        INFORM writer cannot produce (naming the key and file).
    """
    ctx = Context(None if path is None else Path(path).resolve())
    check_keys(ctx, "", data, KEYS[""])
    for required in ("tool", "workpiece"):
        if required not in data:
            raise ctx.fail(required, f"missing section [{required}]")
    kwargs: dict[str, Any] = {}
    for name, parse in _SECTIONS.items():
        if name in data:
            kwargs[name] = parse(ctx, table(ctx, name, data[name]))
    if "environment" in data:
        kwargs["environment"] = _parse_environment(ctx, data["environment"])
    cell_name = string(ctx, "name", data.get("name", ctx.path.stem if ctx.path else "cell"))
    cell = Cell(name=cell_name, path=ctx.path, **kwargs)
    _check_controller_numbers(ctx, cell)
    return cell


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

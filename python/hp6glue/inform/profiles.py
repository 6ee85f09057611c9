"""Controller profiles (NX100, DX200) and the writer's options: every limit the INFORM rules check.

Values marked [U] in ``shared/reference/inform.md`` are not published for the NX100; they are options with
documented defaults here, never hidden constants (see docs/inform.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Literal

__all__ = ["PROFILES", "V_UNITS", "ControllerProfile", "WriteOptions", "resolve_options"]

#: Units the controller may be set to for ``V=``; the factor converts mm/s into that unit.
V_UNITS: dict[str, float] = {"mm/s": 1.0, "cm/min": 6.0}


@dataclass(frozen=True)
class ControllerProfile:
    """What one controller generation accepts in a job file.

    Attributes
    ----------
    name : str
        Profile name (``"NX100"``, ``"DX200"``).
    max_name_length : int
        Longest ``//NAME``.
    name_chars : str
        Characters allowed in a job name (besides nothing else).
    tool_range, user_range : (int, int)
        Inclusive ranges of ``///TOOL`` and ``///USER`` numbers.
    pl_range : (int, int)
        Inclusive range of ``PL=``.
    rconf_length : int
        Values written per ``///RCONF`` line by default (6 on the NX100, 24 on DX100 and later).
    p_digits : int
        Digits of P/BP/EX labels in the position table (``P0000`` on the NX100, ``P00000`` on the DX200).
    max_comment_length : int
        Longest ``///COMM``.
    """

    name: str
    max_name_length: int
    name_chars: str
    tool_range: tuple[int, int]
    user_range: tuple[int, int]
    pl_range: tuple[int, int] = (0, 8)
    rconf_length: int = 6
    p_digits: int = 4
    max_comment_length: int = 32


_UPPER_DIGITS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"

PROFILES: dict[str, ControllerProfile] = {
    "NX100": ControllerProfile(
        name="NX100",
        max_name_length=8,
        name_chars=_UPPER_DIGITS + "-_",
        tool_range=(0, 23),
        user_range=(0, 23),
        rconf_length=6,
        p_digits=4,
    ),
    "DX200": ControllerProfile(
        name="DX200",
        max_name_length=32,
        name_chars=_UPPER_DIGITS + "abcdefghijklmnopqrstuvwxyz-_!%&'()",
        tool_range=(0, 63),
        user_range=(0, 63),
        rconf_length=24,
        p_digits=5,
    ),
}


@dataclass(frozen=True)
class WriteOptions:
    """Options of :func:`hp6glue.inform.write_job` (passed as keyword arguments).

    Attributes
    ----------
    v_unit : {"mm/s", "cm/min"} or None
        Unit the controller uses for ``V=``. Required when the job has a ``V=`` speed and the job does not
        say (``Job.v_unit``); never guessed.
    date : datetime or None
        ``///DATE`` to write; overrides ``Job.date``. Without either the current time is used, so pass it
        (or set ``Job.date``) for byte-identical output.
    rconf_length : int or None
        Values per ``///RCONF``; default: the profile's (6 on the NX100; 8 or 24 for other set-ups).
    max_points : int
        Most position-table lines per job [U]; a longer program must be split (``split_job`` /
        ``save_job``). Default 2000.
    linear_speed_range_mm_s : (float, float)
        Allowed TCP speed ``V=`` converted to mm/s [U]; default 0.1..1500.0.
    joint_speed_range_pct : (float, float)
        Allowed ``VJ=`` in percent; default 0.01..100.0.
    rotation_speed_range_deg_s : (float, float)
        Allowed ``VR=`` in deg/s [U]; default 0.1..180.0.
    time_range_s : (float, float)
        Allowed ``T=`` of TIMER, PULSE and WAIT in seconds [U]; default 0.0..655.35.
    signal_range : (int, int)
        Allowed numbers of ``OT#()`` / ``IN#()`` in DOUT, PULSE and WAIT [U]; default 1..4096.
    angle_decimals : int
        Decimals of Rx, Ry, Rz (real generators write 2 to 4) [U]; default 4.
    template_dir : path or None
        A folder searched before the package templates (``job.jbi.j2``, ``instructions.jbi.j2``) so a site
        can adapt the layout.
    """

    v_unit: Literal["mm/s", "cm/min"] | None = None
    date: datetime | None = None
    rconf_length: int | None = None
    max_points: int = 2000
    linear_speed_range_mm_s: tuple[float, float] = (0.1, 1500.0)
    joint_speed_range_pct: tuple[float, float] = (0.01, 100.0)
    rotation_speed_range_deg_s: tuple[float, float] = (0.1, 180.0)
    time_range_s: tuple[float, float] = (0.0, 655.35)
    signal_range: tuple[int, int] = (1, 4096)
    angle_decimals: int = 4
    template_dir: str | Path | None = None


def resolve_options(
    controller: str | ControllerProfile, options: dict
) -> tuple[ControllerProfile, WriteOptions]:
    """The profile named by ``controller`` and the options given as keywords (TypeError if unknown)."""
    if isinstance(controller, ControllerProfile):
        profile = controller
    else:
        try:
            profile = PROFILES[str(controller).upper()]
        except KeyError:
            raise ValueError(
                f"unknown controller {controller!r}; known profiles: {', '.join(PROFILES)}"
            ) from None
    known = {f.name for f in dataclasses.fields(WriteOptions)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(f"unknown write option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    opts = WriteOptions(**options)
    if opts.v_unit is not None and opts.v_unit not in V_UNITS:
        raise ValueError(f"v_unit must be one of {', '.join(V_UNITS)}, got {opts.v_unit!r}")
    return profile, opts

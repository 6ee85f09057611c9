"""Controller profiles (NX100, DX100, DX200, FS100, YRC1000) and the writer's options: every limit the INFORM
rules check.

Values marked [U] in ``shared/reference/inform.md`` are not published for a controller; each profile names
them in ``uncertain`` and they are options with documented defaults here, never hidden constants (see
docs/inform.md). A controller without a profile is refused (by :func:`resolve_options` and at cell load).
The profiles themselves are plain data in :mod:`hp6glue.controllers` (below the cell, which reads them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Literal

from ..controllers import PROFILES, ControllerProfile, profile_for

__all__ = ["PROFILES", "V_UNITS", "ControllerProfile", "WriteOptions", "profile_for", "resolve_options"]

#: Units the controller may be set to for ``V=``; the factor converts mm/s into that unit.
V_UNITS: dict[str, float] = {"mm/s": 1.0, "cm/min": 6.0}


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
    max_points : int or None
        Most position-table lines per job [U]; a longer program must be split (``split_job`` /
        ``save_job``). Default: the profile's (2000).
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
    angle_decimals : int or None
        Decimals of Rx, Ry, Rz (real generators write 2 to 4) [U]; default: the file's for a parsed job,
        else 4.
    keep_format : bool
        Write the parts of a parsed job that it still holds as its file wrote them (default True; see
        :mod:`hp6glue.inform.writer`).
    template_dir : path or None
        A folder searched before the package templates (``job.jbi.j2``, ``instructions.jbi.j2``) so a site
        can adapt the layout.
    """

    v_unit: Literal["mm/s", "cm/min"] | None = None
    date: datetime | None = None
    rconf_length: int | None = None
    max_points: int | None = None
    linear_speed_range_mm_s: tuple[float, float] = (0.1, 1500.0)
    joint_speed_range_pct: tuple[float, float] = (0.01, 100.0)
    rotation_speed_range_deg_s: tuple[float, float] = (0.1, 180.0)
    time_range_s: tuple[float, float] = (0.0, 655.35)
    signal_range: tuple[int, int] = (1, 4096)
    angle_decimals: int | None = None
    keep_format: bool = True
    template_dir: str | Path | None = None


def resolve_options(
    controller: str | ControllerProfile, options: dict
) -> tuple[ControllerProfile, WriteOptions]:
    """The profile named by ``controller`` and the options given as keywords (TypeError if unknown)."""
    profile = profile_for(controller)
    known = {f.name for f in dataclasses.fields(WriteOptions)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(f"unknown write option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    opts = WriteOptions(**options)
    if opts.max_points is None:
        opts = dataclasses.replace(opts, max_points=profile.max_points)
    if opts.v_unit is not None and opts.v_unit not in V_UNITS:
        raise ValueError(f"v_unit must be one of {', '.join(V_UNITS)}, got {opts.v_unit!r}")
    return profile, opts

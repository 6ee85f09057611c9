"""The program -> job step: a planned robot program (or plain arrays of one) -> an INFORM
:class:`~hp6glue.inform.model.Job`, and the job's files.

:func:`job_from_program` builds a job from arrays of poses (or pulses), configuration flags, speeds, move types
and I/O events; :func:`program_to_job` reads them off a planned program (:class:`PlannedProgram`: what the
planner's ``RobotProgram`` offers, described here so that this stage imports no later one) and its cell;
:func:`save_program` writes it and returns every file written. SI units come in (m, m/s, rad); the job
holds the file's units (mm, degrees, pulses, the configured ``V=`` unit).
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import Check
from ..errors import InputError, UnreachableError, ValidationError
from .build import IoEvent, poses_to_rectan
from .model import Comment, Dout, Instruction, Job, Move, Position, PosRef, Speed, Timer, v_unit_comment
from .profiles import V_UNITS
from .writer import save_job

__all__ = ["PlannedProgram", "job_from_program", "program_to_job", "save_program"]

_LINEAR = ("MOVL", "MOVC", "MOVS")
#: Failures listed in a forced job's comments (the rest are counted).
MAX_FAILURE_COMMENTS = 50
#: Longest comment text written for one failure (characters).
FAILURE_COMMENT_LENGTH = 120


class _Pulses(Protocol):
    def to_pulses(self, q: ArrayLike) -> NDArray[np.int64]: ...


class _Controller(Protocol):
    @property
    def type(self) -> str: ...
    @property
    def position_type(self) -> str: ...
    @property
    def job_name(self) -> str: ...
    @property
    def speed_unit(self) -> str: ...
    @property
    def rconf_length(self) -> int: ...
    @property
    def pl_bead(self) -> int: ...
    @property
    def max_points_per_job(self) -> int: ...
    def pulses(self) -> _Pulses | None: ...


class _Number(Protocol):
    @property
    def number(self) -> int: ...


class _UserFrame(Protocol):
    @property
    def user_frame(self) -> int: ...


class _GunOutput(Protocol):
    @property
    def gun_output(self) -> int: ...


class _RobotFrame(Protocol):
    @property
    def T_base_robot_frame(self) -> NDArray[np.float64]: ...


class JobCell(Protocol):
    """What the job needs of the cell (``hp6glue.cell.Cell``): controller, robot frame, gun output, tool and
    user frame numbers."""

    @property
    def controller(self) -> _Controller: ...
    @property
    def robot(self) -> _RobotFrame: ...
    @property
    def io(self) -> _GunOutput: ...
    @property
    def tool(self) -> _Number: ...
    @property
    def workpiece(self) -> _UserFrame: ...


class _GunEvent(Protocol):
    @property
    def index(self) -> int: ...
    @property
    def on(self) -> bool: ...
    @property
    def wait(self) -> float: ...


class _Bead(Protocol):
    @property
    def first(self) -> int: ...
    @property
    def last(self) -> int: ...


class _ToolPath(Protocol):
    @property
    def beads(self) -> Sequence[_Bead]: ...
    def where(self, i: int) -> str: ...


class PlannedProgram(Protocol):
    """What a job is made of: the planner's ``hp6glue.plan.RobotProgram`` (M waypoints) and its cell."""

    @property
    def q(self) -> NDArray[np.float64]: ...  # (M, 6) rad
    @property
    def T_base_tcp(self) -> NDArray[np.float64]: ...  # (M, 4, 4) m, robot base
    @property
    def T_work_tcp(self) -> NDArray[np.float64]: ...  # (M, 4, 4) m, work frame
    @property
    def motion(self) -> tuple[str, ...]: ...
    @property
    def speed(self) -> NDArray[np.float64]: ...  # (M,) m/s, NaN for MOVJ
    @property
    def vj_pct(self) -> NDArray[np.float64]: ...  # (M,) %, NaN for MOVL
    @property
    def rconf(self) -> NDArray[np.int8]: ...  # (M, 6)
    @property
    def kind(self) -> tuple[str, ...]: ...
    @property
    def events(self) -> Sequence[_GunEvent]: ...
    @property
    def tool_path(self) -> _ToolPath: ...
    @property
    def cell(self) -> JobCell: ...
    @property
    def failures(self) -> list[Check]: ...
    @property
    def not_run(self) -> list[Check]: ...
    def __len__(self) -> int: ...


# ---- a planned program -> a job ----------------------------------------------------------------------


def _positions(program: PlannedProgram) -> NDArray[np.float64] | NDArray[np.int64]:
    """The job's position values: RECTAN (mm, deg) in the cell's position type, or PULSE."""
    cell = program.cell
    postype = cell.controller.position_type
    if postype == "PULSE":
        pulses = cell.controller.pulses()
        if pulses is None:
            raise ValidationError(
                "PULSE jobs need the controller's pulse data: set [controller] pulses_per_deg and zero_pulses "
                "(hp6glue calibrate pulses) or pulse_parameters, or use position_type USER, ROBOT or BASE"
            )
        return pulses.to_pulses(program.q)
    # ROBOT/BASE positions are in the controller's ROBOT frame (URDF `base`), not the foot R
    T_R_C = cell.robot.T_base_robot_frame
    T = program.T_work_tcp if postype == "USER" else np.linalg.inv(T_R_C) @ program.T_base_tcp
    return poses_to_rectan(T)


def _gun_events(program: PlannedProgram) -> list[IoEvent]:
    """``DOUT`` at the tool path's events, with ``TIMER`` dwells for the on-lead and a positive off-lag."""
    out = program.cell.io.gun_output
    events = []
    for ev in program.events:
        # an event at waypoint k happens on arrival at k: before the move to k + 1
        before = ev.index + 1
        if ev.on:
            events.append(IoEvent(before, Dout(out, True)))
        if ev.wait > 0:
            events.append(IoEvent(before, Timer(round(ev.wait, 2))))
        if not ev.on:
            events.append(IoEvent(before, Dout(out, False)))
    return events


def _failure_comments(fails: Sequence[Check]) -> list[IoEvent]:
    """The comments that open a forced job: what it fails."""
    head = [IoEvent(0, Comment("FORCED JOB: the program failed these checks"))]
    if len(fails) > MAX_FAILURE_COMMENTS:
        head.append(IoEvent(0, Comment(f"... and {len(fails) - MAX_FAILURE_COMMENTS} more failures")))
    listed = fails[:MAX_FAILURE_COMMENTS]
    return head + [IoEvent(0, Comment(f"FAILED {c}"[:FAILURE_COMMENT_LENGTH])) for c in reversed(listed)]


def _position_levels(program: PlannedProgram) -> list[int]:
    """PL=0 (exact stop) where the gun switches and at the ends of every bead; blending inside beads."""
    stops = {0, len(program) - 1} | {ev.index for ev in program.events}
    for info in program.tool_path.beads:
        stops |= {info.first, info.last}
    pl_bead = program.cell.controller.pl_bead
    return [0 if (k != "bead" or i in stops) else pl_bead for i, k in enumerate(program.kind)]


def program_to_job(
    program: PlannedProgram, *, force: bool = False, name: str | None = None, date: datetime | None = None
) -> Job:
    """The INFORM job of a planned program.

    Positions are RECTAN in the cell's position type (USER: the work frame with the cell's user frame
    number, which must be taught on the controller as the glass frame; BASE/ROBOT: the controller's
    ROBOT frame, URDF ``base``) with the RCONF of each joint solution, or PULSE (the cell's pulse data).
    The gun is switched with ``DOUT`` at the tool path's events, with ``TIMER`` dwells for the on-lead
    and a positive off-lag.

    Raises
    ------
    ValidationError
        When a check failed or did not run and ``force`` is False (the error carries those checks).
    UnreachableError
        A waypoint has no joint solution at all (there is nothing to write, forced or not).
    """
    fails = program.failures + program.not_run  # an unchecked program is not written unless forced
    if fails and not force:
        raise ValidationError(
            f"the program fails {len(fails)} check(s); first: {fails[0]} (use force to write it anyway)",
            fails,
        )
    if not np.isfinite(program.q).all():
        bad = int(np.flatnonzero(~np.isfinite(program.q).all(axis=1))[0])
        raise UnreachableError(f"no joint solution at {program.tool_path.where(bad)}: cannot write a job")
    cell = program.cell
    cc = cell.controller
    postype = cc.position_type
    events = _gun_events(program)
    if fails:
        events = _failure_comments(fails) + events
    return job_from_program(
        name or cc.job_name,
        _positions(program),
        postype=postype,
        rconf=None if postype == "PULSE" else program.rconf[:, :6],
        moves=list(program.motion),
        tcp_speed_m_s=np.where(np.isfinite(program.speed), program.speed, 0.0),
        joint_speed_pct=np.where(np.isfinite(program.vj_pct), program.vj_pct, 0.0),
        v_unit=cc.speed_unit,
        pl=_position_levels(program),
        events=events,
        tool=cell.tool.number,
        user=cell.workpiece.user_frame if postype == "USER" else None,
        rconf_length=cc.rconf_length,
        comment="FORCED: FAILS CHECKS" if fails else "hp6glue glue bead",
        date=date,
    )


def save_program(
    program: PlannedProgram,
    path: str | Path,
    *,
    force: bool = False,
    name: str | None = None,
    date: datetime | None = None,
) -> list[Path]:
    """Write a planned program as a .JBI job, atomically (split into parts called from a main job above the
    controller's maximum number of points; the parts are written next to it, first).

    A failing program is refused (:class:`~hp6glue.errors.ValidationError`) unless ``force``; a forced job's
    comments list every failure.

    Returns
    -------
    list of Path
        Every file written: the parts (if any), then the main job (``files[-1]``).
    """
    job = program_to_job(program, force=force, name=name, date=date)
    cc = program.cell.controller
    files = save_job(
        job,
        path,
        controller=cc.type if cc.type in ("NX100", "DX200") else "DX200",
        max_points=cc.max_points_per_job,
        v_unit=cc.speed_unit,
        rconf_length=cc.rconf_length,
    )
    return [Path(f) for f in files]


# ---- plain arrays -> a job ---------------------------------------------------------------------------


def _per_point(value: ArrayLike | None, n: int, name: str, dtype: Any = np.float64) -> NDArray[Any] | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim == 0:
        return np.full(n, arr, dtype=dtype)
    if arr.shape != (n,):
        raise InputError(f"needs one value per point: shape ({n},), got {arr.shape}", field=name)
    return arr


def job_from_program(
    name: str,
    positions: ArrayLike,
    *,
    postype: str = "ROBOT",
    rconf: ArrayLike | None = None,
    moves: str | Sequence[str] = "MOVL",
    tcp_speed_m_s: float | ArrayLike | None = None,
    joint_speed_pct: float | ArrayLike | None = None,
    v_unit: str | None = None,
    pl: int | ArrayLike | None = None,
    events: Sequence[IoEvent] = (),
    tool: int | None = 0,
    user: int | None = None,
    rconf_length: int = 6,
    comment: str | None = None,
    attributes: tuple[str, ...] = ("SC", "RW"),
    group: str = "RB1",
    date: datetime | None = None,
) -> Job:
    """A job that moves through ``positions`` in order, one motion per point.

    Parameters
    ----------
    name : str
        Job name (checked against the controller when written).
    positions : array_like, shape (N, 6)
        RECTAN (``postype`` BASE/ROBOT/USER/TOOL): X, Y, Z mm and Rx, Ry, Rz deg (see
        :func:`poses_to_rectan`); PULSE: integer pulses (see :func:`joints_to_pulses`).
    postype : {"ROBOT", "BASE", "USER", "TOOL", "PULSE"}
    rconf : array_like of int, shape (N, k), optional
        Configuration flags per point (NX100 order: flip, lower arm, rear, R>=180, T>=180, S>=180), required
        for RECTAN; padded with zeros to ``rconf_length``.
    moves : str or sequence of str
        ``"MOVJ"``, ``"MOVL"``, ``"MOVC"`` or ``"MOVS"``, one for all or one per point.
    tcp_speed_m_s : float or array_like (N,)
        TCP speed of the linear moves in m/s, converted to ``v_unit`` (``V=``).
    joint_speed_pct : float or array_like (N,)
        ``VJ=`` of the joint moves, % of maximum joint speed.
    v_unit : {"mm/s", "cm/min"}
        Unit of ``V=`` on the controller; required when there are linear moves (never guessed).
    pl : int or array_like (N,), optional
        Position level per move; None leaves it out (PL=0 behaviour is the controller's).
    events : sequence of IoEvent
        I/O and other instructions inserted between the moves.
    tool, user : int or None
        ``///TOOL`` number; ``///USER`` frame number (required for ``postype="USER"``).
    rconf_length : int
        Values per ``///RCONF`` (6 on the NX100; 8 or 24 for other set-ups).
    comment, attributes, group, date
        ``///COMM``, ``///ATTR``, ``///GROUP1``, ``///DATE``.

    Returns
    -------
    Job
        With ``v_unit`` set (and stated by its first instruction, the comment ``'hp6glue: V= in mm/s``, when
        it has linear moves); speeds and positions unrounded (the writer applies the format).
    """
    values = np.asarray(positions)
    if values.ndim != 2 or values.shape[1] != 6:
        raise InputError(f"positions must have shape (N, 6), got {values.shape}", field="positions")
    n = values.shape[0]
    postype = postype.upper()
    pos_list = _position_table(values, postype, rconf, rconf_length, tool, user)
    commands = _move_commands(moves, n)
    linear = np.array([c in _LINEAR for c in commands], dtype=bool)
    speeds = _speeds(linear, tcp_speed_m_s, joint_speed_pct, v_unit)
    levels = _per_point(pl, n, "pl", dtype=np.int64)
    moves_out = [
        Move(commands[i], (PosRef("C", i),), speeds[i], None if levels is None else int(levels[i]))
        for i in range(n)
    ]
    # the job states its V= unit, so whoever reads it back (job show --check, validate) knows it
    head: list[Instruction] = [v_unit_comment(v_unit)] if linear.any() else []  # type: ignore[arg-type]
    return Job(name=name, positions=pos_list, instructions=head + _interleave(moves_out, events), date=date,
               comment=comment, attributes=tuple(attributes), groups=((group,),),
               v_unit=v_unit if linear.any() else None)  # type: ignore[arg-type]  # fmt: skip


def _speeds(
    linear: NDArray[np.bool_],
    tcp_speed_m_s: float | ArrayLike | None,
    joint_speed_pct: float | ArrayLike | None,
    v_unit: str | None,
) -> list[Speed]:
    """Each move's speed: ``V=`` (m/s converted to ``v_unit``) of the linear moves, ``VJ=`` of the others."""
    n = len(linear)
    v = _per_point(tcp_speed_m_s, n, "tcp_speed_m_s")
    vj = _per_point(joint_speed_pct, n, "joint_speed_pct")
    if linear.any():
        if v is None:
            raise InputError("linear moves need tcp_speed_m_s", field="tcp_speed_m_s")
        if v_unit not in V_UNITS:
            raise InputError(
                f"v_unit must be given explicitly as one of {', '.join(V_UNITS)} (the controller's V= unit), "
                f"got {v_unit!r}",
                field="v_unit",
            )
    if (~linear).any() and vj is None:
        raise InputError("joint moves need joint_speed_pct", field="joint_speed_pct")
    return [
        Speed("V", float(v[i]) * 1000.0 * V_UNITS[v_unit]) if linear[i] else Speed("VJ", float(vj[i]))  # type: ignore[index]
        for i in range(n)
    ]


def _position_table(
    values: NDArray[Any], postype: str, rconf: ArrayLike | None, rconf_length: int, tool: int | None,
    user: int | None,
) -> list[Position]:  # fmt: skip
    """The job's C positions, one per row of ``values``."""
    rows, flags = _position_rows(values, postype, rconf, rconf_length)
    if postype == "USER" and user is None:
        raise InputError("postype USER needs a user frame number", field="user")
    return [
        Position("C", i, rows[i], postype=postype, tool=tool, user=user if postype == "USER" else None,
                 rconf=None if flags is None else flags[i])
        for i in range(len(rows))
    ]  # fmt: skip


def _position_rows(
    values: NDArray[Any], postype: str, rconf: ArrayLike | None, rconf_length: int
) -> tuple[list[tuple[Any, ...]], list[tuple[int, ...]] | None]:
    """Each position's values (PULSE: integers; RECTAN: floats) and RECTAN's RCONF flags, padded."""
    n = values.shape[0]
    if postype == "PULSE":
        if not np.all(np.isfinite(values.astype(np.float64))) or np.any(np.rint(values) != values):
            raise InputError("PULSE positions must be integers", field="positions")
        return [tuple(int(v) for v in row) for row in values], None
    if not np.all(np.isfinite(values)):
        raise InputError("positions must be finite", field="positions")
    rows = [tuple(float(v) for v in row) for row in values.astype(np.float64)]
    if rconf is None:
        raise InputError(f"RECTAN positions ({postype}) need RCONF flags per point", field="rconf")
    flags_arr = np.asarray(rconf, dtype=np.int64)
    if flags_arr.ndim == 1:
        flags_arr = np.broadcast_to(flags_arr, (n, flags_arr.shape[0]))
    if flags_arr.shape[0] != n or flags_arr.shape[1] > rconf_length:
        raise InputError(
            f"rconf must have shape ({n}, k<= {rconf_length}), got {flags_arr.shape}", field="rconf"
        )
    padded = np.zeros((n, rconf_length), dtype=np.int64)
    padded[:, : flags_arr.shape[1]] = flags_arr
    return rows, [tuple(int(v) for v in row) for row in padded]


def _move_commands(moves: str | Sequence[str], n: int) -> list[str]:
    commands = [moves] * n if isinstance(moves, str) else list(moves)
    if len(commands) != n:
        raise InputError(f"needs one move type per point ({n}), got {len(commands)}", field="moves")
    commands = [c.upper() for c in commands]
    bad = sorted(set(commands) - {"MOVJ", *_LINEAR})
    if bad:
        raise InputError(f"unknown move type(s) {bad}; expected MOVJ, MOVL, MOVC, MOVS", field="moves")
    return commands


def _interleave(moves: list[Move], events: Sequence[IoEvent]) -> list[Instruction]:
    """The moves with each event before the move to its point (``before == N``: after the last)."""
    n = len(moves)
    by_point: dict[int, list[Instruction]] = {}
    for ev in events:
        if not 0 <= ev.before <= n:
            raise InputError(f"event index {ev.before} outside 0..{n}", field="events")
        by_point.setdefault(ev.before, []).append(ev.instruction)
    out: list[Instruction] = []
    for i in range(n):
        out += by_point.get(i, [])
        out.append(moves[i])
    return out + by_point.get(n, [])

"""Build jobs from plain robot-program data, convert poses and joints to the file's units, split long jobs.

SI units come in (m, m/s, rad); the job holds the file's units (mm, degrees, pulses, the configured ``V=``
unit). Jobs from the planner's arrays are built by :mod:`hp6glue.inform.from_program`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError
from .model import Call, Instruction, Job, Move, Position, PosRef, Verbatim, v_unit_comment
from .profiles import ControllerProfile, profile_for

__all__ = [
    "IoEvent",
    "joints_to_pulses",
    "part_name",
    "poses_to_rectan",
    "pulses_to_joints",
    "rectan_to_poses",
    "split_job",
]

_LOCAL = ("C", "BC", "EC")


@dataclass(frozen=True)
class IoEvent:
    """An instruction inserted before the move to point ``before`` (``before == N``: after the last move).

    Several events with the same ``before`` keep their order.
    """

    before: int
    instruction: Instruction


def poses_to_rectan(T: ArrayLike) -> NDArray[np.float64]:
    """Poses ``(N, 4, 4)`` (translation in m) -> RECTAN values ``(N, 6)``: X, Y, Z mm and Rx, Ry, Rz deg."""
    from ..frames import matrix_to_motoman

    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"T must have shape (N, 4, 4), got {T.shape}")
    out = np.empty((T.shape[0], 6))
    out[:, :3] = T[:, :3, 3] * 1000.0
    out[:, 3:] = matrix_to_motoman(T[:, :3, :3]).reshape(-1, 3)
    return out


def rectan_to_poses(values: ArrayLike) -> NDArray[np.float64]:
    """RECTAN values ``(N, 6)`` (mm, deg) -> poses ``(N, 4, 4)`` with translation in m."""
    from ..frames import motoman_to_matrix

    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] < 6:
        raise ValueError(f"values must have shape (N, 6), got {v.shape}")
    T = np.zeros((v.shape[0], 4, 4))
    T[:, :3, :3] = motoman_to_matrix(v[:, 3:6]).reshape(-1, 3, 3)
    T[:, :3, 3] = v[:, :3] / 1000.0
    T[:, 3, 3] = 1.0
    return T


def joints_to_pulses(
    q: ArrayLike, pulses_per_deg: ArrayLike, zero_pulses: ArrayLike | None = None
) -> NDArray[np.int64]:
    """Joint angles ``(N, 6)`` in rad -> integer pulses ``round(deg * pulses_per_deg + zero_pulses)``.

    ``pulses_per_deg`` (6,) are the controller's ratios, sign included (from ALL.PRM, see hp6.md: no
    public HP6 values exist, so they are always the caller's configuration); ``zero_pulses`` (6,) the
    pulse count at joint zero (default 0). The conversion is the C++ core's (as
    :class:`hp6glue.robot.Pulses`); non-finite angles and zero ratios raise ``ValueError``.
    """
    from .. import _core

    ratio, zero = _pulse_config(pulses_per_deg, zero_pulses)
    q = np.ascontiguousarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(ratio):
        raise ValueError(f"q must have shape (N, {len(ratio)}), got {q.shape}")
    return _core.kin_joints_to_pulses(q, ratio, zero)


def pulses_to_joints(
    pulses: ArrayLike, pulses_per_deg: ArrayLike, zero_pulses: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Inverse of :func:`joints_to_pulses`: integer pulses ``(N, 6)`` -> joint angles in rad."""
    from .. import _core

    ratio, zero = _pulse_config(pulses_per_deg, zero_pulses)
    p = np.asarray(pulses)
    if p.ndim != 2 or p.shape[1] != len(ratio):
        raise ValueError(f"pulses must have shape (N, {len(ratio)}), got {p.shape}")
    if not np.array_equal(p, np.rint(p)):
        raise ValueError("pulses must be integers")
    return _core.kin_pulses_to_joints(np.ascontiguousarray(p, dtype=np.int64), ratio, zero)


def _pulse_config(
    pulses_per_deg: ArrayLike, zero_pulses: ArrayLike | None
) -> tuple[list[float], list[float]]:
    ratio = np.asarray(pulses_per_deg, dtype=np.float64).reshape(-1)
    zero = (
        np.zeros_like(ratio) if zero_pulses is None else np.asarray(zero_pulses, dtype=np.float64).reshape(-1)
    )
    return ratio.tolist(), zero.tolist()


# ---- splitting ---------------------------------------------------------------------------------------

_LOCAL_REF_TEXT = re.compile(r"\b(C|BC|EC)\d{5}\b")


def part_name(name: str, number: int, count: int, profile: ControllerProfile) -> str:
    """Name of part ``number`` (1-based) of ``count``: ``NAME_1``, shortened to fit the profile."""
    suffix = f"_{number:0{len(str(count))}d}"
    return name[: profile.max_name_length - len(suffix)] + suffix


def _refs(ins: Instruction) -> list[PosRef]:
    out: list[PosRef] = []
    m = ins if isinstance(ins, Move) else None
    while m is not None:
        out += m.targets
        m = m.plus
    return out


def _units(job: Job) -> list[list[int]]:
    """Instruction indices grouped into pieces a split may not cut: a run of MOVC (an arc) stays whole."""
    units: list[list[int]] = []
    in_arc = False
    for i, ins in enumerate(job.instructions):
        if isinstance(ins, Verbatim) and _LOCAL_REF_TEXT.search(ins.text):
            raise ValidationError(
                f"cannot split job {job.name!r}: instruction {i + 1} {ins.text!r} names a teach point but is "
                "kept verbatim, so it cannot be renumbered"
            )
        is_arc = isinstance(ins, Move) and ins.command in ("MOVC", "SMOVC")
        if isinstance(ins, Move):
            if is_arc and in_arc:
                units[-1].append(i)
            else:
                units.append([i])
            in_arc = is_arc
        elif in_arc:
            units[-1].append(i)  # I/O between arc points stays with the arc
        else:
            units.append([i])
    return units


def _remap(ins: Instruction, mapping: dict[tuple[str, int], int]) -> Instruction:
    if not isinstance(ins, Move):
        return ins
    targets = tuple(
        PosRef(r.kind, mapping[(r.kind, r.index)]) if r.kind in _LOCAL else r for r in ins.targets
    )
    plus = None if ins.plus is None else _remap(ins.plus, mapping)
    return Move(ins.command, targets, ins.speed, ins.pl, ins.extra, plus)  # type: ignore[arg-type]


def split_job(job: Job, max_points: int, controller: str | ControllerProfile = "NX100") -> list[Job]:
    """Split ``job`` into parts of at most ``max_points`` positions, called in order from a main job.

    Returns ``[job]`` if it fits. Otherwise ``[main, part1, part2, ...]``: the main job (named
    ``job.name``, no positions) holds one ``CALL JOB:`` per part; each part holds the positions its
    instructions use, teach points (C, BC, EC) renumbered from 0, variables (P, BP, EX) unchanged.
    Cuts fall between instructions, never inside a run of MOVC (an arc). Positions no instruction
    uses go with the first part. Whether the controller blends (PL) across a CALL is not published [U]:
    a part boundary may stop the robot briefly.
    """
    if max_points < 1:
        raise ValueError(f"max_points must be >= 1, got {max_points}")
    if len(job.positions) <= max_points:
        return [job]
    profile = profile_for(controller)
    by_key = {(p.kind, p.index): p for p in job.positions}
    order = {(p.kind, p.index): i for i, p in enumerate(job.positions)}
    # position variables the tables do not hold are the controller's (set at run time): not moved
    used = {
        (r.kind, r.index)
        for ins in job.instructions
        for r in _refs(ins)
        if (r.kind, r.index) in by_key or not r.is_variable
    }
    missing = sorted(used - set(by_key))
    if missing:
        raise ValidationError(
            f"cannot split job {job.name!r}: {PosRef(*missing[0])} is not in the position tables"
        )
    unused = [k for k in by_key if k not in used]

    chunks: list[tuple[list[int], set[tuple[str, int]]]] = []
    current: list[int] = []
    keys: set[tuple[str, int]] = set(unused)
    for unit in _units(job):
        unit_keys = {(r.kind, r.index) for i in unit for r in _refs(job.instructions[i])} & used
        if len(unit_keys) > max_points:
            raise ValidationError(
                f"cannot split job {job.name!r}: instructions {unit[0] + 1}..{unit[-1] + 1} (one arc) use "
                f"{len(unit_keys)} positions, more than max_points={max_points}"
            )
        if current and len(keys | unit_keys) > max_points:
            chunks.append((current, keys))
            current, keys = [], set()
        current += unit
        keys |= unit_keys
    if current or keys:
        chunks.append((current, keys))

    count = len(chunks)
    parts = []
    for number, (indices, part_keys) in enumerate(chunks, start=1):
        ordered = sorted(part_keys, key=order.__getitem__)
        mapping: dict[tuple[str, int], int] = {}
        next_index = dict.fromkeys(_LOCAL, 0)
        positions = []
        for key in ordered:
            pos = by_key[key]
            if pos.kind in _LOCAL:
                mapping[key] = next_index[pos.kind]
                next_index[pos.kind] += 1
                pos = Position(pos.kind, mapping[key], pos.values, pos.postype, pos.tool, pos.user, pos.rconf)
            positions.append(pos)
        name = part_name(job.name, number, count, profile)
        instructions = [_remap(job.instructions[i], mapping) for i in indices]
        if job.v_unit and not (instructions and instructions[0] == v_unit_comment(job.v_unit)):
            instructions.insert(0, v_unit_comment(job.v_unit))  # each part states its V= unit too
        parts.append(
            job.copy(
                name=name,
                positions=positions,
                instructions=instructions,
                comment=f"{job.name} part {number}/{count}"[: profile.max_comment_length],
            )
        )
    main = job.copy(positions=[], instructions=[Call(p.name) for p in parts])
    return [main, *parts]

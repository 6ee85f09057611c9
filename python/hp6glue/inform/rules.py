"""Controller rules every job is checked against before it is written (NX100 by default).

Each rule has a short name (``name-length``, ``tool-range``, ...) that the error message starts with, so a
failure says which rule broke, where, and what is allowed. All rules are checked; the error lists every
failure, not only the first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ValidationError
from .model import POSTYPES, Call, Dout, Instruction, Job, Move, Position, PosRef, Pulse, Speed, Timer, Wait
from .profiles import V_UNITS, ControllerProfile, WriteOptions

__all__ = ["RULES", "RuleViolation", "check_job", "check_name", "raise_for_violations"]

#: Every rule name and what it requires.
RULES: dict[str, str] = {
    "name-length": "job name not empty and at most max_name_length characters",
    "name-chars": "job name only from the profile's character set",
    "comment-length": "///COMM at most max_comment_length characters",
    "tool-range": "///TOOL inside the profile's tool range",
    "user-range": "///USER inside the profile's user-frame range",
    "user-missing": "USER positions have a ///USER number",
    "postype": "position type is one of PULSE, BASE, ROBOT, TOOL, USER, MTOOL, ANGLE",
    "values": "RECTAN robot positions have 6 finite values; PULSE positions integers",
    "rconf-missing": "RECTAN positions have a ///RCONF",
    "rconf-length": "///RCONF has the configured number of values (or one the controller reads)",
    "rconf-flags": "///RCONF values are 0 or 1",
    "position-number": "position numbers fit their label (5 digits for C/BC/EC, p_digits for P/BP/EX)",
    "duplicate-position": "each position appears once in its table",
    "references": "every teach point (C, BC, EC) a move names is in the position tables",
    "pl-range": "PL inside the profile's range",
    "speed-v": "V= (converted to mm/s) inside linear_speed_range_mm_s",
    "speed-vj": "VJ= inside joint_speed_range_pct",
    "speed-vr": "VR= inside rotation_speed_range_deg_s",
    "v-unit": "the unit of V= is configured (mm/s or cm/min), one the controller offers, and consistent",
    "call-name": "CALL JOB: names follow the job-name rules",
    "time-range": "T= of TIMER, PULSE and WAIT (2 decimals) inside time_range_s",
    "signal-range": "OT#() / IN#() numbers inside signal_range",
    "max-points": "at most max_points position lines per job (longer programs are split)",
    "ascii": "the job text is ASCII only",
}


@dataclass(frozen=True)
class RuleViolation:
    """One failed rule: ``name`` from :data:`RULES`, a message saying where and what is allowed."""

    name: str
    message: str
    passed: bool = False
    margin: float | None = None

    def __str__(self) -> str:
        return f"{self.name}: {self.message}"


def check_name(name: str, profile: ControllerProfile, what: str = "job name") -> list[RuleViolation]:
    """The name rules for a job name (also used for ``CALL JOB:`` targets and split parts)."""
    out = []
    if not name or len(name) > profile.max_name_length:
        out.append(
            RuleViolation(
                "name-length",
                f"{what} {name!r} has {len(name)} characters; {profile.name} allows 1 to "
                f"{profile.max_name_length}",
                margin=float(profile.max_name_length - len(name)),
            )
        )
    bad = sorted({c for c in name if c not in profile.name_chars})
    if bad:
        out.append(
            RuleViolation(
                "name-chars",
                f"{what} {name!r} contains {''.join(bad)!r}; {profile.name} allows only "
                f"{_describe_chars(profile.name_chars)}",
            )
        )
    return out


def _describe_chars(chars: str) -> str:
    parts = []
    if "A" in chars:
        parts.append("A-Z")
    if "a" in chars:
        parts.append("a-z")
    if "0" in chars:
        parts.append("0-9")
    parts += [c for c in chars if not c.isalnum()]
    return " ".join(parts)


def _in(value: float, lo: float, hi: float) -> bool:
    return math.isfinite(value) and lo <= value <= hi


def check_job(job: Job, profile: ControllerProfile, opts: WriteOptions) -> list[RuleViolation]:
    """Check ``job`` against ``profile`` and ``opts``; returns every violation (empty list: all passed).

    The ``ascii`` rule is checked on the rendered text by the writer.
    """
    out: list[RuleViolation] = []
    p = profile.name
    out += check_name(job.name, profile)
    if job.comment is not None and len(job.comment) > profile.max_comment_length:
        out.append(
            RuleViolation(
                "comment-length",
                f"///COMM has {len(job.comment)} characters; {p} allows at most {profile.max_comment_length}",
            )
        )

    # an explicit option asks for one length; otherwise any length this controller reads is accepted
    rconf_lengths = (
        (opts.rconf_length,) if opts.rconf_length else (profile.rconf_length, *profile.rconf_lengths)
    )
    max_points = opts.max_points or profile.max_points
    seen: set[tuple[str, int]] = set()
    for pos in job.positions:
        where = f"position {pos.table_label(profile.p_digits)}"
        key = (pos.kind, pos.index)
        if key in seen:
            out.append(RuleViolation("duplicate-position", f"{where} appears more than once"))
        seen.add(key)
        digits = 5 if pos.kind in ("C", "BC", "EC") else profile.p_digits
        if not 0 <= pos.index < 10**digits:
            out.append(
                RuleViolation(
                    "position-number", f"{where}: number {pos.index} needs more than {digits} digits"
                )
            )
        if pos.tool is not None and not profile.tool_range[0] <= pos.tool <= profile.tool_range[1]:
            lo, hi = profile.tool_range
            out.append(RuleViolation("tool-range", f"{where}: ///TOOL {pos.tool} outside {lo}..{hi} ({p})"))
        if pos.user is not None and not profile.user_range[0] <= pos.user <= profile.user_range[1]:
            lo, hi = profile.user_range
            out.append(RuleViolation("user-range", f"{where}: ///USER {pos.user} outside {lo}..{hi} ({p})"))
        if pos.postype == "USER" and pos.user is None:
            out.append(RuleViolation("user-missing", f"{where}: POSTYPE USER without a ///USER number"))
        if pos.postype not in POSTYPES:
            out.append(RuleViolation("postype", f"{where}: unknown ///POSTYPE {pos.postype!r}"))
            continue
        out += _value_rules(pos, where, profile, rconf_lengths)

    if len(job.positions) > max_points:
        out.append(
            RuleViolation(
                "max-points",
                f"job {job.name!r} has {len(job.positions)} positions; at most {max_points} per job "
                "(option max_points): split it with split_job() or save_job()",
                margin=float(max_points - len(job.positions)),
            )
        )

    out += _check_instructions(job, profile, opts, seen)
    return out


def _value_rules(
    pos: Position, where: str, profile: ControllerProfile, rconf_lengths: tuple[int, ...]
) -> list[RuleViolation]:
    """A position's values (integers for PULSE, finite, 6 for RECTAN) and its ///RCONF flags."""
    out: list[RuleViolation] = []
    p = profile.name
    if pos.is_pulse:
        if not pos.values or not all(
            isinstance(v, int) or (isinstance(v, float) and v.is_integer()) for v in pos.values
        ):
            out.append(RuleViolation("values", f"{where}: PULSE values must be integers, got {pos.values}"))
    elif pos.data == "ANGLE":
        if not pos.values or not all(math.isfinite(v) for v in pos.values):
            out.append(RuleViolation("values", f"{where}: ANGLE values must be finite, got {pos.values}"))
    else:
        needed = 6 if pos.kind in ("C", "P") else None
        if needed is not None and len(pos.values) != needed:
            out.append(
                RuleViolation(
                    "values",
                    f"{where}: RECTAN needs {needed} values (X,Y,Z,Rx,Ry,Rz), got {len(pos.values)}",
                )
            )
        if not all(math.isfinite(v) for v in pos.values):
            out.append(RuleViolation("values", f"{where}: values must be finite, got {pos.values}"))
        if pos.rconf is None:
            out.append(RuleViolation("rconf-missing", f"{where}: RECTAN position without ///RCONF"))
        else:
            if len(pos.rconf) not in rconf_lengths:
                allowed = " or ".join(map(str, dict.fromkeys(rconf_lengths)))
                out.append(
                    RuleViolation(
                        "rconf-length",
                        f"{where}: ///RCONF has {len(pos.rconf)} values; {p} takes {allowed} "
                        f"(default {profile.rconf_length}, option rconf_length)",
                    )
                )
            if any(v not in (0, 1) for v in pos.rconf):
                out.append(
                    RuleViolation("rconf-flags", f"{where}: ///RCONF values must be 0 or 1, got {pos.rconf}")
                )
    return out


def _v_unit_rules(
    job: Job, profile: ControllerProfile, opts: WriteOptions
) -> tuple[str | None, list[RuleViolation]]:
    """The unit V= numbers are in (option or job) and whether the controller offers it."""
    out: list[RuleViolation] = []
    v_unit = opts.v_unit or job.v_unit
    if opts.v_unit and job.v_unit and opts.v_unit != job.v_unit:
        out.append(
            RuleViolation(
                "v-unit", f"the job's V= numbers are in {job.v_unit} but the option v_unit says {opts.v_unit}"
            )
        )
    if v_unit is not None and v_unit not in profile.v_units:
        out.append(
            RuleViolation("v-unit", f"V= in {v_unit}: {profile.name} offers {', '.join(profile.v_units)}")
        )
    return v_unit, out


def _io_rules(ins: Instruction, number: int, opts: WriteOptions) -> list[RuleViolation]:
    """Signal numbers and times of DOUT, PULSE, WAIT and TIMER within the options' ranges."""
    out: list[RuleViolation] = []
    if isinstance(ins, (Dout, Pulse, Wait)):
        lo, hi = opts.signal_range
        if not lo <= ins.signal <= hi:
            port = getattr(ins, "port", "OT")
            out.append(
                RuleViolation(
                    "signal-range",
                    f"instruction {number} ({type(ins).__name__.upper()}): {port}#({ins.signal}) "
                    f"outside {lo}..{hi}",
                )
            )
    if isinstance(ins, (Timer, Pulse, Wait)):
        seconds = ins.seconds if isinstance(ins, (Timer, Pulse)) else ins.timeout
        t_lo, t_hi = opts.time_range_s
        if seconds is not None and not _in(round(seconds, 2), t_lo, t_hi):
            out.append(
                RuleViolation(
                    "time-range",
                    f"instruction {number} ({type(ins).__name__.upper()}): T={seconds} s outside {t_lo}..{t_hi} s",
                )
            )
    return out


def _speed_rules(speed: Speed, where: str, opts: WriteOptions, v_unit: str | None) -> list[RuleViolation]:
    """A move's speed within the options' range, checked as written: V= and VR= carry 1 decimal, VJ= 2
    (the templates' formats). An unconfigured V= unit gives a ``v-unit`` violation."""
    s = type(speed)(speed.kind, round(speed.value, 2 if speed.kind in ("VJ", "VE") else 1))
    if s.kind == "VJ":
        lo, hi = opts.joint_speed_range_pct
        if not _in(s.value, lo, hi):
            return [RuleViolation("speed-vj", f"{where}: VJ={s.value} % outside {lo}..{hi} %")]
    elif s.kind == "VR":
        lo, hi = opts.rotation_speed_range_deg_s
        if not _in(s.value, lo, hi):
            return [RuleViolation("speed-vr", f"{where}: VR={s.value} deg/s outside {lo}..{hi}")]
    elif s.kind == "V":
        if v_unit is None:
            return [
                RuleViolation(
                    "v-unit",
                    f"{where}: the unit of V= is not configured; pass v_unit='mm/s' or "
                    "'cm/min' (the controller's setting)",
                )
            ]
        mm_s = s.value / V_UNITS[v_unit]
        lo, hi = opts.linear_speed_range_mm_s
        if not _in(mm_s, lo, hi):
            return [
                RuleViolation(
                    "speed-v", f"{where}: V={s.value} {v_unit} = {mm_s:g} mm/s outside {lo}..{hi} mm/s"
                )
            ]
    return []


def _check_instructions(
    job: Job, profile: ControllerProfile, opts: WriteOptions, tables: set[tuple[str, int]]
) -> list[RuleViolation]:
    v_unit, out = _v_unit_rules(job, profile, opts)
    unit_reported = False  # an unconfigured V= unit is reported once
    missing: set[PosRef] = set()
    for number, ins in enumerate(job.instructions, start=1):
        if isinstance(ins, Call):
            out += [
                RuleViolation("call-name", f"instruction {number} (CALL): {v.message}")
                for v in check_name(ins.job, profile, "called job")
            ]
            continue
        out += _io_rules(ins, number, opts)
        move: Move | None = ins if isinstance(ins, Move) else None
        while move is not None:
            where = f"instruction {number} ({move.command} {' '.join(map(str, move.targets))})"
            for ref in move.targets:
                # a position variable the tables do not hold is the controller's, set at run time
                if ref.is_variable:
                    continue
                if (ref.kind, ref.index) not in tables and ref not in missing:
                    missing.add(ref)
                    out.append(RuleViolation("references", f"{where}: {ref} is not in the position tables"))
            if move.pl is not None and not profile.pl_range[0] <= move.pl <= profile.pl_range[1]:
                lo, hi = profile.pl_range
                out.append(RuleViolation("pl-range", f"{where}: PL={move.pl} outside {lo}..{hi}"))
            if move.speed is not None:
                for v in _speed_rules(move.speed, where, opts, v_unit):
                    if v.name == "v-unit":
                        if unit_reported:
                            continue
                        unit_reported = True
                    out.append(v)
            move = move.plus
    return out


def raise_for_violations(job: Job, profile: ControllerProfile, violations: list[RuleViolation]) -> None:
    """Raise :class:`hp6glue.errors.ValidationError` listing ``violations`` (nothing if empty)."""
    if not violations:
        return
    first = violations[0]
    more = f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""
    lines = [f"job {job.name!r} breaks {profile.name} rule {first.name}: {first.message}{more}"]
    lines += [f"  - {line}" for line in summarize_violations(violations)]
    raise ValidationError("\n".join(lines), checks=violations)


def summarize_violations(violations: list[RuleViolation], per_rule: int = 3) -> list[str]:
    """One line per violation, at most ``per_rule`` per rule followed by ``... and N more <rule>``."""
    shown: dict[str, int] = {}
    hidden: dict[str, int] = {}
    lines = []
    for v in violations:
        if shown.get(v.name, 0) < per_rule:
            shown[v.name] = shown.get(v.name, 0) + 1
            lines.append(str(v))
        else:
            hidden[v.name] = hidden.get(v.name, 0) + 1
    lines += [f"... and {n} more {name}" for name, n in hidden.items()]
    return lines

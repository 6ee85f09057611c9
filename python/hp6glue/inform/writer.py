"""Job -> INFORM text through the Jinja2 templates in ``templates/``, after checking the controller rules.

The writer is deterministic: the same job and options give the same bytes (pass ``date`` or set
``Job.date``). Output is ASCII with CRLF line endings; ``///NPOS`` is computed from the tables.

A job read from a file keeps the file's format (option ``keep_format``, default True): each part of the
file (position tables, instruction header, instructions) is written as the file wrote it while the job
still holds what that part said, and rendered through the templates, with the file's angle decimals and
P-label digits, once it was changed. So ``write_job(parse_job(text))`` reproduces ``text`` (with CRLF).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

import jinja2

from ..errors import InputError
from ..io import atomic_write
from .model import Instruction, Job, Position
from .profiles import ControllerProfile, WriteOptions, resolve_options
from .rules import RuleViolation, check_job, raise_for_violations

__all__ = ["format_fixed", "instruction_text", "save_job", "write_job", "write_program"]

DATE_FORMAT = "%Y/%m/%d %H:%M"


def format_fixed(value: float, decimals: int) -> str:
    """``value`` with ``decimals`` decimals; a value that rounds to zero is written without a minus sign."""
    text = f"{float(value):.{decimals}f}"
    if text.startswith("-") and not text.strip("-0."):
        text = text[1:]
    return text


@functools.lru_cache(maxsize=8)
def _environment(template_dir: str | None) -> jinja2.Environment:
    loaders: list[jinja2.BaseLoader] = []
    if template_dir is not None:
        loaders.append(jinja2.FileSystemLoader(template_dir))
    loaders.append(jinja2.PackageLoader("hp6glue.inform", "templates"))
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(loaders),
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        undefined=jinja2.StrictUndefined,
        autoescape=False,
    )
    env.filters["fixed"] = format_fixed
    return env


class _PositionLine:
    """What the template needs for one position line."""

    __slots__ = ("header", "label", "values")

    def __init__(self, header: list[tuple[str, str | None]], label: str, values: list[str]) -> None:
        self.header = header
        self.label = label
        self.values = values


def _format_values(pos: Position, angle_decimals: int) -> list[str]:
    if pos.is_pulse:
        return [str(int(v)) for v in pos.values]
    if pos.data == "ANGLE":  # joint angles of base or station axes, degrees
        return [format_fixed(v, angle_decimals) for v in pos.values]
    # X, Y, Z in mm; Rx, Ry, Rz in degrees; further values (external axes) in mm.
    return [format_fixed(v, angle_decimals if 3 <= i < 6 else 3) for i, v in enumerate(pos.values)]


def _position_lines(positions: Iterable[Position], p_digits: int, angle_decimals: int) -> list[_PositionLine]:
    """Each position with the header lines that must precede it (only where the state changes)."""
    out = []
    user = tool = postype = rconf = None
    for pos in positions:
        header: list[tuple[str, str | None]] = []
        if pos.postype == "USER" and pos.user is not None and pos.user != user:
            user = pos.user
            header.append(("USER", str(user)))
        if pos.tool is not None and pos.tool != tool:
            tool = pos.tool
            header.append(("TOOL", str(tool)))
        type_changed = pos.postype != postype
        if type_changed:
            postype = pos.postype
            header.append(("POSTYPE", postype))
            header.append((pos.data, None))
        if pos.data == "RECTAN" and pos.rconf is not None and (type_changed or pos.rconf != rconf):
            rconf = pos.rconf
            header.append(("RCONF", ",".join(str(v) for v in rconf)))
        out.append(_PositionLine(header, pos.table_label(p_digits), _format_values(pos, angle_decimals)))
    return out


def _job_date(job: Job, opts: WriteOptions) -> datetime:
    if opts.date is not None:
        return opts.date
    if job.date is not None:
        return job.date
    epoch = os.environ.get("SOURCE_DATE_EPOCH")  # reproducible-builds convention
    if epoch:
        # integer seconds from 1970 to the end of year 9999 (what a job's date can hold); anything else is
        # a user's error, one line
        if not (
            epoch.strip().isascii()
            and epoch.strip().isdigit()
            and len(epoch.strip()) <= 12
            and int(epoch) <= 253402300799
        ):
            raise InputError(
                f"{epoch[:40]!r} is not a Unix time (integer seconds, 0..253402300799)",
                field="SOURCE_DATE_EPOCH",
            )
        return datetime.fromtimestamp(int(epoch), UTC).replace(tzinfo=None)
    return datetime.now()


def _kept_blocks(job: Job, opts: WriteOptions, date: datetime) -> dict[str, tuple[str, ...] | None]:
    """The file's own lines for each part of a parsed job that still holds what the file said (else None)."""
    fmt = job.format if opts.keep_format else None
    if fmt is None:
        return {"pos_lines": None, "head_lines": None, "inst_lines": None}
    from .parser import head_model

    head = head_model(job.copy(date=date))
    return {
        "pos_lines": fmt.pos_lines if tuple(job.positions) == fmt.pos_model else None,
        "head_lines": fmt.head_lines if head == fmt.head_model else None,
        "inst_lines": fmt.inst_lines if tuple(job.instructions) == fmt.inst_model else None,
    }


def _render(job: Job, profile: ControllerProfile, opts: WriteOptions) -> str:
    env = _environment(None if opts.template_dir is None else str(opts.template_dir))
    fmt = job.format if opts.keep_format else None
    angle_decimals = next(
        d for d in (opts.angle_decimals, fmt.angle_decimals if fmt else None, 4) if d is not None
    )
    p_digits = (fmt.p_digits if fmt is not None else None) or profile.p_digits
    date = _job_date(job, opts)
    # ///LVARS follows the control groups on real controllers; other extra lines (////FRAME) precede them
    lvars = tuple(line for line in job.extra_header if line.startswith("///LVARS"))
    text = env.get_template("job.jbi.j2").render(
        job=job,
        npos=job.npos,
        positions=_position_lines(job.positions, p_digits, angle_decimals),
        date=date.strftime(DATE_FORMAT),
        extra_before_groups=tuple(line for line in job.extra_header if line not in lvars),
        extra_after_groups=lvars,
        **_kept_blocks(job, opts, date),
    )
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return "\r\n".join(lines) + "\r\n"


def instruction_text(ins: Instruction, template_dir: str | os.PathLike[str] | None = None) -> str:
    """One instruction as the templates write it (no line ending), e.g. ``MOVL C00003 V=100.0 PL=0``."""
    macros = (
        _environment(None if template_dir is None else str(template_dir))
        .get_template("instructions.jbi.j2")
        .module
    )
    return str(macros.move(ins) if ins.op == "move" else macros.instruction(ins))  # type: ignore[attr-defined]


def _ascii_violations(text: str) -> list[RuleViolation]:
    if text.isascii():
        return []
    out = []
    for number, line in enumerate(text.split("\r\n"), start=1):
        bad = sorted({c for c in line if not c.isascii()})
        if bad:
            out.append(RuleViolation("ascii", f"line {number} {line!r}: non-ASCII {''.join(bad)!r}"))
    return out


def write_job(job: Job, controller: str | ControllerProfile = "NX100", **options: object) -> str:
    """Check ``job`` against the controller's rules and render it as INFORM text.

    Parameters
    ----------
    job : Job
    controller : {"NX100", "DX200"} or ControllerProfile
        Profile of the target controller (name length, tool/user ranges, RCONF length, ...).
    **options
        Fields of :class:`hp6glue.inform.WriteOptions`: ``v_unit``, ``date``, ``rconf_length``,
        ``max_points``, speed ranges, ``angle_decimals``, ``keep_format``, ``template_dir``.

    Returns
    -------
    str
        The job text, ASCII, CRLF line endings, ending with ``END\\r\\n``.

    Raises
    ------
    hp6glue.errors.ValidationError
        A rule is broken (its ``checks`` list every :class:`RuleViolation`; the message names the rules).
    """
    profile, opts = resolve_options(controller, options)
    violations = check_job(job, profile, opts)
    raise_for_violations(job, profile, violations)
    text = _render(job, profile, opts)
    raise_for_violations(job, profile, _ascii_violations(text))
    return text


def write_program(
    job: Job, controller: str | ControllerProfile = "NX100", **options: object
) -> dict[str, str]:
    """Render ``job``, split into parts called from a main job if it has more than ``max_points`` positions.

    Returns
    -------
    dict
        Job name -> text; parts first, the main job (named ``job.name``) last.
    """
    from .build import split_job

    profile, opts = resolve_options(controller, options)
    assert opts.max_points is not None  # resolve_options takes the profile's when none is given
    jobs = split_job(job, opts.max_points, controller=profile)
    texts = {}
    for part in jobs[1:] + jobs[:1]:  # parts first, main job last
        texts[part.name] = write_job(part, profile, **options)
    return texts


def save_job(
    job: Job, path: str | os.PathLike[str], controller: str | ControllerProfile = "NX100", **options: object
) -> list[Path]:
    """Write ``job`` to ``path`` (a ``.JBI`` file or a folder) atomically, with its parts if it is split.

    Every job is rendered and checked before the first file is written; parts are written before the
    main job, so a controller never sees a main job whose parts are missing.

    Returns
    -------
    list of Path
        The files written, main job last.
    """
    texts = write_program(job, controller, **options)
    target = Path(path)
    folder = target if target.is_dir() or not target.suffix else target.parent
    written = []
    for name, text in texts.items():
        file = target if (name == job.name and target.suffix) else folder / f"{name}.JBI"
        with atomic_write(file, "w", encoding="ascii", newline="") as f:
            f.write(text)
        written.append(file)
    return written

"""INFORM text -> Job: reads any job file into the model, tolerating what real files contain.

Tolerated: CRLF, CR, LF and mixed line endings; blank lines; header lines (``///TOOL``, ``///USER``,
``///POSTYPE``, ``///RCONF``) that change between positions or precede none; multi-group jobs (``+MOVJ``,
station and base tables, ``///POSTYPE ANGLE``); P variables with 4 or 5 digits; ``///FOLDERNAME``,
``//ARGINFO`` and ``///LVARS`` (kept in place); instructions it does not model (kept verbatim); non-ASCII
bytes in comments (read as Latin-1; the writer refuses them). Anything else in the structure (an unknown
header line or section) is refused: :class:`hp6glue.errors.InputError` names the file, the line and the
construct. The job remembers the file's text (:class:`~hp6glue.inform.model.JobFormat`) so that writing it
back reproduces the file.
"""

from __future__ import annotations

import errno
import math
import os
import re
from datetime import datetime

from ..errors import InputError
from ..io import read_input_bytes
from .model import (
    DATA_OF_POSTYPE,
    MOVE_COMMANDS,
    POSITION_KINDS,
    POSTYPES,
    Call,
    Comment,
    Dout,
    Instruction,
    Job,
    JobFormat,
    Jump,
    Label,
    Move,
    Position,
    PosRef,
    Pulse,
    Speed,
    Timer,
    Verbatim,
    Wait,
    v_unit_of_comment,
)

__all__ = ["parse_instruction", "parse_job"]

_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_POSITION = re.compile(r"^(C|BC|EC|P|BP|EX)(\d+)=(.*)$")
_SPEED = re.compile(r"^(V|VJ|VR|VE)=([0-9]+(?:\.[0-9]*)?|\.[0-9]+)$")
_NUMBER = r"([0-9]+(?:\.[0-9]*)?)"
_DOUT = re.compile(r"^DOUT OT#\((\d+)\) (ON|OFF)$")
_PULSE = re.compile(rf"^PULSE OT#\((\d+)\)(?: T={_NUMBER})?$")
_WAIT = re.compile(rf"^WAIT (IN|OT)#\((\d+)\)=(ON|OFF)(?: T={_NUMBER})?$")
_TIMER = re.compile(rf"^TIMER T={_NUMBER}$")
_CALL = re.compile(r"^CALL JOB:(\S+)(?: (.+))?$")
_JUMP = re.compile(r"^JUMP (\*\S+|JOB:\S+)(?: IF (.+))?$")
_LABEL = re.compile(r"^\*(\S+)$")

_GROUP = re.compile(r"^///GROUP(\d+)(?: (.*))?$")
_DATE_FORMAT = "%Y/%m/%d %H:%M"


def _parse_move(tokens: list[str]) -> Move | None:
    """A motion from its tokens, or None if they are not in the form ``CMD REFS [speed] [PL=n] [tags]``."""
    for k, tok in enumerate(tokens[1:], start=1):
        if tok.startswith("+"):
            head = _parse_move(tokens[:k])
            plus = _parse_move([tok[1:], *tokens[k + 1 :]])
            if head is None or plus is None or head.plus is not None:
                return None
            return Move(head.command, head.targets, head.speed, head.pl, head.extra, plus)
    if not tokens or tokens[0] not in MOVE_COMMANDS:
        return None
    i = 1
    targets = []
    while i < len(tokens) and (ref := PosRef.parse(tokens[i])) is not None:
        targets.append(ref)
        i += 1
    if not targets:
        return None
    speed: Speed | None = None
    pl: int | None = None
    extra: list[str] = []
    for tok in tokens[i:]:
        m = _SPEED.match(tok)
        if m and speed is None and pl is None and not extra:
            speed = Speed(m.group(1), float(m.group(2)))  # type: ignore[arg-type]
        elif re.fullmatch(r"PL=\d+", tok) and pl is None and not extra:
            pl = int(tok[3:])
        elif re.match(r"^(V|VJ|VR|VE|PL)=", tok):
            return None  # a speed or PL given by a variable or out of order: keep the line verbatim
        else:
            extra.append(tok)
    return Move(tokens[0], tuple(targets), speed, pl, tuple(extra))


def parse_instruction(line: str) -> Instruction:
    """One instruction line (without line ending) -> its model object (``Verbatim`` if unknown)."""
    if line.startswith("'"):
        return Comment(line[1:])
    norm = " ".join(line.split())
    tokens = norm.split(" ")
    if tokens[0] in MOVE_COMMANDS:
        move = _parse_move(tokens)
        if move is not None:
            return move
    elif (m := _DOUT.match(norm)) is not None:
        return Dout(int(m.group(1)), m.group(2) == "ON")
    elif (m := _PULSE.match(norm)) is not None:
        return Pulse(int(m.group(1)), None if m.group(2) is None else float(m.group(2)))
    elif (m := _WAIT.match(norm)) is not None:
        timeout = None if m.group(4) is None else float(m.group(4))
        return Wait(int(m.group(2)), m.group(3) == "ON", m.group(1), timeout)  # type: ignore[arg-type]
    elif (m := _TIMER.match(norm)) is not None:
        return Timer(float(m.group(1)))
    elif (m := _CALL.match(norm)) is not None:
        return Call(m.group(1), m.group(2))
    elif (m := _JUMP.match(norm)) is not None:
        return Jump(m.group(1), m.group(2))
    elif (m := _LABEL.match(norm)) is not None:
        return Label(m.group(1))
    return Verbatim(line)


def _read_text(path_or_text: str | bytes | os.PathLike[str]) -> tuple[str, str | None]:
    """The job text and the file it came from (None for text given directly)."""
    if isinstance(path_or_text, bytes):
        data, path = path_or_text, None
    elif isinstance(path_or_text, str) and (
        "\n" in path_or_text or "\r" in path_or_text or path_or_text.lstrip("\ufeff \t").startswith("/JOB")
    ):
        return path_or_text.lstrip("\ufeff"), None
    else:
        path = str(path_or_text)
        if not os.path.lexists(path) and "\0" not in path:  # documented: a missing job is FileNotFoundError
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), path)
        data = read_input_bytes(path, "job")  # a regular file within the size limit, else InputError
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # keep the bytes; write_job's ascii rule reports them
    return text.lstrip("\ufeff"), path


class _Lines:
    """Numbered lines with look-ahead; blank lines skipped."""

    def __init__(self, text: str, path: str | None) -> None:
        self.lines = _LINE_BREAK.split(text)
        self.path = path
        self.i = 0
        self.end_line = 0  # index of the END line, once read

    def error(self, message: str, number: int | None = None, field: str | None = None) -> InputError:
        return InputError(message, path=self.path, line=number if number is not None else self.i, field=field)

    def peek(self) -> tuple[int, str] | None:
        while self.i < len(self.lines) and not self.lines[self.i].strip():
            self.i += 1
        if self.i >= len(self.lines):
            return None
        return self.i + 1, self.lines[self.i]

    def next(self, expected: str) -> tuple[int, str]:
        item = self.peek()
        if item is None:
            raise self.error(f"the job ends where {expected} was expected", len(self.lines))
        self.i += 1
        return item


# Bounds of the numbers in a job (docs/inform.md): at most 18 digits in a row (every integer fits in 64
# bits; an NX100's pulse counts and positions have at most 10) and an exponent of at most two digits (every
# real stays finite). Checked on the text before any int()/float(): int() refuses over 4300 digits with a
# ValueError, and float() turns 400 digits into inf.
# (a number standing alone, not a name such as job 0E000, and an exponent whose value has three digits)
_LONG_NUMBER = re.compile(r"\d{19,}|(?<![A-Za-z0-9_.])\d+(?:\.\d*)?[eE][+-]?0*[1-9]\d{2,}(?![A-Za-z0-9_])")


# Text that is a name or free text, never a number: the job's //NAME, a JOB:name, a *label, a 'comment. It
# is blanked (same length, newlines kept) before the scan, so a job named 0E100 is not "a number".
_NOT_NUMBERS = re.compile(r"(?m)^//NAME[ \t][^\r\n]*|JOB:[^\s,]+|(?<![\w.])\*[^\s,]+|'[^\r\n]*")


def _check_number_sizes(text: str, path: str | None) -> None:
    text = _NOT_NUMBERS.sub(lambda n: " " * len(n.group()), text)
    m = _LONG_NUMBER.search(text)
    if m is not None:
        line = text.count("\n", 0, m.start()) + 1
        raise InputError(
            "a number out of range (more than 18 digits, or an exponent of more than 2)", path=path, line=line
        )


def _int(text: str, lines: _Lines, number: int, field: str) -> int:
    try:
        return int(text.strip())
    except ValueError:
        raise lines.error(f"expected an integer, got {text.strip()!r}", number, field) from None


def _header_value(line: str, key: str) -> str | None:
    """The value of ``///KEY value`` (``""`` for a bare ``///KEY``), None if the line is another key."""
    if line == key:
        return ""
    if line.startswith(key + " "):
        return line[len(key) + 1 :].strip()
    return None


def _parse_job_header(lines: _Lines) -> tuple[str, str | None, list[int], int]:
    """``/JOB``, ``//NAME``, an optional ``///FOLDERNAME``, ``//POS`` and ``///NPOS``: (name, folder,
    position counts, line of ///NPOS)."""
    number, line = lines.next("/JOB")
    if line.strip() != "/JOB":
        raise lines.error(f"expected '/JOB' on the first line, got {line.strip()!r}", number)
    number, line = lines.next("//NAME")
    name = _header_value(line.strip(), "//NAME")
    if not name:
        raise lines.error(f"expected '//NAME <name>', got {line.strip()!r}", number, "NAME")
    folder = None
    number, line = lines.next("//POS")
    while (value := _header_value(line.strip(), "///FOLDERNAME")) is not None and folder is None:
        folder = value
        number, line = lines.next("//POS")
    if line.strip() != "//POS":
        raise lines.error(f"expected '//POS' (or one ///FOLDERNAME before it), got {line.strip()!r}", number)
    npos_line, line = lines.next("///NPOS")
    npos_text = _header_value(line.strip(), "///NPOS")
    if npos_text is None:
        raise lines.error(f"expected '///NPOS C,BC,EC,P,BP,EX', got {line.strip()!r}", npos_line, "NPOS")
    npos = [_int(v, lines, npos_line, "NPOS") for v in npos_text.split(",")]
    if len(npos) != len(POSITION_KINDS):
        raise lines.error(f"///NPOS needs 6 counts (C,BC,EC,P,BP,EX), got {len(npos)}", npos_line, "NPOS")
    return name, folder, npos, npos_line


def parse_job(path_or_text: str | bytes | os.PathLike[str], v_unit: str | None = None) -> Job:
    """Read an INFORM job from a file path, its bytes or its text.

    Parameters
    ----------
    path_or_text : str, bytes or path-like
        A path, or the job itself (a string containing a line break or starting with ``/JOB``).
    v_unit : {"mm/s", "cm/min"}, optional
        The controller's unit of ``V=`` if known (a file does not say); stored as ``Job.v_unit``. Without
        it, the unit hp6glue's own jobs state in their comment ``'hp6glue: V= in mm/s`` is taken.

    Returns
    -------
    Job
        With ``Job.format`` recording the file's text, decimals and RCONF length.

    Raises
    ------
    hp6glue.errors.InputError
        Malformed input or a construct it does not know; the message names the file, the 1-based line and
        the field or construct.
    FileNotFoundError
        The path does not exist.
    """
    if v_unit is not None and v_unit not in ("mm/s", "cm/min"):
        raise ValueError(f"v_unit must be 'mm/s' or 'cm/min', got {v_unit!r}")
    text, path = _read_text(path_or_text)
    _check_number_sizes(text, path)
    lines = _Lines(text, path)

    name, folder, npos, npos_line = _parse_job_header(lines)
    start = lines.i
    positions, fmt, section = _parse_positions(lines)
    pos_lines = tuple(lines.lines[start : lines.i - 1])
    counts = [sum(1 for p in positions if p.kind == k) for k in POSITION_KINDS]
    if counts != npos:
        diff = ", ".join(
            f"{k}: NPOS {n}, file {c}" for k, n, c in zip(POSITION_KINDS, npos, counts, strict=True) if n != c
        )
        raise lines.error(f"///NPOS does not match the position tables ({diff})", npos_line, "NPOS")
    arg_info = _parse_arg_info(lines) if section == "//ARGINFO" else None

    job = Job(name=name, positions=positions, attributes=(), groups=(), v_unit=v_unit)  # type: ignore[arg-type]
    job.folder, job.arg_info = folder, arg_info
    start = lines.i
    _parse_inst_header(lines, job)
    head_lines = tuple(lines.lines[start : lines.i - 1])
    start = lines.i
    job.instructions = _parse_instructions(lines)
    inst_lines = tuple(lines.lines[start : lines.end_line])
    if job.v_unit is None:
        marks = [u for i in job.instructions if isinstance(i, Comment) and (u := v_unit_of_comment(i))]
        job.v_unit = marks[0] if marks else None  # type: ignore[assignment]
    job.format = JobFormat(
        **fmt,
        pos_lines=pos_lines,
        pos_model=tuple(positions),
        head_lines=head_lines,
        head_model=head_model(job),
        inst_lines=inst_lines,
        inst_model=tuple(job.instructions),
    )
    return job


def head_model(job: Job) -> tuple[object, ...]:
    """What the instruction header holds (compared to decide whether the file's header lines still fit)."""
    return (job.date, job.comment, job.attributes, job.groups, job.extra_header)


def _parse_positions(lines: _Lines) -> tuple[list[Position], dict, str]:
    """The position tables, the file's number format and the section line that ends them (//INST or
    //ARGINFO)."""
    positions: list[Position] = []
    fmt: dict[str, int | None] = {"angle_decimals": None, "p_digits": None, "rconf_length": None}
    tool: int | None = None
    user: int | None = None
    postype: str | None = None
    data: str | None = None  # "PULSE", "RECTAN" or "ANGLE"
    rconf: tuple[int, ...] | None = None
    while True:
        number, raw = lines.next("//INST")
        line = raw.strip()
        if line in ("//INST", "//ARGINFO"):
            return positions, fmt, line
        if (m := _POSITION.match(line)) is not None:
            kind, index, body = m.group(1), int(m.group(2)), m.group(3)
            label = f"{kind}{m.group(2)}"
            fmt_ = data or ("PULSE" if postype == "PULSE" else None)
            if fmt_ is None:
                raise lines.error(
                    f"{label} comes before ///POSTYPE and ///PULSE, ///RECTAN or ///ANGLE", number, label
                )
            kind_of_type = postype or ("PULSE" if fmt_ == "PULSE" else None)
            if kind_of_type is None:
                raise lines.error(f"{label}: {fmt_} data without ///POSTYPE", number, label)
            if DATA_OF_POSTYPE[kind_of_type] != fmt_:
                raise lines.error(
                    f"{label}: ///POSTYPE {kind_of_type} does not fit ///{fmt_} data", number, label
                )
            values = _parse_values(body, fmt_, lines, number, label)
            _note_format(fmt, kind, m.group(2), body, fmt_, rconf)
            positions.append(
                Position(
                    kind=kind,
                    index=index,
                    values=values,
                    postype=kind_of_type,
                    tool=tool,
                    user=user if kind_of_type == "USER" else None,
                    rconf=rconf if fmt_ == "RECTAN" else None,
                )
            )
            continue
        if (value := _header_value(line, "///TOOL")) is not None:
            tool = _int(value, lines, number, "TOOL")
        elif (value := _header_value(line, "///USER")) is not None:
            user = _int(value, lines, number, "USER")
        elif (value := _header_value(line, "///POSTYPE")) is not None:
            if value not in POSTYPES:
                raise lines.error(
                    f"unknown ///POSTYPE {value!r} (expected one of {', '.join(POSTYPES)})", number, "POSTYPE"
                )
            postype = value
        elif line in ("///PULSE", "///RECTAN", "///ANGLE"):
            data = line[3:]
        elif (value := _header_value(line, "///RCONF")) is not None:
            rconf = tuple(_int(v, lines, number, "RCONF") for v in value.split(","))
        elif line.startswith("//"):
            raise lines.error(f"unsupported construct {line.split()[0]!r} in the position section", number)
        else:
            raise lines.error(f"expected a position line like 'C00000=...' or '//INST', got {line!r}", number)


def _note_format(fmt: dict, kind: str, digits: str, body: str, data: str, rconf: tuple | None) -> None:
    """Record the file's number format from its first positions (decimals of angles, digits of P labels)."""
    if kind in ("P", "BP", "EX") and fmt["p_digits"] is None:
        fmt["p_digits"] = len(digits)
    if data == "RECTAN" and kind in ("C", "P") and fmt["angle_decimals"] is None:
        parts = body.split(",")
        if len(parts) >= 4:
            frac = parts[3].strip().partition(".")[2]
            fmt["angle_decimals"] = len(frac)
        if rconf is not None:
            fmt["rconf_length"] = len(rconf)


def _parse_arg_info(lines: _Lines) -> tuple[str, ...]:
    """The lines of an //ARGINFO section (job arguments), verbatim up to //INST."""
    start = lines.i
    while lines.i < len(lines.lines) and lines.lines[lines.i].strip() != "//INST":
        lines.i += 1
    if lines.i >= len(lines.lines):
        raise lines.error("the job ends in //ARGINFO where //INST was expected", len(lines.lines))
    out = tuple(lines.lines[start : lines.i])
    lines.i += 1
    return out


def _parse_values(body: str, fmt: str, lines: _Lines, number: int, label: str) -> tuple[float, ...]:
    parts = body.split(",")
    if fmt == "PULSE":
        out: list[float] = []
        for part in parts:
            try:
                out.append(int(part.strip()))
            except ValueError:
                raise lines.error(f"pulse values are integers, got {part.strip()!r}", number, label) from None
        return tuple(out)
    values = []
    for part in parts:
        try:
            v = float(part.strip())
        except ValueError:
            raise lines.error(f"expected a number, got {part.strip()!r}", number, label) from None
        if not math.isfinite(v):
            raise lines.error(f"expected a finite number, got {part.strip()!r}", number, label)
        values.append(v)
    return tuple(values)


def _parse_inst_header(lines: _Lines, job: Job) -> None:
    groups: list[tuple[str, ...]] = []
    extra: list[str] = []
    while True:
        item = lines.peek()
        if item is None:
            raise lines.error("the job ends before NOP", len(lines.lines))
        number, raw = item
        line = raw.strip()
        if not line.startswith("//"):
            break
        lines.i += 1
        if (value := _header_value(line, "///DATE")) is not None:
            try:
                job.date = datetime.strptime(value, _DATE_FORMAT)
            except ValueError:
                raise lines.error(f"expected 'YYYY/MM/DD HH:MM', got {value!r}", number, "DATE") from None
        elif line == "///COMM" or line.startswith("///COMM "):
            job.comment = raw.rstrip("\r\n")[raw.index("///COMM") + 7 :].removeprefix(" ")
        elif (value := _header_value(line, "///ATTR")) is not None:
            job.attributes = tuple(a.strip() for a in value.split(",") if a.strip())
        elif (m := _GROUP.match(line)) is not None:
            if int(m.group(1)) != len(groups) + 1:
                raise lines.error(f"expected ///GROUP{len(groups) + 1}, got {line!r}", number, "GROUP")
            groups.append(tuple(g.strip() for g in (m.group(2) or "").split(",") if g.strip()))
        else:
            extra.append(line)
    job.groups = tuple(groups)
    job.extra_header = tuple(extra)
    number, line = lines.next("NOP")
    if line.strip() != "NOP":
        raise lines.error(f"expected 'NOP' as the first instruction, got {line.strip()!r}", number)


def _parse_instructions(lines: _Lines) -> list[Instruction]:
    out: list[Instruction] = []
    while True:
        item = lines.peek()
        if item is None:
            raise lines.error("the job has no END", len(lines.lines))
        _, raw = item
        lines.i += 1
        if raw.strip() == "END":
            lines.end_line = lines.i - 1
            break
        text = raw.lstrip()
        out.append(parse_instruction(text if text.startswith("'") else text.rstrip()))
    # a DOS end-of-file mark (Ctrl-Z) after END is not text
    while (rest := lines.peek()) is not None and rest[1].strip() == "\x1a":
        lines.i += 1
    if rest is not None:
        raise lines.error(f"text after END: {rest[1].strip()!r}", rest[0])
    return out

"""What every parser produces before cleaning: per-sensor raw streams in file units, plus helpers.

Parsers (binary, ASCII, CSV) only decode; :mod:`hp6glue.capture.clean` turns a :class:`RawFile` into
:class:`~hp6glue.capture.model.Demonstration` objects (duplicates, rate, gaps, flips, units).
"""

from __future__ import annotations

import io
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .model import Issue

__all__ = [
    "UNIT_SCALE",
    "RawFile",
    "RawStream",
    "iter_lines",
    "orientation_to_quat",
    "parse_numeric_lines",
    "parse_numeric_text",
    "parse_units",
    "row_norm",
    "same_as_previous",
]

#: metres per file unit
UNIT_SCALE = {"in": 0.0254, "cm": 0.01, "mm": 0.001, "m": 1.0}
_UNIT_ALIASES = {
    "in": "in",
    "inch": "in",
    "inches": "in",
    "u0": "in",
    "cm": "cm",
    "centimetres": "cm",
    "centimeters": "cm",
    "u1": "cm",
    "mm": "mm",
    "m": "m",
    "metres": "m",
    "meters": "m",
}


def parse_units(text: str, *, path=None, field: str | None = "units") -> str:
    """Normalise a unit name (``in``, ``inch``, ``cm``, ``U1``, ``mm``, ``m`` ...) or raise InputError."""
    key = str(text).strip().lower()
    if key not in _UNIT_ALIASES:
        raise InputError(f"unknown position unit {text!r} (use in, cm, mm or m)", path=path, field=field)
    return _UNIT_ALIASES[key]


@dataclass
class RawStream:
    """One sensor's records in file order, decoded but not cleaned.

    Attributes
    ----------
    sensor : int
    position : ndarray (N, 3), file units
    quaternion : ndarray (N, 4), ``(w, x, y, z)``; NaN rows where the orientation was unreadable
    error_code : ndarray (N,), uint8
    where : ndarray (N,), int64 — 1-based line or byte offset of each record
    frame : ndarray (N,), int64, optional — device frame counter
    device_ms : ndarray (N,), float64, optional — device timestamp in ms
    host_time : ndarray (N,), float64, optional — host time in s
    trigger : ndarray (N,), bool, optional — the gun's trigger switch (glue on) per record
    """

    sensor: int
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    error_code: NDArray[np.uint8]
    where: NDArray[np.int64]
    frame: NDArray[np.int64] | None = None
    device_ms: NDArray[np.float64] | None = None
    host_time: NDArray[np.float64] | None = None
    trigger: NDArray[np.bool_] | None = None


@dataclass
class RawFile:
    """A decoded file: its streams and what the parser found."""

    path: str | None
    format: str
    device: str
    where_unit: str
    streams: list[RawStream]
    issues: list[Issue] = field(default_factory=list)
    declared_units: str | None = None
    declared_units_reason: str = ""
    declared_rate_hz: float | None = None
    header: dict | None = None  # an ``hp6glue record`` file's JSON header (hp6glue.capture.recording)
    first_bad: int | None = None  # first bad line / byte, for "not a recording" errors


# The line boundaries of str.splitlines (\r\n counts once).
_LINE_BREAK = re.compile("\r\n|[\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")
_ODD_BREAKS = "\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


def iter_lines(text: str, start: int = 0) -> Iterator[tuple[str, int]]:
    """The lines of ``text[start:]`` as ``str.splitlines`` gives them, lazily, each with the offset where
    the next line starts: reading a file's first lines costs nothing for the rest of it."""
    pos = start
    for m in _LINE_BREAK.finditer(text, start):
        yield text[pos : m.start()], m.end()
        pos = m.end()
    if pos < len(text):
        yield text[pos:], len(text)


_BLANK_BYTES = frozenset(b" \t\r\n")


def parse_numeric_text(
    text: str,
    start: int,
    ncols: int,
    delimiter: str | None,
    usecols: list[int] | None = None,
    *,
    data: bytes | None = None,
) -> NDArray[np.float64] | None:
    """The fast path of :func:`parse_numeric_lines` on the block ``text[start:]``, no list of lines built.

    Returns the values of every line, ``(N, len(usecols))``, only when ``text[start:].splitlines()`` gives
    N lines (trailing blank ones dropped) of ``ncols`` numeric fields; otherwise None, and the caller
    parses line by line (which reports each bad line). ``data``: the bytes ``text`` was decoded from, if
    at hand (an ASCII text is then not encoded again).
    """
    if delimiter is None or len(delimiter) != 1 or not delimiter.isascii():
        return None
    if text.isascii():  # byte offsets are character offsets
        buf = data if (data is not None and len(data) == len(text)) else text.encode("ascii")
    else:
        body = text[start:]
        if not body.isascii():
            return None
        buf, start = body.encode("ascii"), 0
    sep = delimiter.encode()
    # Every field is read as a float, so text, quotes, comments, missing fields and line boundaries that
    # pandas does not share with str.splitlines (\x1c-\x1e) fail the read as a whole. Two do not: \v and
    # \f, blanks to pandas' number parser, line boundaries to str.splitlines; and a lone \r is left to the
    # line-wise path too.
    if buf.find(b"\x0b", start) != -1 or buf.find(b"\x0c", start) != -1:
        return None
    if buf.find(b"\r", start) != -1 and buf.count(b"\r", start) != buf.count(b"\r\n", start):
        return None
    end = len(buf)
    while end > start and buf[end - 1] in _BLANK_BYTES:  # trailing blank lines (and blanks) dropped
        end -= 1
    first_end = buf.find(b"\n", start, end)
    last_start = buf.rfind(b"\n", start, end) + 1 or start
    if (
        end == start
        or buf.count(sep, start, first_end if first_end != -1 else end) != ncols - 1
        or buf.count(sep, last_start, end) != ncols - 1
    ):
        return None  # pandas would drop the fields of a first line longer than ncols; last line truncated
    cols = list(range(ncols)) if usecols is None else list(usecols)
    # A line of more fields is a pandas error; one of fewer leaves an empty field, which makes its column
    # text (na_filter off): every column numeric means every line had ncols fields.
    fast = _parse_fast(memoryview(buf)[start:end], ncols, delimiter, cols, every_column_numeric=True)
    if fast is None or not fast[1].all():
        return None  # blank lines inside, not numbers: the line-wise path tells which
    return fast[0]


def row_norm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norm of each row of ``a`` (N, k), summed column by column in order, as np.linalg.norm
    sums a short row, but without numpy's slow reduction along a short contiguous axis."""
    total = a[:, 0] * a[:, 0]
    for j in range(1, a.shape[1]):
        total += a[:, j] * a[:, j]
    return np.sqrt(total)


def same_as_previous(a: NDArray) -> NDArray[np.bool_]:
    """(N-1,) bool: row i+1 of ``a`` (N, k) equals row i in every column (== semantics: NaN never equal)."""
    eq = a[1:] == a[:-1]
    same = eq[:, 0].copy()
    for j in range(1, a.shape[1]):
        same &= eq[:, j]
    return same


def orientation_to_quat(kind: str, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Convert orientations to quaternions ``(w, x, y, z)``; unreadable rows become NaN.

    Parameters
    ----------
    kind : {"quaternion", "euler", "dcm"}
        ``euler``: azimuth, elevation, roll in degrees (``Rz @ Ry @ Rx``). ``dcm``: 9 values, the
        sensor's x, y and z axes in source coordinates one after the other (the columns of R).
    values : ndarray (N, 4), (N, 3) or (N, 9)
    """
    from .. import frames

    n = values.shape[0]
    ok = np.isfinite(values).all(axis=1)
    every = bool(ok.all())  # the usual case: no row to mask out, no copies
    if kind == "quaternion":
        q = values if every else np.where(ok[:, None], values, 0.0)
        out = np.array(q, dtype=np.float64, order="C")
        out[~ok | ((q * q).sum(axis=1) == 0)] = np.nan  # |q| = 0 (the sum np.linalg.norm takes)
        return out
    out = np.full((n, 4), np.nan)
    if kind == "euler":
        ok &= (np.abs(values) <= 360.0).all(axis=1)
        if n and ok.all():
            return frames.matrix_to_quat(frames.polhemus_to_matrix(values))
        if ok.any():
            out[ok] = frames.matrix_to_quat(frames.polhemus_to_matrix(values[ok]))
        return out
    if kind == "dcm":
        R = values.reshape(n, 3, 3).transpose(0, 2, 1)  # columns are the sensor axes
        Rs = np.where(ok[:, None, None], R, np.eye(3))
        err = np.abs(np.einsum("nji,njk->nik", Rs, Rs) - np.eye(3)).max(axis=(1, 2))
        ok &= (err < 1e-3) & (np.linalg.det(Rs) > 0)
        if ok.any():
            U, _, Vt = np.linalg.svd(Rs[ok])
            out[ok] = frames.matrix_to_quat(U @ Vt)
        return out
    raise ValueError(f"unknown orientation kind {kind!r}")


def parse_numeric_lines(
    lines: list[str], ncols: int, delimiter: str | None, usecols: list[int] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Parse text lines of ``ncols`` numbers each; bad lines are reported, not fatal.

    pandas' C parser reads every line with the right number of fields at once; only the lines it cannot
    read (a field that is not a number) are parsed again one by one, and those with the wrong number of
    fields are rejected without parsing, so a dirty file costs little more than a clean one.

    Parameters
    ----------
    lines : list of str
        Data lines (no header).
    ncols : int
        Expected fields per line.
    delimiter : str or None
        Field separator (None: any whitespace).
    usecols : list of int, optional
        Only these fields must be numbers (and are returned); default all.

    Returns
    -------
    values : ndarray (M, len(usecols) or ncols)
        Rows of the good lines (``M = ok.sum()``), in order.
    ok : ndarray (len(lines),) bool
        Which lines parsed.
    """
    n = len(lines)
    cols = list(range(ncols)) if usecols is None else list(usecols)
    width = len(cols)
    if n == 0:
        return np.zeros((0, width)), np.zeros(0, dtype=bool)
    vals = np.full((n, width), np.nan)
    ok = np.zeros(n, dtype=bool)
    text = "\n".join(lines)
    data = _utf8(text)
    # Every line has ncols fields if the delimiters add up, the first line has ncols and pandas (which then
    # rejects any line with more) reads them all; otherwise count the fields of each line and parse only
    # the right ones.
    fast = None
    if (
        data is not None
        and delimiter is not None
        and len(delimiter) == 1
        and lines[0].count(delimiter) == ncols - 1
        and text.count(delimiter) == n * (ncols - 1)
    ):
        right = np.arange(n)
        fast = _parse_fast(data, ncols, delimiter, cols)
        if fast is not None and len(fast[0]) != n:
            fast = None
    if fast is None:
        counted = _field_counts(lines, delimiter)
        if counted is None:
            split = (lambda x: x.split(delimiter)) if delimiter is not None else str.split
            counted = np.fromiter((len(split(x)) for x in lines), dtype=np.int64, count=n)
        right = np.flatnonzero(counted == ncols)
        sub = _utf8("\n".join([lines[i] for i in right])) if len(right) < n else data
        fast = _parse_fast(sub, ncols, delimiter, cols) if len(right) else None
    if fast is not None and len(fast[0]) == len(right):
        got, good = fast
        vals[right] = got
        ok[right] = good
        retry = right[~good]
    else:
        retry = np.arange(n)
    # Slow path: the lines the fast one rejected, field by field with Python's float().
    for i in retry:
        line = lines[i]
        parts = line.split(delimiter) if delimiter is not None else line.split()
        if len(parts) != ncols:
            continue
        try:
            vals[i] = [float(parts[c]) for c in cols]
        except ValueError:
            continue
        ok[i] = True
    return (vals if ok.all() else vals[ok]), ok


def _field_counts(lines: list[str], delimiter: str | None) -> NDArray[np.int64] | None:
    """Fields per line as ``str.split(delimiter)`` counts them, vectorised over the joined bytes; None
    where that cannot be done exactly (a delimiter of several characters, non-ASCII whitespace)."""
    try:
        b = np.frombuffer("\n".join(lines).encode("utf-8"), dtype=np.uint8)
    except UnicodeEncodeError:
        return None
    lengths = np.fromiter((len(x) for x in lines), dtype=np.int64, count=len(lines))
    if b.size != int(lengths.sum()) + len(lines) - 1:
        return None  # multi-byte characters: offsets in bytes differ from offsets in characters
    end = np.cumsum(lengths + 1) - 1
    if delimiter is not None:
        if len(delimiter) != 1 or not delimiter.isascii():
            return None
        mark = b == ord(delimiter)
        extra = 1
    else:
        if np.isin(b, np.frombuffer(b"\x0b\x0c\x1c\x1d\x1e\x1f\r", dtype=np.uint8)).any():
            return None
        ws = (b == 32) | (b == 9) | (b == 10)
        mark = ~ws
        mark[1:] &= ws[:-1]  # a token starts after whitespace (or at the start)
        extra = 0
    # marks before each line's end; lines are contiguous, so a line's count is the difference to the last
    before = np.searchsorted(np.flatnonzero(mark), end)
    return np.diff(before, prepend=0) + extra


def _utf8(text: str) -> bytes | None:
    try:
        return text.encode("utf-8")
    except UnicodeEncodeError:  # lone surrogates: those lines go the slow way
        return None


def _parse_fast(
    data: bytes | memoryview | None,
    ncols: int,
    delimiter: str | None,
    cols: list[int],
    every_column_numeric: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
    """pandas' C parser on UTF-8 lines (joined by newlines) of ``ncols`` fields: values (N, len(cols)) and
    which rows it read as numbers (the others, NaN included, are for the slow path); None if it failed as a
    whole, or (``every_column_numeric``) if a column other than ``cols`` is not numbers."""
    import csv

    import pandas as pd

    if data is None:
        return None
    try:
        with warnings.catch_warnings():
            # with low_memory, a column of numbers in one block and of text in another is left to the
            # checks below
            warnings.simplefilter("ignore", pd.errors.DtypeWarning)
            df = pd.read_csv(
                io.BytesIO(data),
                sep=delimiter if delimiter is not None else r"\s+",
                header=None,
                names=list(range(ncols)),
                index_col=False,  # never take a first field as the index (usecols would hide extra ones)
                engine="c",
                na_filter=False,  # an empty or "NA" field is not a number (as for float())
                quoting=csv.QUOTE_NONE,
                skip_blank_lines=False,
                comment=None,
                # in blocks, and every field as a float (faster), when every column must be numbers
                low_memory=every_column_numeric,
                dtype=np.float64 if every_column_numeric else None,
            )
    except (ValueError, IndexError, pd.errors.ParserError):
        return None
    if every_column_numeric:  # one float block: no column by column
        vals = df.to_numpy(dtype=np.float64, copy=False)
        out = vals if cols == list(range(ncols)) else vals[:, cols]
        nan = np.isnan(out)
        return out, (~nan.any(axis=1) if nan.any() else np.ones(len(out), dtype=bool))
    n = len(df)
    out = np.empty((n, len(cols)), order="F")
    good = np.ones(n, dtype=bool)
    for j, c in enumerate(cols):
        col = df[c]
        if col.dtype.kind in "fiu":
            out[:, j] = col.to_numpy(dtype=np.float64)
        elif col.dtype.kind == "O":
            try:
                out[:, j] = pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64)
            except OverflowError:  # an integer past float's range: pandas raises despite "coerce"
                return out, np.zeros(n, dtype=bool)  # every row to the slow path, which reads it as float()
        else:
            good[:] = False
    good &= ~np.isnan(out).any(axis=1)  # not numbers, or "nan" itself (the slow path keeps that)
    return out, good

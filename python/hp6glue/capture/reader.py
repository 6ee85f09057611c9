"""``read_recording``: detect the format of a LIBERTY recording, decode it and clean it."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io import read_input_bytes
from .ascii import parse_ascii
from .binary import PREAMBLES, looks_binary, parse_binary
from .clean import ReadOptions, clean_file
from .csvfmt import parse_csv
from .model import Demonstration, Issue
from .raw import RawFile, iter_lines, parse_units
from .recording import ENDINGS, HEADER_SIZE, split_recording

__all__ = ["decode", "read_bytes", "read_recording"]

_FORMATS = ("binary", "ascii", "csv")
_TEXT_BYTES = b"\t\n\r" + bytes(range(32, 127)) + bytes(range(128, 256))


def _options(options: dict[str, Any]) -> ReadOptions:
    names = {f.name for f in dataclasses.fields(ReadOptions)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise TypeError(f"read_recording: unknown option(s) {unknown}; known: {sorted(names)}")
    opts = ReadOptions(**options)
    if opts.format is not None and opts.format not in _FORMATS:
        raise InputError(f"format must be one of {_FORMATS}, got {opts.format!r}", field="format")
    if opts.output_list is not None:
        opts.output_list = tuple(int(c) for c in opts.output_list)
    if opts.sensors is not None:
        opts.sensors = tuple(int(s) for s in opts.sensors)
    return opts


def decode(data: bytes, opts: ReadOptions, path: str | None = None) -> RawFile:
    """Decode bytes into raw streams (format detected unless ``opts.format`` says)."""
    fmt = opts.format
    if fmt is None:
        head = data[:4096]
        text_like = not head[:512].translate(None, _TEXT_BYTES)  # no control bytes left: text
        fmt = (
            "binary" if (any(p in head for p in PREAMBLES) and looks_binary(head) and not text_like) else None
        )
        if fmt is None:
            if not text_like and b"\x00" in head:
                raise InputError(
                    "binary content without LIBERTY/PATRIOT/LATUS records: not a recording", path=path, line=1
                )
    if fmt == "binary":
        return parse_binary(data, path=path, output_list=opts.output_list, device=opts.device)
    text = data.decode("utf-8", errors="replace")
    if fmt is None:
        first = next((ln for ln, _ in iter_lines(text) if ln.strip() and not ln.lstrip().startswith("#")), "")
        tok = first.split(None, 1)[0] if first.split() else ""
        fmt = "ascii" if (tok[:2].isdigit() and "," not in first) else "csv"
    if fmt == "ascii":
        lines = text.splitlines(keepends=True)
        skip = 0
        while skip < len(lines) and lines[skip].lstrip().startswith("#"):
            skip += 1
        return parse_ascii(
            "".join(lines[skip:]),
            path=path,
            output_list=opts.output_list,
            first_line=skip + 1,
            device=opts.device or "LIBERTY",
        )
    return parse_csv(text, path=path, column_map=opts.column_map, device=opts.device or "unknown", data=data)


def _from_header(header: dict[str, Any], opts: ReadOptions, path: str | None) -> ReadOptions:
    """Reader options from an ``hp6glue record`` header: what the recorder set on the device, never a guess.
    An option contradicting the header is an error."""
    units = parse_units(header["units"], path=path, field="header units")
    declared: dict[str, Any] = {
        "output_list": tuple(int(c) for c in header["output_list"]),
        "rate_hz": float(header["rate_hz"]),
        "format": "binary",
    }
    for key, value in {**declared, "units": units}.items():
        given = getattr(opts, key)
        if (
            given is not None
            and key != "rate_hz"
            and (parse_units(given) if key == "units" else given) != value
        ):
            raise InputError(
                f"the recording's header says {key} {value!r}; the option {given!r} contradicts it",
                path=path,
                field=key,
            )
    stations = tuple(int(s) for s in header["stations"])
    sensors = opts.sensors if opts.sensors is not None else stations
    return dataclasses.replace(opts, **{**declared, "rate_hz": opts.rate_hz or declared["rate_hz"]},
                               sensors=sensors, device=opts.device or header.get("device"))  # fmt: skip


def _decode_recording(data: bytes, opts: ReadOptions, path: str | None) -> tuple[RawFile, ReadOptions]:
    header, body = split_recording(data, path)
    if header is None:
        return decode(data, opts, path), opts
    opts = _from_header(header, opts, path)
    trig = header.get("trigger_item")
    raw = parse_binary(body, path=path, output_list=opts.output_list, device=opts.device,
                       trigger_item=None if trig is None else int(trig))  # fmt: skip
    for s in raw.streams:
        s.where = s.where + HEADER_SIZE
    for i in raw.issues:
        i.where = [w + HEADER_SIZE for w in i.where]
    raw.header = header
    raw.format = "hp6glue-recording"
    raw.declared_units = parse_units(header["units"], path=path, field="header units")
    raw.declared_units_reason = "set on the device by hp6glue record (recording header)"
    raw.declared_rate_hz = opts.rate_hz
    ending = str(header.get("ending", "running"))
    if ending != "duration":
        raw.issues.append(
            Issue(
                "recording_ended",
                1,
                "noted",
                f"recording ended: {ending} ({ENDINGS.get(ending, 'unknown ending')})",
            )
        )
    return raw, opts


def read_bytes(data: bytes, *, name: str | None = None, **options: object) -> list[Demonstration]:
    """Like :func:`read_recording` for content already in memory (``name`` is used in messages)."""
    opts = _options(options)
    raw, opts = _decode_recording(data, opts, name)
    if opts.rate_hz is None and raw.declared_rate_hz is not None:
        opts = dataclasses.replace(opts, rate_hz=raw.declared_rate_hz)
    return clean_file(raw, opts)


def read_recording(path: str | os.PathLike[str], **options: object) -> list[Demonstration]:
    """Read a LIBERTY recording (binary, ASCII or CSV) into one Demonstration per sensor.

    Parameters
    ----------
    path : path-like
        The recording.
    **options
        See :class:`hp6glue.capture.clean.ReadOptions`: ``units``, ``rate_hz``, ``strict``, ``format``,
        ``output_list``, ``column_map``, ``sensors``, ``device``, ``max_host_gap_s``, ``flip_min_jump_m``,
        ``snap_tolerance``, ``repair_flips``, ``out_of_map_codes``.

    Returns
    -------
    list of Demonstration
        Sorted by sensor.

    Raises
    ------
    InputError
        The file is not a recording (naming the file and the first bad line), an option is invalid,
        or ``strict=True`` and the file has any dirt.
    """
    p = Path(path)
    data = read_input_bytes(p, "recording")  # a regular file within the size limit, else InputError
    demos = read_bytes(data, name=str(p), **options)
    return sorted(demos, key=lambda d: d.sensor)

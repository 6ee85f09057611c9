"""LIBERTY ASCII records: station token, then the output-list items as whitespace-separated numbers.

The first token is the 2-digit station, optionally followed by one character: ``C``/``P`` are the
initiating command, any other character is taken as the device error byte ([U]: the exact table was not
retrievable; see docs/capture.md). Bad lines are skipped and reported with their line numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .binary import COMMON_OUTPUT_LISTS, counter_check
from .model import Issue
from .raw import RawFile, RawStream, orientation_to_quat, parse_numeric_lines

__all__ = ["ASCII_TOKENS", "format_ascii_item_count", "parse_ascii"]

#: numbers each item contributes to an ASCII record
ASCII_TOKENS = {0: 0, 1: 0, 2: 3, 3: 3, 4: 3, 5: 3, 6: 9, 7: 4, 8: 1, 9: 1, 10: 1, 11: 1, 12: 1, 14: 1}


def format_ascii_item_count(output_list: Sequence[int]) -> int:
    return sum(ASCII_TOKENS[c] for c in output_list)


def _columns(output_list: Sequence[int]) -> dict[int, slice]:
    out: dict[int, slice] = {}
    c = 0
    for code in output_list:
        k = ASCII_TOKENS[code]
        if k and code not in out:
            out[code] = slice(c, c + k)
        c += k
    return out


def _plausible(vals: np.ndarray, output_list: Sequence[int]) -> float:
    cols = _columns(output_list)
    checks = []
    with np.errstate(all="ignore"):
        if 7 in cols:
            checks.append(np.abs(np.linalg.norm(vals[:, cols[7]], axis=1) - 1) < 1e-3)
        for c in (4, 5):
            if c in cols:
                e = vals[:, cols[c]]
                checks.append((np.abs(e) <= 180.01).all(axis=1) & (np.abs(e[:, 1]) <= 90.01))
        if 6 in cols:
            R = vals[:, cols[6]].reshape(-1, 3, 3)
            checks.append(np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2)) < 1e-3)
        for c in (8, 9):
            if c in cols:
                checks.append(counter_check(vals[:, cols[c]][:, 0], c))
    return float(np.mean([c.mean() for c in checks])) if checks else 0.0


def _records(text: str, first_line: int, path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The non-blank lines split into station token and values: (line numbers, station or -1, error byte,
    value text of each)."""
    idx, heads, tails = [], [], []
    for i, line in enumerate(text.splitlines()):
        parts = line.split(None, 1)
        if not parts:
            continue
        idx.append(i)
        heads.append(parts[0])
        tails.append(parts[1] if len(parts) > 1 else "")
    if not idx:
        raise InputError("empty file: not a recording", path=path, line=first_line)
    line_no = np.asarray(idx, dtype=np.int64) + first_line
    station = np.full(len(idx), -1, dtype=np.int64)
    code = np.zeros(len(idx), dtype=np.uint8)
    for j, h in enumerate(heads):
        if len(h) >= 2 and h[:2].isdigit() and len(h) <= 3 and h.isascii():
            station[j] = int(h[:2])
            if len(h) == 3 and h[2] not in "CP":
                code[j] = ord(h[2])
    return line_no, station, code, tails


def _guess_output_list(vals: np.ndarray, width: int, path, line: int) -> tuple[int, ...]:
    """The common output list of ``width`` values whose first records look most like tracker data."""
    best, best_score = None, 0.0
    for ol in COMMON_OUTPUT_LISTS:
        if format_ascii_item_count(ol) != width:
            continue
        sc = _plausible(vals[:64], ol)
        if sc > best_score + 1e-9:
            best, best_score = ol, sc
    if best is None or best_score < 0.9:
        raise InputError(
            f"cannot tell the output list of {width}-value ASCII records; pass output_list=",
            path=path,
            line=line,
            field="output_list",
        )
    return tuple(best)


def _streams(
    vals: np.ndarray, ol: Sequence[int], station: np.ndarray, code: np.ndarray, line_no: np.ndarray
) -> list[RawStream]:
    """One RawStream per station from the good records' values."""
    cols = _columns(ol)
    n = vals.shape[0]
    pc = cols.get(2, cols.get(3))
    pos = vals[:, pc] if pc is not None else np.full((n, 3), np.nan)
    if 7 in cols:
        q = orientation_to_quat("quaternion", vals[:, cols[7]])
    elif 4 in cols or 5 in cols:
        q = orientation_to_quat("euler", vals[:, cols.get(4, cols.get(5))])
    elif 6 in cols:
        q = orientation_to_quat("dcm", vals[:, cols[6]])
    else:
        q = np.full((n, 4), np.nan)
    ms = vals[:, cols[8]][:, 0] if 8 in cols else None
    fr = vals[:, cols[9]][:, 0] if 9 in cols else None
    streams = []
    for s in np.unique(station):
        m = station == s
        frame = None
        if fr is not None:
            f = fr[m]
            frame = np.where(np.isfinite(f) & (f >= 0) & (f < 2**53), f, -1).astype(np.int64)
        streams.append(
            RawStream(int(s), pos[m], q[m], code[m], line_no[m], frame, None if ms is None else ms[m])
        )
    for st in streams:
        if st.frame is not None and (st.frame < 0).any():
            st.position[st.frame < 0] = np.nan
    return streams


def parse_ascii(
    text: str,
    *,
    path=None,
    output_list: Sequence[int] | None = None,
    first_line: int = 1,
    device: str = "LIBERTY",
) -> RawFile:
    """Decode LIBERTY ASCII output.

    Parameters
    ----------
    text : str
        File content (after any ``#`` comment lines, which the caller strips).
    path : path-like, optional
    output_list : sequence of int, optional
        Item codes; inferred from the number of values per record when omitted.
    first_line : int
        Line number of the first line of ``text`` in the file.
    """
    line_no, station, code, tails = _records(text, first_line, path)
    ntok = np.fromiter((len(t.split()) for t in tails), dtype=np.int64, count=len(tails))
    good_head = (station >= 1) & (station <= 16)
    if not good_head.any():
        raise InputError(
            "no LIBERTY ASCII record (station number first): not a recording", path=path, line=int(line_no[0])
        )
    width = int(np.argmax(np.bincount(ntok[good_head])))
    if output_list is not None:
        ol = tuple(int(c) for c in output_list)
        if any(c not in ASCII_TOKENS for c in ol):
            raise InputError(f"unknown output item code in {list(ol)}", path=path, field="output_list")
        width = format_ascii_item_count(ol)
    cand = good_head & (ntok == width)
    if width == 0 or cand.sum() == 0:
        raise InputError(
            "no LIBERTY ASCII record with values: not a recording", path=path, line=int(line_no[0])
        )
    sel = np.flatnonzero(cand)
    vals, ok = parse_numeric_lines([tails[j] for j in sel], width, None)
    good = np.zeros(len(line_no), dtype=bool)
    good[sel[ok]] = True
    issues: list[Issue] = []
    bad = ~good
    if good.sum() < 0.5 * len(line_no):
        first_bad = int(line_no[np.flatnonzero(bad)[0]])
        raise InputError(
            "not a LIBERTY ASCII recording (most lines are not records)", path=path, line=first_bad
        )
    if bad.any():
        n_bad = int(bad.sum())
        msg = f"{n_bad} lines are not {width}-value records (truncated or garbled)"
        issues.append(Issue("bad_line", n_bad, "skipped", msg, [int(w) for w in line_no[bad][:20]], "line"))
    if output_list is None:
        ol = _guess_output_list(vals, width, path, int(line_no[good][0]))
    return RawFile(
        path=None if path is None else str(path),
        format="liberty-ascii",
        device=device,
        where_unit="line",
        streams=_streams(vals, ol, station[good], code[good], line_no[good]),
        issues=issues,
        first_bad=int(line_no[bad][0]) if bad.any() else None,
    )

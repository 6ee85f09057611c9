"""LIBERTY / PATRIOT / LATUS binary stream: 8-byte ``LY``/``PA``/``LU`` headers and any output list.

Records are found by walking header to header; after garbage or a broken record the walk resynchronises
on the next valid preamble (as the open drivers do) and the skipped bytes are reported with their offset.
Runs of same-length records are decoded at once with a numpy structured dtype, so a clean stream costs
one Python iteration.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .model import Issue
from .raw import RawFile, RawStream, orientation_to_quat

__all__ = ["COMMON_OUTPUT_LISTS", "ITEMS", "PREAMBLES", "looks_binary", "parse_binary", "record_dtype"]

#: LIBERTY output-list item code -> (name, size in bytes, numpy dtype string of the payload item)
ITEMS: dict[int, tuple[str, int, str]] = {
    0: ("space", 1, "u1"),
    1: ("crlf", 2, "2u1"),
    2: ("position", 12, "3<f4"),
    3: ("position_ext", 12, "3<f4"),
    4: ("euler", 12, "3<f4"),
    5: ("euler_ext", 12, "3<f4"),
    6: ("dcm", 36, "9<f4"),
    7: ("quaternion", 16, "4<f4"),
    8: ("timestamp_ms", 4, "<u4"),
    9: ("frame", 4, "<u4"),
    10: ("stylus", 4, "<i4"),
    11: ("distortion", 4, "<i4"),
    12: ("external_sync", 4, "<i4"),
    14: ("digital_io", 4, "<i4"),
}
PREAMBLES = {b"LY": "LIBERTY", b"PA": "PATRIOT", b"LU": "LATUS"}
_PRE_PAIRS = tuple((p[0], p[1]) for p in PREAMBLES)
#: Output lists tried (in order) when a file does not say which one it used.
COMMON_OUTPUT_LISTS: tuple[tuple[int, ...], ...] = (
    (2, 4, 1),
    (2, 7, 1),
    (2, 7, 8, 0),
    (8, 9, 11, 3, 7),
    (8, 9, 2, 7, 1),
    (9, 2, 7, 1),
    (8, 2, 7, 1),
    (2, 4),
    (2, 7),
    (2, 4, 0),
    (2, 7, 0),
    (2, 6, 1),
    (3, 5, 1),
    (3, 7, 1),
    (8, 9, 2, 4, 1),
    (9, 2, 4, 1),
    (8, 9, 3, 7, 1),
    (2, 7, 9, 1),
    (3, 7, 9, 1),
    (2, 7, 8, 9, 1),
    (3, 7, 8, 9, 1),
)


def counter_check(values, code: int):
    """Per-record check that an integer column behaves as a frame count (code 9: steps of 1-2) or a
    millisecond timestamp (code 8: steps of several ms at <= 240 Hz); tells the two apart."""
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v) & (v >= 0) & (v == np.round(v))
    d = np.diff(v[ok]) if ok.sum() > 1 else np.zeros(0)
    d = d[d > 0]
    if d.size == 0 and ok.sum() > 2:
        return np.zeros_like(ok)  # a counter that never advances is not a counter
    if d.size:
        med = float(np.median(d))
        fits = med <= 2.5 if code == 9 else med >= 3.0
        if not fits:
            ok = np.zeros_like(ok)
    return ok


_MAX_PAYLOAD = 512


def record_dtype(output_list: Sequence[int]) -> np.dtype:
    """The numpy structured dtype of one record (header + items) for an output list."""
    return _record_dtype(tuple(int(c) for c in output_list))


@functools.lru_cache(maxsize=256)
def _record_dtype(output_list: tuple[int, ...]) -> np.dtype:
    fields: list[tuple[str, str]] = [
        ("pre", "<u2"),
        ("station", "u1"),
        ("cmd", "u1"),
        ("err", "u1"),
        ("res", "u1"),
        ("length", "<u2"),
    ]
    seen: dict[str, int] = {}
    for code in output_list:
        if code not in ITEMS:
            raise ValueError(f"unknown LIBERTY output item code {code}")
        name, _, dt = ITEMS[code]
        seen[name] = seen.get(name, 0) + 1
        fields.append((name if seen[name] == 1 else f"{name}_{seen[name]}", dt))
    return np.dtype(fields)


def payload_size(output_list: Sequence[int]) -> int:
    return sum(ITEMS[c][1] for c in output_list)


def looks_binary(head: bytes) -> bool:
    """Whether the first bytes contain a LIBERTY-family preamble followed by a plausible header."""
    for i in range(max(0, min(len(head), 4096) - 7)):
        if (
            head[i : i + 2] in PREAMBLES
            and 1 <= head[i + 2] <= 16
            and head[i + 6] + 256 * head[i + 7] <= _MAX_PAYLOAD
        ):
            return True
    return False


def _score(rec: np.ndarray, output_list: Sequence[int]) -> float:
    """How well the first records fit an output list (1 = every check passes)."""
    with np.errstate(all="ignore"):
        return _score_impl(rec)


def _score_impl(rec: np.ndarray) -> float:
    names = rec.dtype.names or ()
    checks = []
    if "crlf" in names:
        checks.append(np.all(rec["crlf"] == np.array([13, 10], dtype=np.uint8), axis=1))
    if "space" in names:
        checks.append(rec["space"] == 32)
    for name in ("quaternion",):
        if name in names:
            q = rec[name].astype(np.float64)
            with np.errstate(all="ignore"):
                checks.append(np.abs(np.linalg.norm(q, axis=1) - 1.0) < 1e-3)
    for name in ("euler", "euler_ext"):
        if name in names:
            e = rec[name].astype(np.float64)
            with np.errstate(all="ignore"):
                checks.append((np.abs(e) <= 180.001).all(axis=1) & (np.abs(e[:, 1]) <= 90.001))
    if "dcm" in names:
        R = rec["dcm"].astype(np.float64).reshape(-1, 3, 3)
        with np.errstate(all="ignore"):
            checks.append(np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2)) < 1e-3)
    for name, code in (("timestamp_ms", 8), ("frame", 9)):
        if name in names:
            checks.append(counter_check(rec[name], code))
    for name in ("position", "position_ext"):
        if name in names:
            p = rec[name].astype(np.float64)
            with np.errstate(all="ignore"):
                checks.append(np.isfinite(p).all(axis=1) & (np.abs(p) < 1e4).all(axis=1))
    if not checks:
        return 0.0
    return float(np.mean([c.mean() for c in checks]))


def _single_run(b: np.ndarray) -> int | None:
    """The record size when the whole file is one run of equal records (a clean recording), else None."""
    n = b.size
    if tuple(b[:2].tolist()) not in _PRE_PAIRS:
        return None
    size = 8 + (int(b[6]) | (int(b[7]) << 8))
    if not (8 < size <= 8 + _MAX_PAYLOAD and n % size == 0):
        return None
    hdr = b.reshape(-1, size)[:, :8]
    st = hdr[:, 2]
    c = hdr[:, 3] | 32
    if (
        (hdr[:, 0] == b[0]).all()
        and (hdr[:, 1] == b[1]).all()
        and (hdr[:, 6] == b[6]).all()
        and (hdr[:, 7] == b[7]).all()
        and ((st >= 1) & (st <= 16)).all()
        and ((c >= 97) & (c <= 122)).all()
    ):
        return size
    return None


def _headers(b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Offsets that start a plausible record header (sorted), and per byte offset (n + 1): whether one
    starts there, its payload length and its preamble."""
    n = b.size
    lo, hi = b[:-1], b[1:]
    hit = np.zeros(n - 1, dtype=bool)
    for first, second in _PRE_PAIRS:
        hit |= (lo == first) & (hi == second)
    two = lo.astype(np.uint16) | (hi.astype(np.uint16) << 8)
    cand = np.flatnonzero(hit)
    cand = cand[cand + 8 <= n]
    st = b[cand + 2]
    ln = b[cand + 6].astype(np.int64) | (b[cand + 7].astype(np.int64) << 8)
    cmd = b[cand + 3]
    ok = (st >= 1) & (st <= 16) & (ln > 0) & (ln <= _MAX_PAYLOAD) & (((cmd | 32) >= 97) & ((cmd | 32) <= 122))
    cand, ln = cand[ok], ln[ok]
    valid = np.zeros(n + 1, dtype=bool)
    valid[cand] = True
    length = np.zeros(n + 1, dtype=np.int64)
    length[cand] = ln
    pre = np.zeros(n + 1, dtype=np.uint16)
    pre[cand] = two[cand]
    return cand, valid, length, pre


def _walk(b: np.ndarray) -> tuple[list[tuple[int, int, int]], list[tuple[int, int]], int | None]:
    """Find records: runs (start, count, record size), skipped byte ranges (start, length), truncated tail."""
    n = b.size
    if n < 8:
        return [], ([(0, n)] if n else []), None
    size = _single_run(b)
    if size is not None:
        return [(0, n // size, size)], [], None
    cand, valid, length, pre = _headers(b)
    runs: list[tuple[int, int, int]] = []
    skipped: list[tuple[int, int]] = []
    truncated: int | None = None
    pos = 0
    while True:
        j = int(np.searchsorted(cand, pos))
        if j >= cand.size:
            if pos < n:
                skipped.append((pos, n - pos))
            break
        nxt = int(cand[j])
        if nxt > pos:
            skipped.append((pos, nxt - pos))
        pos = nxt
        size = 8 + int(length[pos])
        if pos + size > n:
            truncated = pos
            if pos + 2 < n:
                # maybe a later valid record hides inside this "record"
                rest = cand[cand > pos]
                fits = rest[rest + 8 + length[rest] <= n]
                if fits.size:
                    skipped.append((pos, int(fits[0]) - pos))
                    truncated = None
                    pos = int(fits[0])
                    continue
            break
        m = (n - pos) // size
        idx = pos + np.arange(m, dtype=np.int64) * size
        good = valid[idx] & (length[idx] == length[pos]) & (pre[idx] == pre[pos])
        f = int(np.argmin(good)) if not good.all() else m
        if f == 1 and pos + size < n and not valid[pos + size]:
            # a lone "record" whose successor is not a header: likely a false preamble in garbage that
            # swallowed the start of a real record; resynchronise on the next preamble inside it
            inner = cand[(cand > pos) & (cand < pos + size)]
            if inner.size:
                skipped.append((pos, int(inner[0]) - pos))
                pos = int(inner[0])
                continue
        runs.append((pos, f, size))
        pos = pos + f * size
        if pos >= n:
            break
        if pos + size > n and not valid[pos]:
            # a partial record at the very end
            truncated = pos
            break
    return runs, skipped, truncated


def _output_lists(
    data: bytes, runs: list[tuple[int, int, int]], output_list: Sequence[int] | None, path
) -> dict[int, tuple[int, ...] | None]:
    """The output list of each payload size (None: not understood, its records are garbage). The dominant
    size must be understood; the given ``output_list`` must match it."""
    # group runs by record size; the dominant size must be understood, odd sizes that are not are garbage
    by_size: dict[int, int] = {}
    for _, count, size in runs:
        by_size[size - 8] = by_size.get(size - 8, 0) + count
    dominant = max(by_size, key=lambda k: by_size[k])
    lists: dict[int, tuple[int, ...] | None] = {}
    for start, count, size in sorted(runs, key=lambda r: r[2] - 8 != dominant):
        L = size - 8
        if L in lists:
            continue
        if output_list is not None:
            ol = tuple(int(c) for c in output_list)
            try:
                ps = payload_size(ol)
            except KeyError as exc:
                raise InputError(f"unknown output item code {exc}", path=path, field="output_list") from None
            lists[L] = ol if ps == L else None
            if L == dominant and ps != L:
                raise InputError(
                    f"records carry {L} payload bytes but output list {list(ol)} has {ps}",
                    path=path,
                    field="output_list",
                )
            continue
        best, best_score = None, 0.0
        for ol in COMMON_OUTPUT_LISTS:
            if payload_size(ol) != L:
                continue
            probe = np.frombuffer(data, dtype=record_dtype(ol), count=min(count, 64), offset=start)
            sc = _score(probe, ol)
            if sc > best_score + 1e-9:
                best, best_score = ol, sc
        if best is None or best_score < 0.9:
            if L == dominant:
                raise InputError(
                    f"cannot tell the output list of {L}-byte records (byte {start}); pass output_list=",
                    path=path,
                    field="output_list",
                )
            best = None
        lists[L] = best
    return lists


def _garbage(places: list[tuple[int, int]], what: str) -> Issue:
    """A ``garbage_bytes`` issue for byte ranges (start, length)."""
    tot = sum(p[1] for p in places)
    return Issue(
        "garbage_bytes", tot, "skipped", f"{tot} bytes in {len(places)} places {what}",
        [p[0] for p in places[:20]], "byte",
    )  # fmt: skip


def _decode_runs(
    data: bytes,
    runs: list[tuple[int, int, int]],
    lists: dict[int, tuple[int, ...] | None],
    issues: list[Issue],
) -> list[tuple[np.ndarray, np.ndarray, tuple[int, ...]]]:
    """Each run of understood records as (records, byte offsets, output list); the others are reported."""
    decoded: list[tuple[np.ndarray, np.ndarray, tuple[int, ...]]] = []
    odd: list[tuple[int, int]] = []
    for start, count, size in runs:
        ol = lists[size - 8]
        if ol is None:
            odd.append((start, count * size))
            continue
        rec = np.frombuffer(data, dtype=record_dtype(ol), count=count, offset=start)
        offs = start + np.arange(count, dtype=np.int64) * size
        decoded.append((rec, offs, ol))
    if odd:
        issues.append(_garbage(odd, "looked like records of an unknown size (skipped)"))
    return decoded


def parse_binary(
    data: bytes,
    *,
    path=None,
    output_list: Sequence[int] | None = None,
    device: str | None = None,
    trigger_item: int | None = None,
) -> RawFile:
    """Decode a binary LIBERTY-family stream.

    Parameters
    ----------
    data : bytes
        The file content.
    path : path-like, optional
        For messages.
    output_list : sequence of int, optional
        The item codes of the ``O`` command in force; inferred per record length when omitted.
    device : str, optional
        Overrides the device named by the preamble.
    trigger_item : int, optional
        The output item wired to the gun's trigger (a recording's header says; e.g. 10, the stylus flag):
        read into ``RawStream.trigger``.

    Returns
    -------
    RawFile
        Streams per station; locations are byte offsets.
    """
    b = np.frombuffer(data, dtype=np.uint8)
    runs, skipped, truncated = _walk(b)
    issues: list[Issue] = []
    if not runs:
        raise InputError(
            "no LIBERTY/PATRIOT/LATUS binary record found: not a recording", path=path, line=None
        )
    first = runs[0][0]
    dev = device or PREAMBLES.get(bytes(b[first : first + 2]), "unknown")
    if skipped:
        issues.append(_garbage(skipped, "were not records (resynchronised on the preamble)"))
    if truncated is not None:
        issues.append(
            Issue("truncated_record", 1, "skipped", "the last record is truncated", [truncated], "byte")
        )

    lists = _output_lists(data, runs, output_list, path)
    decoded = _decode_runs(data, runs, lists, issues)
    if not decoded:
        raise InputError("no complete binary record found: not a recording", path=path)

    # per-record columns
    with np.errstate(invalid="ignore", over="ignore"):
        return _columns(decoded, issues, path, dev, trigger_item)


def _record_columns(rec: np.ndarray, offs: np.ndarray, trig_name: str | None) -> dict[str, np.ndarray]:
    """One run's records as columns: station, err, pos, q, ms (NaN if none), frame (-1 if none), where,
    bad (broken end-of-record bytes), trig."""
    names = rec.dtype.names
    assert names is not None  # a structured record dtype
    k = rec.shape[0]
    pos_name = "position" if "position" in names else "position_ext" if "position_ext" in names else None
    pos = rec[pos_name].astype(np.float64) if pos_name else np.full((k, 3), np.nan)
    if "quaternion" in names:
        q = orientation_to_quat("quaternion", rec["quaternion"].astype(np.float64))
    elif "euler" in names or "euler_ext" in names:
        q = orientation_to_quat("euler", rec["euler" if "euler" in names else "euler_ext"].astype(np.float64))
    elif "dcm" in names:
        q = orientation_to_quat("dcm", rec["dcm"].astype(np.float64))
    else:
        q = np.full((k, 4), np.nan)
    bad = np.zeros(k, dtype=bool)
    if "crlf" in names:
        bad |= ~np.all(rec["crlf"] == np.array([13, 10], dtype=np.uint8), axis=1)
    if "space" in names:
        bad |= rec["space"] != 32
    return {
        "station": rec["station"].astype(np.int64),
        "err": rec["err"].astype(np.uint8),
        "pos": pos,
        "q": q,
        "ms": rec["timestamp_ms"].astype(np.float64) if "timestamp_ms" in names else np.full(k, np.nan),
        "frame": rec["frame"].astype(np.int64) if "frame" in names else np.full(k, -1, dtype=np.int64),
        "where": offs,
        "bad": bad,
        "trig": rec[trig_name].reshape(k, -1)[:, 0] != 0 if trig_name in names else np.zeros(k, dtype=bool),
    }


def _columns(decoded, issues: list[Issue], path, dev: str, trigger_item: int | None = None) -> RawFile:
    trig_name = ITEMS[trigger_item][0] if trigger_item is not None else None
    parts = [_record_columns(rec, offs, trig_name) for rec, offs, _ol in decoded]
    cols = {key: [p[key] for p in parts] for key in parts[0]}
    station = np.concatenate(cols["station"])
    err = np.concatenate(cols["err"])
    pos = np.concatenate(cols["pos"])
    q = np.concatenate(cols["q"])
    ms = np.concatenate(cols["ms"])
    frame = np.concatenate(cols["frame"])
    where = np.concatenate(cols["where"])
    bad = np.concatenate(cols["bad"])
    trig = np.concatenate(cols["trig"]) if trig_name else None
    if bad.any():
        issues.append(
            Issue(
                "bad_line",
                int(bad.sum()),
                "removed",
                f"{int(bad.sum())} records with broken end-of-record bytes removed",
                [int(w) for w in where[bad][:20]],
                "byte",
            )
        )
    has_ms = bool(np.isfinite(ms).all())
    has_frame = bool((frame >= 0).all())
    streams = []
    for s in np.unique(station):
        sel = (station == s) & ~bad
        if not sel.any():
            continue
        streams.append(
            RawStream(
                sensor=int(s),
                position=pos[sel],
                quaternion=q[sel],
                error_code=err[sel],
                where=where[sel],
                frame=frame[sel] if has_frame else None,
                device_ms=ms[sel] if has_ms else None,
                trigger=None if trig is None else trig[sel],
            )
        )
    return RawFile(
        path=None if path is None else str(path),
        format="liberty-binary",
        device=dev,
        where_unit="byte",
        streams=streams,
        issues=issues,
        first_bad=None,
    )

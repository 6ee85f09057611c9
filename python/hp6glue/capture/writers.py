"""Writers of LIBERTY recordings (binary, ASCII, FieldTrip CSV, corpus CSV) from per-frame tracker data.

Used by the demonstration simulator and the benchmarks; each writer is the exact inverse of its reader
(positions and orientations are rounded to float32 first, as the device does, and text keeps 9
significant digits, so a round trip is exact). Files are written atomically.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import frames
from ..io import atomic_write
from .ascii import ASCII_TOKENS
from .binary import record_dtype
from .raw import UNIT_SCALE

__all__ = [
    "TrackerFrames",
    "bursty_host_time",
    "write_ascii",
    "write_binary",
    "write_corpus_csv",
    "write_fieldtrip_csv",
]


@dataclass
class TrackerFrames:
    """What a tracker reported, frame by frame, for every sensor.

    Attributes
    ----------
    frame : (F,) int64
        Device frame counter of each reported frame (holes are dropouts).
    sensors : tuple of int
        Station numbers, in the order of the first axis below.
    position : (S, F, 3) float64, metres, source frame
    quaternion : (S, F, 4) float64, ``(w, x, y, z)``
    error_code : (S, F) uint8
    repeat : (F,) int64
        Extra exact copies of the frame's records the host wrote (duplicate rows).
    rate_hz : float
    host_time : (F,) float64, optional
        Host time (s) of each frame, bursty, used by the corpus layout.
    """

    frame: NDArray[np.int64]
    sensors: tuple[int, ...]
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    error_code: NDArray[np.uint8]
    repeat: NDArray[np.int64]
    rate_hz: float
    host_time: NDArray[np.float64] | None = None

    @property
    def device_ms(self) -> NDArray[np.int64]:
        """Device timestamp in ms (uint32 in the LIBERTY)."""
        return np.rint(self.frame * 1000.0 / self.rate_hz).astype(np.int64)


def _rows(tf: TrackerFrames) -> NDArray[np.int64]:
    """Frame index of every written frame, repeats included (frame-major order)."""
    return np.repeat(np.arange(tf.frame.size), 1 + tf.repeat)


def bursty_host_time(
    t: NDArray[np.float64],
    *,
    period: float = 1 / 3,
    row_spacing: float = 3e-5,
    start: float = 1.7e9,
    seed: int = 0,
) -> NDArray[np.float64]:
    """Host timestamps written in bursts, as in the corpus: the samples of each ``period`` are written
    together just after it ends, ``row_spacing`` apart (with a little jitter)."""
    rng = np.random.default_rng(seed)
    b = np.floor(t / period)
    first = np.concatenate([[True], b[1:] != b[:-1]])
    start_idx = np.maximum.accumulate(np.where(first, np.arange(t.size), 0))
    within = np.arange(t.size) - start_idx
    jitter = rng.uniform(0.0, 0.3, t.size) * row_spacing
    return start + (b + 1) * period + 0.002 + within * row_spacing + jitter


def _f32(a: NDArray[np.float64]) -> NDArray[np.float32]:
    return np.asarray(a, dtype=np.float32)


def _euler(q: NDArray[np.float64]) -> NDArray[np.float64]:
    shp = q.shape[:-1]
    return frames.matrix_to_polhemus(frames.quat_to_matrix(q.reshape(-1, 4))).reshape(*shp, 3)


def _dcm(q: NDArray[np.float64]) -> NDArray[np.float64]:
    shp = q.shape[:-1]
    R = frames.quat_to_matrix(q.reshape(-1, 4))
    return R.transpose(0, 2, 1).reshape(*shp, 9)  # the sensor axes (columns of R) one after the other


def binary_bytes(
    tf: TrackerFrames,
    *,
    output_list: Sequence[int] = (8, 9, 2, 7, 1),
    units: str = "in",
    preamble: bytes = b"LY",
) -> bytes:
    """The binary stream as bytes (records frame-major, sensors within a frame)."""
    dt = record_dtype(output_list)
    rows = _rows(tf)
    S = len(tf.sensors)
    n = rows.size * S
    rec = np.zeros(n, dtype=dt)
    fi = np.repeat(rows, S)
    si = np.tile(np.arange(S), rows.size)
    rec["pre"] = int.from_bytes(preamble, "little")
    rec["station"] = np.asarray(tf.sensors, dtype=np.uint8)[si]
    rec["cmd"] = ord("C")
    rec["err"] = tf.error_code[si, fi]
    rec["length"] = dt.itemsize - 8
    pos = tf.position[si, fi] / UNIT_SCALE[units]
    q = tf.quaternion[si, fi]
    for name in dt.names or ():
        if name in ("position", "position_ext"):
            rec[name] = _f32(pos)
        elif name == "quaternion":
            rec[name] = _f32(q)
        elif name in ("euler", "euler_ext"):
            rec[name] = _f32(_euler(q))
        elif name == "dcm":
            rec[name] = _f32(_dcm(q))
        elif name == "timestamp_ms":
            rec[name] = tf.device_ms[fi].astype(np.uint32)
        elif name == "frame":
            rec[name] = tf.frame[fi].astype(np.uint32)
        elif name == "crlf":
            rec[name] = np.array([13, 10], dtype=np.uint8)
        elif name == "space":
            rec[name] = 32
    return rec.tobytes()


def write_binary(path: str | os.PathLike[str], tf: TrackerFrames, **kw) -> None:
    """Write a LIBERTY binary stream (see :func:`binary_bytes` for the options)."""
    data = binary_bytes(tf, **kw)
    with atomic_write(path, "wb") as f:
        f.write(data)


def _fmt_table(values: NDArray[np.float64], fmts: list[str], sep: str) -> str:
    """Format a numeric table fast: one ``%`` format per column, rows joined by newlines."""
    line = sep.join(fmts)
    buf = io.StringIO()
    np.savetxt(buf, values, fmt=line, delimiter="", newline="\n")
    return buf.getvalue()


def write_ascii(
    path: str | os.PathLike[str],
    tf: TrackerFrames,
    *,
    output_list: Sequence[int] = (3, 7, 9, 1),
    units: str = "in",
) -> None:
    """Write LIBERTY ASCII records (``01`` station, error character, then the items; 9 significant digits)."""
    rows = _rows(tf)
    S = len(tf.sensors)
    fi = np.repeat(rows, S)
    si = np.tile(np.arange(S), rows.size)
    cols: list[NDArray[np.float64]] = []
    fmts: list[str] = []
    pos = _f32(tf.position[si, fi] / UNIT_SCALE[units]).astype(np.float64)
    q = tf.quaternion[si, fi]
    for code in output_list:
        k = ASCII_TOKENS[code]
        if code in (2, 3):
            cols.append(pos)
        elif code in (4, 5):
            cols.append(_f32(_euler(q)).astype(np.float64))
        elif code == 6:
            cols.append(_f32(_dcm(q)).astype(np.float64))
        elif code == 7:
            cols.append(_f32(q).astype(np.float64))
        elif code == 8:
            cols.append(tf.device_ms[fi][:, None].astype(np.float64))
        elif code == 9:
            cols.append(tf.frame[fi][:, None].astype(np.float64))
        elif k:
            cols.append(np.zeros((fi.size, k)))
        if k:
            fmts += ["%d" if code >= 8 else "%.8e"] * k
    body = _fmt_table(np.hstack(cols), fmts, " ") if cols else ""
    err = tf.error_code[si, fi]
    heads = np.char.add(
        np.char.mod("%02d", np.asarray(tf.sensors)[si]),
        np.where(err == 0, " ", np.array([chr(c) for c in range(256)])[err]),
    )
    lines = body.splitlines()
    text = "\r\n".join(f"{h} {b}" for h, b in zip(heads.tolist(), lines, strict=True)) + "\r\n"
    with atomic_write(path, "w", newline="") as f:
        f.write(text)


def write_fieldtrip_csv(
    path: str | os.PathLike[str],
    tf: TrackerFrames,
    *,
    units: str = "cm",
    orientation: str = "euler",
    declare_units: bool = True,
) -> None:
    """Write the FieldTrip layout: one row per sensor per sample, device timestamp in ms.

    ``orientation`` is ``euler`` (azimuth, elevation, roll in degrees) or ``quaternion``; with
    ``declare_units`` a ``# units:`` comment line precedes the header.
    """
    rows = _rows(tf)
    S = len(tf.sensors)
    fi = np.repeat(rows, S)
    si = np.tile(np.arange(S), rows.size)
    pos = _f32(tf.position[si, fi] / UNIT_SCALE[units]).astype(np.float64)
    q = tf.quaternion[si, fi]
    if orientation == "euler":
        ori = _f32(_euler(q)).astype(np.float64)
        onames = ["orientation_azimuth", "orientation_elevation", "orientation_roll"]
    elif orientation == "quaternion":
        ori = _f32(q).astype(np.float64)
        onames = ["orientation_w", "orientation_x", "orientation_y", "orientation_z"]
    else:
        raise ValueError(f"orientation must be 'euler' or 'quaternion', got {orientation!r}")
    table = np.column_stack(
        [np.asarray(tf.sensors)[si], tf.frame[fi], tf.device_ms[fi], pos, ori, tf.error_code[si, fi]]
    )
    fmts = ["%d", "%d", "%d"] + ["%.9g"] * (3 + ori.shape[1]) + ["%d"]
    header = ",".join(
        ["sensor", "sample", "timestamp", "position_x", "position_y", "position_z", *onames, "error"]
    )
    pre = f"# units: {units}\n" if declare_units else ""
    with atomic_write(path, "w", newline="") as f:
        f.write(pre + header + "\n" + _fmt_table(table, fmts, ","))


def write_corpus_csv(path: str | os.PathLike[str], tf: TrackerFrames, *, units: str = "in") -> None:
    """Write the corpus layout (``Time,w1,x1,y1,z1,...,loc1_x,...``) as its recording software does.

    For every frame the host writes one row per sensor, updating one more sensor in each (so a row mixes
    this frame's and the previous frame's values), then the frame's ``repeat`` exact copies; ``Time`` is
    the bursty host time (``tf.host_time`` or :func:`bursty_host_time`).
    """
    F = tf.frame.size
    S = len(tf.sensors)
    pos = _f32(tf.position / UNIT_SCALE[units]).astype(np.float64)  # (S, F, 3)
    q = _f32(tf.quaternion).astype(np.float64)
    n_per = S + tf.repeat  # rows per frame
    frame_of_row = np.repeat(np.arange(F), n_per)
    start = np.concatenate([[0], np.cumsum(n_per)[:-1]])
    j = np.arange(frame_of_row.size) - start[frame_of_row]  # row index within the frame
    cols_q, cols_p = [], []
    for s in range(S):
        # sensor s shows this frame from row s on, else the previous frame
        src = np.where(j >= s, frame_of_row, np.maximum(frame_of_row - 1, 0))
        cols_q.append(q[s, src])
        cols_p.append(pos[s, src])
    t_dev = tf.frame / tf.rate_hz
    host = tf.host_time if tf.host_time is not None else bursty_host_time(t_dev)
    host_rows = host[frame_of_row] + j * 2e-5
    table = np.column_stack([host_rows, *cols_q, *cols_p])
    names = (
        ["Time"]
        + [f"{c}{sid}" for sid in tf.sensors for c in "wxyz"]
        + [f"loc{sid}_{c}" for sid in tf.sensors for c in "xyz"]
    )
    fmts = ["%.7f"] + ["%.9g"] * (7 * S)
    with atomic_write(path, "w", newline="") as f:
        f.write(",".join(names) + "\n" + _fmt_table(table, fmts, ","))

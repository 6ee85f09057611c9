"""Capture speed: 10 minutes of 2 sensors at 240 Hz (288k records) read from each format, on one core.

Run: tools/dev.sh bench capture   (or .venv/bin/python benchmarks/bench_capture.py)
Targets (issue 5): binary < 0.5 s, CSV < 1.5 s. Prints the best of 3 runs per format (5 for the CSVs).
For the CSV files the peer runs in the same run on the same file, best of 5 as well, alternating with
hp6glue's reads: ``pandas.read_csv`` plus the project's own Euler / quaternion conversion to matrices
(issue 19: hp6glue's whole read, cleaning included, within 2x).
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hp6glue import frames  # noqa: E402
from hp6glue.capture import read_recording  # noqa: E402
from hp6glue.capture.writers import (  # noqa: E402
    TrackerFrames,
    write_ascii,
    write_binary,
    write_corpus_csv,
    write_fieldtrip_csv,
)


def tracker_frames(minutes: float = 10.0, rate: float = 240.0, seed: int = 0) -> TrackerFrames:
    """Two sensors moving smoothly, with 1 % repeated frames and a few dropouts (like a real session)."""
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * rate)
    t = np.arange(n) / rate
    p = np.stack(
        [
            np.column_stack(
                [0.5 + 0.1 * np.sin(0.3 * t + k), 0.1 * np.cos(0.2 * t + k), 0.2 + 0.01 * k + 0.0 * t]
            )
            for k in range(2)
        ]
    )
    rv = np.stack(
        [
            np.column_stack([0.5 * np.sin(0.1 * t + k), 0.3 * np.cos(0.07 * t), 0.2 * np.ones(n)])
            for k in range(2)
        ]
    )
    q = frames.rotvec_to_quat(rv.reshape(-1, 3)).reshape(2, n, 4)
    keep = rng.random(n) > 0.001
    keep[0] = True
    kf = np.flatnonzero(keep)
    rep = (rng.random(kf.size) < 0.01).astype(np.int64)
    n_rec = 2 * int((1 + rep).sum())
    tf = TrackerFrames(
        kf.astype(np.int64), (1, 2), p[:, kf], q[:, kf], np.zeros((2, kf.size), np.uint8), rep, rate
    )
    tf.n_records = n_rec  # type: ignore[attr-defined]
    return tf


def best_of(fn, k: int = 3) -> tuple[float, float]:
    """Best wall time and best CPU time (s) of k runs (CPU time is less disturbed by a busy machine)."""
    wall, cpu = [], []
    for _ in range(k):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def pandas_peer(path: Path) -> None:
    """The peer: pandas' CSV reader and the orientation columns converted to rotation matrices."""
    import pandas as pd

    df = pd.read_csv(path, comment="#")
    if "orientation_azimuth" in df:
        frames.polhemus_to_matrix(
            df[["orientation_azimuth", "orientation_elevation", "orientation_roll"]].to_numpy()
        )
    else:
        for k in (1, 2):
            frames.quat_to_matrix(df[[f"w{k}", f"x{k}", f"y{k}", f"z{k}"]].to_numpy())


def main() -> None:
    tf = tracker_frames()
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall times inflate on a busy machine)"
    )
    print(
        f"capture benchmark: {tf.n_records} records (2 sensors, 10 min at 240 Hz, 1 % repeats, 0.1 % dropouts), "
        f"one core"
    )
    with tempfile.TemporaryDirectory() as d:
        files = {
            "binary (LY, O*,8,9,2,7,1)": (Path(d) / "r.bin", lambda p: write_binary(p, tf)),
            "CSV FieldTrip (Euler)": (Path(d) / "r.csv", lambda p: write_fieldtrip_csv(p, tf)),
            "CSV corpus layout": (Path(d) / "r.corpus.csv", lambda p: write_corpus_csv(p, tf)),
            "LIBERTY ASCII": (Path(d) / "r.txt", lambda p: write_ascii(p, tf)),
        }
        for name, (path, write) in files.items():
            write(path)
            size = path.stat().st_size / 1e6
            demos = read_recording(path)
            n = sum(x.n for x in demos)
            if path.suffix == ".csv":
                # alternate ours and the peer's, so that a change of load hits both alike
                pairs = [
                    (
                        best_of(lambda path=path: read_recording(path), 1),
                        best_of(lambda path=path: pandas_peer(path), 1),
                    )
                    for _ in range(5)
                ]
                sec, cpu = min(p[0][0] for p in pairs), min(p[0][1] for p in pairs)
                peer = min(p[1][1] for p in pairs)
            else:
                sec, cpu = best_of(lambda path=path: read_recording(path))
            print(
                f"  {name:28s} {size:7.1f} MB  wall {sec:6.3f} s  cpu {cpu:6.3f} s  ({n} samples out, "
                f"{tf.n_records / cpu / 1e6:.2f} M records/s by cpu)"
            )
            if path.suffix == ".csv":
                print(
                    f"  {'  peer: pandas.read_csv + conversion':28s} {'':7s}     cpu {peer:6.3f} s  "
                    f"(hp6glue / peer = {cpu / peer:.2f})"
                )


if __name__ == "__main__":
    main()

"""Speed of the INFORM writer and parser: build, write (rules + Jinja2 templates) and parse jobs of
increasing size; also a 20000-point program split into parts. Prints one line per size.

Run: tools/dev.sh bench inform   (or .venv/bin/python benchmarks/bench_inform.py)
"""

from __future__ import annotations

import time
from datetime import datetime

import numpy as np

from hp6glue.inform import Dout, IoEvent, job_from_program, parse_job, write_job, write_program


def make(n: int):
    t = np.linspace(0.0, 2 * np.pi, n)
    values = np.column_stack(
        [
            800 + 200 * np.cos(t),
            300 * np.sin(t),
            np.full(n, 400.0),
            np.full(n, 180.0),
            np.zeros(n),
            np.rad2deg(t),
        ]
    )
    return job_from_program(
        "BENCH",
        values,
        rconf=[1, 0, 0, 0, 0, 0],
        moves="MOVL",
        tcp_speed_m_s=0.08,
        v_unit="mm/s",
        pl=2,
        events=[IoEvent(1, Dout(1, True)), IoEvent(n, Dout(1, False))],
        date=datetime(2025, 1, 1),
    )


def best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    print("points  build_ms  write_ms  parse_ms  write_us/pt  parse_us/pt  bytes")
    for n in (100, 1000, 2000):
        job = make(n)
        text = write_job(job, max_points=n)
        tb = best(lambda n=n: make(n))
        tw = best(lambda job=job, n=n: write_job(job, max_points=n))
        tp = best(lambda text=text: parse_job(text))
        print(
            f"{n:6d}  {tb * 1e3:8.1f}  {tw * 1e3:8.1f}  {tp * 1e3:8.1f}  {tw / n * 1e6:11.1f}  "
            f"{tp / n * 1e6:11.1f}  {len(text)}"
        )
    big = make(20000)
    t = best(lambda: write_program(big, max_points=2000), repeat=3)
    parts = write_program(big, max_points=2000)
    print(f"split 20000 points into {len(parts) - 1} parts + main: {t * 1e3:.0f} ms")


if __name__ == "__main__":
    main()

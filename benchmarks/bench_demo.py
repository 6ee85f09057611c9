"""Wall time of ``hp6glue demo`` per stage (process start excluded): python benchmarks/bench_demo.py [--runs N]."""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hp6glue.pipeline import DEMO_STAGES, Progress, run_demo


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    totals = []
    per_stage: dict[str, list[float]] = {}
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            progress = Progress(DEMO_STAGES, enabled=False)
            t0 = time.perf_counter()
            outcome = run_demo(Path(tmp) / "demo", progress)
            totals.append(time.perf_counter() - t0)
            for k, v in progress.timings.items():
                per_stage.setdefault(k, []).append(v)
            print(
                f"run {i + 1}: {totals[-1]:.2f} s, ok={outcome.ok}, {outcome.facts.get('waypoints')} waypoints"
            )
    print(f"demo total: best {min(totals):.2f} s, median {sorted(totals)[len(totals) // 2]:.2f} s")
    for k, v in per_stage.items():
        print(f"  {k:<16} best {min(v):.3f} s")


if __name__ == "__main__":
    main()

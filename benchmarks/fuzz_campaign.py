"""The long fuzz campaign: N deterministic mutations per reader (default 10,000) and per CLI command (default
1,000), read one after another by a forked worker process with a 2 GB address-space cap and a 5 s CPU-time
alarm per input (tests/fuzz/fuzz_isolate.py, Worker); an input that crashes or hangs the worker is counted
and the worker replaced. Every failing input is kept under tests/fuzz/regressions/ (the test suite replays
them).

Run: .venv/bin/python benchmarks/fuzz_campaign.py [--inputs N] [--cli-inputs M] [--targets a,b]
     [--start K] [--seconds S] [--progress FILE]
The targets take turns (``--batch`` inputs each), so a run stopped by ``--seconds`` has given every target
its share. Prints one row per target as a Markdown table for docs/robustness.md (inputs, ok, InputError,
untyped, crashes, hangs, memory, inputs over 5 s of wall time, slowest wall time, CPU time, peak RSS);
``--progress`` rewrites a JSON file of the counts after every turn. Exit 1 when anything failed.
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fuzz"))
from fuzz_isolate import FAILURES, Worker, save_regression  # noqa: E402
from fuzz_mutate import mutate  # noqa: E402
from fuzz_targets import ALL_TARGETS as TARGETS  # noqa: E402
from fuzz_targets import CLI_TARGETS, warm_up  # noqa: E402

#: Inputs a worker reads before it is replaced (its heap and caches start afresh).
RECYCLE = 2000


class Tally:
    """The counts of one target."""

    def __init__(self, name: str, goal: int) -> None:
        self.name, self.goal = name, goal
        self.counts: Counter = Counter()
        self.done = 0
        self.slowest = self.cpu = self.wall = 0.0
        self.over_5s_wall = 0
        self.starved = 0  # past the wall watchdog, then read alone within it (load, not a hang)
        self.failures: list[str] = []

    def add(self, kind: str, seconds: float, cpu: float) -> None:
        self.counts[kind] += 1
        self.done += 1
        self.slowest = max(self.slowest, seconds)
        self.wall += seconds
        self.cpu += cpu
        self.over_5s_wall += seconds > 5.0

    def row(self, rss: float) -> str:
        c = self.counts
        return (
            f"| {self.name} | {self.done} | {c['ok']} | {c['input_error']} | {c['untyped']} | {c['crash']} | "
            f"{c['hang']} | {c['memory']} | {self.over_5s_wall} | {self.slowest:.2f} | {self.cpu:.0f} | {rss:.0f} |"
        )


def run_turn(worker: Worker, tally: Tally, seeds: list[bytes], first: int, count: int) -> int:
    """``count`` inputs of one target from mutation number ``first``; returns the failures."""
    bad = 0
    for i in range(first, first + count):
        data = mutate(seeds[i % len(seeds)], rng_seed=i)
        out = worker.run(tally.name, data)
        if out.kind == "hang" and "wall" in out.detail:
            # the wall watchdog, not the CPU alarm: a loaded machine can starve a nice-19 worker for a
            # minute; the input counts as a hang only if it hangs again alone with five times the time
            again = Worker(worker.targets, memory_limit=worker.memory_limit, cpu_limit=worker.cpu_limit,
                           wall_limit=5 * worker.wall_limit)  # fmt: skip
            out = again.run(tally.name, data)
            again.recycle()
            tally.starved += out.kind != "hang"
        tally.add(out.kind, out.seconds, out.cpu)
        if out.kind in FAILURES:
            bad += 1
            path = save_regression(TARGETS[tally.name], data)
            tally.failures.append(f"{out.kind} {out.detail[:200]} -> {path.name}")
            print(
                f"  {tally.name} #{i}: {out.kind} {out.detail[:200]} -> {path}", file=sys.stderr, flush=True
            )
            worker.recycle()
        elif worker.inputs >= RECYCLE:
            worker.recycle()
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=10_000, help="mutations per reader (default 10,000)")
    ap.add_argument("--cli-inputs", type=int, default=1_000, help="mutations per CLI command (default 1,000)")
    ap.add_argument("--targets", help="comma-separated targets (default: all)")
    ap.add_argument("--start", type=int, default=1_000_000, help="first mutation seed (default 1,000,000)")
    ap.add_argument("--batch", type=int, default=50, help="inputs of one target per turn")
    ap.add_argument("--seconds", type=float, default=float("inf"), help="stop after this much wall time")
    ap.add_argument("--cpu-limit", type=float, default=5.0, help="CPU seconds per input (the hang alarm)")
    ap.add_argument("--wall-limit", type=float, default=60.0, help="wall seconds per input (watchdog)")
    ap.add_argument("--memory-gb", type=float, default=2.0)
    ap.add_argument("--progress", type=Path, help="JSON file of the counts, rewritten after every turn")
    args = ap.parse_args()
    names = args.targets.split(",") if args.targets else sorted(TARGETS)
    warm_up()
    worker = Worker(
        {n: TARGETS[n] for n in names}, memory_limit=int(args.memory_gb * (1 << 30)),
        cpu_limit=args.cpu_limit, wall_limit=args.wall_limit,
    )  # fmt: skip
    tallies = {n: Tally(n, args.cli_inputs if n in CLI_TARGETS else args.inputs) for n in names}
    seeds = {n: TARGETS[n].seeds() for n in names}
    t_all, c_all = time.perf_counter(), os.times()
    bad = 0
    while time.perf_counter() - t_all < args.seconds:
        todo = [t for t in tallies.values() if t.done < t.goal]
        if not todo:
            break
        for t in todo:
            if time.perf_counter() - t_all >= args.seconds:
                break
            n = min(args.batch, t.goal - t.done)
            bad += run_turn(worker, t, seeds[t.name], args.start + t.done, n)
        if args.progress:
            state = {
                t.name: {"inputs": t.done, **t.counts, "over_5s_wall": t.over_5s_wall, "starved": t.starved, "slowest_s": t.slowest,
                         "failures": t.failures}
                for t in tallies.values()
            }  # fmt: skip
            state["_elapsed_s"] = time.perf_counter() - t_all  # type: ignore[assignment]
            args.progress.write_text(json.dumps(state, indent=1))
        print(f"  {time.perf_counter() - t_all:.0f} s: " + ", ".join(f"{t.name} {t.done}" for t in todo),
              file=sys.stderr, flush=True)  # fmt: skip
    worker.recycle()
    c_end = os.times()
    cpu_all = sum(c_end[:4]) - sum(c_all[:4])
    print(
        "| target | inputs | ok | InputError | untyped | crashes | hangs (> 5 s CPU) | memory | > 5 s wall | "
        "slowest wall (s) | CPU (s) | peak RSS (MB) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for t in tallies.values():
        print(t.row(worker.max_rss_mb))
    total = sum(t.done for t in tallies.values())
    print(
        f"\n{len(names)} targets, {total} inputs, {time.perf_counter() - t_all:.0f} s wall, {cpu_all:.0f} s CPU, "
        f"{bad} failing inputs",
        flush=True,
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Run fuzz inputs in forked child processes with an address-space cap and a watchdog, and classify
the outcome: ok, input_error (both fine), untyped (any other exception), crash (a signal), hang (over the
watchdog) or memory (MemoryError under the cap).

- :func:`run_isolated`: one input in a fresh forked child (the short run of the test suite,
  tests/fuzz/test_fuzz_short.py, and the regression files).
- :class:`Worker`: one forked child that reads many inputs, each under a CPU-time alarm, and is replaced
  when an input crashes it, hangs it or exhausts its memory (the long campaign,
  benchmarks/fuzz_campaign.py: no fork and no temporary folder per input).

The parent imports everything once before forking, so no child pays for Python's start-up.
"""

from __future__ import annotations

import faulthandler
import hashlib
import os
import pickle
import resource
import select
import shutil
import signal
import struct
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from fuzz_targets import Target, run_target

__all__ = ["FAILURES", "Outcome", "REGRESSIONS", "Worker", "run_isolated", "save_regression"]

#: Outcome kinds that are failures of the reader.
FAILURES = ("untyped", "crash", "hang", "memory")
#: Where every failing input ever found is kept (one folder per target), replayed by the test suite.
REGRESSIONS = Path(__file__).resolve().parent / "regressions"


@dataclass(frozen=True)
class Outcome:
    kind: str  # ok, input_error, untyped, crash, hang, memory
    detail: str
    seconds: float
    max_rss_mb: float  # peak resident set of the child (includes what it shares with the parent)
    cpu: float = 0.0  # CPU seconds of the input (Worker: its own and its children's, e.g. assimp's)


def _classified(target: Target, data: bytes, workdir: Path) -> str:
    """``run_target``'s answer, or "memory ..." / "untyped <type> at <file:line>: <message>"."""
    try:
        return run_target(target, data, workdir)
    except MemoryError:
        return "memory MemoryError"
    except Exception as exc:
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" at {Path(frame.filename).name}:{frame.lineno}" if frame else ""
        return f"untyped {type(exc).__name__}{where}: {str(exc)[:300]}"


def _child(target: Target, data: bytes, workdir: Path, memory_limit: int, timeout: float, w: int) -> None:
    try:
        resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        signal.alarm(int(timeout) + 5)  # a backstop; the parent's watchdog kills first
        msg = _classified(target, data, workdir)
    except BaseException as exc:  # SystemExit, KeyboardInterrupt from a reader: a failure too
        msg = f"untyped {type(exc).__name__}: {str(exc)[:300]}"
    try:
        os.write(w, msg.encode("utf-8", "replace")[:4000])
    finally:
        os._exit(0)


def run_isolated(
    target: Target, data: bytes, *, memory_limit: int = 2 << 30, timeout: float = 5.0
) -> Outcome:
    """Run one input in a forked child with ``memory_limit`` bytes of address space and ``timeout`` s."""
    with tempfile.TemporaryDirectory(prefix=f"fuzz-{target.name}-") as tmp:
        r, w = os.pipe()
        t0 = time.perf_counter()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            os.close(r)
            _child(target, data, Path(tmp), memory_limit, timeout, w)
        os.close(w)
        ready, _, _ = select.select([r], [], [], timeout)
        chunks = []
        if ready:
            while chunk := os.read(r, 4096):
                chunks.append(chunk)
        hung = not ready
        if hung:
            os.kill(pid, signal.SIGKILL)
        _, status, usage = os.wait4(pid, 0)
        os.close(r)
        seconds = time.perf_counter() - t0
    rss = usage.ru_maxrss / 1024.0
    if hung:
        return Outcome("hang", f"no result after {timeout:g} s", seconds, rss)
    if os.WIFSIGNALED(status):
        return Outcome("crash", signal.Signals(os.WTERMSIG(status)).name, seconds, rss)
    msg = b"".join(chunks).decode("utf-8", "replace")
    kind, _, detail = msg.partition(" ")
    if kind not in ("ok", "input_error", "untyped", "memory"):
        return Outcome("crash", f"child exited without a result ({msg[:100]!r})", seconds, rss)
    return Outcome(kind, detail, seconds, rss)


def save_regression(target: Target, data: bytes) -> Path:
    """Keep a failing input as ``regressions/<target>/<sha1>.<suffix>``."""
    folder = REGRESSIONS / target.name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{hashlib.sha1(data).hexdigest()[:16]}{target.suffix}"
    path.write_bytes(data)
    return path


# ---- a worker that reads many inputs ----------------------------------------------------------------


def _send(fd: int, obj: object) -> None:
    blob = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    os.write(fd, struct.pack("<Q", len(blob)))
    view = memoryview(blob)
    while view:
        view = view[os.write(fd, view) :]


def _recv_exact(fd: int, n: int) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(1 << 20, n - got))
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _recv(fd: int) -> object | None:
    head = _recv_exact(fd, 8)
    if head is None:
        return None
    blob = _recv_exact(fd, struct.unpack("<Q", head)[0])
    return None if blob is None else pickle.loads(blob)


class Worker:
    """A forked child with ``memory_limit`` bytes of address space that reads inputs one after another.

    Each input runs under a CPU-time alarm of ``cpu_limit`` s (``ITIMER_PROF``, whose default action ends
    the process: it stops C code too) and the parent's wall-clock watchdog of ``wall_limit`` s (a reader
    blocked without using CPU). An input that ends the worker (a signal, either limit) is reported, and
    the next input gets a new worker. Wall time on a shared machine stretches with the load; CPU time
    does not, so the CPU alarm is the hang criterion and the wall time of every input is reported.
    """

    def __init__(
        self, targets: dict[str, Target], *, memory_limit: int = 2 << 30, cpu_limit: float = 5.0,
        wall_limit: float = 60.0,
    ) -> None:  # fmt: skip
        self.targets, self.memory_limit = targets, memory_limit
        self.cpu_limit, self.wall_limit = cpu_limit, wall_limit
        self.pid = 0
        self.inputs = 0  # inputs read by the current child
        self.max_rss_mb = 0.0  # peak resident set of every child so far

    def _start(self) -> None:
        req_r, req_w = os.pipe()
        res_r, res_w = os.pipe()
        # the child's folder is made and removed by the parent, so a child that is killed leaves none
        self._root = Path(tempfile.mkdtemp(prefix="fuzz-worker-"))
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            os.close(req_w)
            os.close(res_r)
            self._serve(req_r, res_w)
        os.close(req_r)
        os.close(res_w)
        self.pid, self._w, self._r, self.inputs = pid, req_w, res_r, 0

    def _serve(self, r: int, w: int) -> None:  # pragma: no cover - the child
        try:
            faulthandler.disable()  # a crash is the parent's to report, without the child's traceback
            resource.setrlimit(resource.RLIMIT_AS, (self.memory_limit, self.memory_limit))
            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
            signal.signal(signal.SIGPROF, signal.SIG_DFL)  # the alarm ends the process
            while (req := _recv(r)) is not None:
                name, data = req
                workdir = self._root / "in"
                workdir.mkdir()
                t0, c0 = time.perf_counter(), sum(os.times()[:4])
                signal.setitimer(signal.ITIMER_PROF, self.cpu_limit)
                msg = _classified(self.targets[name], data, workdir)
                signal.setitimer(signal.ITIMER_PROF, 0)
                seconds, cpu = time.perf_counter() - t0, sum(os.times()[:4]) - c0
                shutil.rmtree(workdir, ignore_errors=True)
                _send(w, (msg, seconds, cpu))
        finally:
            os._exit(0)

    def _reap(self, kill: bool) -> tuple[int, float]:
        if kill:
            os.kill(self.pid, signal.SIGKILL)
        else:
            os.close(self._w)  # end of requests: the child exits
        _, status, usage = os.wait4(self.pid, 0)
        shutil.rmtree(self._root, ignore_errors=True)
        for fd in (self._r,) if kill is False else (self._r, self._w):
            os.close(fd)
        self.pid = 0
        rss = usage.ru_maxrss / 1024.0
        self.max_rss_mb = max(self.max_rss_mb, rss)
        return status, rss

    def run(self, name: str, data: bytes) -> Outcome:
        """Read ``data`` as target ``name``'s file in the worker (started or replaced as needed)."""
        if not self.pid:
            self._start()
        t0 = time.perf_counter()
        _send(self._w, (name, data))
        self.inputs += 1
        ready, _, _ = select.select([self._r], [], [], self.wall_limit)
        reply = _recv(self._r) if ready else None
        if reply is not None:
            msg, seconds, cpu = reply
            kind, _, detail = msg.partition(" ")
            return Outcome(kind, detail, seconds, self.max_rss_mb, cpu)
        seconds = time.perf_counter() - t0
        status, rss = self._reap(kill=True)  # no answer: hung (wall watchdog) or ended by a signal
        if not ready:
            return Outcome("hang", f"no result after {self.wall_limit:g} s wall", seconds, rss)
        if os.WIFSIGNALED(status):
            sig = signal.Signals(os.WTERMSIG(status))
            if sig == signal.SIGPROF:
                return Outcome("hang", f"over {self.cpu_limit:g} s of CPU time", seconds, rss)
            return Outcome("crash", sig.name, seconds, rss)
        return Outcome("crash", f"worker exited ({os.WEXITSTATUS(status)}) without a result", seconds, rss)

    def recycle(self) -> None:
        """End the current child (a fresh one serves the next input)."""
        if self.pid:
            self._reap(kill=False)

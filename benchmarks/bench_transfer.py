"""Transfer benchmark: time of a safe upload (list, backup, temp write, read-back, rename, verify) vs a bare copy.

Runs a pyftpdlib server on 127.0.0.1 (the `test` extra) and a media folder in a temporary directory, and
prints the median time of a new-job upload, a replacing upload (with backup) and a download for a few job
sizes. Loopback numbers show the protocol overhead of the safety steps, not a controller's speed.

    .venv/bin/python benchmarks/bench_transfer.py
"""

from __future__ import annotations

import logging
import shutil
import statistics
import tempfile
import threading
import time
from pathlib import Path

from pyftpdlib.authorizers import DummyAuthorizer
from pyftpdlib.handlers import FTPHandler
from pyftpdlib.servers import FTPServer

from hp6glue.transfer import FtpTransport, MediaTransport


def job(npoints: int) -> bytes:
    lines = ["/JOB", "//NAME BENCH", "//POS", f"///NPOS {npoints},0,0,0,0,0", "///TOOL 0", "///POSTYPE PULSE"]
    lines += ["///PULSE"] + [f"C{i:05d}={i},{-i},{2 * i},{3 * i},0,{i % 7}" for i in range(npoints)]
    lines += ["//INST", "///DATE 2026/12/12 08:00", "///ATTR SC,RW", "///GROUP1 RB1", "NOP"]
    lines += [f"MOVL C{i:05d} V=100.0" for i in range(npoints)] + ["END"]
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


def median_ms(fn, repeat: int = 7) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    logging.basicConfig(level=logging.WARNING)  # keep pyftpdlib's per-command log quiet
    tmp = Path(tempfile.mkdtemp(prefix="hp6glue-bench-"))
    root = tmp / "server"
    (root / "JOB").mkdir(parents=True)
    auth = DummyAuthorizer()
    auth.add_user("ftp", "pw", str(root), perm="elradfmwMT")
    handler = type("H", (FTPHandler,), {"authorizer": auth})
    server = FTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"timeout": 0.05}, daemon=True)
    thread.start()
    card = tmp / "card"
    card.mkdir()
    try:
        print(
            f"{'transport':<8} {'points':>6} {'kB':>6} {'new upload ms':>14} {'replace ms':>11} {'download ms':>12}"
            f" {'bare STOR/copy ms':>18}"
        )
        for npoints in (100, 1000, 5000):
            data = job(npoints)
            ftp = FtpTransport("127.0.0.1", server.address[1], password="pw", backup_dir=tmp / "bk")
            med = MediaTransport(card, backup_dir=tmp / "bk")
            for label, t in (("ftp", ftp), ("media", med)):

                def new(t=t, data=data):
                    if t.exists("BENCH"):
                        t._delete("BENCH.JBI")
                    t.upload("BENCH", data)

                new_ms = median_ms(new)
                rep_ms = median_ms(lambda t=t, data=data: t.upload("BENCH", data, overwrite=True))
                down_ms = median_ms(lambda t=t: t.read_job("BENCH"))
                bare_ms = median_ms(lambda t=t, data=data: t._write_file("BARE.JBI", data))
                print(
                    f"{label:<8} {npoints:>6} {len(data) / 1e3:>6.1f} {new_ms:>14.1f} {rep_ms:>11.1f}"
                    f" {down_ms:>12.1f} {bare_ms:>18.1f}"
                )
            ftp.close()
    finally:
        server.close_all()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

"""The recording loop of ``hp6glue record``: device -> whole records -> disk (fsynced) + live checks.

:func:`record` configures the unit (:class:`~hp6glue.capture.device.LibertyClient`), checks the link can
carry the rate, opens the file (:class:`~hp6glue.capture.recording.RecordingFile`) and streams until the
duration is reached or something ends it: Ctrl-C, a pulled cable, a silent unit, a full disk or records that
do not match the output list set. Whatever ends it, the file holds every whole record received and its header
names the ending. Alerts from :class:`~hp6glue.capture.livecheck.LiveChecks` go to ``on_alert`` at once.
"""

from __future__ import annotations

import errno
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from .device import DeviceError, LibertyClient, LinkLost, RecordStream, required_bytes_per_s
from .livecheck import Alert, LiveChecks
from .recording import FAULT_ENDINGS, RecordingFile

__all__ = ["RecordResult", "check_bandwidth", "record"]

_DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


@dataclass
class RecordResult:
    """How a recording went: ending (see ``recording.ENDINGS``), records written, per-station counts, bytes of
    garbage skipped, unexpected records, device seconds recorded, the alerts raised."""

    path: Any
    ending: str
    records: int
    per_station: dict[int, int]
    garbage_bytes: int
    unexpected_records: int
    device_seconds: float
    alerts: list[Alert] = field(default_factory=list)
    error: str | None = None

    @property
    def fault(self) -> bool:
        return self.ending in FAULT_ENDINGS


def check_bandwidth(link: Any, client: LibertyClient, n_stations: int) -> float:
    """Bytes/s needed; raises DeviceError when the link cannot carry them (frames would be lost silently)."""
    need = required_bytes_per_s(client.settings, n_stations)
    have = float(link.capacity_bytes_per_s)
    if need > 0.9 * have:
        s = client.settings
        raise DeviceError(
            f"{link.name} carries about {have / 1e3:.1f} kB/s; {n_stations} station(s) at {s.rate_hz:g} Hz with "
            f"{s.record_size}-byte records need {need / 1e3:.1f} kB/s: raise the unit's baud rate (--baud), record "
            "fewer stations (--sensors), or use USB"
        )
    return need


def _utc() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _header(client: LibertyClient, stations: tuple[int, ...], extra: dict[str, Any] | None) -> dict[str, Any]:
    """What the recording's header says from the start: the device, the link and every mode set on it."""
    from .. import __version__

    s = client.settings
    return {
        "device": client.device,
        "link": client.link.name,
        "units": s.units,
        "output_list": list(s.output_list),
        "output_command": s.output_command(),
        "stations": list(stations),
        "active_stations": list(client.active),
        "rate_hz": s.rate_hz,
        "rate_command": s.rate_command,
        "trigger_item": s.trigger_item,
        "hemisphere": None if s.hemisphere is None else list(s.hemisphere),
        "drained_bytes_at_start": client.drained_bytes,
        "started_utc": _utc(),
        "hp6glue": __version__,
        **(extra or {}),
    }


def record(
    client: LibertyClient,
    out_path: Any,
    *,
    header_extra: dict[str, Any] | None = None,
    checks: LiveChecks | None = None,
    duration_s: float | None = None,
    sync_interval_s: float = 0.5,
    silent_s: float = 2.0,
    on_alert: Callable[[Alert], None] | None = None,
    on_records: Callable[[bytes, float], None] | None = None,
    stations: tuple[int, ...] | None = None,
    batch_s: float = 0.05,
    stop: Callable[[], bool] | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> RecordResult:
    """Configure the unit, then record to ``out_path`` until the duration (device time) or a fault.

    Records are taken in batches about ``batch_s`` apart (the warnings' latency is that plus the link's);
    the file is fsynced every ``sync_interval_s``; ``silent_s`` without a byte ends it as ``device_silent``;
    ``stop()`` returning True ends it as ``interrupted`` (like Ctrl-C, from another thread).

    ``stations``: already configured (``client.configure()`` was called); otherwise it is called here.
    """
    if stations is None:
        stations = client.configure()
    check_bandwidth(client.link, client, len(client.active))
    f = RecordingFile(out_path, _header(client, stations, header_extra))
    run = _Run(client, f, stations, checks, on_alert, on_records, clock)
    try:
        try:
            client.start()
            run.loop(duration_s, sync_interval_s, silent_s, batch_s, stop)
            run.flush(clock())
            # stop the stream; records still in flight are whole records too: keep them
            client.stop()
            run.drain()
        except KeyboardInterrupt:
            run.ending = "interrupted"
            run.flush(clock())
            try:
                client.stop()
            except DeviceError:
                pass
    except LinkLost as exc:
        run.ending, run.error = "cable_pulled", str(exc)
        run.flush(clock())
    except OSError as exc:
        if exc.errno not in _DISK_ERRNOS:
            run.ending, run.error = "error", f"{type(exc).__name__}: {exc}"
            raise
        run.ending, run.error = "disk_full", str(exc)
    except BaseException as exc:
        run.ending, run.error = "error", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        if not f.closed:
            run.close()
    return run.result()


class _Run:
    """One recording in progress: the stream splitter, the file, the counts, the batch not yet taken."""

    def __init__(
        self,
        client: LibertyClient,
        f: RecordingFile,
        stations: tuple[int, ...],
        checks: LiveChecks | None,
        on_alert: Callable[[Alert], None] | None,
        on_records: Callable[[bytes, float], None] | None,
        clock: Callable[[], float],
    ) -> None:
        self.client, self.link, self.s = client, client.link, client.settings
        self.f, self.checks, self.on_alert, self.on_records, self.clock = (
            f,
            checks,
            on_alert,
            on_records,
            clock,
        )
        self.stream = RecordStream(self.s.record_size, tuple(client.active), preamble=client.preamble)
        self.per_station: Counter[int] = Counter()
        self.records, self.ending = 0, "running"
        self.error: str | None = None
        self.first, self.size, self.keep = stations[0], self.s.record_size, set(stations)
        self.t0 = self.last_data = self.last_take = clock()
        self.pend = bytearray()  # bytes read, not yet taken: the checks and the disk get ~20 batches a second

    def alert(self, alerts) -> None:
        for a in alerts:
            if self.on_alert:
                self.on_alert(a)

    def take(self, data: bytes, now: float) -> None:
        recs = self.stream.feed(data)
        if not recs:
            return
        size = self.size
        if self.keep != set(self.client.active):
            recs = b"".join(recs[i : i + size] for i in range(0, len(recs), size) if recs[i + 2] in self.keep)
        for i in range(2, len(recs), size):
            self.per_station[recs[i]] += 1
        self.records += len(recs) // size
        self.f.append(recs)
        if self.checks is not None:
            self.alert(self.checks.update(recs, now))
        if self.on_records is not None:
            self.on_records(recs, now)

    def flush(self, now: float) -> None:
        if self.pend:
            data = bytes(self.pend)
            self.pend.clear()
            self.take(data, now)

    def loop(
        self,
        duration_s: float | None,
        sync_interval_s: float,
        silent_s: float,
        batch_s: float,
        stop: Callable[[], bool] | None,
    ) -> None:
        """Read and take batches until the duration, a silent device, a refused layout or ``stop()``."""
        last_sync = self.t0
        while True:
            data = self.link.read(0.05)
            now = self.clock()
            if data:
                self.last_data = now
                self.pend += data
            if self.pend and (now - self.last_take >= batch_s or len(self.pend) >= 65536):
                self.flush(now)
                self.last_take = now
            elif not data and self.checks is not None:
                self.alert(self.checks.tick(now))
            if now - self.last_data > silent_s:
                self.ending = "device_silent"
                return
            if self.stream.unexpected and not self.records and now - self.t0 > 1.0:
                self.ending = "refused"
                self.error = (
                    f"{self.stream.unexpected} records of another layout than {self.s.output_command()}"
                )
                return
            if now - last_sync >= sync_interval_s:
                self.f.sync()
                last_sync = now
            if duration_s is not None and self.per_station[self.first] >= duration_s * self.s.rate_hz:
                self.ending = "duration"
                return
            if stop is not None and stop():
                self.ending = "interrupted"
                return

    def drain(self) -> None:
        """After the stop command: take what is still in flight (up to 3 s, until 0.25 s of silence)."""
        t_end = self.clock()
        while self.clock() - t_end < 3.0:
            data = self.link.read(0.05)
            if not data and self.clock() - self.last_data > 0.25:
                break
            if data:
                self.last_data = self.clock()
                self.take(data, self.last_data)

    def close(self) -> None:
        checks = self.checks
        self.f.close(
            self.ending,
            ended_utc=_utc(),
            records=self.records,
            records_per_station={str(k): v for k, v in sorted(self.per_station.items())},
            garbage_bytes=self.stream.garbage,
            unexpected_records=self.stream.unexpected,
            device_seconds=self.per_station[self.first] / self.s.rate_hz,
            alerts=dict(Counter(a.kind for a in checks.alerts if a.on)) if checks else {},
            error=self.error,
        )

    def result(self) -> RecordResult:
        checks = self.checks
        return RecordResult(
            self.f.path, self.f.header["ending"], self.records, dict(self.per_station), self.stream.garbage,
            self.stream.unexpected, self.per_station[self.first] / self.s.rate_hz,
            list(checks.alerts) if checks else [], self.error,
        )  # fmt: skip

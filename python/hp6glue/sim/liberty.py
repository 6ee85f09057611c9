"""A simulated LIBERTY that answers the protocol of shared/reference/liberty.md, over a pty or a fake USB bus.

:class:`SimulatedLiberty` is the unit: it parses the CR-terminated commands (``p``/``P``, ``c``, ``f0``/``f1``,
``u0``/``u1``, ``O*,...``, ``h*,...``, Ctrl-U 0, and an optional rate command) and emits, frame by frame, the
records of a simulated worker (:class:`SimulatedWorker`, from :mod:`hp6glue.sim.demonstration`) in the mode
set. :class:`SimFaults` injects what real units and cables do: still streaming ASCII when the recorder starts,
line noise, a station dropping out, distortion, a hemisphere flip, a pulled cable, a unit going silent, or a
unit that ignores the unit or output-list command.

Two transports carry it: :class:`PtyLiberty` (a pseudo-terminal: the recorder opens its slave path with
pyserial) and :class:`FakeUsbBackend` (a pyusb backend presenting the unit as 0F44:FF20, so the real pyusb
code path runs). Both run in real time, at ``speed`` times real time, or as fast as the reader takes
(``speed=None``). Every continuous binary record sent is kept in ``sent`` for bit-exact comparisons.
"""

from __future__ import annotations

import errno
import os
import select
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from usb.backend import IBackend  # pyusb: the fake bus implements its backend interface

from ..capture.binary import record_dtype
from ..capture.device import (
    CMD_CONTINUOUS,
    CMD_POLL,
    CMD_STATIONS,
    USB_EP_IN,
    USB_EP_OUT,
    USB_PRODUCT,
    USB_VENDOR,
)
from ..capture.raw import UNIT_SCALE

__all__ = [
    "FakeUsbBackend",
    "PtyLiberty",
    "SimFaults",
    "SimulatedLiberty",
    "SimulatedWorker",
    "worker_for_cell",
    "worker_for_world",
]

_DEFAULT_LIST = (2, 4, 1)  # the power-up output list


@dataclass
class SimulatedWorker:
    """What the unit measures, frame by frame (looped when the recording is longer).

    position (S, F, 3) m and quaternion (S, F, 4) per station in the source frame; trigger (F,) bool: the
    gun's trigger switch (wired to the stylus input) of the first station.
    """

    stations: tuple[int, ...]
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    trigger: NDArray[np.bool_]
    rate_hz: float = 240.0

    @property
    def frames(self) -> int:
        return int(self.position.shape[1])

    @classmethod
    def from_simulation(cls, sim: Any, trigger: NDArray[np.bool_] | None = None) -> SimulatedWorker:
        """From a :class:`~hp6glue.sim.demonstration.SimulatedRecording` made without dropouts or repeats; the
        trigger defaults to the simulated bead being laid (``bead_on``)."""
        rep = sim.reported
        if rep.frame.size != sim.t.size:
            raise ValueError(
                "the simulation has dropouts: simulate with dropout_rate=0 (the unit drops none)"
            )
        trig = np.asarray(sim.bead_on if trigger is None else trigger, dtype=bool)
        return cls(tuple(sim.sensors), rep.position, rep.quaternion, trig, float(sim.rate_hz))


def worker_for_cell(
    cell: Any, *, seed: int = 0, reference_station: bool = True, tracker: Any = None
) -> tuple[SimulatedWorker, Any]:
    """A simulated worker gluing the cell's bead (its DXF and mesh), the source where the cell says, with a
    static reference sensor on station 2; returns the worker and the simulation (ground truth).

    ``tracker``: the :class:`~hp6glue.sim.demonstration.TrackerModel` (default: the simulator's default);
    the unit drops no frame, so its dropouts and repeated rows are switched off."""
    import dataclasses

    from ..cad import read_bead_path
    from .demonstration import TrackerModel, simulate_demonstration

    wp = cell.workpiece
    bead = read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m)[0]
    if cell.tracker.T_world_source is None:
        raise ValueError(
            "the cell gives no tracker source pose (tracker.source_xyz_mm): cannot place the worker"
        )
    T_SW = np.linalg.inv(cell.tracker.T_world_source) @ wp.T_world_work
    T_ref = np.eye(4)
    T_ref[:3, 3] = T_SW[:3, 3] + np.array([0.0, 0.25, 0.0])
    tracker = dataclasses.replace(tracker or TrackerModel(), dropout_rate=0.0, repeat_fraction=0.0)
    kw = {} if cell.tracker.T_marker_tip is None else {"T_marker_tip": cell.tracker.T_marker_tip}
    sim = simulate_demonstration(bead.points, bead.normals, closed=bead.closed, tracker=tracker, seed=seed,
                                 T_source_work=T_SW, T_source_reference=T_ref if reference_station else None,
                                 **kw)  # fmt: skip
    return SimulatedWorker.from_simulation(sim), sim


def worker_for_world(world: Any, bead: Any, *, reference_station: bool = True) -> tuple[SimulatedWorker, Any]:
    """A simulated worker in one of the shared worlds (:func:`hp6glue.sim.worlds.draw_world`: its source pose,
    sensor mount, skill, static field and noise) gluing ``bead`` (``points``, ``normals``, ``closed``), with a
    static reference sensor on station 2; returns the worker and the simulation (ground truth). The unit drops
    no frame, so the tracker's dropouts and repeated rows are switched off."""
    import dataclasses

    from .demonstration import simulate_demonstration

    T_ref = np.eye(4)
    T_ref[:3, 3] = world.T_source_work[:3, 3] + np.array([0.0, 0.25, 0.0])
    tracker = dataclasses.replace(world.tracker, dropout_rate=0.0, repeat_fraction=0.0)
    sim = simulate_demonstration(bead.points, bead.normals, closed=bead.closed, skill=world.skill, tracker=tracker,
                                 T_source_work=world.T_source_work, T_marker_tip=world.T_marker_tip, seed=world.seed,
                                 field=world.field, T_source_reference=T_ref if reference_station else None)  # fmt: skip
    return SimulatedWorker.from_simulation(sim), sim


@dataclass
class SimFaults:
    """Faults to inject; times are seconds of continuous output (device time)."""

    streaming_at_start: bool = True  #: left streaming ASCII with the power-up output list
    garbage_every_s: float | None = None  #: line noise between records this often
    garbage_bytes: int = 11
    station_dropout: tuple[int, float, float] | None = None  #: (station, from, to): no records
    distortion: tuple[float, float, int] | None = None  #: (from, to, level) of item 11
    distortions: tuple[tuple[float, float, int], ...] = ()  #: more such windows
    flip: tuple[float, float] | None = None  #: (from, to): positions mirrored (hemisphere)
    cable_pull_at_s: float | None = None
    silent_at_s: float | None = None  #: the unit stops sending but the link stays up
    ignore_units: bool = False
    ignore_output_list: bool = False
    actual_rate_hz: float | None = None  #: the unit's true rate, when not the worker's (timestamps show it)
    forget_output_list_on_start: bool = False  #: streams the power-up list after ``c`` (polls were right)


@dataclass
class SimulatedLiberty:
    """The simulated unit (protocol state and record generation); transports call :meth:`receive`/:meth:`emit`."""

    worker: SimulatedWorker
    faults: SimFaults = field(default_factory=SimFaults)
    preamble: bytes = b"LY"
    frame_start: int = 73_000  #: [U] where the unit's frame counter stands when recording starts
    rate_command: str | None = None  #: accepted and ignored (the rate is fixed)
    keep_sent: bool = True

    def __post_init__(self) -> None:
        self.binary = not self.faults.streaming_at_start
        self.units = "in"
        self.output_list: tuple[int, ...] = _DEFAULT_LIST
        self.hemisphere: tuple[float, ...] | None = None
        self.streaming = self.faults.streaming_at_start
        self.frame = 0  # frames since power-up
        self.stream_frames = 0  # frames of the current/last binary continuous run (fault clock)
        self.pending = bytearray()  # bytes to send
        self.sent = bytearray()  # every continuous binary record sent
        self.sent_records = 0
        self.commands: list[str] = []
        self.unplugged = False
        self.marks: dict[str, float] = {}  #: fault name -> monotonic time its first record was queued
        self._cmd = bytearray()

    # -------------------------------------------------------------------------------------------- input
    def receive(self, data: bytes) -> None:
        self._cmd += data
        while b"\r" in self._cmd:
            line, _, rest = bytes(self._cmd).partition(b"\r")
            self._cmd = bytearray(rest)
            self._command(line.decode("ascii", errors="replace").strip("\n"))

    def _command(self, c: str) -> None:
        self.commands.append(c)
        if c in ("p", "P"):
            if self.streaming:
                self.streaming = False
            else:
                self._records(CMD_POLL, np.array([self.frame]))
        elif c == "c":
            self.streaming = True
            self.stream_frames = 0
            if self.faults.forget_output_list_on_start:
                self.output_list = _DEFAULT_LIST
        elif c in ("f0", "f1"):
            self.binary = c == "f1"
        elif c in ("u0", "u1") and not self.faults.ignore_units:
            self.units = "in" if c == "u0" else "cm"
        elif c.startswith("O") and "," in c and not self.faults.ignore_output_list:
            self.output_list = tuple(int(v) for v in c.split(",")[1:] if v.strip())
        elif c.startswith("h") and "," in c:
            self.hemisphere = tuple(float(v) for v in c.split(",")[1:4])
        elif c == "\x150":
            masks = np.zeros(2, dtype="<u2")
            for s in self.worker.stations:
                masks |= np.uint16(1 << (s - 1))
            self.pending += self.preamble + bytes([0, CMD_STATIONS, 0, 0, 4, 0]) + masks.tobytes()

    # ------------------------------------------------------------------------------------------- output
    @property
    def silent(self) -> bool:
        f = self.faults
        return (
            f.silent_at_s is not None
            and self.binary
            and self.stream_frames / self.worker.rate_hz >= f.silent_at_s
        )

    def emit(self, n_frames: int) -> None:
        """Advance the unit by ``n_frames`` frames, queueing their records if streaming."""
        if n_frames <= 0:
            return
        ks = self.frame + np.arange(n_frames)
        self.frame += n_frames
        if not self.streaming:
            return
        if not self.binary:
            self.pending += self._ascii(ks)
            return
        f = self.faults
        t_run = (self.stream_frames + np.arange(n_frames)) / self.worker.rate_hz
        self.stream_frames += n_frames
        if f.cable_pull_at_s is not None and t_run[-1] >= f.cable_pull_at_s:
            keep = t_run < f.cable_pull_at_s
            self._records(CMD_CONTINUOUS, ks[keep], t_run[keep])
            self.unplugged = True
            return
        if f.silent_at_s is not None:
            keep = t_run < f.silent_at_s
            ks, t_run = ks[keep], t_run[keep]
        self._records(CMD_CONTINUOUS, ks, t_run)

    def _values(self, run: NDArray[np.int64]):
        """The worker's frames ``run`` (frames since continuous output started: the worker starts then)."""
        w = self.worker
        i = run % w.frames
        return i, w.position[:, i] / UNIT_SCALE[self.units], w.quaternion[:, i]

    def _records(self, cmd: int, ks: NDArray[np.int64], t_run: NDArray[np.float64] | None = None) -> None:
        if ks.size == 0:
            return
        f, w = self.faults, self.worker
        if t_run is None:
            t_run = np.full(ks.size, self.stream_frames / w.rate_hz)
        i, pos, quat = self._values(np.rint(t_run * w.rate_hz).astype(np.int64))
        if f.flip is not None:
            m = (t_run >= f.flip[0]) & (t_run < f.flip[1])
            pos[:, m] *= -1.0
        S = len(w.stations)
        dt = record_dtype(self.output_list)
        rec = np.zeros((ks.size, S), dtype=dt)
        rec["pre"] = int.from_bytes(self.preamble, "little")
        rec["station"] = np.asarray(w.stations, dtype=np.uint8)[None, :]
        rec["cmd"] = cmd
        rec["length"] = dt.itemsize - 8
        for name in dt.names:
            if name in ("position", "position_ext"):
                rec[name] = np.swapaxes(pos, 0, 1).astype(np.float32)
            elif name == "quaternion":
                rec[name] = np.swapaxes(quat, 0, 1).astype(np.float32)
            elif name in ("euler", "euler_ext"):
                from ..capture.writers import _euler

                rec[name] = np.swapaxes(_euler(quat), 0, 1).astype(np.float32)
            elif name == "timestamp_ms":
                rate = f.actual_rate_hz or w.rate_hz
                rec[name] = (np.rint(ks * 1000.0 / rate).astype(np.int64) % 2**32)[:, None]
            elif name == "frame":
                rec[name] = ((self.frame_start + ks) % 2**32)[:, None]
            elif name == "stylus":
                rec[name][:, 0] = w.trigger[i]
            elif name == "distortion":
                windows = ((f.distortion,) if f.distortion is not None else ()) + tuple(f.distortions)
                for j, (a, b, level) in enumerate(windows):
                    m = (t_run >= a) & (t_run < b)
                    rec[name][m] = level
                    if m.any() and cmd == CMD_CONTINUOUS:
                        self.marks.setdefault(f"distortion{j}", time.monotonic())
            elif name == "crlf":
                rec[name] = np.array([13, 10], dtype=np.uint8)
            elif name == "space":
                rec[name] = 32
        keep = np.ones((ks.size, S), dtype=bool)
        if f.station_dropout is not None and cmd == CMD_CONTINUOUS:
            st, a, b = f.station_dropout
            if st in w.stations:
                keep[(t_run >= a) & (t_run < b), w.stations.index(st)] = False
        rec = rec[keep]
        if f.garbage_every_s and cmd == CMD_CONTINUOUS:
            every = max(1, int(f.garbage_every_s * w.rate_hz))
            noise = bytes((k * 37 + 11) % 256 for k in range(f.garbage_bytes))
            fr = ks[np.repeat(np.arange(ks.size), keep.sum(axis=1))]
            new = np.concatenate([[True], np.diff(fr) != 0]) & (fr % every == 0)
            cuts = np.flatnonzero(new)
            parts = np.split(rec, cuts[cuts > 0])
            data = (noise if cuts.size and cuts[0] == 0 else b"") + noise.join(p.tobytes() for p in parts)
        else:
            data = rec.tobytes()
        self.pending += data
        if cmd == CMD_CONTINUOUS and self.keep_sent:
            self.sent += rec.tobytes()
        if cmd == CMD_CONTINUOUS:
            self.sent_records += int(rec.size)

    def _ascii(self, ks: NDArray[np.int64]) -> bytes:
        _, pos, quat = self._values(ks)  # a unit left streaming: the worker is anywhere
        from ..capture.writers import _euler

        e = _euler(quat)
        lines = []
        for j in range(ks.size):
            for k, s in enumerate(self.worker.stations):
                vals = " ".join(f"{v:9.4f}" for v in (*pos[k, j], *e[k, j]))
                lines.append(f"{s:02d}  {vals}\r\n")
        return "".join(lines).encode("ascii")

    def take(self, n: int | None = None) -> bytes:
        """Remove and return up to ``n`` queued bytes."""
        n = len(self.pending) if n is None else n
        out = bytes(self.pending[:n])
        del self.pending[:n]
        return out


class _Pacer:
    """Frames due: real time times ``speed``, or ``batch`` frames per call when ``speed`` is None."""

    def __init__(self, rate_hz: float, speed: float | None, batch: int = 24):
        self.rate, self.speed, self.batch = rate_hz, speed, batch
        self.t0 = time.monotonic()
        self.done = 0

    def due(self) -> int:
        if self.speed is None:
            self.done += self.batch
            return self.batch
        k = int((time.monotonic() - self.t0) * self.speed * self.rate)
        n, self.done = k - self.done, max(k, self.done)
        return max(n, 0)

    def wait_s(self) -> float:
        if self.speed is None:
            return 0.0
        return max(0.0, (self.done + 1) / (self.rate * self.speed) - (time.monotonic() - self.t0))


class PtyLiberty:
    """The simulated unit behind a pseudo-terminal; open :attr:`port` with pyserial. A thread runs it."""

    def __init__(self, unit: SimulatedLiberty, *, speed: float | None = 1.0):
        import tty

        self.unit = unit
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave  # kept open so the pty lives until the simulated cable is pulled
        self._pacer = _Pacer(unit.worker.rate_hz, speed)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pty-liberty", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        u, fd = self.unit, self.master
        out = b""
        try:
            while not self._stop.is_set():
                if u.unplugged and not out and not u.pending:
                    break
                want_write = bool(out or u.pending)
                r, w, _ = select.select(
                    [fd], [fd] if want_write else [], [], min(0.005, self._pacer.wait_s()) or 0.001
                )
                if r:
                    u.receive(os.read(fd, 4096))
                if not out:
                    out = u.take(4096)
                if w and out:
                    out = out[os.write(fd, out) :]
                if self._pacer.speed is not None or not (out or u.pending):
                    u.emit(self._pacer.due())
        except OSError as exc:
            if exc.errno not in (errno.EIO, errno.EBADF):
                raise
        finally:
            if u.unplugged:
                self._unplug()

    def _unplug(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.master = self._slave = -1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._unplug()


# ------------------------------------------------------------------------------------------ fake USB bus
class _Desc:
    def __init__(self, **kw: Any):
        self.__dict__.update(kw)
        self.extra_descriptors = []


class FakeUsbBackend(IBackend):
    """A pyusb backend (``usb.backend.IBackend`` interface) with one simulated LIBERTY on it.

    Pass it as ``backend=`` to ``usb.core.find`` (or to :func:`hp6glue.capture.device.find_usb_device`).
    Bulk OUT 0x04 feeds the unit's command parser, bulk IN 0x88 returns its output in 512-byte transfers.
    """

    def __init__(self, unit: SimulatedLiberty, *, speed: float | None = 1.0, product: int = USB_PRODUCT):
        self.unit = unit
        self.product = product
        self._pacer = _Pacer(unit.worker.rate_hz, speed)

    def enumerate_devices(self):
        return iter([] if self.unit.unplugged else ["liberty"])

    def get_device_descriptor(self, dev):
        return _Desc(bLength=18, bDescriptorType=1, bcdUSB=0x200, bDeviceClass=0xFF, bDeviceSubClass=0,
                     bDeviceProtocol=0, bMaxPacketSize0=64, idVendor=USB_VENDOR, idProduct=self.product,
                     bcdDevice=0x100, iManufacturer=0, iProduct=0, iSerialNumber=0, bNumConfigurations=1,
                     address=7, bus=1, port_number=2, port_numbers=(2,), speed=3)  # fmt: skip

    def get_configuration_descriptor(self, dev, config):
        return _Desc(bLength=9, bDescriptorType=2, wTotalLength=32, bNumInterfaces=1, bConfigurationValue=1,
                     iConfiguration=0, bmAttributes=0x80, bMaxPower=250)  # fmt: skip

    def get_interface_descriptor(self, dev, intf, alt, config):
        if intf != 0 or alt != 0:
            raise IndexError("no such interface")
        return _Desc(bLength=9, bDescriptorType=4, bInterfaceNumber=0, bAlternateSetting=0, bNumEndpoints=2,
                     bInterfaceClass=0xFF, bInterfaceSubClass=0, bInterfaceProtocol=0, iInterface=0)  # fmt: skip

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        if ep > 1:
            raise IndexError("no such endpoint")
        addr = (USB_EP_OUT, USB_EP_IN)[ep]
        return _Desc(bLength=7, bDescriptorType=5, bEndpointAddress=addr, bmAttributes=2, wMaxPacketSize=512,
                     bInterval=0, bRefresh=0, bSynchAddress=0)  # fmt: skip

    def open_device(self, dev):
        return "handle"

    def close_device(self, handle):
        pass

    def set_configuration(self, handle, value):
        pass

    def get_configuration(self, handle):
        return 1

    def claim_interface(self, handle, intf):
        pass

    def release_interface(self, handle, intf):
        pass

    def _gone(self):
        import usb.core

        return usb.core.USBError("No such device (it may have been disconnected)", -4, errno.ENODEV)

    def bulk_write(self, handle, ep, intf, data, timeout):
        if self.unit.unplugged:
            raise self._gone()
        self.unit.receive(bytes(data))
        return len(data)

    def bulk_read(self, handle, ep, intf, buff, timeout):
        import usb.core

        u = self.unit
        deadline = time.monotonic() + timeout / 1000.0
        while True:
            if not u.pending:
                if u.unplugged:
                    raise self._gone()
                u.emit(self._pacer.due())
            if u.pending:
                data = u.take(len(buff))
                memoryview(buff).cast("B")[: len(data)] = data
                return len(data)
            left = deadline - time.monotonic()
            if left <= 0:
                raise usb.core.USBTimeoutError("Operation timed out", -7, errno.ETIMEDOUT)
            time.sleep(min(left, max(self._pacer.wait_s(), 0.0005)))

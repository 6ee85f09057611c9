"""A LIBERTY / PATRIOT client over RS-232 (pyserial) or USB (pyusb on libusb): find, stop, configure, stream.

The protocol facts are in shared/reference/liberty.md ("Talking to the device"). What no source confirms is
configuration in :class:`DeviceSettings` with a documented default, never a hidden constant: the rate
command, the trigger wiring (which output item carries the gun's trigger switch), the serial baud rate.
Nothing the unit may have been left in is assumed: the client stops any stream and drains it, sets every mode
it relies on, and checks the first polled records against the output list and unit it set
(:meth:`LibertyClient.configure`); a unit that does not obey is refused.

The link objects (:class:`SerialLink`, :class:`UsbLink`) share one small interface (``write``, ``read``,
``close``, ``capacity_bytes_per_s``, ``name``); :class:`RecordStream` splits what arrives into whole records.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import Hp6glueError
from .binary import ITEMS, PREAMBLES, payload_size, record_dtype

__all__ = [
    "DEFAULT_OUTPUT_LIST",
    "USB_PRODUCT",
    "USB_PRODUCT_NO_FIRMWARE",
    "USB_VENDOR",
    "DeviceError",
    "DeviceSettings",
    "LibertyClient",
    "LinkLost",
    "RecordStream",
    "SerialLink",
    "UsbLink",
    "find_usb_device",
    "hemisphere_from_cell",
    "open_link",
    "required_bytes_per_s",
]

USB_VENDOR = 0x0F44  #: Polhemus
USB_PRODUCT = 0xFF20  #: LIBERTY with its firmware loaded
USB_PRODUCT_NO_FIRMWARE = 0xFF21  #: before fxload has loaded the firmware
USB_EP_OUT, USB_EP_IN, USB_TRANSFER = 0x04, 0x88, 512
CMD_CONTINUOUS, CMD_POLL, CMD_STATIONS = 67, 80, 21  # record header byte 3
#: timestamp, frame count, distortion level, extended-precision position, quaternion, stylus (trigger) flag
DEFAULT_OUTPUT_LIST: tuple[int, ...] = (8, 9, 11, 3, 7, 10)
_UNIT_COMMAND = {"in": "u0", "cm": "u1"}
_CM_PER_IN = 2.54


class DeviceError(Hp6glueError):
    """The tracker could not be found, configured or read (the message says which and what to do)."""


class LinkLost(DeviceError):
    """The link went away while in use (cable pulled, device powered off)."""


@dataclass(frozen=True)
class DeviceSettings:
    """What the recorder sets on the unit.

    Attributes
    ----------
    units : {"cm", "in"}
        Position unit set with ``u1`` / ``u0``.
    output_list : tuple of int
        Item codes of ``O*,...`` (must contain 3 or 2 position, 7 quaternion, 9 frame count).
    rate_hz : float
        The unit's update rate per station (LIBERTY 240/8, 240/16: 240 Hz).
    rate_command : str or None
        [U] The command that sets that rate, when the unit needs one (no source confirms it); None sends none.
    trigger_item : int or None
        [U] The output item the gun's trigger switch is wired to: 10 (stylus flag) by default; None when the
        gun has no trigger input (the bead's ends are then inferred from the motion).
    hemisphere : (3,) or None
        Hemisphere zenith (source frame) for ``h*,x,y,z``; None leaves the unit's own setting.
    baud : int
        Serial baud rate [U: configurable on the unit; 115200 is the LIBERTY's default].
    reply_timeout_s : float
        How long to wait for an answer to a command.
    """

    units: str = "cm"
    output_list: tuple[int, ...] = DEFAULT_OUTPUT_LIST
    rate_hz: float = 240.0
    rate_command: str | None = None
    trigger_item: int | None = 10
    hemisphere: tuple[float, float, float] | None = None
    baud: int = 115200
    reply_timeout_s: float = 1.0
    stations: tuple[int, ...] | None = None  #: stations to record (None: every active one)

    def __post_init__(self) -> None:
        if self.units not in _UNIT_COMMAND:
            raise ValueError(f"units must be 'cm' or 'in', got {self.units!r}")
        bad = [c for c in self.output_list if c not in ITEMS]
        if bad:
            raise ValueError(f"unknown output item codes {bad}")
        for need, what in ((9, "frame count (9)"), (7, "quaternion (7)")):
            if need not in self.output_list:
                raise ValueError(f"the output list must contain the {what}")
        if not ({2, 3} & set(self.output_list)):
            raise ValueError("the output list must contain a position (2 or 3)")
        if self.trigger_item is not None and self.trigger_item not in self.output_list:
            raise ValueError(f"the trigger item {self.trigger_item} is not in the output list")

    @property
    def record_size(self) -> int:
        """Bytes per record, 8-byte header included."""
        return 8 + payload_size(self.output_list)

    def output_command(self) -> str:
        return "O*," + ",".join(str(c) for c in self.output_list)


def required_bytes_per_s(settings: DeviceSettings, n_stations: int) -> float:
    """Bytes per second the link must carry: one record per station per frame."""
    return settings.rate_hz * n_stations * settings.record_size


def hemisphere_from_cell(cell: Any) -> tuple[float, float, float] | None:
    """The hemisphere zenith for ``h*``: the direction from the source to the glass, in the source frame.

    The gun works over the glass, so the half-space around that direction is the one to track; None when
    the cell does not give the source's nominal pose.
    """
    T_FS = getattr(cell.tracker, "T_world_source", None)
    if T_FS is None:
        return None
    p = np.linalg.solve(T_FS, cell.workpiece.T_world_work[:, 3])[:3]
    n = float(np.linalg.norm(p))
    if n < 1e-6:
        return None
    return tuple(float(round(v, 3)) for v in p / n)  # type: ignore[return-value]


# ------------------------------------------------------------------------------------------------ links
class SerialLink:
    """RS-232 link through pyserial (8N1, no flow control)."""

    def __init__(self, port: str, baud: int = 115200, *, serial_module: Any = None):
        try:
            import serial  # pyserial
        except ImportError:  # pragma: no cover - a dependency of hp6glue
            raise DeviceError("pyserial is not installed (pip install pyserial)") from None
        self._serial = serial
        try:
            self._port = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=2.0)
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"cannot open serial port {port}: {exc} (see docs/recording.md)") from None
        self.name = f"serial {port} at {baud} baud"
        self.baud = int(baud)
        #: 8N1: ten bits on the wire per byte
        self.capacity_bytes_per_s = baud / 10.0

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
            self._port.flush()
        except (self._serial.SerialException, OSError) as exc:
            raise LinkLost(f"{self.name}: write failed: {exc}") from None

    def read(self, timeout: float) -> bytes:
        """Whatever arrived within ``timeout`` seconds (b"" if nothing)."""
        try:
            self._port.timeout = timeout
            first = self._port.read(1)
            if not first:
                return b""
            self._port.timeout = 0
            n = self._port.in_waiting
            return first + (self._port.read(n) if n else b"")
        except (self._serial.SerialException, OSError) as exc:
            raise LinkLost(f"{self.name}: {exc}") from None

    def close(self) -> None:
        try:
            self._port.close()
        except Exception:
            pass


class UsbLink:
    """USB link through pyusb: bulk OUT 0x04, bulk IN 0x88, 512-byte transfers."""

    def __init__(self, device: Any):
        import usb.core

        self._usb = usb.core
        self._dev = device
        try:
            device.set_configuration()
        except usb.core.USBError as exc:
            raise DeviceError(
                f"cannot configure the USB tracker: {exc} (permissions? see docs/recording.md)"
            ) from None
        self.name = (
            f"USB {device.idVendor:04x}:{device.idProduct:04x} bus {device.bus} address {device.address}"
        )
        # High-speed bulk carries far more than any output list needs; 1 MB/s is a conservative figure.
        self.capacity_bytes_per_s = 1.0e6

    def write(self, data: bytes) -> None:
        try:
            self._dev.write(USB_EP_OUT, data, 1000)
        except self._usb.USBError as exc:
            raise LinkLost(f"{self.name}: write failed: {exc}") from None

    def read(self, timeout: float) -> bytes:
        """What arrived within ``timeout`` s: one transfer, and the following ones while they come full."""
        out = bytearray()
        ms = max(1, int(timeout * 1000))
        try:
            while True:
                chunk = self._dev.read(USB_EP_IN, USB_TRANSFER, ms)
                out += chunk
                if len(chunk) < USB_TRANSFER:
                    return bytes(out)
                ms = 1
        except self._usb.USBTimeoutError:
            return bytes(out)
        except self._usb.USBError as exc:
            raise LinkLost(f"{self.name}: {exc}") from None

    def close(self) -> None:
        try:
            import usb.util

            usb.util.dispose_resources(self._dev)
        except Exception:
            pass


def find_usb_device(backend: Any = None) -> Any:
    """The first LIBERTY/PATRIOT on USB (pyusb ``Device``); ``backend`` selects a pyusb backend (tests)."""
    try:
        import usb.core
    except ImportError:  # pragma: no cover - a dependency of hp6glue
        raise DeviceError("pyusb is not installed (pip install pyusb)") from None
    try:
        dev = usb.core.find(idVendor=USB_VENDOR, idProduct=USB_PRODUCT, backend=backend)
        raw = (
            None
            if dev
            else usb.core.find(idVendor=USB_VENDOR, idProduct=USB_PRODUCT_NO_FIRMWARE, backend=backend)
        )
    except usb.core.NoBackendError:
        raise DeviceError(
            "no libusb found for USB (apt-get install libusb-1.0-0), or give the serial port with --port"
        ) from None
    if dev is None and raw is not None:
        raise DeviceError(
            f"the tracker is on USB as {USB_VENDOR:04x}:{USB_PRODUCT_NO_FIRMWARE:04x} without its firmware: load "
            "it with fxload (the udev rule of docs/recording.md does it when the device is plugged in)"
        )
    if dev is None:
        raise DeviceError(
            f"no tracker found on USB ({USB_VENDOR:04x}:{USB_PRODUCT:04x}): is it on and plugged in, is the udev "
            "rule installed (docs/recording.md)? For RS-232 give --port /dev/ttyS0 or /dev/ttyUSB0"
        )
    return dev


def open_link(port: str | None, settings: DeviceSettings, *, usb_backend: Any = None) -> SerialLink | UsbLink:
    """A :class:`SerialLink` on ``port`` when given, else a :class:`UsbLink` on the first tracker found."""
    if port:
        return SerialLink(port, settings.baud)
    return UsbLink(find_usb_device(usb_backend))


# ------------------------------------------------------------------------------------------ record stream
@dataclass
class RecordStream:
    """Splits bytes from the link into whole records of one expected layout, resynchronising on the preamble.

    Records whose header does not match (another length, station or command) are counted as ``unexpected``
    and left out; bytes that are not records are counted as ``garbage``. The records kept are returned as
    received, byte for byte.
    """

    record_size: int
    stations: tuple[int, ...]
    preamble: bytes = b"LY"
    command: int = CMD_CONTINUOUS
    garbage: int = 0
    unexpected: int = 0
    _buf: bytearray = field(default_factory=bytearray, repr=False)

    def feed(self, data: bytes) -> bytes:
        """Add bytes; return the whole, expected records now complete (concatenated)."""
        buf = self._buf
        buf += data
        size, pre, n = self.record_size, self.preamble, len(buf)
        out = bytearray()
        i = 0
        stations = self.stations
        length = size - 8
        while n - i >= 8:
            if buf[i : i + 2] != pre:
                j = buf.find(pre, i + 1)
                if j < 0:
                    skip = n - i - 1 if buf[n - 1 : n] == pre[:1] else n - i
                    self.garbage += skip
                    i += skip
                    break
                self.garbage += j - i
                i = j
                continue
            ln = buf[i + 6] | (buf[i + 7] << 8)
            ok = ln == length and buf[i + 2] in stations and buf[i + 3] == self.command
            if not ok:
                if 0 < ln <= 512 and buf[i + 3] in (CMD_CONTINUOUS, CMD_POLL) and 1 <= buf[i + 2] <= 16:
                    if n - i < 8 + ln:
                        break
                    self.unexpected += 1
                    i += 8 + ln
                else:
                    self.garbage += 1
                    i += 1
                continue
            if n - i < size:
                break
            # fast path: a run of aligned records
            k = i + size
            while (
                n - k >= size
                and buf[k : k + 2] == pre
                and buf[k + 6] == buf[i + 6]
                and buf[k + 7] == buf[i + 7]
            ):
                if buf[k + 2] not in stations or buf[k + 3] != self.command:
                    break
                k += size
            out += buf[i:k]
            i = k
        del buf[:i]
        return bytes(out)

    @property
    def pending(self) -> int:
        """Bytes held back (an incomplete record at the end)."""
        return len(self._buf)


# ------------------------------------------------------------------------------------------------ client
def _find_records(data: bytes, command: int) -> list[tuple[int, int, bytes]]:
    """(station, error byte, payload) of every well-formed record with header command ``command``."""
    out: list[tuple[int, int, bytes]] = []
    i = 0
    while True:
        j = min((k for k in (data.find(p, i) for p in PREAMBLES) if k >= 0), default=-1)
        if j < 0 or len(data) - j < 8:
            return out
        ln = data[j + 6] | (data[j + 7] << 8)
        if data[j + 3] == command and len(data) - j >= 8 + ln:
            out.append((data[j + 2], data[j + 4], data[j + 8 : j + 8 + ln]))
            i = j + 8 + ln
        else:
            i = j + 1


class LibertyClient:
    """Commands of the LIBERTY family over a link (see the module docstring)."""

    def __init__(self, link: Any, settings: DeviceSettings | None = None, *, clock=time.monotonic):
        self.link = link
        self.settings = settings or DeviceSettings()
        self.clock = clock
        self.device = "unknown"
        self.preamble = b"LY"
        self.detected: tuple[int, ...] = ()
        self.active: tuple[int, ...] = ()
        self.stations: tuple[int, ...] = ()  #: the stations to record, once configured
        self.drained_bytes = 0

    def send(self, command: str | bytes) -> None:
        data = command.encode("ascii") if isinstance(command, str) else command
        self.link.write(data + b"\r")

    def _collect(self, quiet_s: float, max_s: float) -> bytes:
        """Read until nothing arrives for ``quiet_s`` (or ``max_s`` passed)."""
        got = bytearray()
        t0 = last = self.clock()
        while True:
            chunk = self.link.read(0.02)
            now = self.clock()
            if chunk:
                got += chunk
                last = now
            elif now - last >= quiet_s or now - t0 >= max_s:
                return bytes(got)

    def stop_and_drain(self, quiet_s: float = 0.25, attempts: int = 3) -> int:
        """Stop continuous output (``p``) and discard what is still in flight; returns the bytes drained."""
        total = 0
        for _ in range(attempts):
            self.send("p")
            got = self._collect(quiet_s, 3.0)
            total += len(got)
            if len(self._collect(quiet_s, quiet_s + 0.1)) == 0:
                self.drained_bytes = total
                return total
        raise DeviceError(
            f"{self.link.name}: the tracker does not stop streaming after {attempts} 'p' commands"
        )

    def _wait_reply(self, command: int, count: int) -> list[tuple[int, int, bytes]]:
        got = bytearray()
        t0 = self.clock()
        while self.clock() - t0 < self.settings.reply_timeout_s:
            got += self.link.read(0.02)
            recs = _find_records(bytes(got), command)
            if len(recs) >= count:
                for p, name in PREAMBLES.items():
                    if p in got:
                        self.preamble, self.device = p, name
                        break
                return recs
        return _find_records(bytes(got), command)

    def query_stations(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Ask the active-station state (Ctrl-U 0): (detected, active) station numbers."""
        self.send(b"\x150")
        recs = self._wait_reply(CMD_STATIONS, 1)
        if not recs or len(recs[0][2]) < 4:
            raise DeviceError(
                f"{self.link.name}: no answer to the active-station query (Ctrl-U 0): is it a LIBERTY?"
            )
        det, act = np.frombuffer(recs[0][2][:4], dtype="<u2")
        self.detected = tuple(i + 1 for i in range(16) if int(det) >> i & 1)
        self.active = tuple(i + 1 for i in range(16) if int(act) >> i & 1)
        return self.detected, self.active

    def poll(self, n_stations: int) -> np.ndarray:
        """One single-poll record per station, decoded with the output list set (structured array)."""
        self.send("P")
        recs = self._wait_reply(CMD_POLL, n_stations)
        want = payload_size(self.settings.output_list)
        if len(recs) < n_stations:
            raise DeviceError(f"{self.link.name}: {len(recs)} of {n_stations} stations answered a poll")
        bad = [len(r[2]) for r in recs if len(r[2]) != want]
        if bad:
            raise DeviceError(
                f"{self.link.name}: the tracker answers {bad[0]}-byte records, not the {want} bytes of output list "
                f"{self.settings.output_command()}: it did not take the output list; refused"
            )
        dt = record_dtype(self.settings.output_list)
        hdr = bytes(8)
        return np.frombuffer(b"".join(hdr + r[2] for r in recs[:n_stations]), dtype=dt)

    def configure(self) -> tuple[int, ...]:
        """Stop, drain, binary mode, stations, output list, hemisphere, rate, units -- and check them.

        Returns the stations that will be recorded. Raises DeviceError when the unit does not obey.
        """
        s = self.settings
        self.stop_and_drain()
        self.send("f1")
        self.query_stations()
        stations = self.active
        if s.stations is not None:
            missing = sorted(set(s.stations) - set(self.active))
            if missing:
                raise DeviceError(
                    f"{self.link.name}: station(s) {missing} not active (active: {list(self.active) or 'none'}); "
                    "is the sensor plugged in?"
                )
            stations = tuple(s.stations)
        if not stations:
            raise DeviceError(f"{self.link.name}: no active station: plug a sensor in")
        self.send(s.output_command())
        if s.hemisphere is not None:
            self.send("h*," + ",".join(f"{v:.3f}" for v in s.hemisphere))
        if s.rate_command:
            self.send(s.rate_command)
        self._check_units(len(self.active))
        self._collect(0.05, 0.5)  # anything unasked-for before streaming
        self.stations = stations
        return stations

    def _check_units(self, n: int) -> None:
        """Set the units and check that the unit obeys: the same (near-still) sensor polled in inches and in
        centimetres must differ by 2.54 (a unit ignoring ``u`` would otherwise be recorded in the wrong unit)."""
        pos = "position_ext" if 3 in self.settings.output_list else "position"
        self.send("u0")
        p_in = self.poll(n)[pos].astype(np.float64)
        self.send("u1")
        p_cm = self.poll(n)[pos].astype(np.float64)
        d_in, d_cm = np.linalg.norm(p_in, axis=1), np.linalg.norm(p_cm, axis=1)
        ok = d_in > 1e-3
        ratio = float(np.median(d_cm[ok] / d_in[ok])) if ok.any() else float("nan")
        if not np.isfinite(ratio) or abs(ratio / _CM_PER_IN - 1.0) > 0.05:
            raise DeviceError(
                f"{self.link.name}: positions polled after u0 and u1 differ by x{ratio:.3f}, not x2.54: the "
                "tracker does not obey the unit command; refused (its unit would be a guess)"
            )
        if self.settings.units == "in":
            self.send("u0")

    def start(self) -> None:
        """Start continuous output."""
        self.send("c")

    def stop(self) -> None:
        self.send("p")

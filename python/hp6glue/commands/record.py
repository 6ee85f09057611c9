"""``hp6glue record``: record a worker's demonstration from the LIBERTY, with live checks and a live page."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

EXIT_FAULT = 3


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "record",
        help="record a demonstration from the LIBERTY (USB or RS-232), checking it live",
        description="Record a worker's demonstration: find the tracker (USB, or --port for RS-232), stop and "
        "drain any stream, set binary output, units, the output list (frame count, timestamp, distortion, "
        "position, quaternion, trigger) and the hemisphere from the cell's source pose, and stream to OUT "
        "(append-only, fsynced twice a second, with a JSON header naming device, units, output list, "
        "stations, rate, cell and how the recording ended). Warnings (distortion, station lost, hemisphere "
        "flip, frame gaps, tip outside the calibrated volume, rate off) are printed at once. Exit code 0: "
        "recorded to the end; 2: bad input; 3: the device or the disk failed, or Ctrl-C (the file holds every "
        "whole record received and says how it ended).",
        epilog="examples:\n  hp6glue record --cell cell.toml --out demo.bin --duration 60\n"
        "  hp6glue record --cell cell.toml --out demo.bin --port /dev/ttyUSB0 --baud 921600 --sensors 1\n"
        "  hp6glue record --simulate --out d.bin && hp6glue run --recording d.bin --cell example.toml --out o",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--cell", metavar="CELL.toml", help="the cell (default with --simulate: the bundled example)"
    )
    p.add_argument(
        "--out", required=True, type=Path, metavar="FILE", help="recording to create (never overwritten)"
    )
    p.add_argument("--port", metavar="P", help="serial port (RS-232); default: the tracker on USB")
    p.add_argument(
        "--baud", type=int, default=115200, help="serial baud rate set on the unit [U] (default 115200)"
    )
    p.add_argument("--duration", type=float, metavar="S", help="seconds to record (default: until Ctrl-C)")
    p.add_argument("--sensors", metavar="1,2", help="stations to record (default: every active one)")
    p.add_argument("--units", choices=["cm", "in"], default="cm", help="position unit set on the unit")
    p.add_argument("--rate", type=float, default=240.0, metavar="HZ", help="the unit's rate per station")
    p.add_argument(
        "--rate-command", metavar="CMD", help="[U] command that sets that rate (default: none sent)"
    )
    p.add_argument("--trigger-item", default="10", metavar="N|none",
                   help="[U] output item the gun's trigger is wired to (default 10, the stylus flag)")  # fmt: skip
    p.add_argument("--distortion-max", type=int, default=0, metavar="N",
                   help="[U] warn when the distortion level (item 11) exceeds N (default 0)")  # fmt: skip
    p.add_argument("--volume", metavar="JSON", help="field calibration whose volume the tip must stay in")
    p.add_argument("--live", action="store_true", help="serve a live page on http://127.0.0.1:PORT/")
    p.add_argument("--live-port", type=int, default=8717, help="port of the live page (0: any free port)")
    p.add_argument(
        "--live-host", default="127.0.0.1", help="address of the live page (default loopback only)"
    )
    p.add_argument("--simulate", nargs="?", const="usb", choices=["usb", "serial"],
                   help="record a simulated worker from a simulated unit (fake USB bus, or a pty)")  # fmt: skip
    p.add_argument("--speed", type=float, default=1.0,
                   help="with --simulate: times real time (0: as fast as the recorder reads)")  # fmt: skip
    p.add_argument("--sim-faults", metavar="JSON", help=argparse.SUPPRESS)  # tests: SimFaults fields
    p.add_argument("--seed", type=int, default=1, help="with --simulate: the simulated worker's seed")
    p.set_defaults(func=run)


def _stations(text: str | None) -> tuple[int, ...] | None:
    from ..errors import InputError

    if not text:
        return None
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(
            f"bad --sensors {text!r} (comma-separated station numbers)", field="--sensors"
        ) from None


def _volume(path: str | None):
    """(min, max) of the field calibration's volume (keys ``volume_min_m``/``volume_max_m`` or ``points_m``)."""
    if not path:
        return None, None
    import numpy as np

    from ..errors import InputError

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if "volume_min_m" in data:
            return tuple(data["volume_min_m"]), tuple(data["volume_max_m"])
        pts = np.asarray(data["points_m"], dtype=float).reshape(-1, 3)
        return tuple(pts.min(axis=0)), tuple(pts.max(axis=0))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not a field calibration with a volume: {exc}", path=path) from None


def _printer(t0: float):
    def show(alert) -> None:
        word = "WARNING" if alert.on else "ok     "
        print(f"{alert.t:8.2f} s  {word} {alert.kind}: {alert.message}", file=sys.stderr, flush=True)

    return show


def run(args: argparse.Namespace) -> int:
    from ..capture import device, livecheck, recorder
    from ..cell import load_cell
    from ..errors import InputError
    from ..sim import liberty as devsim

    if not args.simulate and not args.cell:
        raise InputError("--cell is required (or --simulate for the bundled example)", field="--cell")
    if args.out.exists():
        raise InputError("exists: a recording is never overwritten; choose another --out", path=args.out)
    cell = load_cell(args.cell)
    trig = None if args.trigger_item.lower() == "none" else int(args.trigger_item)
    settings = device.DeviceSettings(
        units=args.units, rate_hz=args.rate, rate_command=args.rate_command, trigger_item=trig,
        hemisphere=device.hemisphere_from_cell(cell), baud=args.baud, stations=_stations(args.sensors),
    )  # fmt: skip
    sim = None
    duration = args.duration
    if args.simulate:
        worker, _ = devsim.worker_for_cell(cell, seed=args.seed)
        faults = devsim.SimFaults(**json.loads(args.sim_faults)) if args.sim_faults else devsim.SimFaults()
        unit = devsim.SimulatedLiberty(worker, faults=faults, keep_sent=False)
        speed = None if args.speed <= 0 else args.speed
        if duration is None:
            duration = worker.frames / worker.rate_hz  # one whole demonstration
        if args.simulate == "serial":
            sim = devsim.PtyLiberty(unit, speed=speed)
            link: device.SerialLink | device.UsbLink = device.SerialLink(sim.port, settings.baud)
        else:
            link = device.UsbLink(device.find_usb_device(devsim.FakeUsbBackend(unit, speed=speed)))
    try:
        if not args.simulate:
            link = device.open_link(args.port, settings)
        return _record(args, cell, settings, link, duration, device, livecheck, recorder)
    except device.DeviceError as exc:
        print(f"hp6glue record: error: {exc}", file=sys.stderr)
        return EXIT_FAULT
    finally:
        if sim is not None:
            sim.close()


def _record(args, cell, settings, link, duration, device, livecheck, recorder) -> int:
    try:
        client = device.LibertyClient(link, settings)
        stations = client.configure()
        recorder.check_bandwidth(link, client, len(client.active))
        lo, hi = _volume(args.volume)
        checks = livecheck.LiveChecks(
            livecheck.CheckSettings(distortion_max=args.distortion_max, volume_min=lo, volume_max=hi,
                                    T_marker_tip=cell.tracker.T_marker_tip, hemisphere=settings.hemisphere),
            output_list=settings.output_list, units=settings.units, stations=stations, rate_hz=settings.rate_hz,
        )  # fmt: skip
        live = None
        show = _printer(time.monotonic())
        on_alert, on_records = show, None
        if args.live:
            live = open_live_page(cell, settings, stations, host=args.live_host, port=args.live_port)
            print(f"live page: {live.url}", file=sys.stderr, flush=True)

            def on_alert(a, _show=show, _live=live):
                _show(a)
                _live.alert(a)

            on_records = live.records
        cell_facts = {"path": str(cell.path) if cell.path else None, "name": cell.name}
        print(f"recording stations {list(stations)} from {client.device} over {link.name} to {args.out}"
              + (f" for {duration:g} s" if duration else " until Ctrl-C"), file=sys.stderr, flush=True)  # fmt: skip
        old = signal.signal(signal.SIGTERM, signal.default_int_handler)
        try:
            res = recorder.record(client, args.out, header_extra={"cell": cell_facts, "simulated": bool(args.simulate)},
                                  checks=checks, duration_s=duration, on_alert=on_alert, on_records=on_records,
                                  stations=stations)  # fmt: skip
        finally:
            signal.signal(signal.SIGTERM, old)
            if live is not None:
                live.close()
    finally:
        link.close()
    counts = ", ".join(f"station {k}: {v}" for k, v in sorted(res.per_station.items()))
    print(f"{res.path}: {res.records} records ({counts}), {res.device_seconds:.2f} s; ended: {res.ending}"
          + (f" ({res.error})" if res.error else ""), file=sys.stderr)  # fmt: skip
    return EXIT_FAULT if res.fault else 0


def live_scene(cell) -> dict:
    """The live page's scene: glass mesh (world, m), the CAD bead paths (world, and work x-y for the top view)."""
    import numpy as np

    from ..cad import read_bead_path

    wp = cell.workpiece
    T_FW = np.asarray(wp.T_world_work, dtype=float)
    out: dict = {"mesh": None, "beads": [], "beads_xy": []}
    if wp.mesh is not None:
        import trimesh

        m = trimesh.load(wp.mesh, force="mesh")
        assert isinstance(m, trimesh.Trimesh)  # force="mesh" gives one mesh
        v = np.asarray(m.vertices, dtype=float) * wp.mesh_unit_m @ T_FW[:3, :3].T + T_FW[:3, 3]
        out["mesh"] = {
            "positions": np.round(v, 5).reshape(-1).tolist(),
            "indices": np.asarray(m.faces).reshape(-1).tolist(),
        }
    if wp.dxf is not None:
        for b in read_bead_path(dxf=wp.dxf, mesh=wp.mesh, layer=wp.bead_layer, mesh_units=wp.mesh_unit_m):
            p = np.asarray(b.points, dtype=float)
            out["beads_xy"].append(np.round(p[:, :2], 5).tolist())
            out["beads"].append(np.round(p @ T_FW[:3, :3].T + T_FW[:3, 3], 5).reshape(-1).tolist())
    return out


def open_live_page(cell, settings, stations, *, host: str = "127.0.0.1", port: int = 0):
    """Start the live page (:class:`hp6glue.capture.live.LiveServer`) with the cell's scene and three.js."""
    from ..capture.live import LiveServer
    from ..report import three_js_source

    return LiveServer(cell, settings, stations, scene=live_scene(cell), three_js=three_js_source(), host=host,
                      port=port)  # fmt: skip

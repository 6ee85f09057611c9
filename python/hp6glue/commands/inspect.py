"""``hp6glue inspect RECORDING``: what a LIBERTY recording holds and what the reader repaired."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "inspect",
        help="show a LIBERTY recording's sensors, true rate, gaps, duplicates, flips and ranges",
        description="Read a LIBERTY recording (binary, ASCII or CSV) and print, per sensor: samples, duration, "
        "the recovered sample rate and how, units and why, gaps, duplicates removed, hemisphere flips repaired, "
        "position and orientation ranges, and every issue found.",
        epilog="examples:\n  hp6glue inspect demo.csv\n  hp6glue inspect demo.bin --json\n"
        "  hp6glue inspect rec.csv --units cm --strict",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("recording", help="recording file")
    p.add_argument("--json", action="store_true", help="print the facts as JSON (SI units)")
    p.add_argument(
        "--units", choices=["in", "cm", "mm", "m"], help="position unit of the file (default: inferred)"
    )
    p.add_argument("--rate", type=float, metavar="HZ", help="tracker rate (default: recovered from the file)")
    p.add_argument("--format", choices=["binary", "ascii", "csv"], help="file format (default: detected)")
    p.add_argument("--output-list", metavar="CODES", help="LIBERTY output list, e.g. 2,7,8,0 (binary/ASCII)")
    add_read_arguments(p)
    p.set_defaults(func=run)


def add_read_arguments(p: argparse.ArgumentParser) -> None:
    """Reader flags shared by the commands that read recordings."""
    p.add_argument(
        "--columns",
        metavar="JSON",
        help="column map of a CSV in another layout: JSON text or a .json "
        'file, e.g. \'{"time": "t", "sensors": {"1": {"position": ["x","y","z"], '
        '"quaternion": ["qw","qx","qy","qz"]}}}\'',
    )
    p.add_argument("--strict", action="store_true", help="any dirt in the file is an error")


def read_options(args: argparse.Namespace) -> dict:
    """Reader options from the common command-line flags."""
    from ..errors import InputError

    opts: dict = {"strict": bool(getattr(args, "strict", False))}
    if getattr(args, "units", None):
        opts["units"] = args.units
    if getattr(args, "rate", None) is not None:
        opts["rate_hz"] = args.rate
    if getattr(args, "format", None):
        opts["format"] = args.format
    if getattr(args, "output_list", None):
        try:
            opts["output_list"] = tuple(
                int(c) for c in args.output_list.replace("O*", "").split(",") if c.strip()
            )
        except ValueError:
            raise InputError(
                f"bad output list {args.output_list!r} (comma-separated item codes)", field="--output-list"
            ) from None
    cols = getattr(args, "columns", None)
    if cols:
        import json as _json

        from ..io import read_input_text

        text = read_input_text(cols, "calibration") if cols.strip().endswith(".json") else cols
        try:
            opts["column_map"] = _json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise InputError(f"bad column map: {exc}", field="--columns") from None
        if not isinstance(opts["column_map"], dict):
            raise InputError("the column map must be a JSON object", field="--columns")
    return opts


def run(args: argparse.Namespace) -> int:
    from ..capture import read_recording

    demos = read_recording(args.recording, **read_options(args))
    facts: dict[str, Any] = {
        "recording": str(args.recording),
        "format": demos[0].format,
        "device": demos[0].device,
        "sensors": [d.summary() for d in demos],
    }
    header = _recording_header(args.recording) if demos[0].format == "hp6glue-recording" else None
    if header is not None:
        facts["recording_header"] = header
    if args.json:
        print_json(facts)
        return 0
    if args.quiet:
        return 0
    out = [f"{args.recording}: {facts['format']}, {facts['device']}, {len(demos)} sensor(s)"]
    if header is not None:
        out.append(
            f"recorded by hp6glue record over {header.get('link')}, {header.get('started_utc')} .. "
            f"{header.get('ended_utc', '?')}; ended: {header.get('ending')} ({header.get('ending_means', '')})"
        )
    for d, s in zip(demos, facts["sensors"], strict=True):
        lo = " ".join(f"{v * 1e3:.1f}" for v in s["position_min_m"])
        hi = " ".join(f"{v * 1e3:.1f}" for v in s["position_max_m"])
        out += [
            f"sensor {d.sensor}: {s['samples']} samples, {s['duration_s']:.3f} s at {d.rate_hz:g} Hz",
            f"  rate: {d.rate_method}",
            f"  units: {d.units} ({d.units_reason})",
            f"  gaps: {s['gaps']} ({s['missing_samples']} samples missing); duplicates removed: "
            f"{s['duplicates_removed']}; hemisphere flips repaired: {s['flips_repaired']}",
            f"  position range (mm): [{lo}] .. [{hi}]",
            f"  largest rotation from the first sample: {s['max_rotation_from_first_deg']:.1f} deg",
        ]
        own = [i for i in d.issues if i.sensor == d.sensor or (i.sensor is None and d is demos[0])]
        for i in own:
            out.append(f"  - {i}")
    print("\n".join(out))
    return 0


def _recording_header(path) -> dict:
    """The JSON header of an ``hp6glue record`` file."""
    from pathlib import Path

    from ..capture.recording import HEADER_SIZE, split_recording

    with Path(path).open("rb") as f:
        header, _ = split_recording(f.read(HEADER_SIZE), path)
    return header or {}

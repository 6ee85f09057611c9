"""The fuzz targets: every reader of a user's file, with its seed files and what it may raise.

A target reads one input file; the only acceptable outcomes are a result or an ``InputError`` (a typed,
one-line error naming the file). Anything else is a failure of the reader: an untyped exception, a crash,
a hang or a memory blow-up (the campaign runs each input in a child process to see the last three).

Seeds come from the project's own data (the example window's DXF and glass mesh, the HP6's URDF and link
meshes, the example cell, the glue gun), from files the project writes (simulated recordings in every
format, meshes exported in every format trimesh writes), and from the shared corpus of real JBI jobs and
LIBERTY recordings when it is there ($HP6GLUE_CORPUS).
"""

from __future__ import annotations

import functools
import io
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["ALL_TARGETS", "CLI_TARGETS", "TARGETS", "Target", "run_target", "warm_up"]

DATA = Path(str(resources.files("hp6glue") / "data"))


@dataclass(frozen=True)
class Target:
    """One reader: the file suffix its inputs get, its seeds, and the call."""

    name: str
    suffix: str
    seeds: Callable[[], list[bytes]]
    read: Callable[[Path], object]


# ---- seeds ------------------------------------------------------------------------------------------


def _corpus(sub: str, pattern: str) -> list[Path]:
    root = Path(os.environ.get("HP6GLUE_CORPUS", Path(__file__).resolve().parents[3] / "shared" / "corpus"))
    return sorted((root / sub).glob(pattern)) if (root / sub).is_dir() else []


def _head(data: bytes, lines: int) -> bytes:
    return b"\n".join(data.split(b"\n")[:lines]) + b"\n"


@functools.cache
def _frames():
    from hp6glue.capture.simulate import simulate_pivot

    return simulate_pivot(n=60, seed=3)


def _written(write: Callable[[Path], None]) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "f"
        write(p)
        return p.read_bytes()


def _seeds_binary() -> list[bytes]:
    from hp6glue.capture.writers import binary_bytes

    return [binary_bytes(_frames()), binary_bytes(_frames(), output_list=(2, 7, 8, 9, 1), units="cm")]


def _seeds_ascii() -> list[bytes]:
    from hp6glue.capture.writers import write_ascii

    return [
        _written(lambda p: write_ascii(p, _frames())),
        _written(lambda p: write_ascii(p, _frames(), units="cm")),
    ]


def _seeds_csv() -> list[bytes]:
    from hp6glue.capture.writers import write_corpus_csv, write_fieldtrip_csv

    out = [_head(p.read_bytes(), 120) for p in _corpus("liberty", "*.csv")]
    out.append(_written(lambda p: write_corpus_csv(p, _frames())))
    out.append(_written(lambda p: write_fieldtrip_csv(p, _frames())))
    return out


def _seeds_jbi() -> list[bytes]:
    out = [p.read_bytes() for p in _corpus("jbi", "*.JBI")]
    out.append(
        b"/JOB\r\n//NAME T1\r\n//POS\r\n///NPOS 2,0,0,0,0,0\r\n///TOOL 0\r\n///POSTYPE PULSE\r\n///PULSE\r\n"
        b"C00000=0,0,0,0,0,0\r\nC00001=1000,-2000,3000,100,-200,300\r\n//INST\r\n///DATE 2024/01/01 00:00\r\n"
        b"///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\nMOVJ C00000 VJ=10.00\r\nMOVL C00001 V=100.0 PL=1\r\n"
        b"DOUT OT#(1) ON\r\nTIMER T=0.50\r\nEND\r\n"
    )
    return out


def _seeds_dxf() -> list[bytes]:
    import ezdxf

    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    a = {"layer": "BEAD"}
    msp.add_lwpolyline(
        [(0, 0, 0), (100, 0, 0.3), (100, 50, 0), (0, 50, -0.2)], format="xyb", close=True, dxfattribs=a
    )
    msp.add_spline([(0, 0), (30, 40), (60, -10), (90, 20)], dxfattribs=a)
    msp.add_ellipse((50, 25), major_axis=(40, 0), ratio=0.5, dxfattribs=a)
    msp.add_arc((10, 10), 5, 0, 120, dxfattribs=a)
    msp.add_line((0, 0), (10, 10), dxfattribs=a)
    blk = doc.blocks.new("B")
    blk.add_circle((0, 0), 3)
    msp.add_blockref("B", (20, 20), dxfattribs=a)
    stream = io.StringIO()
    doc.write(stream)
    return [stream.getvalue().encode("utf-8"), (DATA / "example/window.dxf").read_bytes()]


@functools.cache
def _small_mesh():
    import trimesh

    return trimesh.creation.icosphere(subdivisions=1, radius=0.1)


def _seeds_mesh(file_type: str) -> Callable[[], list[bytes]]:
    def seeds() -> list[bytes]:
        m = _small_mesh()
        out = [m.export(file_type=file_type)]
        if file_type == "stl":
            out += [
                (DATA / "robots/motoman_hp6/meshes/base_link.stl").read_bytes(),
                m.export(file_type="stl_ascii"),
            ]
        if file_type == "ply":
            out.append(m.export(file_type="ply", encoding="ascii"))
        return [o if isinstance(o, bytes) else o.encode("utf-8") for o in out]

    return seeds


def _seeds_gltf() -> list[bytes]:
    # a self-contained glTF: its buffer embedded as a data URI
    return [_small_mesh().export(file_type="gltf", embed_buffers=True)["model.gltf"]]


def _seeds_dae() -> list[bytes]:
    return [
        b'<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">'
        b'<library_geometries><geometry id="g"><mesh><source id="p"><float_array id="pa" count="9">0 0 0 1 0 0 0 1 0'
        b'</float_array><technique_common><accessor source="#pa" count="3" stride="3"><param name="X" type="float"/>'
        b'<param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>'
        b'<vertices id="v"><input semantic="POSITION" source="#p"/></vertices><triangles count="1">'
        b'<input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles></mesh></geometry>'
        b'</library_geometries><library_visual_scenes><visual_scene id="s"><node><instance_geometry url="#g"/>'
        b'</node></visual_scene></library_visual_scenes><scene><instance_visual_scene url="#s"/></scene></COLLADA>'
    ]


def _seeds_cell() -> list[bytes]:
    text = (DATA / "cells/example.toml").read_text(encoding="utf-8")
    return [text.replace('"../example/', f'"{DATA / "example"}/').encode("utf-8")]


def _seeds_urdf() -> list[bytes]:
    text = (DATA / "robots/motoman_hp6/motoman_hp6.urdf").read_text(encoding="utf-8")
    return [
        text.replace('filename="meshes/', f'filename="{DATA / "robots/motoman_hp6/meshes"}/').encode("utf-8")
    ]


def _seeds_calibration() -> list[bytes]:
    T = np.eye(4)
    T[:3, 3] = (0.02, -0.01, 0.16)
    d = {
        "T_marker_tip": T.tolist(),
        "T_work_source": np.eye(4).tolist(),
        "pivot": {"rms_mm": 0.4},
        "notes": ["x"],
    }
    return [json.dumps(d, indent=2).encode("utf-8")]


def _seeds_tracker_cal() -> list[bytes]:
    """A tracker-cal.json as FieldCalibration.save writes it: a fitted polynomial and a B-spline field."""
    from hp6glue.calibrate.field_model import FieldModel, fit_coefficients
    from hp6glue.calibrate.tracker import FieldCalibration

    rng = np.random.default_rng(7)
    lo, hi = np.array([-0.3, -0.4, 0.1]), np.array([0.5, 0.4, 0.6])
    p = lo + (hi - lo) * rng.random((60, 3))
    out = []
    for kind, size in (("polynomial", 2), ("bspline", 2)):
        m = FieldModel(kind, size, 1e-4, lo, hi)
        m.coef = fit_coefficients(m, m.basis(p), 1e-3 * rng.normal(size=(60, 6)), np.ones(60))
        T = np.eye(4)
        T[:3, 3] = (0.9, 0.1, 0.2)
        cal = FieldCalibration(T, np.eye(4), m, 1e-4, 2e-4, {"name": "example", "fingerprint": "abc"},
                               {"poses_used": 60}, np.diag([1e-8] * 3 + [1e-8] * 3))  # fmt: skip
        out.append(_written(cal.save))
    return out


def _seeds_cal_poses() -> list[bytes]:
    """A poses.json in the layout the calibration planner writes (three poses)."""
    poses = []
    for k in range(3):
        T = np.eye(4)
        T[:3, 3] = (0.8 + 0.05 * k, 0.1 * k, 0.5)
        poses.append({"index": k, "T_base_flange": T.tolist(), "q_rad": [0.1 * k] * 6, "move_s": 1.5,
                      "hold_start_s": 3.5 * k, "hold_s": 2.0})  # fmt: skip
    d = {"what": "hp6glue tracker calibration poses", "job": "CALIB.JBI",
         "cell": {"name": "example", "fingerprint": "abc"}, "T_flange_sensor_nominal": np.eye(4).tolist(),
         "T_base_source_nominal": None, "hold_s": 2.0, "vj_pct": 20.0, "duration_s": 12.5, "poses": poses}  # fmt: skip
    return [json.dumps(d, indent=1).encode("utf-8")]


def _read_tracker_cal(path: Path) -> object:
    from hp6glue.calibrate.tracker import FieldCalibration

    cal = FieldCalibration.load(path)
    return cal.correct(np.array([[0.1, 0.0, 0.3]]), np.array([[1.0, 0.0, 0.0, 0.0]]))  # and evaluate it


def _read_cal_poses(path: Path) -> object:
    from hp6glue.calibrate.tracker_plan import load_poses

    return load_poses(path)


def _seeds_points() -> list[bytes]:
    return [
        b"name,source_x_mm,source_y_mm,source_z_mm,work_x_mm,work_y_mm,work_z_mm\n"
        b"a,100,0,0,0,0,0\nb,200,10,0,100,10,0\nc,150,90,5,50,90,5\nd,120,40,2,20,40,2\n"
    ]


# ---- readers ----------------------------------------------------------------------------------------


def _read_recording(path: Path) -> object:
    from hp6glue.capture import read_recording

    return read_recording(path)


def _read_jbi(path: Path) -> object:
    from hp6glue.inform import parse_job

    return parse_job(path)


def _read_dxf(path: Path) -> object:
    from hp6glue.cad.dxf import read_dxf_layer

    return read_dxf_layer(path, "BEAD", units="mm")


def _read_mesh(path: Path) -> object:
    from hp6glue import _core
    from hp6glue.meshes import read_mesh

    v, t = read_mesh(path)
    scene = _core.CollisionScene()  # through the C++ core: its own index checks and FCL's BVH
    scene.add_body("m", 0, _core.Shape.mesh(v, t, "m"), np.eye(4))
    return len(t)


def _read_cell(path: Path) -> object:
    from hp6glue.cell import load_cell

    return load_cell(path)


def _read_urdf(path: Path) -> object:
    from hp6glue.collision import Scene
    from hp6glue.robot import Robot

    return Scene(Robot.from_urdf(path))


def _read_calibration(path: Path) -> object:
    from hp6glue.calibrate import Calibration

    return Calibration.load(path)


def _read_points(path: Path) -> object:
    from hp6glue.commands.calibrate import read_points

    return read_points(path)


def _cli(argv: Callable[[Path], list[str]]) -> Callable[[Path], object]:
    """A CLI command on the input: exit 0-3 with at most one error line and no traceback, else a failure."""

    def read(path: Path) -> object:
        import contextlib
        import logging

        from hp6glue.cli import main

        # a worker runs many commands: the CLI's logging.basicConfig must bind a handler to this call's
        # stderr, not to an earlier call's
        root = logging.getLogger()
        for handler in root.handlers[:]:
            root.removeHandler(handler)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv(path))
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip() and not ln.startswith("WARNING")]
        if code not in (0, 1, 2, 3) or "Traceback" in err.getvalue() or (code == 2 and len(lines) != 1):
            raise AssertionError(f"exit {code}: {err.getvalue()[-300:]!r}")
        return code

    return read


_FIXTURES: dict[str, Path] = {}


def _fixture(name: str) -> str:
    """A file a CLI target needs beside its fuzzed input, made once per process in a temporary folder
    removed at exit: the demo's simulated ``recording`` and ``calibration`` (no field distortion), and a
    36-pose tracker calibration plan (``poses``) with its simulated run (``calibration_run``)."""
    if not _FIXTURES:
        import atexit
        import shutil
        import tempfile

        from hp6glue.calibrate.tracker_plan import load_poses, plan_tracker_calibration
        from hp6glue.capture.writers import write_binary
        from hp6glue.cell import load_cell
        from hp6glue.pipeline import prepare_demo_inputs
        from hp6glue.sim.robot_run import random_calibration_world, simulate_calibration_run

        d = Path(tempfile.mkdtemp(prefix="hp6glue-fuzz-"))
        atexit.register(shutil.rmtree, d, True)
        inputs = prepare_demo_inputs(d / "demo", seed=2, field=False)
        cell = load_cell(None)
        plan_tracker_calibration(cell, d / "calib", n_poses=36, hold_s=1.0)
        poses = load_poses(d / "calib" / "poses.json")
        T_bs, T_fs, field = random_calibration_world(cell, poses, 0)
        rec, _truth = simulate_calibration_run(d / "calib" / "CALIB.JBI", cell, T_base_source=T_bs,
                                               T_flange_sensor=T_fs, field=field, seed=0)  # fmt: skip
        write_binary(d / "calib" / "run.bin", rec)
        _FIXTURES.update(recording=inputs["recording"], calibration=inputs["calibration"],
                         poses=d / "calib" / "poses.json", calibration_run=d / "calib" / "run.bin")  # fmt: skip
    return str(_FIXTURES[name])


def _seeds_cal_poses_planned() -> list[bytes]:
    return [Path(_fixture("poses")).read_bytes()]


def _seeds_cell_for_run() -> list[bytes]:
    _fixture("recording")  # made here, in the parent, so every forked child finds it
    return _seeds_cell()


def _run_argv(p: Path) -> list[str]:
    return ["run", "--recording", _fixture("recording"), "--calibration", _fixture("calibration"), "--cell",
            str(p), "--out", str(p.parent / "run-out"), "--json", "--no-progress"]  # fmt: skip


def _view_argv(p: Path) -> list[str]:
    return ["view", "--cell", str(p), "--out", str(p.parent / "view.html"), "--json"]


def _solve_argv(p: Path) -> list[str]:
    return ["calibrate", "tracker", "solve", "--recording", _fixture("calibration_run"), "--poses", str(p),
            "--out", str(p.parent / "tracker-cal.json"), "--json"]  # fmt: skip


def _card(path: Path) -> str:
    card = path.parent / "card"
    card.mkdir(exist_ok=True)
    return str(card)


CLI_TARGETS: dict[str, Target] = {
    t.name: t
    for t in (
        Target("cli_inspect", ".bin", _seeds_binary, _cli(lambda p: ["inspect", str(p), "--json"])),
        Target("cli_job_show", ".JBI", _seeds_jbi, _cli(lambda p: ["job", "show", str(p), "--json"])),
        Target("cli_validate", ".JBI", _seeds_jbi, _cli(lambda p: ["validate", str(p), "--json"])),
        Target(
            "cli_register", ".csv", _seeds_points, _cli(lambda p: ["calibrate", "register", str(p), "--json"])
        ),
        Target(
            "cli_upload", ".JBI", _seeds_jbi, _cli(lambda p: ["upload", str(p), "--to", "media:" + _card(p)])
        ),
        Target("cli_pivot", ".bin", _seeds_binary, _cli(lambda p: ["calibrate", "pivot", str(p), "--json"])),
        Target("cli_view", ".toml", _seeds_cell, _cli(_view_argv)),
        Target("cli_run", ".toml", _seeds_cell_for_run, _cli(_run_argv)),
        Target("cli_tracker_solve", ".json", _seeds_cal_poses_planned, _cli(_solve_argv)),
    )
}


TARGETS: dict[str, Target] = {
    t.name: t
    for t in (
        Target("recording_binary", ".bin", _seeds_binary, _read_recording),
        Target("recording_ascii", ".txt", _seeds_ascii, _read_recording),
        Target("recording_csv", ".csv", _seeds_csv, _read_recording),
        Target("jbi", ".JBI", _seeds_jbi, _read_jbi),
        Target("dxf", ".dxf", _seeds_dxf, _read_dxf),
        Target("mesh_stl", ".stl", _seeds_mesh("stl"), _read_mesh),
        Target("mesh_obj", ".obj", _seeds_mesh("obj"), _read_mesh),
        Target("mesh_ply", ".ply", _seeds_mesh("ply"), _read_mesh),
        Target("mesh_off", ".off", _seeds_mesh("off"), _read_mesh),
        Target("mesh_glb", ".glb", _seeds_mesh("glb"), _read_mesh),
        Target("mesh_gltf", ".gltf", _seeds_gltf, _read_mesh),
        Target("mesh_dae", ".dae", _seeds_dae, _read_mesh),
        Target("cell", ".toml", _seeds_cell, _read_cell),
        Target("urdf", ".urdf", _seeds_urdf, _read_urdf),
        Target("calibration", ".json", _seeds_calibration, _read_calibration),
        Target("points", ".csv", _seeds_points, _read_points),
        Target("tracker_cal", ".json", _seeds_tracker_cal, _read_tracker_cal),
        Target("cal_poses", ".json", _seeds_cal_poses, _read_cal_poses),
    )
}


#: Every target: the readers and the CLI commands.
ALL_TARGETS: dict[str, Target] = {**TARGETS, **CLI_TARGETS}


def warm_up() -> None:
    """Import every reader's libraries in the parent, so that each forked child starts with them loaded."""
    import importlib

    for m in ("trimesh", "trimesh.exchange.load", "ezdxf", "ezdxf.recover", "hp6glue.cli", "hp6glue.meshes",
              "hp6glue.cad.dxf", "hp6glue.capture", "hp6glue.inform", "hp6glue.cell", "hp6glue.calibrate",
              "hp6glue.collision", "hp6glue.robot", "hp6glue.pipeline", "hp6glue.plan", "hp6glue.transfer",
              "hp6glue.commands.calibrate", "hp6glue.commands.inspect", "hp6glue.commands.job",
              "hp6glue.commands.validate", "hp6glue.commands.transfer"):  # fmt: skip
        importlib.import_module(m)


def run_target(target: Target, data: bytes, workdir: Path) -> str:
    """Read ``data`` as ``target``'s file in ``workdir``: "ok" or "input_error"; anything else raises."""
    from hp6glue.errors import InputError

    path = workdir / f"input{target.suffix}"
    path.write_bytes(data)
    try:
        target.read(path)
    except InputError:
        return "input_error"
    return "ok"

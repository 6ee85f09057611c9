"""No input crashes, hangs or floods hp6glue: special files to every command that reads a file, corrupt
meshes named by a cell, hostile cell values, and the checked reads of hp6glue.io (issue 20).

The special-file cases run the installed console script (a real process, so a crash would show as a
signal) and measure its peak memory with wait4.
"""

from __future__ import annotations

import os
import select
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hp6glue.errors import InputError
from hp6glue.io import MAX_BYTES, check_input_file, json_ready, read_input_bytes, read_input_text

HP6GLUE = str(Path(sys.executable).with_name("hp6glue"))
PEAK_MB = 200.0


@pytest.fixture(scope="module")
def special(tmp_path_factory) -> dict[str, Path]:
    """The hostile files: a 2 GB sparse file, a FIFO, a symlink loop, a directory and /dev/zero."""
    d = tmp_path_factory.mktemp("special")
    sparse = d / "sparse.bin"
    with open(sparse, "wb") as f:
        f.truncate(2 << 30)
    fifo = d / "fifo"
    os.mkfifo(fifo)
    (d / "loop_a").symlink_to(d / "loop_b")
    (d / "loop_b").symlink_to(d / "loop_a")
    (d / "folder").mkdir()
    return {
        "sparse": sparse,
        "fifo": fifo,
        "loop": d / "loop_a",
        "dir": d / "folder",
        "zero": Path("/dev/zero"),
    }


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    from hp6glue.cell import example_cell_path

    d = tmp_path_factory.mktemp("good")
    src = example_cell_path()
    cell = d / "cell.toml"
    cell.write_text(
        src.read_text(encoding="utf-8").replace('"../example/', f'"{src.parent.parent / "example"}/'), "utf-8"
    )
    job = d / "JOB.JBI"
    # one position the example cell's robot reaches (BASE frame, TOOL 1), so validate builds the scene
    job.write_bytes(
        b"/JOB\r\n//NAME JOB\r\n//POS\r\n///NPOS 1,0,0,0,0,0\r\n///TOOL 1\r\n///POSTYPE BASE\r\n///RECTAN\r\n"
        b"///RCONF 1,0,0,0,0,0\r\nC00000=883.932,0.000,281.294,180.00,7.40,0.00\r\n//INST\r\n"
        b"///DATE 2026/01/01 00:00\r\n///ATTR SC,RW\r\n///GROUP1 RB1\r\nNOP\r\nMOVJ C00000 VJ=10.00\r\nEND\r\n"
    )
    (d / "card").mkdir()
    return {"cell": cell, "job": job, "card": d / "card", "out": d / "out"}


def _argvs(x: str, good: dict[str, Path]) -> dict[str, list[str]]:
    """Every command and option that reads a file, with ``x`` in that place."""
    c, j = str(good["cell"]), str(good["job"])
    run = ["run", "--recording", c, "--cell", c, "--out", str(good["out"])]
    solve = ["calibrate", "tracker", "solve", "--out", str(good["out"] / "tracker-cal.json")]
    return {
        "inspect": ["inspect", x],
        "job show": ["job", "show", x],
        "validate": ["validate", x],
        "validate --cell": ["validate", j, "--cell", x],
        "run --recording": ["run", "--recording", x, "--cell", c, "--out", str(good["out"])],
        "run --cell": ["run", "--recording", c, "--cell", x, "--out", str(good["out"])],
        "run --dxf": [*run, "--dxf", x],
        "run --mesh": [*run, "--mesh", x],
        "run --calibration": [*run, "--calibration", x],
        "view JOB": ["view", x],
        "view --cell": ["view", j, "--cell", x],
        "calibrate pivot": ["calibrate", "pivot", x],
        "calibrate register": ["calibrate", "register", x],
        # tracker solve reads the cell, then poses.json, then the recording
        "calibrate tracker solve --cell": [*solve, "--cell", x, "--poses", c, "--recording", c],
        "calibrate tracker solve --poses": [*solve, "--cell", c, "--poses", x, "--recording", c],
        "calibrate tracker plan --cell": [
            "calibrate",
            "tracker",
            "plan",
            "--cell",
            x,
            "--out",
            str(good["out"]),
        ],
        "run --field-calibration": [*run, "--field-calibration", x],
        "upload": ["upload", x, "--to", "media:" + str(good["card"])],
    }


# The measured command runs as the grandchild of a small launcher: a process forked from pytest keeps pytest's
# own peak RSS in its ru_maxrss across exec (Linux carries the high-water mark over), which would count the test
# runner's memory, not the command's.
_LAUNCHER = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as f:
    f.write(str(usage.ru_maxrss))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def _run_measured(argv: list[str]) -> tuple[int, str, float]:
    """Exit code, stderr and peak RSS (MB, from wait4 in the launcher) of one hp6glue process."""
    import tempfile

    fd, rss_file = tempfile.mkstemp(suffix=".rss")
    os.close(fd)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        os.setpgid(0, 0)
        os.close(r)
        os.dup2(w, 2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.execv(sys.executable, [sys.executable, "-S", "-c", _LAUNCHER, rss_file, HP6GLUE, *argv])
    os.close(w)
    chunks = []
    deadline = time.monotonic() + 60
    while True:
        ready, _, _ = select.select([r], [], [], max(0.0, deadline - time.monotonic()))
        if not ready:  # a hang: kill it and its launcher, and the assertion below reports it
            os.killpg(pid, 9)
            chunks.append(b"(killed after 60 s)")
            break
        chunk = os.read(r, 65536)
        if not chunk:
            break
        chunks.append(chunk)
    os.close(r)
    _, status, _ = os.wait4(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    text = Path(rss_file).read_text()
    os.unlink(rss_file)
    peak_mb = int(text) / 1024 if text else float("inf")
    return code, b"".join(chunks).decode("utf-8", "replace"), peak_mb


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sparse", "fifo", "loop", "dir", "zero"])
def test_special_files_to_every_command_one_line_exit_2_small_memory(special, good, kind):
    from concurrent.futures import ThreadPoolExecutor

    failures = []
    cases = _argvs(str(special[kind]), good)
    with ThreadPoolExecutor(max_workers=4) as pool:  # the child execs at once: forking from a thread is safe
        results = dict(zip(cases, pool.map(_run_measured, cases.values()), strict=True))
    for what, (code, err, rss) in results.items():
        lines = [ln for ln in err.splitlines() if ln.strip()]
        ok = (
            code == 2
            and len(lines) == 1
            and "error:" in lines[0]
            and "Traceback" not in err
            and rss < PEAK_MB
        )
        if not ok:
            failures.append(f"{what}: exit {code}, {rss:.0f} MB, stderr {err[-300:]!r}")
    assert not failures, "\n".join(failures)


# ---------------------------------------------------------------------------------------------- io helpers
def test_checked_reads_refuse_special_files_without_reading_them(special):
    for kind, path in special.items():
        with pytest.raises(InputError) as ei:
            read_input_bytes(path, "job")
        assert str(path) in str(ei.value) or "loop" in str(ei.value), kind
        with pytest.raises(InputError):
            check_input_file(path, "job")
    with pytest.raises(InputError, match="usable file name"):
        read_input_bytes("a\0b", "cell")
    with pytest.raises(InputError, match="too long"):
        read_input_bytes("x" * 5000, "cell")
    assert set(MAX_BYTES) >= {"cell", "job", "urdf", "calibration", "recording", "dxf", "mesh", "upload"}


def test_text_reads_name_line_and_column_of_a_bad_byte(tmp_path):
    p = tmp_path / "c.toml"
    p.write_bytes(b"a = 1\nb = '\xff'\n")
    with pytest.raises(InputError) as ei:
        read_input_text(p, "cell")
    assert ei.value.line == 2 and ei.value.column == 6
    p.write_bytes(b"\xef\xbb\xbfa = 1\n")
    assert read_input_text(p, "cell") == "a = 1\n"


def test_json_ready_makes_valid_json():
    import json

    d = {"a": float("inf"), "b": [np.float64("nan"), 1.5], "c": np.arange(3), "d": (np.int64(2),)}
    text = json.dumps(json_ready(d), allow_nan=False)
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": [0, 1, 2], "d": [2]}


# ---------------------------------------------------------------------------------------------- meshes
def _corrupt_meshes(tmp_path: Path) -> dict[str, bytes]:
    return {
        "truncated.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
        b"property float y\nproperty float z\nelement face 10\nproperty list uchar int vertex_indices\nend_h",
        "huge_count.off": b"OFF\n99999999999 99999999999 0\n0 0 0\n",
        "bad_index.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 400\n",
        "nan.stl": b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\nvertex 0 1 0\n"
        b"endloop\nendfacet\nendsolid s\n",
        "far.obj": b"v 0 0 0\nv 1e30 0 0\nv 0 1 0\nf 1 2 3\n",
        "garbage.dae": b"<?xml version='1.0'?><COLLADA><library_geometries><geometry><mesh><source>"
        + b"\x00\xff" * 50,
        "not_xml.dae": b"\x00\x01\x02 no collada here",
        "unknown.xyz3": b"whatever",
        "empty.stl": b"",
    }


def test_corrupt_meshes_are_input_errors_naming_the_file(tmp_path):
    from hp6glue.meshes import read_mesh

    for name, data in _corrupt_meshes(tmp_path).items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(InputError) as ei:
            read_mesh(p)
        assert name in str(ei.value), (name, str(ei.value))


def test_triangle_budget_and_degenerate_meshes(tmp_path):
    from hp6glue.meshes import read_mesh, validate_mesh

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(InputError, match="budget"):
        validate_mesh(v, np.tile([0, 1, 2], (11, 1)), "m", max_triangles=10)
    with pytest.raises(InputError, match="degenerate"):
        validate_mesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), [[0, 1, 2]], "m")
    with pytest.raises(InputError, match="out of range"):
        validate_mesh(v, [[0, 1, -1]], "m")
    with pytest.raises(InputError, match="real"):
        validate_mesh(v.astype(complex), [[0, 1, 2]], "m")
    _, tt = validate_mesh(v, [[0, 1, 2], [0, 0, 1]], "m")  # the zero-area triangle is dropped
    assert tt.tolist() == [[0, 1, 2]] and tt.dtype == np.int32
    p = tmp_path / "t.obj"
    p.write_text("v 0 0 0\nv 1000 0 0\nv 0 1000 0\nf 1 2 3\n")
    v2, _ = read_mesh(p, scale=0.001)
    assert np.allclose(v2.max(axis=0), [1, 1, 0])


def test_assimp_only_format_is_read_in_an_isolated_child(tmp_path):
    from hp6glue.meshes import read_mesh

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fuzz"))
    from fuzz_targets import _seeds_dae

    p = tmp_path / "tri.dae"
    p.write_bytes(_seeds_dae()[0])
    v, t = read_mesh(p)
    assert t.shape == (1, 3) and np.allclose(np.sort(np.abs(v).sum(axis=1)), [0, 1, 1])


def test_validate_with_a_corrupt_environment_mesh_is_one_line_exit_2(good, tmp_path):
    for name, data in _corrupt_meshes(tmp_path).items():
        if name.startswith(("unknown", "empty")):
            continue
        mesh = tmp_path / name
        mesh.write_bytes(data)
        cell = tmp_path / f"cell_{name}.toml"
        cell.write_text(
            good["cell"].read_text(encoding="utf-8")
            + f'\n[[environment]]\nname = "bad"\nkind = "mesh"\nmesh = "{mesh}"\nmesh_unit = "m"\n',
            encoding="utf-8",
        )
        code, err, _ = _run_measured(["validate", str(good["job"]), "--cell", str(cell)])
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and name in lines[0], (name, code, err[-400:])


# ---------------------------------------------------------------------------------------------- core bounds
def test_core_refuses_unbounded_steps_and_huge_shapes():
    from hp6glue import _core
    from hp6glue.collision import Scene
    from hp6glue.robot import Robot

    robot = Robot.hp6()
    T = robot.fk(np.zeros(6))[None]
    t0 = time.perf_counter()
    for kw in ({"spin_range": (-np.pi, np.pi), "spin_step": 1e-12}, {"spin_range": (-np.inf, np.inf)}):
        with pytest.raises(ValueError, match="spin"):
            robot.path_ik(np.repeat(T, 5, axis=0), **kw)
    assert time.perf_counter() - t0 < 5.0  # refused before allocating, not after 2 GB
    with pytest.raises(ValueError):
        _core.Shape.box(np.array([1e308, 1.0, 1.0]))
    scene = Scene()
    with pytest.raises(ValueError):
        scene.add_box(
            "far", (1, 1, 1), pose=np.array([[1, 0, 0, 1e9], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        )
    with pytest.raises(ValueError, match="max_step"):
        scene.check_motion(np.zeros((2, 6)), max_step=1e-12)


def test_rconf_of_nan_and_complex_arrays_are_refused():
    from hp6glue import _core
    from hp6glue.collision import Scene
    from hp6glue.robot import Robot

    robot = Robot.hp6()
    with pytest.raises(ValueError, match="finite"):
        robot.rconf(np.full(6, np.nan))
    with pytest.raises(ValueError, match="complex"):
        robot.fk(np.zeros(6) + 1j)
    with pytest.raises(ValueError, match="complex"):  # a float64 array argument of the C++ bindings
        _core.CollisionScene().add_body("b", 0, _core.Shape.sphere(1.0), np.eye(4) + 0j)
    with pytest.raises(ValueError, match="complex"):
        Scene().add_box("b", np.ones(3) + 1j)

"""Mesh files read so that no file can take the process down: trimesh for the formats it reads, assimp
in a child process with memory and time limits for the few only assimp reads, one validation for both.

- STL, OBJ, PLY, OFF, glTF/GLB are read by trimesh (pure Python and numpy: a bad file is an exception,
  never a crash), from bytes read through :func:`hp6glue.io.read_input_bytes` (regular file, size limit).
  A glTF's external buffers are read the same way and only from the glTF's own folder.
- COLLADA (.dae), 3DS and FBX are read by assimp, whose importers can crash or spin on a corrupt file:
  after a size and header check, in a child process limited to :data:`ASSIMP_MEMORY_LIMIT` bytes of
  address space, :data:`ASSIMP_CPU_LIMIT` s of CPU time and :data:`ASSIMP_TIME_LIMIT` s of wall-clock
  time; a crash, a limit or an error there is an InputError naming the file.
- Both results pass :func:`validate_mesh`: finite coordinates within :data:`MAX_COORDINATE` m, integer
  indices in range, at most :data:`MAX_TRIANGLES` triangles, zero-area triangles dropped, at least one
  left. The C++ core checks the indices again (it never trusts its caller).

Example
-------
>>> v, t = read_mesh("glass.stl", scale=0.001)   # (V, 3) m, (T, 3) int32
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import signal
import struct
import subprocess
import sys
import tempfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError
from .io import check_input_file, display_name, raised_in, read_input_bytes

__all__ = [
    "ASSIMP_CPU_LIMIT",
    "ASSIMP_FORMATS",
    "ASSIMP_MEMORY_LIMIT",
    "ASSIMP_TIME_LIMIT",
    "MAX_COORDINATE",
    "MAX_TRIANGLES",
    "TRIMESH_FORMATS",
    "read_mesh",
    "read_trimesh",
    "validate_mesh",
]

Array = NDArray[np.float64]

#: Triangle budget of one mesh file: ~100 MB as binary STL, far above any cell object or link mesh.
MAX_TRIANGLES = 2_000_000
#: Largest coordinate magnitude (m, after scale) of a mesh for the collision scene: a robot cell is tens
#: of metres; beyond this FCL's bounding volumes lose the precision a millimetre clearance needs.
MAX_COORDINATE = 1000.0
#: Limits of the child process that runs assimp ([U] defaults): address space (bytes), CPU time (whole
#: seconds, RLIMIT_CPU: SIGXCPU at the limit, SIGKILL a second later) and wall-clock time (s). The CPU
#: limit stops an importer that spins: on an idle machine within ~3 s of the call, well inside 5 s,
#: including the child's start (~0.4 s of CPU); it does not count the time other processes take from a
#: loaded machine, so a real file is not refused for the load. The wall-clock limit ends a child that
#: blocks without using CPU. A real COLLADA/3DS/FBX cell object loads in well under a second (a larger
#: one: convert it to STL or glTF, which trimesh reads in-process with no such limits).
ASSIMP_MEMORY_LIMIT = 2 << 30
ASSIMP_CPU_LIMIT = 3
ASSIMP_TIME_LIMIT = 30.0

#: File suffix -> trimesh file type.
TRIMESH_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off", ".gltf": "gltf", ".glb": "glb"}
#: File suffix -> what the file must start with (after whitespace) before assimp sees it.
ASSIMP_FORMATS: dict[str, tuple[bytes, ...]] = {
    ".dae": (b"<?xml", b"<COLLADA"),
    ".3ds": (b"MM",),
    ".fbx": (b"Kaydara FBX Binary", b"; FBX"),
}

# What trimesh's loaders raise for a malformed file (seen in the fuzz campaign, tests/fuzz/): parsing
# errors (ValueError incl. UnicodeDecodeError and json.JSONDecodeError, struct.error, zlib.error), short or
# inconsistent data (IndexError, KeyError, EOFError), values of the wrong type (TypeError), exponents
# out of range (OverflowError), unsupported variants (NotImplementedError) and allocations a header asks
# for (MemoryError).
_TRIMESH_ERRORS = (
    ValueError,
    IndexError,
    KeyError,
    TypeError,
    EOFError,
    OverflowError,
    NotImplementedError,
    MemoryError,
    struct.error,
    zlib.error,
)


def read_mesh(
    path: str | os.PathLike[str], scale: float | ArrayLike = 1.0, *, max_triangles: int = MAX_TRIANGLES
) -> tuple[Array, NDArray[np.int32]]:
    """Read a mesh file for the collision scene.

    Parameters
    ----------
    path : path-like
        STL (binary/ASCII), OBJ, PLY, OFF, glTF/GLB (trimesh), or COLLADA, 3DS, FBX (assimp, isolated).
    scale : float or (3,) array
        Multiplies the coordinates, e.g. 0.001 for a file in millimetres.
    max_triangles : int
        The triangle budget.

    Returns
    -------
    vertices : ndarray, shape (V, 3), m
    triangles : ndarray, shape (T, 3), int32

    Raises
    ------
    hp6glue.InputError
        Not a readable regular file within the size limit, an unsupported format, a malformed file, or
        a mesh that fails :func:`validate_mesh`; the message names the file.
    """
    s = _scale(scale)
    name = display_name(path)
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix in TRIMESH_FORMATS:
        v, t = _trimesh_arrays(path, TRIMESH_FORMATS[suffix], max_triangles)
    elif suffix in ASSIMP_FORMATS:
        v, t = _assimp_isolated(path, suffix, max_triangles)
    else:
        known = ", ".join(sorted([*TRIMESH_FORMATS, *ASSIMP_FORMATS]))
        raise InputError(
            f"unsupported mesh format {suffix or '(no suffix)'!r} (supported: {known})", path=name
        )
    v = np.asarray(v)
    if v.ndim != 2 or v.shape[1] != 3 or v.dtype.kind not in "fiu":
        raise InputError(f"vertices must be real (V, 3), got {v.dtype} {v.shape}", path=name)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused by validate_mesh
        v = v.astype(np.float64) * s
    v, t = validate_mesh(v, t, name, max_triangles=max_triangles)
    if np.prod(s) < 0:  # a mirroring scale flips the winding; keep triangles facing outwards
        t = np.ascontiguousarray(t[:, [0, 2, 1]])
    return v, t


def read_trimesh(
    path: str | os.PathLike[str], scale: float | ArrayLike = 1.0, *, max_triangles: int = MAX_TRIANGLES
) -> Any:
    """:func:`read_mesh` as a ``trimesh.Trimesh`` (for the viewer and the CAD stage), not processed."""
    import trimesh

    v, t = read_mesh(path, scale, max_triangles=max_triangles)
    return trimesh.Trimesh(vertices=v, faces=t, process=False)


def validate_mesh(
    vertices: ArrayLike, triangles: ArrayLike, name: str, *, max_triangles: int = MAX_TRIANGLES
) -> tuple[Array, NDArray[np.int32]]:
    """Check a mesh for the collision scene and drop its zero-area triangles.

    Parameters
    ----------
    vertices : array_like, shape (V, 3), m
    triangles : array_like, shape (T, 3), integer vertex indices
    name : str
        Named in the messages (the file).

    Returns
    -------
    vertices : ndarray, shape (V, 3) float64
    triangles : ndarray, shape (T', 3) int32, T' <= T (zero-area triangles dropped)

    Raises
    ------
    hp6glue.InputError
        Wrong shapes or dtypes, non-finite or too-large coordinates, indices out of range, more than
        ``max_triangles`` triangles, or no triangle with an area.
    """
    v = np.asarray(vertices)
    t = np.asarray(triangles)
    if np.iscomplexobj(v) or v.dtype.kind not in "fiu" or v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"vertices must be real (V, 3), got {v.dtype} {v.shape}", path=name)
    if t.size == 0:
        raise InputError("the mesh has no triangles", path=name)
    if t.dtype.kind not in "iu" or t.ndim != 2 or t.shape[1] != 3:
        raise InputError(f"triangles must be integer (T, 3) indices, got {t.dtype} {t.shape}", path=name)
    if len(t) > max_triangles:
        raise InputError(f"{len(t)} triangles: more than the budget of {max_triangles}", path=name)
    v = np.ascontiguousarray(v, dtype=np.float64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise InputError(f"vertex {int(np.flatnonzero(bad)[0])} has a non-finite coordinate", path=name)
    if len(v) and np.abs(v).max() > MAX_COORDINATE:
        raise InputError(
            f"a coordinate of {np.abs(v).max():.3g} m is beyond the {MAX_COORDINATE:g} m of a cell "
            "(wrong mesh unit?)",
            path=name,
        )
    out_of_range = (t < 0) | (t >= len(v))
    if out_of_range.any():
        i = int(np.flatnonzero(out_of_range.any(axis=1))[0])
        raise InputError(f"triangle {i} has a vertex index out of range (0..{len(v) - 1})", path=name)
    t = t.astype(np.int32)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    extent = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    distinct = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    keep = distinct & (area2 > (1e-12 * extent) ** 2)
    if not keep.any() or extent == 0.0:
        raise InputError("the mesh is degenerate (every triangle has zero area)", path=name)
    return v, np.ascontiguousarray(t[keep])


def _scale(scale: float | ArrayLike) -> Array:
    s = np.asarray(scale)
    if np.iscomplexobj(s) or s.dtype.kind not in "fiu":
        raise InputError(f"mesh scale must be real numbers, got {s.dtype}", field="scale")
    s = np.broadcast_to(s.astype(np.float64), (3,)).copy()
    if not np.isfinite(s).all() or (s == 0).any():
        raise InputError(f"mesh scale must be finite and non-zero, got {s.tolist()}", field="scale")
    return s


# ---- trimesh ----------------------------------------------------------------------------------------


def _trimesh_arrays(path: str | os.PathLike[str], file_type: str, max_triangles: int) -> tuple[Array, Any]:
    import trimesh

    name = display_name(path)
    data = read_input_bytes(path, "mesh")
    if not data.strip():
        raise InputError("the mesh file is empty", path=name)
    if file_type in ("gltf", "glb"):
        _check_gltf_counts(data, file_type, name, max_triangles)
    resolver = _resolver(os.path.abspath(os.fspath(path))) if file_type == "gltf" else None
    try:
        with _quiet("trimesh"):  # trimesh logs the tracebacks of its own fallbacks; the error says enough
            mesh = trimesh.load(
                io.BytesIO(data), file_type=file_type, force="mesh", process=False, resolver=resolver
            )
    except InputError:
        raise
    except ModuleNotFoundError as exc:
        # trimesh guesses the encoding of text that is not UTF-8 with an optional package: no such text is a
        # mesh file this project reads
        if exc.name not in ("charset_normalizer", "chardet"):
            raise
        raise InputError(
            f"not a readable {file_type.upper()} file (text that is not UTF-8)", path=name
        ) from None
    except (*_TRIMESH_ERRORS, AssertionError, UnboundLocalError) as exc:
        if isinstance(exc, AssertionError | UnboundLocalError) and not raised_in(exc, "trimesh"):
            # trimesh's glTF reader asserts on inconsistent buffers, and reads its never-set ``access`` on a
            # glTF with meshes but no accessors (trimesh/exchange/gltf); the same errors from us are bugs
            raise
        raise InputError(
            f"not a readable {file_type.upper()} file ({type(exc).__name__}: {exc})", path=name
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("the file holds no triangles", path=name)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _check_gltf_counts(data: bytes, file_type: str, name: str, max_triangles: int) -> None:
    """Refuse a glTF whose accessors ask for more elements than the triangle budget allows, before trimesh
    allocates them (a sparse accessor is zero-filled to its count, whatever the file holds)."""
    try:
        if file_type == "glb":
            if len(data) < 20 or data[:4] != b"glTF":
                raise InputError("not a GLB file (no glTF header)", path=name)
            (length,) = struct.unpack_from("<I", data, 12)
            doc = json.loads(data[20 : 20 + length])
        else:
            doc = json.loads(data)
    except (ValueError, RecursionError, struct.error) as exc:  # JSONDecodeError, UnicodeDecodeError, nesting
        raise InputError(
            f"not a readable {file_type.upper()} file ({type(exc).__name__}: {exc})", path=name
        ) from None
    if not isinstance(doc, dict):
        raise InputError("a glTF document is a JSON object", path=name)
    limit = 3 * max_triangles
    for i, acc in enumerate(doc.get("accessors") or []):
        counts = (
            [acc.get("count"), (acc.get("sparse") or {}).get("count")] if isinstance(acc, dict) else [None]
        )
        for c in counts:
            if c is not None and not (isinstance(c, int) and 0 <= c <= limit):
                raise InputError(f"accessor {i}: count {str(c)[:30]} beyond the budget of {limit}", path=name)


@contextlib.contextmanager
def _quiet(logger: str) -> Iterator[None]:
    """Nothing below ERROR from ``logger`` while reading a file."""
    log = logging.getLogger(logger)
    old = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(old)


def _resolver(source: str) -> Any:
    """A trimesh resolver for a glTF's buffers (a class made on first use: trimesh is imported lazily)."""
    import trimesh

    class CheckedResolver(trimesh.resolvers.FilePathResolver):
        """glTF buffers only from the glTF's folder, read through the same file checks."""

        def get(self, name: str) -> bytes:
            try:
                target = self.absolute(name)
            except ValueError:
                raise InputError(
                    f"refers to {name!r} outside its folder", path=display_name(self.file_path)
                ) from None
            return read_input_bytes(target, "mesh")

    return CheckedResolver(source)


# ---- assimp, in a child process --------------------------------------------------------------------


def _assimp_isolated(path: str | os.PathLike[str], suffix: str, max_triangles: int) -> tuple[Array, Any]:
    name = display_name(path)
    check_input_file(path, "mesh")
    try:
        with open(path, "rb") as f:
            head = f.read(256).lstrip(b"\xef\xbb\xbf \t\r\n")
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror})", path=name) from None
    if not head.startswith(ASSIMP_FORMATS[suffix]):
        raise InputError(f"does not start like a {suffix[1:].upper()} file", path=name)
    with tempfile.TemporaryDirectory(prefix="hp6glue-mesh-") as tmp:
        out = os.path.join(tmp, "mesh.npz")
        cmd = [sys.executable, "-m", "hp6glue.meshes", os.fspath(path), out]
        try:
            proc = subprocess.run(
                cmd,
                capture_output=True,
                timeout=ASSIMP_TIME_LIMIT,
                preexec_fn=_limit_child,
                check=False,
            )
        except subprocess.TimeoutExpired:  # run() has killed the child
            raise InputError(
                f"assimp took more than the {ASSIMP_TIME_LIMIT:g} s limit reading the file", path=name
            ) from None
        if proc.returncode in (-signal.SIGXCPU, -signal.SIGKILL):  # RLIMIT_CPU's soft and hard limit
            raise InputError(
                f"assimp used more than the {ASSIMP_CPU_LIMIT} s CPU limit reading the file", path=name
            )
        if proc.returncode < 0:
            sig = signal.Signals(-proc.returncode).name
            raise InputError(f"assimp crashed reading the file ({sig})", path=name)
        if proc.returncode != 0:
            message = proc.stderr.decode("utf-8", "replace").strip().splitlines()
            reason = message[-1] if message else f"exit {proc.returncode}"
            raise InputError(f"assimp could not read the file: {reason}", path=name)
        with np.load(out, allow_pickle=False) as z:
            v, t = z["vertices"], z["triangles"]
    if len(t) > max_triangles:
        raise InputError(f"{len(t)} triangles: more than the budget of {max_triangles}", path=name)
    return v, t


def _limit_child() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (ASSIMP_MEMORY_LIMIT, ASSIMP_MEMORY_LIMIT))
    cpu = max(1, int(ASSIMP_CPU_LIMIT))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _child_main(argv: list[str]) -> int:
    """``python -m hp6glue.meshes IN OUT.npz``: assimp reads IN, the arrays go to OUT (run isolated)."""
    from . import _core

    src, out = argv
    try:
        v, t = _core.load_mesh(src, np.ones(3))
    except (InputError, ValueError, MemoryError) as exc:
        print(json.dumps(str(exc))[1:-1], file=sys.stderr)
        return 2
    np.savez(out, vertices=v, triangles=t)
    return 0


if __name__ == "__main__":  # pragma: no cover - the isolated child
    sys.exit(_child_main(sys.argv[1:]))

"""Small file helpers shared by the stages: atomic writes, so nothing is ever half-written on disk, and the
checked reads every reader of a user's file goes through (regular file, size limit, encoding)."""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import InputError


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success fsync and rename it over ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : path-like
        Final file name.
    mode : {"w", "wb"}
        Text or binary.
    **open_kwargs
        Passed to :func:`open` (e.g. ``encoding``, ``newline``).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp makes a private (0600) file; give the result the mode a plain open() would have given it:
        # the replaced file's mode, or 0666 less the umask for a new file.
        os.chmod(tmp, _final_mode(target))
        with os.fdopen(fd, mode, **open_kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _final_mode(target: Path) -> int:
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


# ---- reading input files --------------------------------------------------------------------------
# Every reader of a user's file goes through read_input_bytes / read_input_text / check_input_file, so a
# FIFO, a device, a directory, a symlink loop, a name the OS refuses or a file larger than its reader's
# limit is one InputError naming the file, before any parsing and without reading it. The limits (bytes)
# are per kind of file; each is far above any real file of that kind and bounds the reader's memory.

#: Size limits (bytes) of the files each reader accepts. [U] documented defaults, see docs/robustness.md.
MAX_BYTES: dict[str, int] = {
    "cell": 4 << 20,  # a cell TOML file
    "tool": 4 << 20,  # a tool TOML file
    "job": 32 << 20,  # an INFORM job: an NX100 holds a few MB of jobs in all
    "urdf": 32 << 20,
    "calibration": 64 << 20,  # calibration / pivot JSON and point lists
    "recording": 512 << 20,  # a LIBERTY recording: 1 h at 240 Hz of 16 sensors in ASCII is ~90 MB
    "dxf": 128 << 20,
    "mesh": 256 << 20,
    "upload": 32 << 20,  # a job file to send to a controller
    "parameters": 16 << 20,  # controller parameter files (ALL.PRM, RC.PRM)
}


def check_input_file(path: str | os.PathLike[str], kind: str) -> os.stat_result:
    """Check that ``path`` is a regular file within the size limit of ``kind`` (a key of ``MAX_BYTES``).

    Symlinks are followed. Returns the file's ``os.stat_result``.

    Raises
    ------
    hp6glue.InputError
        Missing, not a regular file (directory, FIFO, device, socket), a symlink loop, a name the OS
        refuses (embedded NUL, too long), unreadable, or larger than the limit.
    """
    name = display_name(path)
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:  # ValueError: embedded NUL byte
        raise InputError(_os_reason(exc), path=name) from None
    _check_stat(st, kind, name)
    return st


def read_input_bytes(path: str | os.PathLike[str], kind: str) -> bytes:
    """The whole content of a regular file of at most ``MAX_BYTES[kind]`` bytes.

    The file is opened without blocking (a FIFO never hangs) and checked on the open descriptor, so it
    cannot be swapped between the check and the read; at most the limit plus one byte is read even if
    the file grows meanwhile.

    Raises
    ------
    hp6glue.InputError
        As :func:`check_input_file`, naming the file.
    """
    name = display_name(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError) as exc:
        raise InputError(_os_reason(exc), path=name) from None
    try:
        st = os.fstat(fd)
        _check_stat(st, kind, name)
        limit = MAX_BYTES[kind]
        chunks: list[bytes] = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise InputError(f"larger than the {_size(limit)} limit for a {kind} file", path=name)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(_os_reason(exc), path=name) from None
    finally:
        os.close(fd)


def read_input_text(path: str | os.PathLike[str], kind: str, encoding: str = "utf-8") -> str:
    """:func:`read_input_bytes` decoded; a decoding error is an InputError with the line and column."""
    data = read_input_bytes(path, kind)
    return decode_text(data, display_name(path), encoding)


def decode_text(data: bytes, name: str | None, encoding: str = "utf-8") -> str:
    """``data`` decoded (a leading BOM dropped); a bad byte is an InputError naming line and column."""
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise InputError(
            f"not {encoding} text ({exc.reason}: byte 0x{data[exc.start]:02x})",
            path=name,
            line=line,
            column=column,
        ) from None
    return text.removeprefix("\ufeff")


def _check_stat(st: os.stat_result, kind: str, name: str) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"not a regular file (a {_file_kind(st.st_mode)})", path=name)
    limit = MAX_BYTES[kind]
    if st.st_size > limit:
        raise InputError(
            f"{_size(st.st_size)}: larger than the {_size(limit)} limit for a {kind} file", path=name
        )


def _file_kind(mode: int) -> str:
    for test, what in (
        (stat.S_ISDIR, "directory"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISSOCK, "socket"),
    ):
        if test(mode):
            return what
    return "special file"


def _os_reason(exc: BaseException) -> str:
    if isinstance(exc, ValueError):
        return f"not a usable file name ({exc})"
    assert isinstance(exc, OSError)
    reasons = {
        errno.ENOENT: "does not exist (file not found)",
        errno.ELOOP: "symlink loop (too many levels of symbolic links)",
        errno.ENAMETOOLONG: "file name too long",
        errno.EISDIR: "is a directory, not a file",
        errno.ENOTDIR: "a part of the path is not a directory",
        errno.EACCES: "permission denied",
    }
    return reasons.get(exc.errno or 0, exc.strerror or type(exc).__name__)


def display_name(path: str | os.PathLike[str]) -> str:
    """The file name for messages: printable, and short enough for one line."""
    s = os.fsdecode(path) if isinstance(path, (str, bytes, os.PathLike)) else str(path)
    s = s.encode("unicode_escape", "backslashreplace").decode("ascii") if not s.isprintable() else s
    return s if len(s) <= 200 else s[:90] + "..." + s[-90:]


def _size(n: int) -> str:
    for unit, k in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= k:
            return f"{n / k:.1f} {unit}"
    return f"{n} bytes"


def json_ready(obj: object) -> object:
    """``obj`` with every non-finite float (NaN, inf) replaced by None, so that ``json.dump(...,
    allow_nan=False)`` writes valid JSON (Python's default writes ``NaN`` and ``Infinity``, which no JSON
    parser accepts). numpy scalars and arrays become Python numbers and lists."""
    import math

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist) and type(obj).__module__ == "numpy":
        return json_ready(tolist())
    return obj


def raised_in(exc: BaseException, package: str) -> bool:
    """Whether ``exc`` was raised inside ``package``: the innermost frame that is ``package``'s or
    hp6glue's own is ``package``'s (so an error from a library it calls, e.g. numpy under ezdxf, counts).

    Readers use it to tell a library's complaint about a malformed file (an InputError) from a programming
    error in hp6glue's own code, which must surface as itself.
    """

    def within(name: str, pkg: str) -> bool:
        return name == pkg or name.startswith(pkg + ".")

    owner = ""
    tb = exc.__traceback__
    while tb is not None:
        name = str(tb.tb_frame.f_globals.get("__name__", ""))
        if within(name, package) or within(name, "hp6glue"):
            owner = name
        tb = tb.tb_next
    return within(owner, package)

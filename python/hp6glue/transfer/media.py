"""Removable-media transport: jobs on a mounted CompactFlash card or USB stick for the pendant's EX. MEMORY.

The NX100 loads jobs from the card as ``NAME.JBI`` files in the folder chosen on the pendant (the card's
root by default). Writes go to ``NAME.TMP`` first, are fsynced, dropped from the page cache and read back
from the medium, then renamed; the folder is fsynced after each rename or delete, so pulling the card after
a successful upload cannot lose or half-write the job.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
from pathlib import Path

from ..errors import InputError
from .base import RetryPolicy, Transport

__all__ = ["MediaTransport"]

log = logging.getLogger("hp6glue.transfer")

# Errors that may clear by themselves; EIO (card pulled, bad card), ENOSPC, EROFS, EACCES do not.
_TRANSIENT_ERRNOS = {errno.EAGAIN, errno.EBUSY, errno.EINTR, errno.ETIMEDOUT}


def _write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (os.write may write less than asked)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _drop_cache(fd: int) -> None:
    """Ask the kernel to forget the file's cached pages, so the next read comes from the medium."""
    if hasattr(os, "posix_fadvise"):
        with contextlib.suppress(OSError):
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)


class MediaTransport(Transport):
    """Jobs as files in a folder of a mounted card or stick.

    Parameters
    ----------
    folder : path-like
        The folder the pendant loads from: the mount point, or a subfolder of it.
    require_mount : bool
        Refuse a folder that is not on a mounted file system other than its parent's (guards against writing
        to the empty mount-point folder of a card that is not mounted). Off by default; the CLI warns instead.
    **kwargs
        See :class:`~hp6glue.transfer.base.Transport` (``profile``, ``backup_dir``, ``retry``, ...).
    """

    def __init__(self, folder: str | os.PathLike[str], *, require_mount: bool = False, **kwargs) -> None:
        kwargs.setdefault("retry", RetryPolicy(attempts=2, initial_delay_s=0.2))
        super().__init__(**kwargs)
        self.folder = Path(folder)
        self.target = f"media:{self.folder}"
        if not self.folder.is_dir():
            raise InputError(
                "the media folder does not exist or is not a folder (is the card mounted?)", path=self.folder
            )
        if require_mount and not self.on_mounted_medium():
            raise InputError("the folder is not on a mounted medium (is the card mounted?)", path=self.folder)

    def on_mounted_medium(self) -> bool:
        """Whether the folder, or a parent of it below '/', is a mount point."""
        p = self.folder.resolve()
        while p != p.parent:
            if os.path.ismount(p):
                return True
            p = p.parent
        return False

    def _path(self, name: str) -> Path:
        # Names reaching here are checked job names, or names listed from this folder.
        if "/" in name or "\\" in name or name in ("", ".", ".."):
            raise ValueError(f"not a plain file name: {name!r}")
        return self.folder / name

    def _sync_folder(self) -> None:
        fd = os.open(self.folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        except OSError as exc:
            if exc.errno not in (errno.EINVAL, errno.ENOTSUP):  # some file systems cannot fsync a folder
                raise
        finally:
            os.close(fd)

    def _list_files(self) -> list[str]:
        with os.scandir(self.folder) as it:
            return [e.name for e in it if e.is_file(follow_symlinks=False)]

    def _read_file(self, name: str) -> bytes:
        fd = os.open(self._path(name), os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        try:
            _drop_cache(fd)
            chunks = []
            while chunk := os.read(fd, 1 << 16):
                chunks.append(chunk)
            return b"".join(chunks)
        finally:
            os.close(fd)

    def _write_file(self, name: str, data: bytes) -> None:
        path = self._path(name)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0), 0o644)
        try:
            _write_all(fd, data)
            os.fsync(fd)
            _drop_cache(fd)
        finally:
            os.close(fd)
        self._sync_folder()

    def _rename(self, src: str, dst: str) -> None:
        os.rename(self._path(src), self._path(dst))
        self._sync_folder()

    def _delete(self, name: str) -> None:
        os.unlink(self._path(name))
        self._sync_folder()

    def _is_transient(self, exc: BaseException) -> bool:
        return isinstance(exc, OSError) and exc.errno in _TRANSIENT_ERRNOS

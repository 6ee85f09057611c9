"""Getting jobs onto and off the controller: one :class:`Transport` interface, several safe transports.

- :class:`MediaTransport`: a mounted CompactFlash card or USB stick, loaded on the pendant (EX. MEMORY);
  works with every NX100.
- :class:`FtpTransport`: the controller's FTP server (DX200 and later; [U] on NX100).

Every transport checks job names against the controller's rules, never replaces a job unless told to and
then backs it up first, never leaves a half-written job under the real name, and verifies what arrived
byte for byte. :func:`open_transport` makes a transport from a target text (``ftp://host[:port]/DIR`` or
``media:/mount/point``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TypedDict, Unpack
from urllib.parse import unquote, urlsplit

from ..errors import InputError
from ..inform.profiles import ControllerProfile
from .base import RetryPolicy, TransferResult, Transport
from .credentials import PASSWORD_ENV, Secret, read_password
from .ftp import FtpTransport
from .media import MediaTransport
from .names import PROFILES, check_job_content, job_file_name, job_name, name_in_content

__all__ = [
    "PASSWORD_ENV",
    "PROFILES",
    "FtpTransport",
    "MediaTransport",
    "RetryPolicy",
    "Secret",
    "TransferResult",
    "Transport",
    "check_job_content",
    "job_file_name",
    "job_name",
    "name_in_content",
    "open_transport",
    "read_password",
]


class TransportOptions(TypedDict, total=False):
    """The keyword options :func:`open_transport` passes on: every transport's, then FTP's only."""

    profile: str | ControllerProfile
    backup_dir: str | os.PathLike[str]
    retry: RetryPolicy | None
    use_rename: bool
    temp_suffix: str
    passive: bool
    timeout_s: float
    blocksize: int


def open_transport(
    target: str,
    *,
    user: str | None = None,
    password: Secret | None = None,
    password_file: str | os.PathLike[str] | None = None,
    **kwargs: Unpack[TransportOptions],
) -> Transport:
    """A transport for ``target``: ``ftp://host[:port][/DIR]`` or ``media:/mount/point[/folder]``.

    Parameters
    ----------
    target : str
        The controller or medium. An FTP URL may name the user (``ftp://ftp@host``) but never a password.
        Its path is the job folder relative to the login folder (none: the login folder itself).
    user : str, optional
        FTP user (default: the URL's, else ``ftp``).
    password : Secret, optional
        FTP password; default :func:`read_password` (``password_file``, else ``$HP6GLUE_FTP_PASSWORD``).
    password_file : path-like, optional
        Private file holding the FTP password.
    **kwargs
        Passed to the transport (``profile``, ``backup_dir``, ``retry``, ``timeout_s``, ``passive``, ...).

    Raises
    ------
    InputError
        An unknown scheme, a password in the URL, or a bad password file.
    """
    if target.startswith("media:"):
        folder = target[len("media:") :]
        if folder.startswith("//"):
            folder = folder[2:]
        if not folder:
            raise InputError("media: needs a folder, e.g. media:/media/cf", field="target")
        kwargs.pop("timeout_s", None)  # FTP's own options
        kwargs.pop("passive", None)
        return MediaTransport(Path(folder), **kwargs)
    if target.lower().startswith("ftp://"):
        parts = urlsplit(target)
        if parts.password is not None:
            raise InputError(
                f"never put the password in the URL; use ${PASSWORD_ENV} or --password-file", field="target"
            )
        if not parts.hostname:
            raise InputError(f"no host in {target!r}", field="target")
        try:
            port = parts.port or 21
        except ValueError:
            raise InputError(f"bad port in {target!r}", field="target") from None
        url_user = unquote(parts.username) if parts.username else None
        if user and url_user and user != url_user:
            raise InputError(f"user {user!r} differs from the URL's {url_user!r}", field="target")
        if parts.query or parts.fragment:
            raise InputError(f"unexpected '?' or '#' in {target!r}", field="target")
        job_dir = unquote(parts.path)
        job_dir = job_dir[1:] if job_dir.startswith("/") else job_dir
        secret = password if password is not None else read_password(password_file)
        return FtpTransport(
            parts.hostname, port, job_dir=job_dir, user=user or url_user or "ftp", password=secret, **kwargs
        )
    raise InputError(
        f"unknown target {target!r}: use ftp://host[:port]/DIR or media:/mount/point", field="target"
    )

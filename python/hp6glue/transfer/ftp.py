"""FTP transport (standard library ftplib), for controllers with an FTP server (DX200 and later; NX100 [U]).

Defaults follow DX200 practice: user ``ftp``, any password, jobs in folder ``JOB``. Plain FTP sends the
password in clear text; controller networks are usually isolated cells, which is what FTP is for here.
"""

from __future__ import annotations

import errno
import ftplib
import logging
import re
import socket
from posixpath import basename

from .base import Transport
from .credentials import Secret

__all__ = ["FtpTransport"]

log = logging.getLogger("hp6glue.transfer")

_NO_SPACE = re.compile(r"no space|disk full|insufficient storage|quota|exceed", re.IGNORECASE)
_NETWORK_ERRNOS = {
    errno.ECONNRESET,
    errno.ECONNABORTED,
    errno.ECONNREFUSED,
    errno.EPIPE,
    errno.ETIMEDOUT,
    errno.EHOSTUNREACH,
    errno.ENETUNREACH,
    errno.ENETDOWN,
    errno.EHOSTDOWN,
}


class _Phase(Exception):
    """Internal: a failure while connecting, with the phase (connect, log in, change folder)."""

    def __init__(self, phase: str, cause: BaseException) -> None:
        super().__init__(phase)
        self.phase, self.cause = phase, cause


class FtpTransport(Transport):
    """Jobs in a folder of an FTP server.

    One control connection is opened on first use and reused; after a transient error it is dropped and
    the next try reconnects.

    Parameters
    ----------
    host : str
        Controller address.
    port : int
        FTP control port (21).
    job_dir : str
        Remote job folder, relative to the login folder unless it starts with '/' (``""``: the login folder).
    user : str
        Login name (``ftp``, what controllers with an FTP server commonly expect).
    password : Secret or str
        Login password (never logged; see :func:`~hp6glue.transfer.credentials.read_password`).
    passive : bool
        Passive mode (the client opens the data connections; works through NAT and most firewalls).
    timeout_s : float
        Timeout of every socket operation (connect, each read/write on control and data connections), s.
    blocksize : int
        Bytes per data-connection write.
    **kwargs
        See :class:`~hp6glue.transfer.base.Transport` (``profile``, ``backup_dir``, ``retry``,
        ``use_rename``, ...).
    """

    _errors: tuple[type[BaseException], ...] = (OSError, EOFError, _Phase, *ftplib.all_errors)

    def __init__(
        self,
        host: str,
        port: int = 21,
        *,
        job_dir: str = "JOB",
        user: str = "ftp",
        password: Secret | str = "",
        passive: bool = True,
        timeout_s: float = 30.0,
        blocksize: int = 8192,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        if not 0 < port < 65536:
            raise ValueError(f"port must be 1..65535, got {port}")
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.host, self.port, self.job_dir, self.user = host, port, job_dir, user
        self._password = password if isinstance(password, Secret) else Secret(password)
        self.passive, self.timeout_s, self.blocksize = passive, timeout_s, blocksize
        shown_host = f"[{host}]" if ":" in host else host
        self.target = f"ftp://{shown_host}:{port}/{job_dir}"
        self._ftp: ftplib.FTP | None = None

    # ----------------------------------------------------------------- connection
    def _conn(self) -> ftplib.FTP:
        if self._ftp is not None:
            return self._ftp
        ftp = ftplib.FTP(timeout=self.timeout_s)
        try:
            try:
                ftp.connect(self.host, self.port)
            except Exception as exc:
                raise _Phase("connect", exc) from exc
            try:
                ftp.login(self.user, self._password.reveal())
            except Exception as exc:
                raise _Phase(f"log in as {self.user!r}", exc) from exc
            ftp.set_pasv(self.passive)
            try:
                if self.job_dir:
                    ftp.cwd(self.job_dir)
                ftp.voidcmd("TYPE I")
            except Exception as exc:
                raise _Phase(f"open job folder {self.job_dir!r}", exc) from exc
        except BaseException:
            ftp.close()
            raise
        log.debug("%s: connected as %r", self.target, self.user)
        self._ftp = ftp
        return ftp

    def _reset(self) -> None:
        if self._ftp is not None:
            try:
                self._ftp.close()
            finally:
                self._ftp = None

    def close(self) -> None:
        if self._ftp is not None:
            try:
                self._ftp.quit()
            except self._errors:
                pass
            finally:
                self._reset()

    # ----------------------------------------------------------------- primitives
    def _list_files(self) -> list[str]:
        ftp = self._conn()
        try:
            names = ftp.nlst()
        except ftplib.error_perm as exc:
            # Some servers answer NLST in an empty folder with 550 "No files found".
            if str(exc).startswith("550") and re.search(r"no (such )?file|not found|empty", str(exc), re.I):
                return []
            raise
        return [basename(n.rstrip("/")) for n in names]

    def _read_file(self, name: str) -> bytes:
        buf = bytearray()
        self._conn().retrbinary(f"RETR {name}", buf.extend, blocksize=self.blocksize)
        return bytes(buf)

    def _write_file(self, name: str, data: bytes) -> None:
        # ftplib.storbinary, except that when the server cuts the data connection (a full disk, a refusal
        # mid-transfer) its reply on the control connection is read: it says why, and whether to retry.
        ftp = self._conn()
        ftp.voidcmd("TYPE I")  # binary: an ASCII-mode transfer would rewrite the CRLF line endings
        conn = ftp.transfercmd(f"STOR {name}")
        try:
            with conn:
                view = memoryview(data)
                for i in range(0, len(view), self.blocksize):
                    conn.sendall(view[i : i + self.blocksize])
        except OSError as send_error:
            try:
                ftp.getresp()
            except ftplib.Error as reply:
                raise reply from send_error
            except (OSError, EOFError):
                pass
            raise
        ftp.voidresp()

    def _rename(self, src: str, dst: str) -> None:
        self._conn().rename(src, dst)

    def _delete(self, name: str) -> None:
        self._conn().delete(name)

    # ----------------------------------------------------------------- errors
    def _is_transient(self, exc: BaseException) -> bool:
        if isinstance(exc, _Phase):
            return self._is_transient(exc.cause)
        if isinstance(exc, ftplib.error_temp):  # 4xx: try again later, unless the disk is full
            return not (str(exc).startswith("452") or _NO_SPACE.search(str(exc)))
        if isinstance(exc, ftplib.error_perm):  # 5xx: the server said no
            return False
        if isinstance(exc, (ftplib.error_reply, ftplib.error_proto, EOFError, TimeoutError, ConnectionError)):
            return True  # lost or confused connection: reconnect and retry
        if isinstance(exc, socket.gaierror):
            return False  # unknown host name
        return isinstance(exc, OSError) and exc.errno in _NETWORK_ERRNOS

    def _describe(self, exc: BaseException) -> str:
        if isinstance(exc, _Phase):
            return f"{exc.phase}: {self._describe(exc.cause)}"
        if isinstance(exc, ftplib.Error):
            return f"the server replied '{str(exc).strip()}'"
        if isinstance(exc, TimeoutError):
            return f"no answer within {self.timeout_s:g} s (timed out)"
        if isinstance(exc, EOFError):
            return "the server closed the connection"
        if isinstance(exc, ConnectionError):
            return f"connection lost ({exc.strerror or type(exc).__name__})"
        if isinstance(exc, socket.gaierror):
            return f"unknown host {self.host!r} ({exc.strerror})"
        return super()._describe(exc)

    def _scrub(self, text: str) -> str:
        secret = self._password.reveal()
        return text.replace(secret, "***") if secret else text

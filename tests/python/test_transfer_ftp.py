"""FTP transport and the upload/download commands against a real FTP server (pyftpdlib) on 127.0.0.1.

The server runs in a thread per test, on an ephemeral port, with a file system and data handler that can
inject faults: refused writes (permissions), a full disk, a connection dropped mid-transfer, a stall past
the client's timeout, a rename that refuses to replace, and a disk that alters what it stores.
"""

from __future__ import annotations

import errno
import hashlib
import logging
import os
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pytest.importorskip("pyftpdlib")
from pyftpdlib.authorizers import DummyAuthorizer
from pyftpdlib.exceptions import _FileReadWriteError
from pyftpdlib.filesystems import AbstractedFS
from pyftpdlib.handlers import DTPHandler, FTPHandler
from pyftpdlib.servers import ThreadedFTPServer

from hp6glue import cli
from hp6glue.errors import InputError, TransferError
from hp6glue.transfer import FtpTransport, RetryPolicy, Secret, open_transport

PASSWORD = "s3cr3t-Pw!9"  # distinctive, so a leak into any log line or message is found
FAST = RetryPolicy(attempts=2, initial_delay_s=0.01)


def make_job(name: str = "GLUE01", npoints: int = 20, comment: str = "") -> bytes:
    """A small INFORM-like job with CRLF line endings; ``npoints`` sets the size (~50 bytes each)."""
    lines = [
        "/JOB",
        f"//NAME {name}",
        "//POS",
        f"///NPOS {npoints},0,0,0,0,0",
        "///TOOL 0",
        "///POSTYPE PULSE",
        "///PULSE",
    ]
    lines += [f"C{i:05d}={i},{-i},{2 * i},{3 * i},0,{i % 7}" for i in range(npoints)]
    lines += ["//INST", "///DATE 2026/12/12 08:00", "///ATTR SC,RW", "///GROUP1 RB1", "NOP"]
    if comment:
        lines.append(f"'{comment}")
    lines += [f"MOVJ C{i:05d} VJ=10.00" for i in range(npoints)] + ["END"]
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


@dataclass
class Faults:
    """What the test server does wrong; set by a test before it acts."""

    disk_full_after: int | None = None  # bytes a stored file may hold before ENOSPC
    disk_full_code: str = "426"  # pyftpdlib's reply code for a failed write; RFC 959 says 452
    drop_after: int | None = None  # bytes received on a data connection before the connection is cut
    drop_times: int = 1_000_000  # how many uploads are cut
    stall_after: int | None = None  # bytes received before the server stops answering
    corrupt_marker: bytes | None = None  # stored files holding this get it lower-cased
    refuse_rename_over: bool = False  # RNTO onto an existing file fails (like some embedded servers)
    release: threading.Event = field(default_factory=threading.Event)


class _FaultyFile:
    def __init__(self, f, path: str, faults: Faults) -> None:
        self._f, self._path, self._faults, self._written = f, path, faults, 0

    def write(self, chunk: bytes) -> int:
        limit = self._faults.disk_full_after
        if limit is not None and self._written + len(chunk) > limit:
            keep = max(0, limit - self._written)
            self._f.write(chunk[:keep])
            self._written += keep
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._written += len(chunk)
        return self._f.write(chunk)

    def close(self) -> None:
        self._f.close()
        marker = self._faults.corrupt_marker
        if marker:
            data = Path(self._path).read_bytes()
            if marker in data:
                Path(self._path).write_bytes(data.replace(marker, marker.lower()))

    def __getattr__(self, name):
        return getattr(self._f, name)


class _FaultyFS(AbstractedFS):
    def open(self, filename, mode):
        f = super().open(filename, mode)
        if any(c in mode for c in "wa+"):
            return _FaultyFile(f, filename, self.cmd_channel.faults)
        return f

    def rename(self, src, dst):
        if self.cmd_channel.faults.refuse_rename_over and os.path.exists(dst):
            raise OSError(errno.EEXIST, os.strerror(errno.EEXIST))
        return super().rename(src, dst)


class _FaultyDTP(DTPHandler):
    def handle_read(self):
        super().handle_read()
        faults = self.cmd_channel.faults
        n = self.tot_bytes_received
        if faults.drop_after is not None and n >= faults.drop_after and faults.drop_times > 0:
            faults.drop_times -= 1
            self.cmd_channel.close()  # cuts the control and the data connection
        elif faults.stall_after is not None and n >= faults.stall_after:
            faults.release.wait(10)  # this session's thread stops; other sessions go on

    handle_read_event = handle_read

    def handle_error(self):
        # pyftpdlib means to answer "426 <strerror>" on a failed write but loses the errno ("426 None");
        # answer with the reason, as real servers do, and with the RFC 959 code when asked.
        exc = sys.exc_info()[1]
        cause = exc.__cause__ if isinstance(exc, _FileReadWriteError) else None
        if isinstance(cause, OSError) and cause.errno == errno.ENOSPC:
            code = self.cmd_channel.faults.disk_full_code
            self._resp = (
                f"{code} {cause.strerror}; transfer aborted.",
                logging.getLogger("pyftpdlib").warning,
            )
            self.close()
            return
        super().handle_error()


class _Server(ThreadedFTPServer):
    poll_timeout = 0.02  # quick shutdown of the per-session threads


@dataclass
class FtpServer:
    root: Path
    port: int
    faults: Faults

    @property
    def jobdir(self) -> Path:
        return self.root / "JOB"

    def url(self) -> str:
        return f"ftp://127.0.0.1:{self.port}/JOB"

    def transport(self, tmp: Path, **kw) -> FtpTransport:
        kw.setdefault("retry", FAST)
        kw.setdefault("timeout_s", 2.0)
        kw.setdefault("backup_dir", tmp / "backups")
        kw.setdefault("user", "ftp")
        return FtpTransport("127.0.0.1", self.port, job_dir="JOB", password=Secret(PASSWORD), **kw)


@pytest.fixture
def ftp_server(tmp_path):
    root = tmp_path / "server"
    (root / "JOB").mkdir(parents=True)
    faults = Faults()
    auth = DummyAuthorizer()
    auth.add_user("ftp", PASSWORD, str(root), perm="elradfmwMT")
    auth.add_user("viewer", PASSWORD, str(root), perm="elr")  # may list and read, not write
    handler = type(
        "TestHandler",
        (FTPHandler,),
        {
            "authorizer": auth,
            "abstracted_fs": _FaultyFS,
            "dtp_handler": _FaultyDTP,
            "faults": faults,
            "auth_failed_timeout": 0,
            "banner": "test controller",
        },
    )
    server = _Server(("127.0.0.1", 0), handler)
    stop = threading.Event()

    def run():
        while not stop.is_set():
            server.serve_forever(timeout=0.02, blocking=False, handle_exit=False)
        server.close_all()

    thread = threading.Thread(target=run, name="ftp-test-server", daemon=True)
    thread.start()
    try:
        yield FtpServer(root, server.address[1], faults)
    finally:
        faults.release.set()
        stop.set()
        thread.join(10)


def _no_password_in(caplog, *texts: str) -> None:
    leaks = [r.getMessage() for r in caplog.records if PASSWORD in r.getMessage()]
    leaks += [t for t in texts if PASSWORD in t]
    assert not leaks, leaks


# --------------------------------------------------------------------------------------------- round trip
@pytest.mark.parametrize("passive", [True, False], ids=["passive", "active"])
def test_upload_list_download_round_trip_is_byte_identical(ftp_server, tmp_path, passive, caplog):
    caplog.set_level(logging.DEBUG)
    job = make_job("GLUE01", npoints=400)  # ~ 20 kB: several data blocks
    (tmp_path / "out").mkdir()
    with ftp_server.transport(tmp_path, passive=passive) as t:
        assert t.list_jobs() == []
        r = t.upload("GLUE01", job)
        assert t.list_jobs() == ["GLUE01.JBI"]
        assert t.read_job("glue01.jbi".upper()) == job
        d = t.download("GLUE01", tmp_path / "out")
    assert not r.replaced and r.backup is None and r.nbytes == len(job)
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == job  # what the server stored
    assert sorted(os.listdir(ftp_server.jobdir)) == ["GLUE01.JBI"]  # no temporary file left
    assert d.local_path == tmp_path / "out" / "GLUE01.JBI"
    assert d.local_path.read_bytes() == job
    _no_password_in(caplog)


def test_corpus_job_round_trip(ftp_server, tmp_path, corpus):
    data = (corpus / "jbi" / "R1-MOVE.JBI").read_bytes()  # LF endings: sent as is, with a warning
    with ftp_server.transport(tmp_path, profile="dx200") as t:
        r = t.upload("R1-MOVE", data, source="R1-MOVE.JBI")
        assert t.read_job("R1-MOVE") == data
    assert any("CRLF" in w for w in r.warnings)
    assert (ftp_server.jobdir / "R1-MOVE.JBI").read_bytes() == data


def test_existing_job_is_kept_without_overwrite(ftp_server, tmp_path):
    old, new = make_job(comment="old"), make_job(comment="new")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path) as t, pytest.raises(TransferError) as ei:
        t.upload("GLUE01", new)
    msg = str(ei.value)
    assert "127.0.0.1" in msg and "GLUE01.JBI" in msg and "check existing job" in msg and "overwrite" in msg
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
    assert sorted(os.listdir(ftp_server.jobdir)) == ["GLUE01.JBI"]
    assert not (tmp_path / "backups").exists()


@pytest.mark.parametrize("refuse_rename_over", [False, True], ids=["rename-replaces", "delete-then-rename"])
def test_overwrite_backs_up_then_replaces(ftp_server, tmp_path, refuse_rename_over):
    ftp_server.faults.refuse_rename_over = refuse_rename_over
    old, new = make_job(comment="old"), make_job(comment="new")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path) as t:
        r = t.upload("GLUE01", new, overwrite=True)
    assert r.replaced
    assert r.backup is not None and r.backup.read_bytes() == old
    assert r.backup.parent.parent == tmp_path / "backups"
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == new
    assert sorted(os.listdir(ftp_server.jobdir)) == ["GLUE01.JBI"]
    assert any("delete" in a for a in r.actions) == refuse_rename_over


def test_dry_run_changes_nothing_and_says_what_it_would_do(ftp_server, tmp_path):
    old = make_job(comment="old")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path) as t:
        r = t.upload("GLUE01", make_job(comment="new"), overwrite=True, dry_run=True)
        with pytest.raises(TransferError, match="already exists"):
            t.upload("GLUE01", make_job(), dry_run=True)  # a dry run still refuses what the real run would
    assert r.dry_run and r.replaced
    text = " | ".join(r.actions)
    assert "would back up GLUE01.JBI" in text and "would rename GLUE01.TMP to GLUE01.JBI" in text
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
    assert sorted(os.listdir(ftp_server.jobdir)) == ["GLUE01.JBI"]
    assert not (tmp_path / "backups").exists()


def test_delete_backs_up_first(ftp_server, tmp_path):
    old = make_job()
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path) as t:
        r = t.delete("GLUE01")
        assert t.list_jobs() == []
        with pytest.raises(TransferError, match="no such job"):
            t.read_job("GLUE01")
    assert r.backup.read_bytes() == old


# --------------------------------------------------------------------------------------------- failures
SCENARIOS = {
    # name: (how to break the server, words the error must contain)
    "permission": (lambda s: None, ["upload temporary file", "550"]),
    "disk-full": (
        lambda s: setattr(s.faults, "disk_full_after", 5000),
        ["upload temporary file", "426 No space left"],
    ),
    "disk-full-452": (
        lambda s: (setattr(s.faults, "disk_full_after", 5000), setattr(s.faults, "disk_full_code", "452")),
        ["upload temporary file", "452 No space left"],
    ),
    "dropped": (
        lambda s: setattr(s.faults, "drop_after", 1),
        ["upload temporary file", "gave up after 2 attempts"],
    ),
    "stalled": (lambda s: setattr(s.faults, "stall_after", 1), ["upload temporary file", "timed out"]),
}


@pytest.mark.parametrize("had_old", [True, False], ids=["replacing", "new-job"])
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_failed_upload_is_a_clear_error_and_leaves_no_partial_job(
    ftp_server, tmp_path, scenario, had_old, caplog
):
    caplog.set_level(logging.DEBUG)
    breaker, words = SCENARIOS[scenario]
    old, new = make_job(comment="old"), make_job(npoints=3000, comment="new")  # new: ~190 kB
    local = tmp_path / "GLUE01.JBI"
    local.write_bytes(new)
    stamp = (hashlib.sha256(new).hexdigest(), local.stat().st_mtime_ns)
    if had_old:
        (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    breaker(ftp_server)
    user = "viewer" if scenario == "permission" else "ftp"
    with ftp_server.transport(tmp_path, user=user, timeout_s=0.3) as t, pytest.raises(TransferError) as ei:
        t.upload("GLUE01", local.read_bytes(), overwrite=True)
    msg = str(ei.value)
    assert msg.startswith(f"ftp://127.0.0.1:{ftp_server.port}/JOB: job GLUE01.JBI: "), msg
    for w in words:
        assert w in msg, msg
    assert "\n" not in msg
    assert ("gave up" in msg) == (scenario in ("dropped", "stalled"))  # a full disk is not retried
    if scenario != "permission":  # a partial temporary file was really written, and cleaned up
        assert "the temporary file GLUE01.TMP was removed" in msg, msg
    # nothing partial under the real name; the previous job intact; the temporary file gone
    if had_old:
        assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
        assert "previous GLUE01.JBI is unchanged" in msg
    ftp_server.faults.release.set()
    assert sorted(os.listdir(ftp_server.jobdir)) == (["GLUE01.JBI"] if had_old else [])
    assert (hashlib.sha256(local.read_bytes()).hexdigest(), local.stat().st_mtime_ns) == stamp
    _no_password_in(caplog, msg)


def test_a_connection_dropped_once_is_retried(ftp_server, tmp_path, caplog):
    ftp_server.faults.drop_after, ftp_server.faults.drop_times = 1, 1
    job = make_job(npoints=3000)
    with caplog.at_level(logging.WARNING, logger="hp6glue.transfer"), ftp_server.transport(tmp_path) as t:
        t.upload("GLUE01", job)
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == job
    assert ftp_server.faults.drop_times == 0
    assert any("retrying" in r.getMessage() for r in caplog.records)


def test_permanent_errors_are_not_retried(ftp_server, tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="hp6glue.transfer"), pytest.raises(TransferError) as ei:
        with ftp_server.transport(
            tmp_path, user="viewer", retry=RetryPolicy(attempts=5, initial_delay_s=5)
        ) as t:
            t.upload("GLUE01", make_job())
    assert "gave up" not in str(ei.value)
    assert not any("retrying" in r.getMessage() for r in caplog.records)


def test_server_that_alters_stored_data_is_caught_by_verification(ftp_server, tmp_path, caplog):
    caplog.set_level(logging.DEBUG)
    ftp_server.faults.corrupt_marker = b"NEWJOB"
    old, new = make_job(comment="old"), make_job(comment="NEWJOB")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path) as t, pytest.raises(TransferError) as ei:
        t.upload("GLUE01", new, overwrite=True)
    msg = str(ei.value)
    assert "verify temporary file" in msg and "first difference at byte" in msg
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
    assert sorted(os.listdir(ftp_server.jobdir)) == ["GLUE01.JBI"]
    _no_password_in(caplog, msg)


def test_without_rename_a_bad_write_is_restored_from_the_backup(ftp_server, tmp_path):
    # A controller that cannot rename: the job is written under its real name, verified, and on a
    # mismatch the previous job is put back from the local backup.
    ftp_server.faults.corrupt_marker = b"NEWJOB"
    old, new = make_job(comment="old"), make_job(comment="NEWJOB")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    with ftp_server.transport(tmp_path, use_rename=False) as t, pytest.raises(TransferError) as ei:
        t.upload("GLUE01", new, overwrite=True)
    msg = str(ei.value)
    assert "verify job" in msg and "restored from the backup" in msg
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
    # and a direct write that works is verified as well
    with ftp_server.transport(tmp_path, use_rename=False) as t:
        good = make_job(comment="fine")
        r = t.upload("GLUE01", good, overwrite=True)
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == good and r.backup.read_bytes() == old


def test_without_rename_a_new_job_that_fails_is_removed(ftp_server, tmp_path):
    ftp_server.faults.disk_full_after = 5000
    with ftp_server.transport(tmp_path, use_rename=False) as t, pytest.raises(TransferError) as ei:
        t.upload("GLUE01", make_job(npoints=3000))
    assert "was removed" in str(ei.value)
    assert os.listdir(ftp_server.jobdir) == []


# --------------------------------------------------------------------------------------------- credentials
def test_wrong_password_is_a_clear_error_without_the_password(ftp_server, tmp_path, caplog):
    caplog.set_level(logging.DEBUG)
    wrong = "wr0ng-Pass#77"
    t = FtpTransport("127.0.0.1", ftp_server.port, password=wrong, backup_dir=tmp_path, retry=FAST)
    with pytest.raises(TransferError) as ei:
        t.list_jobs()
    msg = str(ei.value)
    assert "log in as 'ftp'" in msg and "530" in msg and wrong not in msg
    assert not any(wrong in r.getMessage() for r in caplog.records)
    assert wrong not in repr(t.__dict__)


def test_unreachable_server_is_a_clear_error(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t = FtpTransport("127.0.0.1", port, backup_dir=tmp_path, retry=FAST, timeout_s=0.5)
    with pytest.raises(TransferError, match=r"list jobs: connect: connection lost \(Connection refused\)"):
        t.list_jobs()


def test_open_transport_parses_targets_and_refuses_passwords_in_urls(tmp_path, monkeypatch):
    monkeypatch.setenv("HP6GLUE_FTP_PASSWORD", PASSWORD)
    t = open_transport("ftp://10.0.0.2:2121/JOB", backup_dir=tmp_path)
    assert (t.host, t.port, t.job_dir, t.user) == ("10.0.0.2", 2121, "JOB", "ftp")
    assert t._password.reveal() == PASSWORD and PASSWORD not in repr(t.__dict__)
    assert open_transport("ftp://robot@[fe80::1]/", backup_dir=tmp_path).user == "robot"
    assert open_transport("ftp://host", backup_dir=tmp_path).job_dir == ""
    for bad in ("ftp://ftp:pw@host/JOB", "http://host/JOB", "ftp:///JOB", "ftp://host:99999/", "media:"):
        with pytest.raises(InputError):
            open_transport(bad, backup_dir=tmp_path)


# --------------------------------------------------------------------------------------------- CLI
def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _pwfile(tmp_path: Path, mode: int = 0o600) -> Path:
    p = tmp_path / "ftp.pw"
    p.write_text(PASSWORD + "\n")
    p.chmod(mode)
    return p


def test_cli_upload_and_download(ftp_server, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    job = make_job("GLUE01")
    (tmp_path / "GLUE01.JBI").write_bytes(job)
    pw = str(_pwfile(tmp_path))
    code, out, err = _cli(capsys, "upload", "GLUE01.JBI", "--to", ftp_server.url(), "--password-file", pw)
    assert code == 0, err
    assert "uploaded GLUE01.JBI" in out and "verified" in out
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == job
    # again without --overwrite: refused, exit code 3, one line naming host, job and step
    code, out, err = _cli(capsys, "upload", "GLUE01.JBI", "--to", ftp_server.url(), "--password-file", pw)
    assert code == 3
    assert err.count("\n") == 1 and "127.0.0.1" in err and "GLUE01.JBI" in err and "check existing job" in err
    code, out, err = _cli(
        capsys,
        "upload",
        "GLUE01.JBI",
        "--to",
        ftp_server.url(),
        "--password-file",
        pw,
        "--overwrite",
        "--backup-dir",
        "bk",
    )
    assert code == 0 and "backed up to bk" in out
    code, out, err = _cli(
        capsys, "download", "GLUE01", "--from", ftp_server.url(), "--password-file", pw, "--out", "copy.JBI"
    )
    assert code == 0 and (tmp_path / "copy.JBI").read_bytes() == job
    code, out, err = _cli(
        capsys, "download", "GLUE01", "--from", ftp_server.url(), "--password-file", pw, "--out", "copy.JBI"
    )
    assert code == 2 and "exists" in err  # a local file is not replaced without --overwrite
    code, out, err = _cli(capsys, "download", "NOPE", "--from", ftp_server.url(), "--password-file", pw)
    assert code == 3 and "no such job" in err


def test_cli_password_from_environment_and_dry_run(ftp_server, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HP6GLUE_FTP_PASSWORD", PASSWORD)
    (tmp_path / "GLUE01.JBI").write_bytes(make_job())
    code, out, err = _cli(capsys, "upload", "GLUE01.JBI", "--to", ftp_server.url(), "--dry-run")
    assert code == 0 and out.startswith("dry run, nothing changed") and "would rename" in out
    assert os.listdir(ftp_server.jobdir) == []
    monkeypatch.setenv("HP6GLUE_FTP_PASSWORD", "not-it")
    code, out, err = _cli(capsys, "upload", "GLUE01.JBI", "--to", ftp_server.url(), "--retries", "0")
    assert code == 3 and "530" in err and "not-it" not in err


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_cli_failed_upload_exit_3_one_line_local_file_untouched(
    ftp_server, tmp_path, capsys, monkeypatch, scenario
):
    monkeypatch.chdir(tmp_path)
    old = make_job(comment="old")
    (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
    local = tmp_path / "GLUE01.JBI"
    local.write_bytes(make_job(npoints=3000, comment="new"))
    before = (local.read_bytes(), local.stat().st_mtime_ns)
    SCENARIOS[scenario][0](ftp_server)
    user = "viewer" if scenario == "permission" else "ftp"
    code, out, err = _cli(
        capsys,
        "-q",
        "upload",
        "GLUE01.JBI",
        "--to",
        ftp_server.url(),
        "--user",
        user,
        "--overwrite",
        "--password-file",
        str(_pwfile(tmp_path)),
        "--timeout",
        "0.3",
        "--retries",
        "0",
    )
    assert code == 3
    assert err.startswith("hp6glue upload: error: ftp://127.0.0.1") and err.count("\n") == 1, err
    assert PASSWORD not in err + out
    assert (local.read_bytes(), local.stat().st_mtime_ns) == before
    ftp_server.faults.release.set()
    assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
    assert os.listdir(ftp_server.jobdir) == ["GLUE01.JBI"]


def test_cli_refuses_a_world_readable_password_file_and_bad_names(ftp_server, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "GLUE01.JBI").write_bytes(make_job())
    for mode in (0o644, 0o640, 0o604):
        code, _out, err = _cli(
            capsys,
            "upload",
            "GLUE01.JBI",
            "--to",
            ftp_server.url(),
            "--password-file",
            str(_pwfile(tmp_path, mode)),
        )
        assert code == 2 and "chmod 600" in err and PASSWORD not in err
    assert os.listdir(ftp_server.jobdir) == []
    code, _out, err = _cli(capsys, "upload", "GLUE01.JBI", "--to", "ftp://ftp:pw@127.0.0.1/JOB")
    assert code == 2 and "password in the URL" in err
    (tmp_path / "x.JBI").write_bytes(make_job("../ETC"))
    code, _out, err = _cli(
        capsys, "upload", "x.JBI", "--to", ftp_server.url(), "--password-file", str(_pwfile(tmp_path))
    )
    assert code == 2 and "job name" in err
    code, _out, err = _cli(capsys, "download", "../../etc/passwd", "--from", ftp_server.url())
    assert code == 2 and "job name" in err
    code, _out, err = _cli(capsys, "upload", "missing.JBI", "--to", ftp_server.url())
    assert code == 2 and "missing.JBI" in err


def test_rename_refused_entirely_restores_the_previous_job(ftp_server, tmp_path):
    # A server that accepts the temporary file but renames nothing: after deleting the old job to make
    # room, the rename fails again, so the previous job is put back from the backup.
    def refuse(self, src, dst):
        raise OSError(errno.EPERM, os.strerror(errno.EPERM))

    _FaultyFS.rename, saved = refuse, _FaultyFS.rename
    try:
        old = make_job(comment="old")
        (ftp_server.jobdir / "GLUE01.JBI").write_bytes(old)
        with ftp_server.transport(tmp_path) as t, pytest.raises(TransferError) as ei:
            t.upload("GLUE01", make_job(comment="new"), overwrite=True)
        msg = str(ei.value)
        assert "rename temporary file" in msg and "restored from the backup" in msg, msg
        assert os.listdir(ftp_server.jobdir) == ["GLUE01.JBI"]
        assert (ftp_server.jobdir / "GLUE01.JBI").read_bytes() == old
        with ftp_server.transport(tmp_path) as t, pytest.raises(TransferError) as ei:
            t.upload("NEW01", make_job("NEW01"))
        assert "No job was created" in str(ei.value) and "NEW01.TMP was removed" in str(ei.value)
        assert os.listdir(ftp_server.jobdir) == ["GLUE01.JBI"]
    finally:
        _FaultyFS.rename = saved


def test_missing_job_folder_is_a_clear_error(ftp_server, tmp_path):
    t = FtpTransport("127.0.0.1", ftp_server.port, job_dir="NOPE", password=PASSWORD, backup_dir=tmp_path)
    with pytest.raises(TransferError, match=r"list jobs: open job folder 'NOPE': the server replied '550"):
        t.list_jobs()

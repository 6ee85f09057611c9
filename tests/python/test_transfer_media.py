"""Removable-media transport (a folder on a mounted card) and the CLI with media: targets.

Faults are real where the machine allows it (a tiny tmpfs that fills up, a read-only remount; needs root
and mount) and injected otherwise (OSError from the low-level write: ENOSPC, EIO for a pulled card, a
write that alters the bytes). A stall is not a failure mode here: local writes block in the kernel and
there is no timeout to pass, so that FTP test has no media twin.
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import hp6glue.transfer.media as media_mod
from hp6glue import cli
from hp6glue.errors import InputError, TransferError
from hp6glue.transfer import MediaTransport, RetryPolicy

FAST = RetryPolicy(attempts=2, initial_delay_s=0.01)


def make_job(name: str = "GLUE01", npoints: int = 20, comment: str = "") -> bytes:
    lines = [
        "/JOB",
        f"//NAME {name}",
        "//POS",
        f"///NPOS {npoints},0,0,0,0,0",
        "///TOOL 0",
        "///POSTYPE PULSE",
    ]
    lines += ["///PULSE"] + [f"C{i:05d}={i},{-i},{2 * i},{3 * i},0,{i % 7}" for i in range(npoints)]
    lines += ["//INST", "///DATE 2026/12/12 08:00", "///ATTR SC,RW", "///GROUP1 RB1", "NOP"]
    lines += [f"'{comment}"] if comment else []
    lines += [f"MOVJ C{i:05d} VJ=10.00" for i in range(npoints)] + ["END"]
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


@pytest.fixture
def card(tmp_path) -> Path:
    p = tmp_path / "card"
    p.mkdir()
    return p


def transport(folder: Path, tmp_path: Path, **kw) -> MediaTransport:
    kw.setdefault("retry", FAST)
    return MediaTransport(folder, backup_dir=tmp_path / "backups", **kw)


def _mount_tmpfs(where: Path, size: str) -> None:
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("a real tmpfs needs root and mount")
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
    )
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")


@pytest.fixture
def tiny_card(tmp_path):
    """A real 64 KiB file system (tmpfs), so a full disk is a real ENOSPC."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    _mount_tmpfs(mnt, "64k")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


# --------------------------------------------------------------------------------------------- behaviour
def test_round_trip_is_byte_identical(card, tmp_path):
    job = make_job(npoints=400)
    t = transport(card, tmp_path)
    assert t.list_jobs() == []
    r = t.upload("GLUE01.JBI", job)
    assert t.list_jobs() == ["GLUE01.JBI"] and t.read_job("GLUE01") == job
    assert os.listdir(card) == ["GLUE01.JBI"] and (card / "GLUE01.JBI").read_bytes() == job
    d = t.download("GLUE01", tmp_path / "back.JBI")
    assert d.local_path.read_bytes() == job and not r.replaced and r.nbytes == len(job)


def test_existing_job_kept_without_overwrite_backed_up_and_replaced_with_it(card, tmp_path):
    old, new = make_job(comment="old"), make_job(comment="new")
    (card / "glue01.jbi").write_bytes(old)  # FAT cards often show names in lower case
    t = transport(card, tmp_path)
    with pytest.raises(
        TransferError, match=r"media:.*card: job GLUE01\.JBI: check existing job: glue01\.jbi"
    ):
        t.upload("GLUE01", new)
    assert (card / "glue01.jbi").read_bytes() == old and not (tmp_path / "backups").exists()
    r = t.upload("GLUE01", new, overwrite=True)
    assert r.replaced and r.backup.read_bytes() == old
    assert (
        os.listdir(card) == ["glue01.jbi"] and (card / "glue01.jbi").read_bytes() == new
    )  # replaced, not doubled


def test_dry_run_and_delete(card, tmp_path):
    old = make_job()
    (card / "GLUE01.JBI").write_bytes(old)
    t = transport(card, tmp_path)
    r = t.upload("GLUE01", make_job(comment="new"), overwrite=True, dry_run=True)
    assert r.dry_run and any("would back up" in a for a in r.actions)
    assert (card / "GLUE01.JBI").read_bytes() == old and not (tmp_path / "backups").exists()
    d = t.delete("GLUE01")
    assert os.listdir(card) == [] and d.backup.read_bytes() == old


@pytest.mark.parametrize("bad", ["../GLUE01", "A/B", "A\\B", "..", "GLUE 01", "glue01", "TOOLONGNAME", ""])
def test_bad_names_never_reach_the_file_system(card, tmp_path, bad):
    t = transport(card, tmp_path)
    with pytest.raises(InputError, match="job name"):
        t.upload(bad, make_job("GLUE01"))
    with pytest.raises(InputError, match="job name"):
        t.download(bad, tmp_path / "x.JBI")
    assert os.listdir(card) == [] and sorted(os.listdir(tmp_path)) == ["card"]


def test_missing_folder_and_mount_check(tmp_path):
    with pytest.raises(InputError, match="is the card mounted"):
        MediaTransport(tmp_path / "nope")
    (tmp_path / "d").mkdir()
    if os.path.ismount("/") and not any(
        os.path.ismount(p) for p in (tmp_path / "d").parents if p != Path("/")
    ):
        with pytest.raises(InputError, match="not on a mounted medium"):
            MediaTransport(tmp_path / "d", require_mount=True)


# --------------------------------------------------------------------------------------------- failures
def _inject(monkeypatch, fail_errno: int | None = None, alter: bool = False, times: int = 1_000_000):
    """Replace the low-level write: write half, then fail with ``fail_errno``; or write altered bytes."""
    real = media_mod._write_all
    state = {"left": times}

    def write_all(fd, data):
        if state["left"] <= 0:
            return real(fd, data)
        state["left"] -= 1
        if alter:
            return real(fd, data.replace(b"NEWJOB", b"newjob"))
        real(fd, data[: len(data) // 2])
        raise OSError(fail_errno, os.strerror(fail_errno))

    monkeypatch.setattr(media_mod, "_write_all", write_all)
    return state


@pytest.mark.parametrize("had_old", [True, False], ids=["replacing", "new-job"])
@pytest.mark.parametrize(
    ("fault", "words"),
    [
        (errno.ENOSPC, "No space left on device"),
        (errno.EIO, "Input/output error"),
        (errno.EACCES, "Permission"),
    ],
    ids=["disk-full", "card-pulled", "permission"],
)
def test_failed_write_is_a_clear_error_and_leaves_no_partial_job(
    card, tmp_path, monkeypatch, fault, words, had_old
):
    old, new = make_job(comment="old"), make_job(npoints=2000, comment="new")
    if had_old:
        (card / "GLUE01.JBI").write_bytes(old)
    _inject(monkeypatch, fault)
    with pytest.raises(TransferError) as ei:
        transport(card, tmp_path).upload("GLUE01", new, overwrite=True)
    msg = str(ei.value)
    assert msg.startswith(f"media:{card}: job GLUE01.JBI: upload temporary file: {words}"), msg
    assert "gave up" not in msg  # not transient: not retried
    assert os.listdir(card) == (["GLUE01.JBI"] if had_old else [])
    if had_old:
        assert (card / "GLUE01.JBI").read_bytes() == old and "unchanged" in msg


def test_transient_error_is_retried(card, tmp_path, monkeypatch, caplog):
    state = _inject(monkeypatch, errno.EBUSY, times=1)
    job = make_job()
    with caplog.at_level(logging.WARNING, logger="hp6glue.transfer"):
        transport(card, tmp_path).upload("GLUE01", job)
    assert state["left"] == 0 and (card / "GLUE01.JBI").read_bytes() == job
    assert any("retrying" in r.getMessage() for r in caplog.records)


def test_altered_data_is_caught_by_verification(card, tmp_path, monkeypatch):
    old, new = make_job(comment="old"), make_job(comment="NEWJOB")
    (card / "GLUE01.JBI").write_bytes(old)
    _inject(monkeypatch, alter=True)
    with pytest.raises(TransferError, match="verify temporary file: read-back differs"):
        transport(card, tmp_path).upload("GLUE01", new, overwrite=True)
    assert os.listdir(card) == ["GLUE01.JBI"] and (card / "GLUE01.JBI").read_bytes() == old


def test_without_rename_altered_data_is_restored_from_backup(card, tmp_path, monkeypatch):
    old, new = make_job(comment="old"), make_job(comment="NEWJOB")
    (card / "GLUE01.JBI").write_bytes(old)
    _inject(monkeypatch, alter=True, times=1)
    with pytest.raises(TransferError, match=r"verify job: .*restored from the backup"):
        transport(card, tmp_path, use_rename=False).upload("GLUE01", new, overwrite=True)
    assert os.listdir(card) == ["GLUE01.JBI"] and (card / "GLUE01.JBI").read_bytes() == old


def test_real_full_disk(tiny_card, tmp_path):
    old, new = make_job(comment="old"), make_job(npoints=3000, comment="new")  # new ~190 kB > 64 KiB
    (tiny_card / "GLUE01.JBI").write_bytes(old)
    t = transport(tiny_card, tmp_path, require_mount=True)
    with pytest.raises(TransferError, match="upload temporary file: No space left on device"):
        t.upload("GLUE01", new, overwrite=True)
    assert os.listdir(tiny_card) == ["GLUE01.JBI"] and (tiny_card / "GLUE01.JBI").read_bytes() == old
    small = make_job(comment="fits")
    t.upload("GLUE01", small, overwrite=True)  # the space freed by the clean-up is usable again
    assert (tiny_card / "GLUE01.JBI").read_bytes() == small


def test_real_read_only_card(tiny_card, tmp_path):
    old = make_job(comment="old")
    (tiny_card / "GLUE01.JBI").write_bytes(old)
    r = subprocess.run(["mount", "-o", "remount,ro", str(tiny_card)], capture_output=True)
    if r.returncode:
        pytest.skip("cannot remount read-only")
    with pytest.raises(TransferError, match="upload temporary file: Read-only file system"):
        transport(tiny_card, tmp_path).upload("GLUE01", make_job(comment="new"), overwrite=True)
    assert os.listdir(tiny_card) == ["GLUE01.JBI"] and (tiny_card / "GLUE01.JBI").read_bytes() == old


# --------------------------------------------------------------------------------------------- CLI
def test_cli_media_upload_download_and_failures(card, tmp_path, capsys, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    job = make_job()
    (tmp_path / "GLUE01.JBI").write_bytes(job)
    target = f"media:{card}"
    assert cli.main(["upload", "GLUE01.JBI", "--to", target]) == 0
    out, err = capsys.readouterr()
    assert "uploaded GLUE01.JBI" in out
    assert any("not on a mounted medium" in r.getMessage() for r in caplog.records)  # a warning, not an error
    assert (card / "GLUE01.JBI").read_bytes() == job
    assert cli.main(["-q", "upload", "GLUE01.JBI", "--to", target]) == 3
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "check existing job" in err
    assert cli.main(["-q", "download", "GLUE01.JBI", "--from", target, "--out", "copy.JBI"]) == 0
    assert (tmp_path / "copy.JBI").read_bytes() == job
    before = ((tmp_path / "GLUE01.JBI").read_bytes(), (tmp_path / "GLUE01.JBI").stat().st_mtime_ns)
    _inject(monkeypatch, errno.ENOSPC)
    capsys.readouterr()
    assert cli.main(["-q", "upload", "GLUE01.JBI", "--to", target, "--overwrite"]) == 3
    out, err = capsys.readouterr()
    assert err.startswith(
        f"hp6glue upload: error: media:{card}: job GLUE01.JBI: upload temporary file: No space"
    )
    assert err.count("\n") == 1
    assert ((tmp_path / "GLUE01.JBI").read_bytes(), (tmp_path / "GLUE01.JBI").stat().st_mtime_ns) == before
    assert (card / "GLUE01.JBI").read_bytes() == job and os.listdir(card) == ["GLUE01.JBI"]
    assert cli.main(["-q", "upload", "GLUE01.JBI", "--to", f"media:{tmp_path / 'nope'}"]) == 2
    assert "is the card mounted" in capsys.readouterr().err


def test_cli_console_script_exit_codes(card, tmp_path):
    # The installed console script, as an integrator runs it.
    exe = shutil.which("hp6glue", path=str(Path(os.sys.executable).parent))
    assert exe, "the hp6glue console script is not installed next to the interpreter"
    (tmp_path / "BAD.JBI").write_bytes(make_job("OTHER"))
    r = subprocess.run(
        [exe, "-q", "upload", str(tmp_path / "BAD.JBI"), "--name", "BAD", "--to", f"media:{card}"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "//NAME line says 'OTHER'" in r.stderr
    assert "Traceback" not in r.stderr and os.listdir(card) == []

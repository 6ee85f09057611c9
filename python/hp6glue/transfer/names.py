"""Job names and job content as the controller sees them: name rules per controller profile, content checks.

The name check is what keeps path separators, traversal (``..``) and odd characters away from the
controller's file system: only names that pass it are ever joined to a remote or media folder.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["PROFILES", "NameProfile", "check_job_content", "job_file_name", "job_name", "name_in_content"]

log = logging.getLogger("hp6glue.transfer")

JOB_SUFFIX = ".JBI"


@dataclass(frozen=True)
class NameProfile:
    """Job-name rules of one controller family.

    Attributes
    ----------
    name : str
        Profile key (``"nx100"``, ``"dx200"``).
    max_length : int
        Longest job name, without the ``.JBI`` suffix.
    """

    name: str
    max_length: int

    @property
    def pattern(self) -> re.Pattern[str]:
        return re.compile(rf"[A-Z0-9_-]{{1,{self.max_length}}}")


# NX100: 8 characters (the pendant's job-name field); DX200 and later allow 32.
PROFILES: dict[str, NameProfile] = {
    "nx100": NameProfile("nx100", 8),
    "dx200": NameProfile("dx200", 32),
}


def _profile(profile: str | NameProfile) -> NameProfile:
    if isinstance(profile, NameProfile):
        return profile
    try:
        return PROFILES[profile.lower()]
    except KeyError:
        raise InputError(f"unknown controller profile {profile!r} (known: {', '.join(PROFILES)})") from None


def job_name(name: str, profile: str | NameProfile = "nx100") -> str:
    """Check a job name against the controller's rules and return it without the ``.JBI`` suffix.

    Parameters
    ----------
    name : str
        ``NAME`` or ``NAME.JBI`` (the suffix in any case).
    profile : str or NameProfile
        ``"nx100"`` (≤ 8 characters) or ``"dx200"`` (≤ 32).

    Returns
    -------
    str
        The bare job name, e.g. ``"GLUE01"``.

    Raises
    ------
    InputError
        The name is empty, too long, or holds anything but A–Z, 0–9, ``-`` and ``_`` (so no ``/``, ``\\``,
        ``..``, spaces, lower case or control characters).
    """
    prof = _profile(profile)
    stem = name[: -len(JOB_SUFFIX)] if name.upper().endswith(JOB_SUFFIX) else name
    if not stem:
        raise InputError("empty job name", field="job name")
    if len(stem) > prof.max_length:
        raise InputError(
            f"job name {stem!r} has {len(stem)} characters; {prof.name.upper()} allows at most {prof.max_length}",
            field="job name",
        )
    if not prof.pattern.fullmatch(stem):
        bad = sorted({c for c in stem if not re.fullmatch(r"[A-Z0-9_-]", c)})
        hint = (
            " (job names are upper case)"
            if stem.upper() != stem and prof.pattern.fullmatch(stem.upper())
            else ""
        )
        raise InputError(
            f"job name {stem!r} may hold only A-Z, 0-9, '-' and '_', not {''.join(bad)!r}{hint}",
            field="job name",
        )
    return stem


def job_file_name(name: str, profile: str | NameProfile = "nx100") -> str:
    """The controller's file name of a job: the checked name plus ``.JBI``."""
    return job_name(name, profile) + JOB_SUFFIX


_NAME_LINE = re.compile(rb"^//NAME[ \t]+([^\r\n]*)", re.MULTILINE)


def name_in_content(data: bytes) -> str | None:
    """The job name in a job's ``//NAME`` line, or None when there is none."""
    m = _NAME_LINE.search(data)
    return m.group(1).strip().decode("ascii", "replace") if m else None


def check_job_content(data: bytes, *, name: str | None = None, source: str = "job") -> list[str]:
    """Check job bytes before they go to a controller; return warnings (also logged).

    The content is treated as bytes: it is sent exactly as given. Non-ASCII bytes, line endings other
    than CRLF, and a missing ``/JOB`` header are warnings (the pendant may still load the file); an empty
    file, or a ``//NAME`` line that differs from the job name it is stored under, are errors: loading such
    a file would create or replace a job of another name than the one checked here.

    Parameters
    ----------
    data : bytes
        The job file.
    name : str, optional
        The bare job name it will be stored under.
    source : str
        What to call the content in messages (usually the local file name).

    Raises
    ------
    InputError
        Empty content, or a ``//NAME`` mismatch.
    """
    if not data:
        raise InputError("the job file is empty", path=source)
    warnings: list[str] = []
    if not data.startswith(b"/JOB"):
        warnings.append("does not start with '/JOB'; is it an INFORM job?")
    try:
        data.decode("ascii")
    except UnicodeDecodeError as exc:
        warnings.append(
            f"holds non-ASCII bytes (first at byte {exc.start}); the pendant may show them wrongly"
        )
    lf = data.count(b"\n")
    crlf = data.count(b"\r\n")
    if lf != crlf or data.count(b"\r") != crlf:
        warnings.append(f"line endings are not all CRLF ({crlf} of {lf} lines); the NX100 expects CRLF")
    inner = name_in_content(data)
    if name is not None and inner is not None and inner != name:
        raise InputError(
            f"the job's //NAME line says {inner!r} but it would be stored as {name}.JBI; the pendant would load "
            f"it as job {inner!r}. Rename the job inside the file or pass the matching name",
            path=source,
        )
    for w in warnings:
        log.warning("%s: %s", source, w)
    return warnings

"""Job names and job content as the controller sees them: name rules per controller profile, content checks.

The name check is what keeps path separators, traversal (``..``) and odd characters away from the
controller's file system: only names that pass it are ever joined to a remote or media folder.
"""

from __future__ import annotations

import logging
import re

from ..errors import InputError
from ..inform.profiles import PROFILES as _INFORM_PROFILES
from ..inform.profiles import ControllerProfile

__all__ = ["PROFILES", "check_job_content", "job_file_name", "job_name", "name_in_content"]

log = logging.getLogger("hp6glue.transfer")

JOB_SUFFIX = ".JBI"


# Name lengths come from the INFORM controller profiles (one source of truth for what a controller accepts).
# Characters are further limited to the portable file-name set A-Z, 0-9, '-', '_' that every controller and
# removable medium accepts: no '/', '\\' or '.', so a checked name cannot escape the job folder.
_PORTABLE_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_")

PROFILES: dict[str, ControllerProfile] = {key.lower(): prof for key, prof in _INFORM_PROFILES.items()}


def _profile(profile: str | ControllerProfile) -> ControllerProfile:
    if isinstance(profile, ControllerProfile):
        return profile
    try:
        return PROFILES[profile.lower()]
    except KeyError:
        raise InputError(f"unknown controller profile {profile!r} (known: {', '.join(PROFILES)})") from None


def job_name(name: str, profile: str | ControllerProfile = "nx100") -> str:
    """Check a job name against the controller's rules and return it without the ``.JBI`` suffix.

    Parameters
    ----------
    name : str
        ``NAME`` or ``NAME.JBI`` (the suffix in any case).
    profile : str or hp6glue.inform.ControllerProfile
        ``"nx100"`` (≤ 8 characters of A–Z, 0–9, ``-``, ``_``) or ``"dx200"`` (≤ 32, see its profile).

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
    if len(stem) > prof.max_name_length:
        raise InputError(
            f"job name {stem!r} has {len(stem)} characters; {prof.name} allows at most {prof.max_name_length}",
            field="job name",
        )
    allowed = _PORTABLE_CHARS.intersection(prof.name_chars)
    bad = sorted({c for c in stem if c not in allowed})
    if bad:
        hint = (
            " (job names are upper case)"
            if stem.upper() != stem and all(c in allowed for c in stem.upper())
            else ""
        )
        raise InputError(
            f"job name {stem!r} may hold only A-Z, 0-9, '-' and '_', not {''.join(bad)!r}{hint}",
            field="job name",
        )
    return stem


def job_file_name(name: str, profile: str | ControllerProfile = "nx100") -> str:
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

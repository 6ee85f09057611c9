"""Controller profiles (NX100, DX100, DX200, FS100, YRC1000): what each controller generation accepts in a job
file, as plain data.

They sit at the bottom of the package because the cell refuses, at load, a controller without a profile and
takes its job-name and RCONF lengths from it, and the INFORM writer checks every job against them
(:mod:`hp6glue.inform.profiles` re-exports them with the writer's options). Values marked [U] in
``shared/reference/inform.md`` are not published for a controller; each profile names them in ``uncertain``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PROFILES", "ControllerProfile", "profile_for"]


@dataclass(frozen=True)
class ControllerProfile:
    """What one controller generation accepts in a job file.

    Attributes
    ----------
    name : str
        Profile name (``"NX100"``, ``"DX100"``, ``"DX200"``, ``"FS100"``, ``"YRC1000"``).
    max_name_length : int
        Longest ``//NAME``.
    name_chars : str
        Characters allowed in a job name (besides nothing else).
    tool_range, user_range : (int, int)
        Inclusive ranges of ``///TOOL`` and ``///USER`` numbers.
    pl_range : (int, int)
        Inclusive range of ``PL=``.
    rconf_length : int
        Values written per ``///RCONF`` line by default (6 on the NX100, 24 on DX100 and later).
    rconf_lengths : tuple of int
        ``///RCONF`` lengths the controller reads (the NX100's real files show 6 and 8).
    p_digits : int
        Digits of P/BP/EX labels in the position table (``P0000`` on the NX100, ``P00000`` on the DX200).
    max_comment_length : int
        Longest ``///COMM``.
    max_points : int
        Default most position lines per job [U] (option ``max_points``).
    v_units : tuple of str
        Units ``V=`` can be set to on this controller [U: a controller setting; which one is configured].
    uncertain : tuple of str
        Fields whose values are not published for this controller [U]: verify them on the controller.
    """

    name: str
    max_name_length: int
    name_chars: str
    tool_range: tuple[int, int]
    user_range: tuple[int, int]
    pl_range: tuple[int, int] = (0, 8)
    rconf_length: int = 6
    rconf_lengths: tuple[int, ...] = (6,)
    p_digits: int = 4
    max_comment_length: int = 32
    max_points: int = 2000
    v_units: tuple[str, ...] = ("mm/s", "cm/min")
    uncertain: tuple[str, ...] = ("max_points", "v_units")


_UPPER_DIGITS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
# Newer controllers: letters, digits and -_!%&'() (inform.md).
_NEWER_CHARS = _UPPER_DIGITS + "abcdefghijklmnopqrstuvwxyz-_!%&'()"


def _newer(name: str, p_digits: int, uncertain: tuple[str, ...]) -> ControllerProfile:
    """DX100 and later: 32-character names, tool files 0..63, user frames 1..63, 24-value RCONF."""
    return ControllerProfile(
        name=name,
        max_name_length=32,
        name_chars=_NEWER_CHARS,
        tool_range=(0, 63),
        user_range=(1, 63),
        rconf_length=24,
        rconf_lengths=(8, 24),
        p_digits=p_digits,
        uncertain=("max_points", "v_units", *uncertain),
    )


PROFILES: dict[str, ControllerProfile] = {
    # inform.md [S]: 8-character names of A-Z 0-9 - _, tool and user 0..23, 6-value RCONF (8 in real files),
    # 4-digit P labels.
    "NX100": ControllerProfile(
        name="NX100",
        max_name_length=8,
        name_chars=_UPPER_DIGITS + "-_",
        tool_range=(0, 23),
        user_range=(0, 23),
        rconf_length=6,
        rconf_lengths=(6, 8),
        p_digits=4,
    ),
    # DX100 manuals show 4-digit P labels [S]; its tool range is not published [U].
    "DX100": _newer("DX100", 4, ("tool_range", "user_range", "rconf_lengths")),
    # DX200 real files: 5-digit P labels, 24-value RCONF [S] (the corpus' DX200 jobs).
    "DX200": _newer("DX200", 5, ("tool_range", "user_range")),
    # FS100 (small-robot controller of the DX100 generation): assumed like the DX100 [U].
    "FS100": _newer("FS100", 4, ("max_name_length", "tool_range", "user_range", "rconf_lengths", "p_digits")),
    # YRC1000: real OLP exports show 5-digit P labels and 24-value RCONF [S]; ranges as the DX200 [U].
    "YRC1000": _newer("YRC1000", 5, ("tool_range", "user_range")),
}


def profile_for(controller: str | ControllerProfile) -> ControllerProfile:
    """The profile named by ``controller`` (case-insensitive); ValueError naming the known ones if none."""
    if isinstance(controller, ControllerProfile):
        return controller
    try:
        return PROFILES[str(controller).upper()]
    except KeyError:
        raise ValueError(
            f"unknown controller {controller!r}; known profiles: {', '.join(PROFILES)}"
        ) from None

"""One check of a program or a job, as every stage reports it: passed, failed, or not run (and why).

The planner (:mod:`hp6glue.plan`), ``validate`` (:mod:`hp6glue.validate`) and the report all use this one
class. A check that could not run is a result too: it is listed with its reason, and a program with such a
check is NOT VALIDATED, never safe (:func:`verdict`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Final, Literal

__all__ = ["NOT_RUN", "STATUSES", "VERDICTS", "Check", "Status", "verdict"]

Status = Literal["passed", "failed", "not run"]
#: Every status a check can have.
STATUSES: tuple[str, ...] = ("passed", "failed", "not run")
NOT_RUN: Final = "not run"
#: The verdicts of a set of checks, worst first.
VERDICTS: tuple[str, ...] = ("UNSAFE", "NOT VALIDATED", "SAFE")


@dataclass(frozen=True, kw_only=True, slots=True)
class Check:
    """One check, built by keyword (or with :meth:`result` / :meth:`skipped`).

    Attributes
    ----------
    name : str
        What is checked (``"reach"``, ``"joint_limits"``, ``"collision"``, ``"rule tool-range"``, ...).
    status : {"passed", "failed", "not run"}
    margin : float or None
        Distance to failing in ``unit`` (negative when failed), e.g. 12.3 mm of clearance left; None when the
        check has no measurable margin (a count, a rule, a check that did not run). Non-finite values are
        stored as None.
    unit : str
        Unit of ``margin`` as displayed (``"mm"``, ``"deg"``, ``"%"``, ``"positions"``); required with a
        margin.
    where : str
        Where the margin is smallest or the failure is (waypoint, segment, position label, header line).
    detail : str
        One sentence: what was measured against what limit.
    reason : str
        Why the check did not run (required for ``status == "not run"``, empty otherwise).
    """

    name: str
    status: Status
    margin: float | None = None
    unit: str = ""
    where: str = ""
    detail: str = ""
    reason: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"check {self.name!r}: status must be one of {STATUSES}, got {self.status!r}")
        if self.margin is not None:
            m = float(self.margin)
            object.__setattr__(self, "margin", m if math.isfinite(m) else None)
            if self.margin is not None and not self.unit:
                raise ValueError(f"check {self.name!r}: a margin needs its unit")
        if (self.status == NOT_RUN) != bool(self.reason):
            raise ValueError(f"check {self.name!r}: a reason is given exactly when the check did not run")

    # ---- construction -------------------------------------------------------------------------
    @classmethod
    def result(cls, name: str, passed: bool, **fields: Any) -> Check:
        """A check that ran: ``status`` "passed" or "failed" from ``passed``; other fields by keyword."""
        return cls(name=name, status="passed" if passed else "failed", **fields)

    @classmethod
    def skipped(cls, name: str, reason: str, **fields: Any) -> Check:
        """A check that could not run, and why (``reason``: one sentence naming what is missing)."""
        return cls(name=name, status=NOT_RUN, reason=reason, **fields)

    # ---- reading ------------------------------------------------------------------------------
    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @property
    def failed(self) -> bool:
        return self.status == "failed"

    @property
    def ran(self) -> bool:
        return self.status != NOT_RUN

    def margin_text(self) -> str:
        """``"+12.3 mm"``, or ``"no margin"`` when there is none."""
        return "no margin" if self.margin is None else f"{self.margin:+.3g} {self.unit}"

    def to_json(self) -> dict[str, Any]:
        """JSON-ready: margin and unit are null when there is no margin."""
        return {
            "name": self.name,
            "status": self.status,
            "passed": self.passed,
            "margin": self.margin,
            "unit": self.unit if self.margin is not None else None,
            "where": self.where,
            "detail": self.detail,
            "reason": self.reason or None,
        }

    def __str__(self) -> str:
        at = f" at {self.where}" if self.where else ""
        if not self.ran:
            return f"{self.name} not run{at}: {self.reason}"
        state = "ok" if self.passed else "FAILED"
        return f"{self.name} {state}{at}: {self.margin_text()}" + (f" ({self.detail})" if self.detail else "")


def verdict(checks: Iterable[Check]) -> str:
    """``"UNSAFE"`` if a check failed, else ``"NOT VALIDATED"`` if one did not run (or there is none),
    else ``"SAFE"``."""
    checks = list(checks)
    if any(c.failed for c in checks):
        return "UNSAFE"
    if not checks or any(not c.ran for c in checks):
        return "NOT VALIDATED"
    return "SAFE"

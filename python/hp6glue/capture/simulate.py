"""Deprecated old name of the demonstration simulator, which lives in :mod:`hp6glue.sim`: use that.

``from hp6glue.capture import simulate as sim`` keeps working for old callers: every public name of
:mod:`hp6glue.sim.demonstration` (and the tracker field models of :mod:`hp6glue.sim.field`) is re-exported.
A thin alias of the sim stage (tests/python/architecture.py places it there, not in capture): nothing in the
capture stage imports it, and no new code should.
"""

from __future__ import annotations

from ..sim.demonstration import *  # noqa: F403
from ..sim.demonstration import (  # noqa: F401  (private helpers some callers use)
    PHASE_LEAD_IN,
    PHASE_LEAD_OUT,
    PHASE_PAUSE_END,
    PHASE_PAUSE_START,
    PHASE_TRAVEL,
    __all__,
)
from ..sim.field import TrackerField  # noqa: F401

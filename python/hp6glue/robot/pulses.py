"""Joint angles <-> encoder pulses of PULSE positions (the controller's RC1G parameters or the cell's data),
computed in the C++ core."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .._arrays import as_batch as _batch
from ..io import read_input_bytes

__all__ = ["Pulses"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Pulses:
    """Joint angles <-> encoder pulses: ``pulse = zero + round(pulses_per_deg * degrees(q))``.

    No public HP6 values exist: take them from the cell configuration or from the controller's RC1G
    parameters (:meth:`from_rc1g`) and verify against a pose displayed at the pendant.
    """

    pulses_per_deg: tuple[float, ...]
    zero_pulse: tuple[float, ...]

    @classmethod
    def from_rc1g(cls, text_or_path: str | Path, axes: int = 6) -> Pulses:
        """Read pulses/degree from controller parameter text (ALL.PRM / RC.PRM) or a file path.

        pulses per revolution of axis i = 4096 * RC1G(980 + i) / RC1G(972 + i); zero offsets are 0.
        """
        source = "RC1G"
        text = str(text_or_path)
        if isinstance(text_or_path, Path) or ("\n" not in text and "=" not in text and Path(text).is_file()):
            source = str(text_or_path)
            text = read_input_bytes(text_or_path, "parameters").decode("latin-1")
        ratios, zeros = _core.kin_pulse_config_from_rc1g(text, axes, source)
        return cls(tuple(ratios), tuple(zeros))

    def to_pulses(self, q: ArrayLike) -> NDArray[np.int64]:
        """q (N, dof) or (dof,) rad -> pulses, same shape, int64."""
        qb, single = _batch(q, (len(self.pulses_per_deg),), "q")
        p = _core.kin_joints_to_pulses(qb, list(self.pulses_per_deg), list(self.zero_pulse))
        return p[0] if single else p

    def to_joints(self, pulses: ArrayLike) -> Array:
        """pulses (N, dof) or (dof,) -> rad."""
        p = np.ascontiguousarray(pulses, dtype=np.int64)
        single = p.ndim == 1
        q = _core.kin_pulses_to_joints(
            p.reshape(1, -1) if single else p, list(self.pulses_per_deg), list(self.zero_pulse)
        )
        return q[0] if single else q

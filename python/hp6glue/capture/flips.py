"""Cleaning step: hemisphere flips of a magnetic tracker (positions mirrored through the source)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .options import ReadOptions
from .raw import row_norm

__all__ = ["find_flips"]


def find_flips(
    p: NDArray[np.float64], scale: float, opts: ReadOptions
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], list[int]]:
    """Hemisphere flips: samples mirrored relative to the first sample, and the transients between.

    A flip shows as a jump from ``p`` to about ``-p``. The device's own filter smears it over a few samples
    (the corpus shows 3-6 intermediate positions), so consecutive large steps (up to ``8`` small steps
    apart) form one event ``[a, b]``, and it is a flip when ``p[b]`` is much closer to ``-p[a]`` than to
    ``p[a]``. The samples strictly inside the event are filter transients (neither side is right).

    Returns
    -------
    mirrored : (N,) bool
        Samples to negate.
    transient : (N,) bool
        Samples inside a flip event.
    starts : list of int
        Index ``b`` of each flip event (first sample on the new side).
    """
    n = p.shape[0]
    mirrored = np.zeros(n, dtype=bool)
    transient = np.zeros(n, dtype=bool)
    if n < 2:
        return mirrored, transient, []
    step = row_norm(p[1:] - p[:-1])
    thr = max(20.0 * float(np.median(step)), 0.005 / scale)
    big = np.flatnonzero(step > thr)
    if big.size == 0:
        return mirrored, transient, []
    cut = np.flatnonzero(np.diff(big) > 8)
    firsts = np.concatenate([[big[0]], big[cut + 1]])
    lasts = np.concatenate([big[cut], [big[-1]]])
    starts: list[int] = []
    toggles = np.zeros(n + 1, dtype=np.int64)
    for a, last in zip(firsts, lasts, strict=True):
        b = int(last) + 1
        a = int(a)
        if b - a > 60:
            # a long stretch of fast motion: look for instantaneous flips inside it, step by step
            k = np.arange(a, b)
            jump = np.linalg.norm(p[k + 1] - p[k], axis=1)
            mirror = np.linalg.norm(p[k + 1] + p[k], axis=1)
            for j in k[(jump * scale > opts.flip_min_jump_m) & (mirror < 0.25 * jump)]:
                starts.append(int(j) + 1)
                toggles[int(j) + 1] += 1
            continue
        d_same = float(np.linalg.norm(p[b] - p[a]))
        d_mirror = float(np.linalg.norm(p[b] + p[a]))
        if d_same * scale > opts.flip_min_jump_m and d_mirror < 0.25 * d_same:
            starts.append(b)
            toggles[b] += 1
            transient[a + 1 : b] = True
    mirrored = (np.cumsum(toggles[:n]) % 2).astype(bool)
    return mirrored, transient, starts

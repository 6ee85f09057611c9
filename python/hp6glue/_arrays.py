"""Shape handling shared by the batched Python APIs: one item or an (N, ...) batch in, the same form out."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def as_batch(a: ArrayLike, tail: tuple[int, ...], name: str) -> tuple[Array, bool]:
    """Return ``a`` as a C-contiguous float64 ``(N, *tail)`` array and whether it was a single item.

    Raises ``ValueError`` naming ``name`` when the shape is neither ``tail`` nor ``(N, *tail)``, or the
    values are complex (numpy would drop the imaginary part with only a warning).
    """
    if np.iscomplexobj(a):
        raise ValueError(f"{name}: complex values are not accepted")
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.shape == tail:
        return arr.reshape((1, *tail)), True
    if arr.ndim == len(tail) + 1 and arr.shape[1:] == tail:
        return arr, False
    want = ", ".join(str(d) for d in tail)
    raise ValueError(f"{name}: expected shape ({want}) or (N, {want}), got {arr.shape}")


def as_real(a: ArrayLike, name: str) -> Array:
    """``a`` as a C-contiguous float64 array; ``ValueError`` naming ``name`` for complex values (numpy would
    drop the imaginary part with only a warning)."""
    if np.iscomplexobj(a):
        raise ValueError(f"{name}: complex values are not accepted")
    return np.ascontiguousarray(a, dtype=np.float64)


def as_finite(a: ArrayLike, shape: tuple[int, ...], name: str, bound: float = np.inf) -> Array:
    """``a`` as a float64 array of ``shape`` (``-1``: any length) with every value finite, for values read
    from files (``()``: one number), each within ``bound`` in magnitude; ``ValueError`` naming ``name``
    otherwise: a ragged list, text, ``None`` or an integer past float's range included."""
    try:
        complex_values = np.iscomplexobj(a)
        arr = np.array(a, dtype=np.float64)  # not ascontiguousarray: that makes one number shape (1,)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{name}: not numbers ({exc})") from None
    if complex_values:
        raise ValueError(f"{name}: complex values are not accepted")
    if arr.ndim != len(shape) or any(
        want not in (-1, got) for want, got in zip(shape, arr.shape, strict=True)
    ):
        want_text = "(" + ", ".join("N" if d == -1 else str(d) for d in shape) + ")"
        raise ValueError(f"{name}: expected shape {want_text}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: not finite")
    if arr.size and float(np.abs(arr).max()) > bound:
        raise ValueError(f"{name}: {float(np.abs(arr).max()):.6g} is beyond the limit of {bound:g}")
    return arr

"""Input checks for the whole package: one error type and one array validator.

Every error about input a caller gave (arrays of the wrong shape or with NaN/Inf, bad files,
bad options) is an :class:`InputError`, or a subclass that says which kind of file; the
command line turns it into one line and exit status 2.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class InputError(ValueError):
    """Input that cannot be used; the message names the input and what is wrong with it."""


def finite_array(
    name: str, value: Any, shape: tuple[int | str, ...], *, index: str = "row"
) -> np.ndarray:
    """``value`` as a new float64 array of ``shape``, all finite; raises :class:`InputError`.

    In ``shape`` a string stands for a size that may be anything (it names it in the
    message, e.g. ``("N", 46)``). ``index`` names the first axis in the message that points
    at the first non-finite value (e.g. ``"frame"``).
    """
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from exc
    if array.ndim != len(shape) or any(
        isinstance(want, int) and want != got for want, got in zip(shape, array.shape, strict=False)
    ):
        want = "(" + ", ".join(str(s) for s in shape) + (",)" if len(shape) == 1 else ")")
        raise InputError(f"{name} must have shape {want}, got {array.shape}")
    bad = np.argwhere(~np.isfinite(array))
    if len(bad):
        where = f"{index} {bad[0][0]}" if array.ndim > 1 else f"entry {bad[0][0]}"
        raise InputError(f"{name} contains NaN or Inf (first at {where})")
    return array


def finite_batch(name: str, value: Any, width: int, rows: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 (B, width) array; a (width,) vector becomes one row.

    With ``rows`` given, B must be 1 (broadcast) or ``rows``. Raises :class:`InputError`.
    """
    array = finite_array(name, value, (width,)) if np.ndim(value) == 1 else value
    array = finite_array(name, np.atleast_2d(array), ("B", width))
    if rows is not None and array.shape[0] not in (1, rows):
        raise InputError(f"{name} has {array.shape[0]} rows but poses have {rows}")
    return array

"""Read SKEL shape parameters β from a file.

Accepted formats (one subject per row, 10 values each):

- ``.npy``: an array of shape (10,) or (N, 10);
- ``.npz``: a single array, or the array stored under the key ``betas``;
- ``.txt`` / ``.csv`` / ``.dat``: numbers separated by whitespace and/or commas, one
  subject per line (``#`` starts a comment).

Fewer than 10 values per row are zero-padded (β components are zero-mean, so zero means
"average along that direction") with a :class:`BetasPaddingWarning`; more than 10 values,
NaN/Inf, non-numeric data, an empty or missing file raise :class:`BetasError` naming the file.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from skel2mjcf.skeleton import NUM_BETAS
from skel2mjcf.validation import InputError

TEXT_SUFFIXES = (".txt", ".csv", ".dat")


class BetasError(InputError):
    """A β file that cannot be used; the message names the file and the problem."""


class BetasPaddingWarning(UserWarning):
    """A β file had fewer than 10 values per row; the rest were set to zero."""


def _read_text(path: Path) -> np.ndarray:
    rows = []
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in re.split(r"[\s,;]+", line) if f]
        try:
            rows.append([float(f) for f in fields])
        except ValueError as exc:
            raise BetasError(f"{path}: line {lineno} is not numeric ({exc})") from None
    if not rows:
        raise BetasError(f"{path}: the file holds no β values")
    if len({len(r) for r in rows}) != 1:
        raise BetasError(f"{path}: rows have different numbers of values")
    return np.array(rows)


def _read_npz(path: Path) -> np.ndarray:
    with np.load(path, allow_pickle=False) as data:
        keys = list(data.keys())
        if "betas" in keys:
            return data["betas"]
        if len(keys) == 1:
            return data[keys[0]]
    raise BetasError(f"{path}: expected a key 'betas' or a single array, found keys {keys}")


def _read_raw(path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        if suffix == ".npz":
            return _read_npz(path)
    except BetasError:
        raise
    except (ValueError, OSError, EOFError) as exc:
        raise BetasError(f"{path}: cannot read as {suffix} ({exc})") from None
    if suffix in TEXT_SUFFIXES:
        return _read_text(path)
    raise BetasError(
        f"{path}: unknown β file type {suffix!r} (use .npy, .npz, {', '.join(TEXT_SUFFIXES)})"
    )


def validate_betas(raw: np.ndarray, source: str = "betas") -> np.ndarray:
    """Check and normalise a β array to float64 of shape (N, 10).

    ``source`` names where the values came from in error messages. Rows with fewer than 10
    values are zero-padded with a :class:`BetasPaddingWarning`.
    """
    arr = np.asarray(raw)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise BetasError(f"{source}: β must be numeric, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise BetasError(f"{source}: β must be real, got dtype {arr.dtype}")
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2:
        raise BetasError(f"{source}: β must have shape (10,) or (N, 10), got {arr.shape}")
    if arr.size == 0:
        raise BetasError(f"{source}: the β array is empty (shape {arr.shape})")
    n_values = arr.shape[1]
    if n_values > NUM_BETAS:
        raise BetasError(
            f"{source}: {n_values} β values per subject, SKEL uses {NUM_BETAS}; "
            "drop the extra columns explicitly"
        )
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise BetasError(f"{source}: β contains NaN or Inf (first at row {bad[0]}, col {bad[1]})")
    if n_values < NUM_BETAS:
        warnings.warn(
            f"{source}: {n_values} β values per subject, zero-padding to {NUM_BETAS}",
            BetasPaddingWarning,
            stacklevel=2,
        )
        arr = np.pad(arr, ((0, 0), (0, NUM_BETAS - n_values)))
    return arr


def load_betas(path: str | Path) -> np.ndarray:
    """Load β for one or more subjects from ``path``; returns float64 (N, 10).

    Raises :class:`BetasError` (a ``ValueError``) naming the file for a missing, empty,
    non-numeric, non-finite or over-long input.
    """
    path = Path(path)
    if not path.is_file():
        raise BetasError(f"{path}: no such β file")
    if path.stat().st_size == 0:
        raise BetasError(f"{path}: the β file is empty")
    return validate_betas(_read_raw(path), source=str(path))

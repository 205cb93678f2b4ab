"""Read SKEL shape parameters β from a file.

Accepted formats (one subject per row, 10 values each):

- ``.npy``: an array of shape (10,) or (N, 10);
- ``.npz``: a single array, or the array stored under the key ``betas``;
- ``.txt`` / ``.csv`` / ``.dat``: numbers separated by whitespace and/or commas, one
  subject per line (``#`` starts a comment).

Fewer than 10 values per row are zero-padded (β components are zero-mean, so zero means
"average along that direction") with a :class:`BetasPaddingWarning`; more than 10 values,
NaN/Inf, non-numeric data, an empty or missing file raise :class:`BetasError` naming the file.

``.npy``/``.npz`` files are never unpickled: their header is read first, and a file that is
not one (text, a pickle, truncated), or one holding an object array (which only unpickling
could read), is refused with a message saying which it is.
"""

from __future__ import annotations

import re
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from skel2mjcf.skel.skeleton import NUM_BETAS
from skel2mjcf.validation import InputError

TEXT_SUFFIXES = (".txt", ".csv", ".dat")
#: The first bytes of every .npy file, and of a zip archive (an .npz).
NPY_MAGIC = np.lib.format.MAGIC_PREFIX
ZIP_MAGIC = b"PK"
#: Bytes of a file's start that an error message shows, as text and as bytes.
_SHOWN_BYTES, _SHOWN_BINARY = 24, 8


class BetasError(InputError):
    """A β file that cannot be used; the message names the file and the problem."""


class BetasPaddingWarning(UserWarning):
    """A β file had fewer than 10 values per row; the rest were set to zero."""


def _starts_with(head: bytes) -> str:
    """What a file's first bytes ``head`` show it is, for a message (``it starts with ...``)."""
    shown = head[:_SHOWN_BYTES]
    if all(32 <= b < 127 or b in b"\t\r\n" for b in shown):
        return (f"it starts with {shown.decode('ascii')!r}: text; a text file of β is read when "
                f"named {', '.join(TEXT_SUFFIXES)}")  # fmt: skip
    shown, kind = head[:_SHOWN_BINARY], ""
    if head.startswith(NPY_MAGIC):
        kind = ": an .npy array; name it .npy"
    elif head.startswith(ZIP_MAGIC):
        kind = ": a zip archive; an .npz of β is read when named .npz"
    elif head.startswith(b"\x80"):
        kind = ": a Python pickle, which skel2mjcf refuses to load for safety"
    return f"it starts with {shown!r}{kind}"


def _read_text(path: Path) -> np.ndarray:
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        with path.open("rb") as stream:
            head = stream.read(_SHOWN_BYTES)
        raise BetasError(f"{path}: not a text file ({_starts_with(head)})") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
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


def _header_reader(version: tuple[int, int]) -> Callable[[BinaryIO], tuple]:
    """NumPy's reader of an .npy header of format ``version`` (shape, order, dtype)."""
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0
    return np.lib.format.read_array_header_2_0


def _read_npy_stream(stream: BinaryIO, where: str) -> np.ndarray:
    """The array of one seekable ``.npy`` stream, its header checked before any data is read:
    no unpickling, whatever the file holds. ``where`` names the stream in messages."""
    head = stream.read(_SHOWN_BYTES)
    preamble = np.lib.format.MAGIC_LEN  # the magic string and the format version
    if len(head) < preamble and (head.startswith(NPY_MAGIC) or NPY_MAGIC.startswith(head)):
        raise BetasError(f"{where}: a truncated .npy file (it ends after {len(head)} bytes)")
    if not head.startswith(NPY_MAGIC):
        raise BetasError(f"{where}: not a NumPy .npy file ({_starts_with(head)})")
    stream.seek(preamble)
    version = (head[preamble - 2], head[preamble - 1])
    try:
        _, _, dtype = _header_reader(version)(stream)
    except (ValueError, EOFError) as exc:
        raise BetasError(f"{where}: a truncated or damaged .npy file ({exc})") from None
    if dtype.hasobject:
        raise BetasError(
            f"{where}: a pickled object array (dtype {dtype}), which skel2mjcf refuses to load "
            "for safety; save β as numbers: np.save(path, np.asarray(betas, dtype=float))"
        )
    stream.seek(0)
    try:
        return np.lib.format.read_array(stream, allow_pickle=False)
    except (ValueError, EOFError) as exc:
        raise BetasError(f"{where}: a truncated or damaged .npy file ({exc})") from None


def _read_npy(path: Path) -> np.ndarray:
    with path.open("rb") as stream:
        return _read_npy_stream(stream, str(path))


def _read_npz(path: Path) -> np.ndarray:
    """The ``betas`` array of an ``.npz`` archive, or its only array (each member read as by
    :func:`_read_npy_stream`)."""
    with path.open("rb") as stream:
        head = stream.read(_SHOWN_BYTES)
    if not head.startswith(ZIP_MAGIC):
        raise BetasError(f"{path}: not a NumPy .npz file ({_starts_with(head)})")
    try:
        with zipfile.ZipFile(path) as archive:
            keys = [n.removesuffix(".npy") for n in archive.namelist() if n.endswith(".npy")]
            key = "betas" if "betas" in keys else (keys[0] if len(keys) == 1 else None)
            if key is None:
                raise BetasError(
                    f"{path}: expected a key 'betas' or a single array, found keys {keys}"
                )
            with archive.open(f"{key}.npy") as member:
                return _read_npy_stream(member, f"{path} (array {key!r})")
    except zipfile.BadZipFile as exc:
        raise BetasError(f"{path}: a truncated or damaged .npz file ({exc})") from None


def _read_raw(path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return _read_npy(path)
        if suffix == ".npz":
            return _read_npz(path)
        if suffix in TEXT_SUFFIXES:
            return _read_text(path)
    except OSError as exc:
        raise BetasError(f"{path}: cannot read the file ({exc})") from None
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

"""OpenSim coordinate tables as people have them: ``.mot``, ``.sto`` and SIMM-style files.

All share one layout: a free-form header ending with a line ``endheader``, a line of
column names (``time`` first), then one whitespace-separated row per frame. Header
entries are ``key=value`` (OpenSim 3/4: ``inDegrees``, ``nRows``, ``nColumns``) or
``key value`` (SIMM: ``datacolumns``, ``datarows``, ``range t0 t1``); both are read.

Units of the rotational columns: ``inDegrees=yes|no`` when the header has it; SIMM files
have no such line and are in degrees, which is inferred from the values (a rotational
column beyond ±2π rad cannot be radians) and reported in :attr:`CoordinateTable.notes`.
OpenSim's RRA/CMC ``Kinematics_q.sto`` files say ``inDegrees=no`` but hold degrees; the
same test catches them. An explicit ``in_degrees`` always wins.

Repeated column names (SIMM files repeat force and marker columns) are kept once, with a
note, unless a repeated name is a coordinate the caller needs (then it is an error). A
row repeating the previous one exactly (RRA's last frame) is dropped, and a row count in
the header that the file does not have is noted; both happen in OpenSim's own examples.
Uneven time steps (CMC results: a variable-step integrator) are detected by
:func:`is_uneven`; :meth:`CoordinateTable.evenly_sampled` interpolates onto even ones.
Times keep the file's start time (``times[0]`` need not be 0).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from skel2mjcf.motion.clip import MotionFileError

#: |angle| beyond which a rotational column cannot be in radians.
RADIAN_LIMIT = 2.0 * np.pi
#: Header keys giving the row / column counts (OpenSim and SIMM spellings).
_ROW_KEYS = ("nrows", "datarows")
#: Largest deviation of a time step from the mean step, as a fraction of it, of a table
#: that counts as evenly sampled.
UNIFORM_TOLERANCE = 1e-3
_COLUMN_KEYS = ("ncolumns", "datacolumns")


@dataclass(frozen=True)
class CoordinateTable:
    """A parsed OpenSim table: ``values`` (N, C) as in the file, ``times`` (N,) seconds.

    ``columns`` are the unique data column names (``time`` excluded); ``header`` the
    lower-cased header entries; ``notes`` what was inferred or dropped while reading.
    """

    path: Path
    columns: tuple[str, ...]
    times: np.ndarray
    values: np.ndarray
    header: dict[str, str]
    notes: list[str] = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        """The values of one column (N,)."""
        return self.values[:, self.columns.index(name)]

    @property
    def fps(self) -> float:
        """Mean frame rate from the time column, Hz."""
        return (len(self.times) - 1) / (self.times[-1] - self.times[0])

    def evenly_sampled(self) -> CoordinateTable:
        """This table linearly interpolated onto as many evenly spaced times over the same
        span (so at :attr:`fps`), with a note; itself when already even."""
        if not is_uneven(self.times):
            return self
        steps = np.diff(self.times)
        even = np.linspace(self.times[0], self.times[-1], len(self.times))
        values = np.column_stack([np.interp(even, self.times, v) for v in self.values.T])
        note = (f"uneven time steps ({1000 * steps.min():.2g}-{1000 * steps.max():.2g} ms): "
                f"resampled to {self.fps:.6g} Hz")  # fmt: skip
        return replace(self, times=even, values=values, notes=[*self.notes, note])


def is_uneven(times: np.ndarray) -> bool:
    """Whether the time steps of ``times`` (N,) s deviate from their mean by more than
    :data:`UNIFORM_TOLERANCE` of it."""
    steps = np.diff(times)
    return bool(np.max(np.abs(steps - steps.mean())) > UNIFORM_TOLERANCE * steps.mean())


def _header(path: Path, lines: list[str]) -> tuple[dict[str, str], int]:
    entries: dict[str, str] = {}
    for index, line in enumerate(lines):
        text = line.strip()
        if text.lower() == "endheader":
            return entries, index
        key, sep, value = text.partition("=")
        if not sep:
            key, _, value = text.partition(" ")
        if key:
            entries[key.strip().lower()] = value.strip()
    raise MotionFileError(path, "no 'endheader' line: not an OpenSim .mot/.sto file")


def _rows(path: Path, lines: list[str], start: int) -> tuple[list[str], np.ndarray]:
    body = [(n + 1, line.split()) for n, line in enumerate(lines) if n >= start and line.strip()]
    if not body:
        raise MotionFileError(path, "no column-name line after 'endheader'")
    (_, names), rows = body[0], body[1:]
    if names[0].lower() != "time":
        raise MotionFileError(path, f"the first column must be 'time', got {names[0]!r}")
    table = np.empty((len(rows), len(names)))
    for row, (line_no, fields) in enumerate(rows):
        if len(fields) != len(names):
            raise MotionFileError(
                path, f"line {line_no} has {len(fields)} values for {len(names)} columns"
            )
        try:
            table[row] = [float(value) for value in fields]
        except ValueError as exc:
            raise MotionFileError(path, f"line {line_no}: {exc}") from exc
    if not np.all(np.isfinite(table)):
        row, column = np.argwhere(~np.isfinite(table))[0]
        raise MotionFileError(path, f"line {rows[row][0]} has NaN/inf in '{names[column]}'")
    return names, table


def _check_counts(
    path: Path, header: dict[str, str], n_rows: int, n_columns: int, notes: list[str]
) -> None:
    """A stated column count must match; a stated row count that does not is noted (public
    OpenSim files count the column-name line as a row, or state a stale count)."""
    for keys, actual in ((_ROW_KEYS, n_rows), (_COLUMN_KEYS, n_columns)):
        for key in keys:
            if key in header:
                try:
                    stated = int(header[key].split()[0])
                except (ValueError, IndexError) as exc:
                    problem = f"{key} is not an integer: {header[key]!r}"
                    raise MotionFileError(path, problem) from exc
                if stated == actual:
                    continue
                if key in _COLUMN_KEYS:
                    raise MotionFileError(path, f"header says {key}={stated}, file has {actual}")
                notes.append(f"header says {key}={stated}, file has {actual} rows: read them all")


def _drop_repeated_rows(path: Path, table: np.ndarray, notes: list[str]) -> np.ndarray:
    """``table`` without rows that repeat the previous row (same time, values within
    1e-6: RRA writes its last frame twice); any other time that does not increase is an
    error."""
    times = table[:, 0]
    same = np.isclose(table[1:], table[:-1], rtol=0.0, atol=1e-6).all(axis=1)
    repeat = np.r_[False, same & (times[1:] == times[:-1])]
    if np.any(repeat):
        notes.append(f"ignored {int(repeat.sum())} repeated row(s) (t={times[repeat][0]:g} s)")
        table = table[~repeat]
    steps = np.diff(table[:, 0])
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        raise MotionFileError(path, f"time is not increasing at row {row} (t={table[row, 0]!r})")
    return table


def read_table(path: str | os.PathLike, coordinates: tuple[str, ...] = ()) -> CoordinateTable:
    """Read an OpenSim/SIMM text table; ``coordinates`` names columns that must be unique."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionFileError(path, f"cannot read file ({exc})") from exc
    header, end = _header(path, lines)
    names, table = _rows(path, lines, end + 1)
    notes: list[str] = []
    _check_counts(path, header, table.shape[0], len(names), notes)
    keep, seen, repeated = [], set(), []
    for index, name in enumerate(names[1:], start=1):
        if name in seen:
            repeated.append(name)
            continue
        seen.add(name)
        keep.append(index)
    clashing = sorted(set(repeated) & set(coordinates))
    if clashing:
        raise MotionFileError(path, f"duplicate coordinate columns: {', '.join(clashing)}")
    if repeated:
        notes.append(f"ignored repeated columns: {', '.join(sorted(set(repeated)))}")
    table = _drop_repeated_rows(path, table, notes)
    if table.shape[0] < 2:
        raise MotionFileError(path, "need at least two rows to know the frame rate")
    return CoordinateTable(
        path, tuple(names[i] for i in keep), table[:, 0], table[:, keep], header, notes
    )


def rotations_in_degrees(
    table: CoordinateTable, rotational: list[str], override: bool | None
) -> bool:
    """Whether ``table``'s rotational columns are in degrees (see module doc); adds a note."""
    if override is not None:
        table.notes.append(f"rotations read in {'degrees' if override else 'radians'} (option)")
        return bool(override)
    present = [name for name in rotational if name in table.columns]
    largest = max((float(np.abs(table.column(n)).max()) for n in present), default=0.0)
    stated = table.header.get("indegrees", "").lower()
    if stated in ("yes", "no"):
        if stated == "no" and largest > RADIAN_LIMIT:
            table.notes.append(
                f"header says inDegrees=no but a rotation reaches {largest:.0f}: read as degrees "
                "(as OpenSim's RRA/CMC kinematics files are); --in-radians overrides"
            )
            return True
        return stated == "yes"
    degrees = largest > RADIAN_LIMIT or not present
    table.notes.append(
        f"no inDegrees line: rotations inferred to be in {'degrees' if degrees else 'radians'}"
        f" (largest |value| {largest:.3g}); --in-degrees/--in-radians overrides"
    )
    return degrees

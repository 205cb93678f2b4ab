"""Read a CSV of subjects: one body per row, with its name, gender and shape β.

The first line is a header naming the columns ``name`` and ``gender``; every other column,
in order, is a β component (up to 10; fewer are zero-padded with a warning)::

    name,gender,beta0,beta1,beta2
    s01,female,-1.0,2.0,0.1
    s02,male,0.5,0,0

A ``.csv`` file whose header has no ``name`` column is a plain β table instead
(:func:`skel2mjcf.io.betas.load_betas`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skel2mjcf.io.betas import BetasError, validate_betas
from skel2mjcf.io.outputs import check_name
from skel2mjcf.skel.model import GENDERS


@dataclass(frozen=True)
class Subject:
    """One row of a subjects CSV: folder name, gender and β (10,)."""

    name: str
    gender: str
    betas: np.ndarray


def is_subjects_csv(path: str | Path) -> bool:
    """True when ``path`` is a ``.csv`` whose header names a ``name`` column."""
    path = Path(path)
    if path.suffix.lower() != ".csv" or not path.is_file():
        return False
    with path.open(newline="") as handle:
        header = next(csv.reader(handle), [])
    return "name" in [h.strip().lower() for h in header]


def read_subjects(path: str | Path) -> list[Subject]:
    """The subjects of ``path``; raises :class:`BetasError` naming the file and line for a
    missing column, an unknown gender, a bad or repeated name or non-numeric β."""
    path = Path(path)
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    header = [h.strip().lower() for h in rows[0]]
    if "gender" not in header:
        raise BetasError(f"{path}: the header needs the columns name and gender")
    name_col, gender_col = header.index("name"), header.index("gender")
    beta_cols = [i for i in range(len(header)) if i not in (name_col, gender_col)]
    names, genders, values = [], [], []
    for lineno, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise BetasError(f"{path}: line {lineno} has {len(row)} fields, the header has "
                             f"{len(header)}")  # fmt: skip
        name, gender = row[name_col].strip(), row[gender_col].strip().lower()
        try:
            check_name(name)
        except ValueError as exc:
            raise BetasError(f"{path}: line {lineno}: {exc}") from None
        if gender not in GENDERS:
            raise BetasError(f"{path}: line {lineno}: gender {gender!r} is not one of "
                             f"{', '.join(GENDERS)}")  # fmt: skip
        try:
            values.append([float(row[i]) for i in beta_cols])
        except ValueError:
            raise BetasError(f"{path}: line {lineno}: β values are not numeric") from None
        names.append(name)
        genders.append(gender)
    if not names:
        raise BetasError(f"{path}: no subjects below the header")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise BetasError(f"{path}: repeated subject names {', '.join(repeated)}")
    betas = validate_betas(np.array(values, dtype=np.float64), source=str(path))
    return [Subject(n, g, b) for n, g, b in zip(names, genders, betas, strict=True)]

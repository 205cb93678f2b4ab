"""Regenerate the numbers in the docs that the code computes, so none is edited by hand.

A generated block sits in a Markdown file between the lines ``<!-- generated: NAME -->`` and
``<!-- end generated: NAME -->``; NAME is a key of :data:`BLOCKS`. Run from the repository:

    python docs/regenerate.py           # rewrite every block in README.md and docs/*.md
    python docs/regenerate.py --check   # exit 1 and name the blocks that differ

The tests run the check for the blocks that take seconds (tests/test_doc_numbers.py).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BLOCK_PATTERN = re.compile(
    r"(<!-- generated: (?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- end generated: (?P=name) -->)",
    re.DOTALL,
)


def _spread(values: list[float]) -> str:
    low, high = min(values), max(values)
    return f"{low:.1f}" if round(low, 1) == round(high, 1) else f"{low:.1f}–{high:.1f}"


def mass_split() -> str:
    """The stand-in's segment masses at β = 0 (both genders) beside de Leva (1996)."""
    from skel2mjcf.mjcf.inertia import (
        format_mass_fraction_markdown,
        mass_fraction_table,
        segment_inertias,
    )
    from skel2mjcf.skel.source import load_model

    tables = {}
    for gender in ("male", "female"):
        segments = segment_inertias(load_model(None, gender), np.zeros(10))
        tables[f"stand-in {gender}"] = mass_fraction_table(segments)
    differences: dict[str, list[float]] = {}
    for gender, rows in zip(("male", "female"), tables.values(), strict=True):
        for row in rows:
            diff = row["model_percent"] - row[f"de_leva_{gender}"]
            differences.setdefault(row["segment"], []).append(diff)
    trunk = [-d for d in differences.pop("trunk")]
    thigh = differences.pop("thigh")
    others = max(abs(d) for diffs in differences.values() for d in diffs)
    return (
        format_mass_fraction_markdown(tables)
        + "\n\nLimbs are one side; each generated model's README prints this table for its own"
        f" shape. The stand-in's trunk is {_spread(trunk)} points lighter than de Leva's, its"
        f" thighs {_spread(thigh)} points heavier, and every other segment within"
        f" {others:.1f} points.\n"
    )


#: Block name -> function returning its Markdown (without the marker lines).
BLOCKS: dict[str, Callable[[], str]] = {"mass-split": mass_split}


def documents() -> list[Path]:
    """README.md and every Markdown file under docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def regenerate(text: str, names: set[str] | None = None) -> tuple[str, list[str]]:
    """``text`` with its generated blocks recomputed (only ``names``, if given), and the
    names of the blocks whose content changed."""
    changed: list[str] = []
    cache: dict[str, str] = {}

    def replace(match: re.Match) -> str:
        name = match["name"]
        if name not in BLOCKS:
            raise KeyError(f"unknown generated block {name!r}; known: {', '.join(BLOCKS)}")
        if names is not None and name not in names:
            return match[0]
        body = cache.setdefault(name, BLOCKS[name]())
        if body != match["body"]:
            changed.append(name)
        return match[1] + body + match[4]

    return BLOCK_PATTERN.sub(replace, text), changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report blocks that differ")
    args = parser.parse_args(argv)
    stale = []
    for path in documents():
        text = path.read_text()
        new, changed = regenerate(text)
        stale += [f"{path.relative_to(ROOT)}: {name}" for name in changed]
        if changed and not args.check:
            path.write_text(new)
    for line in stale:
        print(("out of date: " if args.check else "rewrote: ") + line)
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main())

"""The clips a ``track`` command names: files, folders, glob patterns and list files.

- a motion file (``.mot``, ``.sto``, ``.pkl``, ``.pickle``, ``.npz``) is one clip;
- a folder stands for every motion file below it (recursively, sorted);
- a pattern with ``*``, ``?`` or ``[`` is expanded with :func:`glob.glob` (``**`` recursive);
- any other file (``.txt``, ``.lst``, ...) is a list file: one path, folder or pattern per
  line, relative to the list file's folder; blank lines and ``#`` comments are skipped.

Every clip is listed once, in the order first named.
"""

from __future__ import annotations

import glob
from collections.abc import Iterable
from pathlib import Path

from skel2mjcf.validation import InputError

MOTION_SUFFIXES = (".mot", ".sto", ".pkl", ".pickle", ".npz")


class ClipListError(InputError):
    """A named clip, folder, pattern or list file that does not give any motion."""


def _is_motion(path: Path) -> bool:
    return path.suffix.lower() in MOTION_SUFFIXES


def _expand(spec: str, base: Path, depth: int) -> list[Path]:
    path = base / spec
    if any(c in spec for c in "*?["):
        found = sorted(Path(p) for p in glob.glob(str(path), recursive=True))
        clips = [p for p in found if p.is_file() and _is_motion(p)]
        if not clips:
            raise ClipListError(f"{spec}: the pattern matches no motion file")
        return clips
    if path.is_dir():
        clips = sorted(p for p in path.rglob("*") if p.is_file() and _is_motion(p))
        if not clips:
            raise ClipListError(f"{spec}: the folder holds no motion file")
        return clips
    if not path.is_file():
        raise ClipListError(f"{spec}: no such motion file")
    if _is_motion(path):
        return [path]
    if depth > 0:
        raise ClipListError(f"{spec}: a list file may not name another list file")
    clips = []
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            clips += _expand(line, path.parent, depth + 1)
    if not clips:
        raise ClipListError(f"{spec}: the list file names no clip")
    return clips


def find_clips(specs: Iterable[str]) -> list[Path]:
    """The motion files ``specs`` name (see the module docstring); raises
    :class:`ClipListError` for one that names nothing."""
    seen: dict[Path, None] = {}
    for spec in specs:
        for clip in _expand(spec, Path(), 0):
            seen.setdefault(clip, None)
    return list(seen)

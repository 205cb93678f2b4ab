"""The clips of a tracking environment, and one walker per body among them.

- :func:`load_clips`: motion clips from :class:`~skel2mjcf.motion.MotionClip`\\ s, motion
  files, folders, glob patterns or list files (the ``track`` command's clip lists,
  :func:`skel2mjcf.tracking.inputs.find_clips`), in the order named;
- :class:`WalkerCache`: the :class:`~skel2mjcf.dm_control.walker.SkelWalker` of each clip's
  β and gender, built once per body (a walker costs a model build, seconds).
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np

from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.tracking.inputs import find_clips

#: β are rounded to this many decimals to decide whether two clips share a body.
_BETAS_DECIMALS = 6


def load_clips(clips: MotionClip | str | os.PathLike | Iterable) -> list[MotionClip]:
    """The clips ``clips`` names: one clip, a path (file, folder, pattern or list file), or
    a sequence of clips and paths. Raises :class:`~skel2mjcf.tracking.inputs.ClipListError`
    (an :class:`~skel2mjcf.validation.InputError`) for a path that names no motion."""
    if isinstance(clips, MotionClip | str | os.PathLike):
        clips = [clips]
    out: list[MotionClip] = []
    for item in clips:
        if isinstance(item, MotionClip):
            out.append(item)
        else:
            out.extend(read_motion(path) for path in find_clips([os.fspath(item)]))
    if not out:
        raise ValueError("no motion clips given")
    return out


def body_key(betas: np.ndarray, gender: str | None) -> tuple:
    """What identifies a clip's body: its β (rounded) and gender ('male' when unknown)."""
    rounded = np.round(np.asarray(betas, dtype=np.float64), _BETAS_DECIMALS) + 0.0
    return tuple(rounded.tolist()), gender or "male"


class WalkerCache:
    """``cache(clip)``: the :class:`SkelWalker` of the clip's β and gender, built on first
    use with ``walker_options`` (e.g. ``physics='fast'``, ``skin=False``) and shared by every
    clip of that body."""

    def __init__(self, **walker_options: object) -> None:
        self._options = walker_options
        self._walkers: dict[tuple, SkelWalker] = {}

    def __call__(self, clip: MotionClip) -> SkelWalker:
        key = body_key(clip.subject_betas, clip.gender)
        if key not in self._walkers:
            self._walkers[key] = SkelWalker(betas=clip.subject_betas, gender=key[1],
                                            **self._options)  # fmt: skip
        return self._walkers[key]

    def __len__(self) -> int:
        return len(self._walkers)

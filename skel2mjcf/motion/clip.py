"""The typed motion clip every reader returns and every writer, replay and tracker takes.

A :class:`MotionClip` is a SKEL motion: per-frame pose parameters ``poses`` (N, 46) in
radians (SKEL DOF order, :data:`skel2mjcf.skel.skeleton.DOF_NAMES`), the root translation
``trans`` (N, 3) in metres in the SKEL world frame (Y up, the body faces +Z, its left is
+X; SKEL adds ``trans`` to every posed joint and vertex), shape ``betas`` (10,) or
(N, 10), an optional gender and a frame rate. Clips are immutable: the arrays are
read-only float64 copies, and every transformation returns a new clip.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from skel2mjcf.skel.model import GENDERS
from skel2mjcf.skel.skeleton import NUM_BETAS, NUM_DOFS
from skel2mjcf.validation import InputError, finite_array


class MotionFileError(InputError):
    """A motion file is missing, unreadable or malformed; the message names the file."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def _frozen(name: str, value: np.ndarray, shape: tuple[int | str, ...]) -> np.ndarray:
    """A read-only float64 copy of ``value``, checked against ``shape`` ("N": any size)."""
    array = finite_array(name, value, shape, index="frame")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class MotionClip:
    """One SKEL motion clip (see the module docstring for frames and units).

    ``betas`` is (10,) for one subject or (N, 10) for per-frame shapes; ``fps`` > 0 is
    the frame rate in Hz (frame ``i`` is at ``i / fps`` s); ``source`` says where the clip
    came from (a path, or a generator and its parameters).
    """

    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    fps: float
    gender: str | None = None
    source: str = ""

    def __post_init__(self) -> None:
        poses = _frozen("poses", self.poses, ("N", NUM_DOFS))
        n = poses.shape[0]
        if n == 0:
            raise ValueError("a motion clip needs at least one frame")
        trans = _frozen("trans", self.trans, (n, 3))
        betas = np.asarray(self.betas)
        betas = _frozen("betas", betas, (n, NUM_BETAS) if betas.ndim == 2 else (NUM_BETAS,))
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {self.fps!r}")
        if self.gender is not None and self.gender not in GENDERS:
            raise ValueError(f"gender must be one of {GENDERS} or None, got {self.gender!r}")
        for name, value in (("poses", poses), ("trans", trans), ("betas", betas), ("fps", fps)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "source", str(self.source))

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return int(self.poses.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last frame, seconds: ``(N - 1) / fps``."""
        return (self.n_frames - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        """Time of each frame, seconds from the first (N,)."""
        return np.arange(self.n_frames) / self.fps

    @property
    def frame_betas(self) -> np.ndarray:
        """``betas`` broadcast to one row per frame (N, 10)."""
        return np.broadcast_to(self.betas, (self.n_frames, NUM_BETAS))

    @property
    def subject_betas(self) -> np.ndarray:
        """One shape for the whole clip (10,): ``betas`` itself, or its per-frame mean."""
        return self.betas if self.betas.ndim == 1 else self.betas.mean(axis=0)

    def replace(self, **changes: object) -> MotionClip:
        """A copy with some fields changed (validated like a new clip)."""
        return dataclasses.replace(self, **changes)

    def slice(self, start: int = 0, stop: int | None = None) -> MotionClip:
        """Frames ``start:stop`` as a new clip (same fps)."""
        betas = self.betas if self.betas.ndim == 1 else self.betas[start:stop]
        return self.replace(poses=self.poses[start:stop], trans=self.trans[start:stop], betas=betas)

    def allclose(self, other: MotionClip, atol: float = 1e-9) -> bool:
        """Same frames, fps, gender and shape, arrays equal within ``atol``."""
        return (
            self.n_frames == other.n_frames
            and self.betas.shape == other.betas.shape
            and self.gender == other.gender
            and abs(self.fps - other.fps) <= atol * max(1.0, self.fps)
            and all(
                np.allclose(a, b, rtol=0.0, atol=atol)
                for a, b in (
                    (self.poses, other.poses),
                    (self.trans, other.trans),
                    (self.betas, other.betas),
                )
            )
        )


class MotionFileWarning(UserWarning):
    """A motion file was read, but something in it was guessed or dropped (see message)."""


def clip_from_file(path: str | os.PathLike, **fields: object) -> MotionClip:
    """Build a :class:`MotionClip` from what a reader parsed; problems name the file.

    Any validation error (shapes, NaN frames, fps, gender) becomes a
    :class:`MotionFileError` for ``path``.
    """
    try:
        return MotionClip(**fields)
    except ValueError as exc:
        raise MotionFileError(path, str(exc)) from exc

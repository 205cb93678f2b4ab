"""The typed motion clip every reader returns and every writer, replay and tracker takes.

A :class:`MotionClip` is a SKEL motion: per-frame pose parameters ``poses`` (N, 46) in
radians (SKEL DOF order, :data:`skel2mjcf.skel.skeleton.DOF_NAMES`), the root translation
``trans`` (N, 3) in metres in the SKEL world frame (Y up, the body faces +Z, its left is
+X; SKEL adds ``trans`` to every posed joint and vertex), shape ``betas`` (10,) or
(N, 10), an optional gender and a frame rate. Clips are immutable: the arrays are
read-only float64 copies, and every transformation returns a new clip.

A clip may carry the **props** it was performed on (:class:`Prop`): static boxes other
than the floor that the body rests on, a drop-jump box under the feet or a chair under the
thighs, in the same SKEL world frame. ``None`` means nobody looked for them (a clip read
from a file without them); ``()`` that there are none.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.model import GENDERS
from skel2mjcf.skel.skeleton import NUM_BETAS, NUM_DOFS
from skel2mjcf.validation import InputError, finite_array

#: What a prop carries: the feet (a box, a step) or the seated thighs (a chair, a bench).
PROP_KINDS = ("box", "seat")
#: Numbers per prop in a clip file's ``props`` array: centre (3), half-sizes (3), quaternion.
PROP_WIDTH = 10


@dataclass(frozen=True, eq=False)
class Prop:
    """A static box the body rests on, SKEL world (Y up), metres.

    ``kind`` one of :data:`PROP_KINDS`; ``center`` (3,) the box's centre; ``half_sizes``
    (3,) half its extent along its own axes (x lateral, y up, z forward for the props
    conversion finds); ``quat`` (4,) w, x, y, z, the rotation from the box's axes to the
    world's (unit length).
    """

    kind: str
    center: np.ndarray
    half_sizes: np.ndarray
    quat: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in PROP_KINDS:
            raise ValueError(f"a prop's kind must be one of {PROP_KINDS}, got {self.kind!r}")
        quat = finite_array("prop quat", self.quat, (4,))
        if not np.isclose(np.linalg.norm(quat), 1.0, atol=1e-6):
            raise ValueError(f"a prop's quat must have unit length, got {quat.tolist()}")
        half = finite_array("prop half_sizes", self.half_sizes, (3,))
        if np.any(half <= 0):
            raise ValueError(f"a prop's half_sizes must be positive, got {half.tolist()}")
        for name, value in (("center", finite_array("prop center", self.center, (3,))),
                            ("half_sizes", half), ("quat", quat)):  # fmt: skip
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def top(self) -> float:
        """Height of the box's highest point, m (its top face for an upright box)."""
        corners = np.abs(self.rotation) @ self.half_sizes
        return float(self.center[1] + corners[1])

    @property
    def rotation(self) -> np.ndarray:
        """The rotation matrix (3, 3) of ``quat``: box axes → SKEL world."""
        w, x, y, z = self.quat
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])  # fmt: skip

    def rotated(self, rotation: np.ndarray) -> Prop:
        """The same box in a world rotated by ``rotation`` (3, 3): its centre and axes
        turned with every other point of the clip."""
        turned = Rotation.from_matrix(rotation @ self.rotation).as_quat(scalar_first=True)
        return Prop(self.kind, rotation @ self.center, self.half_sizes, turned)

    def row(self) -> np.ndarray:
        """The prop as one row (10,) of a clip file's ``props`` array."""
        return np.concatenate([self.center, self.half_sizes, self.quat])

    @classmethod
    def from_row(cls, kind: str, row: np.ndarray) -> Prop:
        """The prop of one ``props`` row (:meth:`row`) of ``kind``."""
        return cls(kind, row[:3], row[3:6], row[6:10])

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether each point (..., 3) (SKEL world, m) lies inside the box grown by
        ``margin`` m on every side."""
        local = (np.asarray(points) - self.center) @ self.rotation
        return np.all(np.abs(local) <= self.half_sizes + margin, axis=-1)

    def as_dict(self) -> dict:
        """The prop for a JSON report: kind, centre, half-sizes and quaternion (m, SKEL
        world), and the height of its top (m)."""
        return {"kind": self.kind, "center_m": self.center.tolist(),
                "half_sizes_m": self.half_sizes.tolist(), "quat_wxyz": self.quat.tolist(),
                "top_m": self.top}  # fmt: skip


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
    came from (a path, or a generator and its parameters); ``props`` the static boxes the
    body rests on besides the floor (None: not looked for).
    """

    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    fps: float
    gender: str | None = None
    source: str = ""
    props: tuple[Prop, ...] | None = None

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
        if self.props is not None:
            props = tuple(self.props)
            if not all(isinstance(p, Prop) for p in props):
                raise ValueError("props must be Prop instances")
            object.__setattr__(self, "props", props)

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

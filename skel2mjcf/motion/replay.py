"""Kinematic replay: a SKEL motion clip as MuJoCo ``qpos``/``qvel``/``qacc`` of a built model.

Positions go through the builder's exact pose mapping
(``built.mapping.qpos_from_skel(poses, trans)``: hinge angles, the coupled spine and
scapula slides from their exact formulas, and the free root). Velocities are central
differences on the configuration manifold (``mujoco.mj_differentiatePos`` between the
neighbouring frames, so the free joint's quaternion is handled properly; one-sided at the
two ends), accelerations central differences of those velocities. This is the reference
a tracking controller follows (e.g. ``mj_inverse`` on ``(qpos, qvel, qacc)`` for a
feed-forward torque).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from skel2mjcf.motion.clip import MotionClip, MotionFileError


class _Mapping(Protocol):
    def qpos_from_skel(self, poses: np.ndarray, trans: np.ndarray | None = None) -> np.ndarray: ...


class _Built(Protocol):
    mapping: _Mapping
    betas: np.ndarray

    def compile(self) -> mujoco.MjModel: ...


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A motion as MuJoCo state: ``qpos`` (N, nq), ``qvel`` and ``qacc`` (N, nv), at ``fps``."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    fps: float
    source: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Time of each frame, seconds (N,)."""
        return np.arange(self.n_frames) / self.fps


def differentiate(
    model: mujoco.MjModel, qpos: np.ndarray, fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """``qvel`` and ``qacc`` (N, nv) of a qpos sequence (N, nq) sampled at ``fps``."""
    n, dt = qpos.shape[0], 1.0 / fps
    qvel = np.zeros((n, model.nv))
    if n > 1:
        before = np.r_[0, np.arange(n - 1)]
        after = np.r_[np.arange(1, n), n - 1]
        for t in range(n):
            span = (after[t] - before[t]) * dt
            mujoco.mj_differentiatePos(model, qvel[t], span, qpos[before[t]], qpos[after[t]])
    qacc = np.gradient(qvel, dt, axis=0) if n > 1 else np.zeros_like(qvel)
    return qvel, qacc


def replay(clip: MotionClip, built: _Built, model: mujoco.MjModel | None = None) -> Trajectory:
    """``clip`` on ``built`` (from :func:`skel2mjcf.mjcf.build`) as a :class:`Trajectory`.

    ``model`` is ``built.compile()`` unless given (pass it to avoid recompiling). A clip
    whose shape differs from the built body's is replayed anyway, with a warning (the
    joint angles carry over, the feet and root height may not fit the other body).
    """
    betas = np.asarray(built.betas)
    if np.max(np.abs(clip.frame_betas - betas)) > 1e-6:
        warnings.warn(
            "replaying a clip recorded for a different body shape (betas differ)", UserWarning, 2
        )
    model = built.compile() if model is None else model
    qpos = built.mapping.qpos_from_skel(clip.poses, clip.trans)
    qvel, qacc = differentiate(model, qpos, clip.fps)
    return Trajectory(qpos, qvel, qacc, clip.fps, clip.source)


def body_positions(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """World positions (N, nbody, 3) of every body frame for each qpos row (mj_kinematics)."""
    data = mujoco.MjData(model)
    out = np.empty((qpos.shape[0], model.nbody, 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[t] = data.xpos
    return out


def save_trajectory(trajectory: Trajectory, path: str | os.PathLike) -> Path:
    """Write a trajectory as ``.npz`` (``qpos``, ``qvel``, ``qacc``, ``fps``, ``source``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        np.savez_compressed(
            handle,
            qpos=trajectory.qpos,
            qvel=trajectory.qvel,
            qacc=trajectory.qacc,
            fps=np.float64(trajectory.fps),
            source=np.str_(trajectory.source),
        )
    return path


def load_trajectory(path: str | os.PathLike) -> Trajectory:
    """Read a trajectory written by :func:`save_trajectory`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            fields: dict[str, Any] = {key: data[key] for key in ("qpos", "qvel", "qacc", "fps")}
            source = str(data["source"]) if "source" in data.files else ""
    except (OSError, KeyError, ValueError) as exc:
        raise MotionFileError(path, f"not a trajectory file ({exc})") from exc
    return Trajectory(fields["qpos"], fields["qvel"], fields["qacc"], float(fields["fps"]), source)

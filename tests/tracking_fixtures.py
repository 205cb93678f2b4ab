"""Shared, cached inputs of the tracking tests: the bundled walk and the body it was made for."""

from __future__ import annotations

import functools

import numpy as np

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import BuiltModel, build_from_model
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.skel.source import load_model

WALK = demo_walk_path()


@functools.cache
def walk() -> MotionClip:
    return read_motion(WALK)


@functools.cache
def walk_body() -> BuiltModel:
    """The walk's body (β of the clip, synthetic stand-in), motors and capsule/box geoms."""
    clip = walk()
    return build_from_model(clip.subject_betas, model=load_model(None, clip.gender or "male"),
                            skin=False, bones=False)  # fmt: skip


@functools.cache
def standing_clip(seconds: float = 1.0, fps: float = 60.0) -> MotionClip:
    """The walk body's ``stand`` keyframe held still (feet flat on the floor)."""
    body = walk_body()
    poses, trans = body.mapping.skel_from_qpos(body.compile().key("stand").qpos[None])
    n = round(seconds * fps) + 1
    return MotionClip(np.repeat(poses, n, axis=0), np.repeat(trans, n, axis=0), body.betas,
                      fps, body.gender, "standing still (stand keyframe)")  # fmt: skip

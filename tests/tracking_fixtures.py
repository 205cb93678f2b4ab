"""Shared, cached inputs of the tracking tests: the bundled walk and the body it was made for."""

from __future__ import annotations

import functools

import numpy as np

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import BuiltModel, build_from_model
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.skel.skeleton import DOF_NAMES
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


def crouch(height: float, steps: int) -> np.ndarray:
    """The walk body's stand keyframe with hips and knees bent (a runner's stance leg; the
    left knee more, so that the right foot is the lower), its lowest collision point
    ``height`` m above the floor of its tracking scene, held still for ``steps`` rows of
    qpos."""
    from skel2mjcf.tracking.tracker import scene_model

    body = walk_body()
    model, _ = scene_model(body)
    qpos = body.compile().key("stand").qpos.copy()
    for side, knee in (("r", 0.8), ("l", 0.85)):
        for dof, angle in ((f"hip_flexion_{side}", 0.4), (f"knee_angle_{side}", knee)):
            k = DOF_NAMES.index(dof)
            qpos[body.mapping.hinge_adr[k]] = angle * body.mapping.hinge_scale[k]
    qpos[2] += height - lowest_collision_z(model, qpos)  # the free joint's height
    return np.repeat(qpos[None], steps, axis=0)

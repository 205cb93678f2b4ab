"""Stance feet on the floor: a clip whose stance foot hovers is followed with it planted."""

from __future__ import annotations

import numpy as np
from tracking_fixtures import walk, walk_body

from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.skeleton import DOF_NAMES
from skel2mjcf.tracking.balance import FOOT, SIDES, LegSolver
from skel2mjcf.tracking.reference import body_frames, reference_motion
from skel2mjcf.tracking.stance import (
    PLANTED_HEIGHT,
    STANCE_HEIGHT,
    planted_stance,
    sink_depth,
    stance_mask,
)
from skel2mjcf.tracking.tracker import scene_model

HOVER = 0.015  # m above the floor: a stance foot as high as a shod runner's can be


def _crouch(steps: int = 60) -> np.ndarray:
    """The walk body's stand keyframe with hips and knees bent (a runner's stance leg; the
    left knee more, so that the left foot is the higher), held still with the right foot
    :data:`HOVER` above the floor (qpos rows)."""
    body = walk_body()
    model, _ = scene_model(body)
    qpos = body.compile().key("stand").qpos.copy()
    for side, knee in zip(SIDES, (0.8, 0.85), strict=True):
        for dof, angle in ((f"hip_flexion_{side}", 0.4), (f"knee_angle_{side}", knee)):
            k = DOF_NAMES.index(dof)
            qpos[body.mapping.hinge_adr[k]] = angle * body.mapping.hinge_scale[k]
    qpos[2] += HOVER - lowest_collision_z(model, qpos)  # the free joint's height
    return np.repeat(qpos[None], steps, axis=0)


def test_hovering_stance_feet_are_lowered_onto_the_floor() -> None:
    """A crouch whose lower foot hovers 15 mm above the floor, held still, is followed with
    that foot on it (within 1 mm), the other foot (higher: double support, the lower foot
    carries the body) and the pelvis where they were; a clip whose stance feet are on the
    floor (the bundled walk, within 0.5 mm) keeps its legs."""
    body = walk_body()
    model, _ = scene_model(body)
    qpos = _crouch()
    dt = model.opt.timestep
    frames = body_frames(model, qpos)
    planted = planted_stance(model, body.mapping, qpos, frames, dt)
    pos, _, clearance = body_frames(model, planted)
    lowest = [frames[2][:, [model.body(f"{b}_{side}").id for b in FOOT]].min(axis=1)
              for side in SIDES]  # fmt: skip
    after = [clearance[:, [model.body(f"{b}_{side}").id for b in FOOT]].min(axis=1)
             for side in SIDES]  # fmt: skip
    np.testing.assert_allclose(lowest[0], HOVER, atol=1e-9)
    assert np.all(lowest[1] > HOVER + 0.002)
    assert np.all(np.abs(after[0]) < 1e-3)
    np.testing.assert_allclose(after[1], lowest[1], atol=1e-12)
    pelvis = model.body("pelvis").id
    np.testing.assert_allclose(pos[:, pelvis], frames[0][:, pelvis], atol=1e-12)
    clip = walk().slice(0, round(1.2 * walk().fps) + 1)
    plain = reference_motion(clip, body, model, dt, out_of_floor=False)
    followed = reference_motion(clip, body, model, dt)
    legs = np.concatenate([LegSolver(model, body.mapping, side).adr for side in SIDES])
    assert np.abs(followed.qpos[:, legs] - plain.qpos[:, legs]).max() < 1e-9


def test_stance_is_the_lower_slow_foot_near_the_floor() -> None:
    """A foot stands while it is the lower one, within ``STANCE_HEIGHT`` of the floor and
    slow; a low foot moving fast (a swing skimming the floor) or a low foot beside a lower
    one (double support) does not."""
    steps, dt = 5, 0.01
    clearance = np.zeros((steps, 4))
    clearance[:, [0, 1]] = 0.01  # foot A: bodies 0, 1
    clearance[:, [2, 3]] = [[0.02], [0.005], [0.02], [0.02], [STANCE_HEIGHT + 0.01]]
    pos = np.zeros((steps, 4, 3))
    pos[:, 2:, 0] = np.arange(steps)[:, None] * dt * 3.0  # foot B moves at 3 m/s
    pos[2:, 2:, 0] = pos[2, 2, 0]  # ... and stops at step 2
    standing = stance_mask(clearance, pos, [[0, 1], [2, 3]], dt)
    np.testing.assert_array_equal(standing[0], [True, False, True, True, True])
    np.testing.assert_array_equal(standing[1], [False, False, False, False, False])
    clearance[:, [2, 3]] = 0.005  # foot B lower throughout
    standing = stance_mask(clearance, pos, [[0, 1], [2, 3]], dt)
    np.testing.assert_array_equal(standing[0], [False] * steps)
    np.testing.assert_array_equal(standing[1], [False, False, False, True, True])


def test_sink_depth_leaves_planted_feet_and_is_continuous() -> None:
    """A foot within ``PLANTED_HEIGHT`` stays, one above twice that goes all the way down,
    and the depth between changes without a jump."""
    assert sink_depth(0.0) == 0.0 and sink_depth(PLANTED_HEIGHT) == 0.0
    assert sink_depth(2 * PLANTED_HEIGHT) == 2 * PLANTED_HEIGHT and sink_depth(0.02) == 0.02
    heights = np.linspace(0.0, 3 * PLANTED_HEIGHT, 301)
    depths = np.array([sink_depth(h) for h in heights])
    assert np.all(np.diff(depths) >= 0) and np.abs(np.diff(depths)).max() < 5e-4
    assert np.all(depths <= heights)

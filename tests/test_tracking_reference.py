"""The tracking reference: the clip at the simulation timestep, exact at the clip's frames."""

from __future__ import annotations

import functools

import numpy as np
from tracking_fixtures import walk, walk_body

from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.tracking.reference import reference_motion, smooth_envelope
from skel2mjcf.tracking.tracker import scene_model

DT = 0.002
FRAMES = 61  # 0.5 s of the 120 fps walk; frames 6k fall on steps 25k


@functools.cache
def _reference():
    body = walk_body()
    model, _ = scene_model(body)
    return model, reference_motion(walk().slice(0, FRAMES), body, model, DT)


def test_reference_passes_through_the_clip_frames() -> None:
    clip = walk().slice(0, FRAMES)
    _, ref = _reference()
    assert ref.n_steps == 251 and ref.qpos.shape[1] == walk_body().mapping.nq
    frames, steps = np.arange(0, FRAMES, 6), np.arange(0, 251, 25)
    np.testing.assert_allclose(ref.poses[steps], clip.poses[frames], atol=1e-9)
    np.testing.assert_allclose(ref.trans[steps], clip.trans[frames], atol=1e-9)
    # the error metric's targets are the SKEL joints themselves (MuJoCo world frame)
    joints = SkelReference(walk_body().skel_model).forward(
        clip.poses[frames], clip.betas, clip.trans[frames], pose_correctives=False,
        skeleton_mesh=False,
    ).joints  # fmt: skip
    assert np.abs(ref.body_pos[steps] - joints @ SKEL_TO_MUJOCO.T).max() < 1e-6


def test_followed_reference_stays_out_of_the_floor() -> None:
    model, ref = _reference()
    assert ref.lift.min() >= 0.0 and ref.lift.max() < 0.01
    lowest = np.array([lowest_collision_z(model, q) for q in ref.qpos[::5]])
    assert lowest.min() > -5e-4  # smoothing may undershoot the depth by a fraction of a mm
    # the lift is vertical only: followed and clip joints differ by it alone
    followed = ref.frame_pos[:, model.body("pelvis").id]
    np.testing.assert_allclose(followed[:, 2] - ref.body_pos[:, 0, 2], ref.lift, atol=1e-9)
    np.testing.assert_allclose(followed[:, :2], ref.body_pos[:, 0, :2], atol=1e-9)


def test_smooth_envelope_covers_a_plateau() -> None:
    values = np.zeros(200)
    values[80:120] = 1.0
    envelope = smooth_envelope(values, 5.0)
    assert envelope[80:120].min() > 0.998 and envelope[:40].max() < 1e-6
    assert np.abs(np.diff(envelope)).max() < 0.1  # no jumps

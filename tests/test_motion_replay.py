"""Kinematic replay: MuJoCo bodies follow the SKEL reference joints exactly; velocities are
the manifold derivatives of qpos."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME, SKEL_TO_MUJOCO
from skel2mjcf.motion import read_motion
from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.replay import body_positions, load_trajectory, replay, save_trajectory
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES


@functools.cache
def _built(model):
    built = build_from_model(
        np.zeros(10), model=model, skin=False, bones=False, collision=None, keyframes=False
    )
    return built, built.compile()


def _random_clip(n: int = 25, seed: int = 0) -> MotionClip:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(n, 46)) * 0.6
    return MotionClip(poses, rng.normal(scale=0.3, size=(n, 3)), np.zeros(10), 30.0)


def _replay_error(model, clip: MotionClip) -> float:
    built, mj = _built(model)
    trajectory = replay(clip, built, mj)
    positions = body_positions(mj, trajectory.qpos)[:, [mj.body(n).id for n in JOINT_NAMES]]
    joints = (
        SkelReference(model)
        .forward(clip.poses, clip.betas, clip.trans, skin=False, skeleton_mesh=False)
        .joints
    )
    return float(np.max(np.abs(positions - joints @ SKEL_TO_MUJOCO.T)))


def test_replay_matches_reference_joints(synthetic_male) -> None:
    assert _replay_error(synthetic_male, _random_clip()) < 5e-15  # README: 2.4e-15 m


def test_replay_velocities(synthetic_male) -> None:
    """Constant-rate hinge and pelvis heading: qvel is the exact rate, qacc zero."""
    built, mj = _built(synthetic_male)
    n, fps = 12, 50.0
    t = np.arange(n) / fps
    poses = np.zeros((n, 46))
    knee, heading = DOF_NAMES.index("knee_angle_r"), DOF_NAMES.index("pelvis_rotation")
    poses[:, knee] = 0.2 + 1.5 * t
    poses[:, heading] = -0.4 + 2.0 * t
    trans = np.column_stack([0.8 * t, np.zeros(n), np.zeros(n)])
    trajectory = replay(MotionClip(poses, trans, np.zeros(10), fps), built, mj)
    mapping = built.mapping
    dof_adr = mj.jnt_dofadr[mj.joint(DOF_NAMES[knee]).id]
    assert np.allclose(trajectory.qvel[:, dof_adr], 1.5 * mapping.hinge_scale[knee], atol=1e-9)
    free = mj.jnt_dofadr[mj.joint(FREE_JOINT_NAME).id]
    # The pelvis body frame has SKEL's world axes: its local angular velocity is rate · axis.
    axis = mapping.dof_axes[heading]
    assert np.allclose(trajectory.qvel[:, free + 3 : free + 6], 2.0 * axis, atol=1e-8)
    assert np.allclose(np.abs(trajectory.qacc).max(), 0.0, atol=1e-6)


def test_trajectory_file_round_trip(synthetic_male, tmp_path) -> None:
    built, mj = _built(synthetic_male)
    trajectory = replay(_random_clip(n=5), built, mj)
    back = load_trajectory(save_trajectory(trajectory, tmp_path / "traj.npz"))
    assert back.fps == trajectory.fps and back.qpos.shape == (5, mj.nq)
    assert np.array_equal(back.qvel, trajectory.qvel) and back.source == trajectory.source


def test_replay_warns_on_other_shape(synthetic_male) -> None:
    built, mj = _built(synthetic_male)
    clip = _random_clip(n=3).replace(betas=np.full(10, 0.5))
    with pytest.warns(UserWarning, match="different body shape"):
        replay(clip, built, mj)


def test_qvel_integrates_back(synthetic_male) -> None:
    """mj_integratePos(qpos_t, qvel_t·dt) lands close to the next frame for a smooth motion."""
    built, mj = _built(synthetic_male)
    n, fps = 60, 120.0
    t = np.arange(n) / fps
    rng = np.random.default_rng(2)
    low, high = DOF_RANGES.T
    mid, amp = 0.5 * (low + high), 0.2 * (high - low)
    poses = mid + amp * np.sin(2 * np.pi * 1.0 * t[:, None] + rng.uniform(0, 6, 46))
    clip = MotionClip(poses, np.column_stack([t, 0 * t, 0.1 * t]), np.zeros(10), fps)
    trajectory = replay(clip, built, mj)
    q = trajectory.qpos[10].copy()
    mujoco.mj_integratePos(mj, q, trajectory.qvel[10], 1.0 / fps)
    assert np.max(np.abs(q - trajectory.qpos[11])) < 2e-3


def test_replay_of_bundled_walk(synthetic_male) -> None:
    """The bundled walk replayed on the built stand-in follows the reference to round-off."""
    clip = read_motion(demo_walk_path())
    assert _replay_error(synthetic_male, clip.slice(0, 140)) < 5e-15

"""The SKEL walker in composer environments: Stand, Track and dm_control's own corridor."""

from __future__ import annotations

import numpy as np
import pytest
from built_models import built
from dm_control import composer
from dm_control.locomotion.arenas import corridors as corridor_arenas
from dm_control.locomotion.tasks import corridors as corridor_tasks

from skel2mjcf.dm_control import SkelWalker, Track, make_environment
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.skel.skeleton import DOF_NAMES

BUNDLED_WALK = demo_walk_path()
#: Observation shapes every task enables on the walker (43 hinges, 4 end effectors, ...).
WALKER_SPECS = {
    "walker/joints_pos": (43,),
    "walker/joints_vel": (43,),
    "walker/body_height": (),
    "walker/end_effectors_pos": (12,),
    "walker/appendages_pos": (15,),
    "walker/world_zaxis": (3,),
    "walker/sensors_gyro": (3,),
    "walker/sensors_velocimeter": (3,),
    "walker/sensors_accelerometer": (3,),
    "walker/sensors_touch": (4,),
    "walker/prev_action": (43,),
}


@pytest.fixture(scope="module")
def model():
    return built("male", "zero", full=True)


def swing_clip(n: int = 60, fps: float = 30.0) -> MotionClip:
    """1-2 s of standing with the right hip and knee swinging (a test-made clip)."""
    t = np.arange(n) / fps
    poses = np.zeros((n, 46))
    poses[:, DOF_NAMES.index("hip_flexion_r")] = 0.25 * (1 - np.cos(2 * np.pi * t))
    poses[:, DOF_NAMES.index("knee_angle_r")] = 0.4 * (1 - np.cos(2 * np.pi * t))
    return MotionClip(poses, np.zeros((n, 3)), np.zeros(10), fps, "male", "test swing")


def _environment(task: str, model, seed: int = 0, **options) -> composer.Environment:
    clip = swing_clip() if task == "track" else None
    return make_environment(task, SkelWalker(built=model), clip, random_state=seed, **options)


def _run(env: composer.Environment, steps: int, seed: int) -> tuple[list[float], int]:
    """Random actions for ``steps`` steps (resetting at episode ends): rewards, resets."""
    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    rewards, resets = [], 0
    timestep = env.reset()
    for _ in range(steps):
        timestep = env.step(rng.uniform(spec.minimum, spec.maximum))
        rewards.append(timestep.reward)
        if timestep.last():
            timestep, resets = env.reset(), resets + 1
    return rewards, resets


@pytest.mark.parametrize("task", ["stand", "track", "corridor"])
def test_two_hundred_steps_with_finite_rewards(task, model) -> None:
    env = _environment(task, model)
    specs = env.observation_spec()
    for name, shape in WALKER_SPECS.items():
        if not (task == "corridor" and name == "walker/prev_action"):  # not enabled there
            assert specs[name].shape == shape, name
    if task == "track":
        assert specs["reference_rel_joints"].shape == (2 * 43,)
        assert specs["reference_rel_bodies_pos_local"].shape == (2 * 24 * 3,)
    assert env.action_spec().shape == (43,)
    rewards, _ = _run(env, 200, seed=1)
    rewards = np.asarray(rewards, dtype=float)
    assert np.all(np.isfinite(rewards))
    assert rewards.max() > 0.0 or task == "corridor"


def test_dm_controls_own_corridor_task(model) -> None:
    """dm_control's RunThroughCorridor, built directly, runs the walker."""
    walker = SkelWalker(built=model)
    task = corridor_tasks.RunThroughCorridor(
        walker, corridor_arenas.EmptyCorridor(), walker_spawn_position=(0.5, 0, 0),
        target_velocity=1.0, physics_timestep=0.002, control_timestep=0.03,
    )  # fmt: skip
    walker.observables.egocentric_camera.enabled = False
    env = composer.Environment(task, time_limit=2.0, random_state=0,
                               recompile_mjcf_every_episode=False)  # fmt: skip
    rewards, _ = _run(env, 60, seed=2)
    assert len(rewards) == 60 and np.all(np.isfinite(rewards))


def test_episodes_are_reproducible(model) -> None:
    def rollout(seed: int) -> list[dict]:
        env = _environment("stand", model, seed=seed)
        rng = np.random.default_rng(9)
        env.reset()
        return [env.step(rng.uniform(-1.0, 1.0, size=43)).observation for _ in range(15)]

    first, again, other = rollout(5), rollout(5), rollout(6)
    for a, b in zip(first, again, strict=True):
        assert a.keys() == b.keys()
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not np.array_equal(first[-1]["walker/joints_pos"], other[-1]["walker/joints_pos"])


def test_stand_reward_is_one_standing_and_zero_lying(model) -> None:
    env = _environment("stand", model, pose_noise=0.0)
    env.reset()
    physics, task = env.physics, env.task
    assert task.get_reward(physics) == pytest.approx(1.0, abs=1e-9)
    walker = task._walker
    qpos = walker.standing_qpos()
    qpos[2] = 0.15
    qpos[3:7] = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # lying on its back
    walker.set_qpos(physics, qpos)
    physics.forward()
    terms = task.reward_terms(physics)
    assert terms["height"] == 0.0 and task.get_reward(physics) == 0.0


def test_track_starts_on_the_reference_and_terminates_when_strayed(model) -> None:
    env = _environment("track", model, random_start=False)
    env.reset()
    physics, task = env.physics, env.task
    assert task.body_distance(physics) < 1e-9
    terms = task.reward_terms(physics)
    assert min(terms.values()) > 1.0 - 1e-9
    np.testing.assert_allclose(
        env.step(np.zeros(43)).observation["reference_rel_joints"].shape, (86,)
    )
    walker = task._walker
    root = physics.bind(walker.root_body)
    position, _ = walker.get_pose(physics)
    walker.set_pose(physics, position=np.asarray(position) + [0.5, 0.0, 0.0])
    timestep = env.step(np.zeros(43))
    assert root.xpos[0] > 0.3 and timestep.last() and timestep.discount == 0.0


def test_track_reward_drops_with_zero_torque(model) -> None:
    """Without torques the body falls away from a swinging reference: the reward drops
    and the episode ends early (discount 0)."""
    env = _environment("track", model, random_start=False)
    env.reset()
    rewards = []
    for _ in range(60):
        timestep = env.step(np.zeros(43))
        rewards.append(timestep.reward)
        if timestep.last():
            break
    assert timestep.last() and timestep.discount == 0.0
    assert rewards[0] > 0.5 > rewards[-1]


def test_track_the_bundled_walk(model) -> None:
    clip = read_motion(BUNDLED_WALK)
    env = make_environment("track", SkelWalker(built=model), clip, random_state=0)
    reference = env.task.reference
    assert reference.n_frames == pytest.approx(clip.duration / 0.03 + 1, abs=1)
    travel = np.linalg.norm(reference.com[-1, :2] - reference.com[0, :2])
    assert travel > 2.0  # it walks
    assert 0.8 < reference.com[:, 2].min() and reference.com[:, 2].max() < 1.3
    rewards, _ = _run(env, 30, seed=3)
    assert np.all(np.isfinite(rewards))


def test_track_refuses_a_clip_of_another_body(model) -> None:
    clip = swing_clip()
    with pytest.raises(ValueError, match="betas differ"):
        Track(SkelWalker(built=model), clip.replace(betas=np.full(10, 0.5)))
    with pytest.raises(ValueError, match="female"):
        Track(SkelWalker(built=model), clip.replace(gender="female"))


def test_track_follows_the_trackers_reference(model) -> None:
    """One reference pipeline: the Track task's states are those the physics tracker
    follows for the same clip at the same rate (cubic splines, out of the floor), and a
    numeric height offset raises the clip's own root path instead."""
    from skel2mjcf.tracking.reference import reference_motion

    walker = SkelWalker(built=model)
    clip = swing_clip()
    task = Track(walker, clip)
    dt = task.control_timestep
    expected = reference_motion(clip, walker, walker.kinematic_model, dt)
    np.testing.assert_allclose(task.reference.qpos, expected.qpos, atol=1e-12)
    np.testing.assert_allclose(task.reference.qvel, expected.qvel, atol=1e-9)
    raised = Track(SkelWalker(built=model), clip, height_offset=0.1).reference
    own = walker.mapping.qpos_from_skel(*_spline(clip, dt))
    np.testing.assert_allclose(raised.qpos[:, 2], own[:, 2] + 0.1, atol=1e-12)


def _spline(clip: MotionClip, dt: float) -> tuple[np.ndarray, np.ndarray]:
    from skel2mjcf.tracking.reference import spline_clip

    fine = spline_clip(clip, dt)
    return fine.poses, fine.trans


def test_track_draws_clips_and_caches_one_walker_per_body() -> None:
    """Several clips: episodes take them in turn, each on its own body's walker (clips of
    one β share one), starting on a random frame; the observation specs stay the same."""
    from skel2mjcf.dm_control import WalkerCache

    swing = swing_clip(n=30)
    clips = [swing, swing.replace(source="again"), swing.replace(betas=np.eye(10)[0])]
    cache = WalkerCache(skin=False, bones=False)
    env = make_environment("track", cache, clips=clips, clip_order="in_order", random_state=0)
    assert len(cache) == 2 and env.task.swaps_walkers
    specs = env.observation_spec()
    seen, starts = [], set()
    for _ in range(4):
        env.reset()
        task = env.task
        seen.append(task.clip_index)
        starts.add(task.frame)
        assert task.walker is cache(task.clip)
        assert task.body_distance(env.physics) < 1e-9  # the clip's own walker and reference
        assert env.observation_spec().keys() == specs.keys()
        assert env.step(np.zeros(43)).observation["walker/joints_pos"].shape == (43,)
    assert seen == [0, 1, 2, 0] and len(starts) > 1
    assert cache(clips[0]) is cache(clips[1]) is not cache(clips[2])


def test_track_clips_from_a_folder(tmp_path, model) -> None:
    from skel2mjcf.motion import write_motion

    for name in ("a", "b"):
        write_motion(swing_clip(n=30), tmp_path / f"{name}.npz")
    env = make_environment("track", SkelWalker(built=model), clips=tmp_path, random_state=1)
    assert [c.source for c in env.task.clips] == [str(tmp_path / n) for n in ("a.npz", "b.npz")]
    assert not env.task.swaps_walkers
    with pytest.raises(ValueError, match=r"clip=\.\.\.\) or clips"):
        make_environment("track", SkelWalker(built=model))

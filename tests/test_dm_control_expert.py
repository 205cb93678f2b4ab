"""The physics tracker as a dm_control policy: ``ExpertPolicy`` in a ``Track`` environment."""

from __future__ import annotations

import numpy as np
import pytest
from built_models import built

from skel2mjcf.dm_control import ExpertPolicy, SkelWalker, make_environment
from skel2mjcf.dm_control.dataset import expert_rollout
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_motion

#: The first 0.1 s of the bundled walk (120 Hz): 10 control steps of 0.01 s.
FRAMES = 13


@pytest.fixture(scope="module")
def expert() -> ExpertPolicy:
    model = built("male", "zero", full=True)
    clip = read_motion(demo_walk_path()).slice(0, FRAMES)
    env = make_environment("track", SkelWalker(built=model), clip, control_timestep=0.01,
                           random_start=False, random_state=0)  # fmt: skip
    return ExpertPolicy(clip, env, built=model)


def test_expert_tracks_the_clip_segment_to_its_end(expert) -> None:
    """The whole segment without early termination, closer to the reference than with the
    motors off, and every action within the action spec."""
    env = expert.environment
    rollout = expert_rollout(expert, noise=0.0, rng=np.random.default_rng(0))
    end_distance = env.task.body_distance(env.physics)
    spec = env.action_spec()
    assert rollout.steps == env.task.reference.n_frames - 1 == 10
    assert not rollout.terminated_early
    assert np.all(rollout.mean_actions >= spec.minimum)
    assert np.all(rollout.mean_actions <= spec.maximum)
    np.testing.assert_array_equal(rollout.actions, rollout.mean_actions)
    env.reset()
    for _ in range(rollout.steps):
        env.step(np.zeros(spec.shape))
    assert end_distance < 0.03 < env.task.body_distance(env.physics)


def test_the_refined_plan_is_a_run_of_the_environment(expert) -> None:
    """Each refinement linearizes around a run of the environment's own physics: its held
    controls, replayed from the first frame, give its states again."""
    env, nominal = expert.environment, expert.nominal
    assert expert.refinements == 2
    env.reset()
    for k in range(nominal.n_steps - 1):
        env.step(nominal.ctrl[k])
        np.testing.assert_allclose(env.physics.data.qpos, nominal.qpos[k + 1], atol=1e-6)


def test_noisy_actions_stay_in_the_action_spec(expert) -> None:
    rollout = expert_rollout(expert, noise=0.5, rng=np.random.default_rng(1))
    spec = expert.environment.action_spec()
    assert np.all(rollout.actions >= spec.minimum) and np.all(rollout.actions <= spec.maximum)
    assert np.abs(rollout.actions - rollout.mean_actions).max() > 0.1


def test_the_environment_replays_the_trackers_run(expert) -> None:
    """The Track floor has the tracker scene's contacts: the tracker's motor controls,
    replayed every physics step in the environment, give the tracker's own motion."""
    env, result = expert.environment, expert.result
    env.reset()
    physics, walker = env.physics, env.task.walker
    walker.set_qpos(physics, result.qpos[0], result.qvel[0])
    physics.forward()
    gaps = []
    for i in range(result.n_steps - 1):
        physics.bind(walker.actuators).ctrl = result.ctrl[i]
        physics.step()
        gaps.append(np.abs(physics.bind(walker.skel_bodies).xpos - result.body_pos[i + 1]).max())
    assert max(gaps) < 1e-6


def test_expert_refuses_a_clip_the_environment_does_not_track(expert) -> None:
    other = expert.clip.slice(0, FRAMES - 1)
    with pytest.raises(ValueError, match="does not track this clip"):
        ExpertPolicy(other, expert.environment)


def test_expert_refuses_a_body_unlike_its_walkers(expert) -> None:
    """Planning on a model without the walker's motors is an error, not a wrong plan."""
    with pytest.raises(ValueError, match="motor strengths differ"):
        ExpertPolicy(expert.clip, expert.environment, built=built("male", "zero"))

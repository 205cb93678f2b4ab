"""The LQR tracker's documented results: the whole bundled walk without any external force,
what its feed-forward term does, and the default weights it tries first.

The whole-walk test takes about a minute on two cores (most of it the residual reduction
of the reference and the linearization); the others a few seconds together.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from tracking_fixtures import walk, walk_body

from skel2mjcf.tracking import LqrPlanner, track, tracking_report
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.lqr import (
    DEFAULT_WEIGHTS,
    LqrPolicy,
    LqrSettings,
    LqrWeights,
    Nominal,
    state_difference,
)
from skel2mjcf.tracking.tracker import scene_model

#: Mean joint position error (mm) docs/tracking.md gives for the LQR on the bundled walk
#: ("Results on the bundled walk", run B), and how far above it a run may land (+25 %:
#: the run depends on round-off through the contacts; reruns land within a few %).
CLAIMED_ERROR_MM = 16.3
ERROR_MARGIN = 0.25


class _Watched:
    """The LQR planner, with a look at the simulation at every control step: the largest
    generalized force (``qfrc_applied``) and body wrench (``xfrc_applied``) applied there,
    summed over the run, and the steps seen."""

    def __init__(self) -> None:
        self.inner = LqrPlanner()
        self.applied = 0.0
        self.steps = 0

    def report(self) -> dict:
        return self.inner.report()

    def plan(self, problem):
        policy = self.inner.plan(problem)
        watcher = self

        class Policy:
            n_steps = policy.n_steps
            choice = policy.choice

            def __call__(self, data: mujoco.MjData, step: int) -> np.ndarray:
                torque = policy(data, step)
                watcher.applied += np.abs(data.qfrc_applied).sum()
                watcher.applied += np.abs(data.xfrc_applied).sum()
                watcher.steps += 1
                return torque

        return Policy()


@functools.cache
def _whole_walk():
    watched = _Watched()
    return track(walk(), walk_body(), residual=False, planner=watched), watched


def _momentum(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Linear momentum (3,) kg·m/s of the whole body at one state."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    return model.body_subtreemass[0] * data.subtree_linvel[0]


def test_lqr_tracks_the_whole_walk_with_the_motors_alone() -> None:
    """The documented result of the default tracker on the bundled 4.4 s walk: no fall, the
    mean joint error within +25 % of the 16.3 mm the docs give (and not far below it:
    a much smaller error would mean the measurement changed), the first regulator holding
    the whole clip ("no other is computed"), and nothing but the motors and the floor acting
    on the body. The last is measured three ways: no generalized force or body wrench is
    applied at any control step; the recorded motor controls, replayed from the recorded
    first state in a fresh simulation of the same scene with nothing applied, reproduce the
    recorded motion; and the floor's recorded force plus gravity accounts for the change
    of the body's momentum over the clip (an external push anywhere, however applied,
    would not be in that balance)."""
    result, watched = _whole_walk()
    report = tracking_report(result)
    clip_steps = result.reference.n_steps
    assert not report["fell"] and not report["diverged"]
    assert result.n_steps == clip_steps
    assert report["seconds_tracked"] == pytest.approx(walk().duration, abs=1e-9)
    error = report["mean_joint_error_mm"]
    assert (1 - ERROR_MARGIN) * CLAIMED_ERROR_MM <= error <= (1 + ERROR_MARGIN) * CLAIMED_ERROR_MM
    choice = report["planner_choice"]
    assert choice["kept"] == 1 and len(choice["tried"]) == 1
    assert choice["tried"][0]["held_s"] == pytest.approx(walk().duration, abs=1e-9)

    # nothing applied at any control step
    assert watched.steps == clip_steps - 1
    assert watched.applied == 0.0
    assert np.all(result.residual == 0.0)

    # the motors' recorded controls alone reproduce the run
    model, _ = scene_model(walk_body())
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = result.qpos[0], result.qvel[0]
    worst, applied = 0.0, 0.0
    for i in range(result.n_steps - 1):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = result.ctrl[i]
        applied += np.abs(data.qfrc_applied).sum() + np.abs(data.xfrc_applied).sum()
        mujoco.mj_step2(model, data)
        worst = max(worst, float(np.abs(data.qpos - result.qpos[i + 1]).max()))
    assert applied == 0.0
    assert worst < 1e-9  # m or rad: the same run, up to round-off

    # the floor and gravity account for the momentum change
    dt, weight = result.dt, result.mass * result.gravity
    floor = result.ground_force[:-1].sum(axis=1).sum(axis=0) * dt  # N·s, the last row repeats
    gravity = np.array([0.0, 0.0, -weight]) * dt * (result.n_steps - 1)
    change = _momentum(model, result.qpos[-1], result.qvel[-1]) - _momentum(
        model, result.qpos[0], result.qvel[0]
    )
    # 0.1 % of the weight's impulse over the clip (3.2 N·s): the Euler step's discretization
    # of the balance leaves 0.1 N·s (measured); a push of 0.1 % BW (0.7 N) held for the
    # clip would show.
    np.testing.assert_allclose(floor + gravity, change, atol=1e-3 * weight * walk().duration)


@functools.cache
def _short_nominal():
    """A 0.3 s residual-assisted run of the walk (no residual reduction: its residual is
    large, tens of % BW at times, so removing it leaves large defects), as an LQR nominal
    in its scene."""
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    assisted = track(walk(), walk_body(), residual=True, duration=0.3)
    nominal = Nominal.from_run(assisted.qpos, assisted.qvel, assisted.ctrl, assisted.residual,
                               layout)  # fmt: skip
    return model, layout, nominal


def _closed_loop_cost(model, layout, nominal, weights, control) -> float:
    """The LQR cost ``Σ δxᵀQδx + δuᵀRδu`` (Q of ``weights``, R = ``weights.control``·I) of
    the plant without residual, from the nominal's first state, driven by ``control(data,
    step)`` (clipped to the motors' range)."""
    q = weights.state_weights(layout)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = nominal.qpos[0], nominal.qvel[0]
    low, high = layout.ctrl_range.T
    cost = 0.0
    for step in range(nominal.n_steps - 1):
        error = state_difference(model, data.qpos, data.qvel, nominal.qpos[step],
                                 nominal.qvel[step])  # fmt: skip
        data.ctrl[:] = np.clip(control(data, step), low, high)
        change = data.ctrl - nominal.ctrl[step]
        cost += error @ (q * error) + weights.control * change @ change
        mujoco.mj_step(model, data)
    error = state_difference(model, data.qpos, data.qvel, nominal.qpos[-1], nominal.qvel[-1])
    return float(cost + error @ (q * error))


def test_feedforward_cancels_what_removing_the_residual_changes() -> None:
    """The regulator's feed-forward ``k`` (its open-loop correction for the defects the
    residual leaves when taken away) lowers the regulator's own cost on the plant: the
    policy ``u + k + K·δx`` tracks the residual-assisted run at less than 70 % of the cost
    of its feedback ``u + K·δx`` alone (about half, measured), and at the run's first
    state, where ``δx = 0``, it asks for the run's controls plus ``k``, which is not
    zero."""
    model, layout, nominal = _short_nominal()
    weights = LqrWeights()
    policy = LqrPolicy(model, layout, nominal, LqrSettings(weights=(weights,)))
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = nominal.qpos[0], nominal.qvel[0]
    np.testing.assert_allclose(policy(data, 0), nominal.ctrl[0] + policy.feedforward[0],
                               atol=1e-9)  # fmt: skip
    assert np.abs(policy.feedforward).max() > 0.01  # of a motor's strength

    def feedback_only(data: mujoco.MjData, step: int) -> np.ndarray:
        error = state_difference(model, data.qpos, data.qvel, nominal.qpos[step],
                                 nominal.qvel[step])  # fmt: skip
        return nominal.ctrl[step] + policy.gains[step] @ error

    with_k = _closed_loop_cost(model, layout, nominal, weights, policy)
    without_k = _closed_loop_cost(model, layout, nominal, weights, feedback_only)
    assert with_k < 0.7 * without_k


def test_default_weights_are_the_documented_ones() -> None:
    """docs/tracking.md gives the cost the tracker tries first (Q: 10⁴ per m² of root
    translation, 10³ per rad² of root rotation, 10² per rad² of hinge angle, 0.1 per
    (rad/s)² of velocity; R: 10 per unit² of motor control) and the (velocity, control)
    pairs after it; on the bundled walk a control weight of 1 instead of 10 falls about
    2 s in, where the documented first regulator holds the whole walk."""
    first = LqrWeights()
    assert (first.root_position, first.root_rotation, first.hinge) == (1e4, 1e3, 1e2)
    assert (first.velocity, first.control) == (0.1, 10.0)
    assert DEFAULT_WEIGHTS[0] == first
    pairs = [(w.velocity, w.control) for w in DEFAULT_WEIGHTS[:4]]
    assert pairs == [(0.1, 10.0), (0.03, 30.0), (0.3, 30.0), (0.1, 100.0)]
    running = DEFAULT_WEIGHTS[4]
    assert (running.root_rotation, running.hinge, running.velocity, running.control) == (
        3e3, 300.0, 0.01, 200.0,
    )  # fmt: skip

"""The time-varying LQR: its Riccati recursion against closed-form solutions, its
linearization, and residual-free tracking of the walk around the residual-assisted run."""

from __future__ import annotations

import dataclasses
import functools
import json
import re

import mujoco
import numpy as np
import pytest
import scipy.linalg
from tracking_fixtures import WALK, walk, walk_body

from skel2mjcf.cli.main import main
from skel2mjcf.tracking import LqrPlanner, lqr, track, tracking_report
from skel2mjcf.tracking.consistency import PASSES
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.lqr import (
    DEFAULT_WEIGHTS,
    LINEARIZATION_STRIDE,
    LqrSettings,
    LqrWeights,
    Nominal,
    RunLinearizer,
    linearization_grid,
    linearize,
    lqr_gains,
    riccati_step,
    state_difference,
    transition_jacobians,
)
from skel2mjcf.tracking.lqr_planner import WIDE_EPSILON
from skel2mjcf.tracking.tracker import scene_model

SLICE = 0.5  # s of the walk tracked


def _system(seed: int, n: int = 4, m: int = 2) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, n)) / np.sqrt(n), rng.normal(size=(n, m)), rng.normal(size=n)


def test_riccati_converges_to_the_infinite_horizon_regulator() -> None:
    """Without defects, iterating the backward step converges to the discrete algebraic
    Riccati equation's solution and its gain (scipy)."""
    a, b, _ = _system(0)
    weights, control = np.array([1.0, 2.0, 0.5, 3.0]), 0.7
    value = (np.diag(weights), np.zeros(4))
    for _ in range(400):
        gain, feedforward, value = riccati_step(a, b, np.zeros(4), weights, control, value)
    p = scipy.linalg.solve_discrete_are(a, b, np.diag(weights), control * np.eye(2))
    expected = -np.linalg.solve(control * np.eye(2) + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(value[0], p, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gain, expected, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(feedforward, 0.0, atol=1e-12)


@pytest.mark.parametrize("offset", [False, True])
def test_affine_policy_solves_the_whole_horizon_least_squares(offset: bool) -> None:
    """With defects, rolling out ``δu = k + K·δx`` from a start error gives the controls of
    the finite-horizon problem solved at once, as one stacked least-squares problem; also
    with the cost measured from a target the nominal is off by ``e`` (states) and ``f``
    (controls), the gradients of an iLQR step."""
    a, b, _ = _system(1)
    rng = np.random.default_rng(2)
    horizon, n, m = 6, 4, 2
    defects = rng.normal(size=(horizon, n))
    weights, control = np.array([2.0, 1.0, 0.3, 1.5]), 0.4
    e = rng.normal(size=(horizon + 1, n)) if offset else np.zeros((horizon + 1, n))
    f = rng.normal(size=(horizon, m)) if offset else np.zeros((horizon, m))
    value = (np.diag(weights), weights * e[horizon])
    gains, feedforward = [None] * horizon, [None] * horizon
    for t in range(horizon - 1, -1, -1):
        gradients = (weights * e[t], control * f[t]) if offset else None
        gains[t], feedforward[t], value = riccati_step(a, b, defects[t], weights, control,
                                                       value, gradients)  # fmt: skip
    start = rng.normal(size=n)
    state, controls = start, []
    for t in range(horizon):
        controls.append(feedforward[t] + gains[t] @ state)
        state = a @ state + b @ controls[-1] + defects[t]
    # states x_1..x_H = free + Γ·u; cost Σ_{t=0..H} xᵀQx + Σ uᵀRu (x_0 fixed)
    free, gamma, x = np.zeros((horizon, n)), np.zeros((horizon, n, horizon, m)), start
    for t in range(horizon):
        x = a @ x + defects[t]
        free[t] = x
        for s in range(t + 1):
            gamma[t, :, s] = np.linalg.matrix_power(a, t - s) @ b
    gamma = gamma.reshape(horizon * n, horizon * m)
    root_q = np.sqrt(np.tile(weights, horizon))
    lhs = np.vstack([root_q[:, None] * gamma, np.sqrt(control) * np.eye(horizon * m)])
    # with offsets: Σ |√Q·(x_t + e_t)|² + Σ |√R·(u_t + f_t)|²
    rhs = np.concatenate([-root_q * (free + e[1:]).ravel(), -np.sqrt(control) * f.ravel()])
    expected = np.linalg.lstsq(lhs, rhs, rcond=None)[0].reshape(horizon, m)
    np.testing.assert_allclose(np.array(controls), expected, rtol=1e-8, atol=1e-10)


PROGRESS: list[str] = []


@functools.cache
def _lqr_run():
    return track(walk(), walk_body(), residual=False, duration=SLICE, planner=LqrPlanner(),
                 progress=PROGRESS.append)  # fmt: skip


def test_lqr_run_reports_each_stage() -> None:
    """Progress lines come from the residual reduction, the assisted run, the
    linearization and the closed loop, before the long stages end; a stage's lines say how
    long it still takes, until its last."""
    _lqr_run()
    passes = [line for line in PROGRESS if "residual reduction pass" in line]
    assert len(passes) == PASSES + 1 and passes[-1].split("pass ")[1].startswith(f"{PASSES + 1}/")
    assert all(re.search(r", ~\d+ s left$", line) for line in passes[:-1])
    assert passes[-1].endswith("s wall")
    assert any(line.endswith("s wall") and "linearized 0.5/0.5 s" in line for line in PROGRESS)
    first = PROGRESS.index(passes[0])
    assert first < PROGRESS.index(next(line for line in PROGRESS if "linearized" in line))


def _nominal(result) -> Nominal:
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    return Nominal.from_run(result.qpos, result.qvel, result.ctrl, result.residual, layout)


def test_defect_is_what_removing_the_residual_changes() -> None:
    """The defect of an assisted step is the state change the residual made (its velocity
    rows: ``-dt·M⁻¹·r`` up to the contacts' response), and a step stepped again with its
    residual has none."""
    assisted = _lqr_run().assisted
    model, _ = scene_model(walk_body())
    nominal = _nominal(assisted)
    data = mujoco.MjData(model)
    step = int(np.argmax(np.linalg.norm(assisted.residual[:-1, :3], axis=1)))
    _, _, defect = linearize(model, nominal, step, data, 1e-6)
    assert np.linalg.norm(assisted.residual[step, :3]) > 5.0  # N: a step with residual
    data.qpos[:], data.qvel[:] = nominal.qpos[step], nominal.qvel[step]
    data.ctrl[:], data.qfrc_applied[:] = nominal.ctrl[step], nominal.applied[step]
    mujoco.mj_step(model, data)
    replayed = state_difference(model, data.qpos, data.qvel, nominal.qpos[step + 1],
                                nominal.qvel[step + 1])  # fmt: skip
    assert np.abs(replayed).max() < 1e-6 * np.abs(defect).max()
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    free_push = -model.opt.timestep * np.linalg.solve(mass, nominal.applied[step])
    velocity = defect[model.nv :]
    cosine = velocity @ free_push / (np.linalg.norm(velocity) * np.linalg.norm(free_push))
    assert cosine > 0.5


@functools.cache
def _short_nominal() -> Nominal:
    return _nominal(track(walk(), walk_body(), residual=True, duration=0.15))


def test_gains_do_not_depend_on_the_threads(monkeypatch) -> None:
    """Linearizing in blocks over threads gives the gains of one thread, bit for bit (small
    blocks, so that the clip's 75 steps span many, the last one short)."""
    monkeypatch.setattr(lqr, "BLOCK_STEPS", 3)
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    nominal = _short_nominal()
    one = lqr_gains(model, layout, nominal, LqrSettings(threads=1))
    done: list[int] = []
    two = lqr_gains(model, layout, nominal, LqrSettings(threads=2), done.append)
    alone = lqr_gains(model, layout, nominal, LqrSettings(weights=(LqrWeights(),)))
    assert len(one) == len(DEFAULT_WEIGHTS) and len(alone) == 1
    for mine, theirs in zip(one, two, strict=True):
        np.testing.assert_array_equal(mine[0], theirs[0])
        np.testing.assert_array_equal(mine[1], theirs[1])
    # the other regulators are computed alongside, and do not change the first
    np.testing.assert_array_equal(one[0][0], alone[0][0])
    assert not np.allclose(one[0][0], one[-1][0])
    assert done[-1] == nominal.n_steps - 1 and len(done) >= 2


def test_a_target_moves_the_feedforward_only_when_it_differs() -> None:
    """Measured from a target equal to the nominal, the gains are those without one, bit
    for bit; from a target whose controls are higher, the same feedback gains (they do not
    depend on the target) and a feed-forward that asks for more."""
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    nominal = _short_nominal()
    settings = LqrSettings(weights=(LqrWeights(),))
    ((gains, feedforward),) = lqr_gains(model, layout, nominal, settings)
    ((same, same_feedforward),) = lqr_gains(model, layout, nominal, settings, target=nominal)
    np.testing.assert_array_equal(same, gains)
    np.testing.assert_array_equal(same_feedforward, feedforward)
    higher = dataclasses.replace(nominal, ctrl=nominal.ctrl + 0.05)
    ((moved, moved_feedforward),) = lqr_gains(model, layout, nominal, settings, target=higher)
    np.testing.assert_array_equal(moved, gains)
    assert np.mean(moved_feedforward - feedforward) > 0.01


def test_linearizing_while_the_run_is_recorded_gives_the_same_gains() -> None:
    """The ``A`` and ``B`` that :class:`RunLinearizer` computes beside the assisted run are
    those of linearizing its steps afterwards, bit for bit, for the steps of the grid only;
    a recorded step that is not the nominal's own is dropped; and the gains computed with
    them are the gains computed without."""
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    settings = LqrSettings(weights=(LqrWeights(),), stride=2)
    watcher = RunLinearizer(model, settings)
    nominal = _nominal(track(walk(), walk_body(), residual=True, duration=0.15,
                             step_hook=watcher))  # fmt: skip
    known = watcher.jacobians(nominal)
    assert known and all(step % 2 == 0 and step < nominal.n_steps - 1 for step in known)
    data = mujoco.MjData(model)
    for step, (a, b) in known.items():
        again = transition_jacobians(model, nominal, step, data, settings.epsilon)
        np.testing.assert_array_equal(a, again[0])
        np.testing.assert_array_equal(b, again[1])
    ((gains, feedforward),) = lqr_gains(model, layout, nominal, settings, known=known)
    ((alone, alone_feedforward),) = lqr_gains(model, layout, nominal, settings)
    np.testing.assert_array_equal(gains, alone)
    np.testing.assert_array_equal(feedforward, alone_feedforward)
    other = RunLinearizer(model, settings)
    moved = mujoco.MjData(model)
    moved.qpos[:], moved.qvel[:] = nominal.qpos[0], nominal.qvel[0]
    moved.ctrl[:] = nominal.ctrl[0] + 0.01
    other(0, moved)
    assert other.jacobians(nominal) == {}


@pytest.mark.parametrize("stride", [1, 3])
def test_gains_interpolate_the_jacobians_between_the_grid_steps(stride: int, monkeypatch) -> None:
    """The gains are the Riccati recursion's over every step, with ``A`` and ``B`` of the
    grid steps (every ``stride``-th and the last) and linearly interpolated in between, and
    each step's own defect: the recursion written out step by step, all in one block or in
    blocks of 4 steps."""
    model, _ = scene_model(walk_body())
    layout = ModelLayout.from_model(model, walk_body().mapping)
    nominal = _short_nominal()
    steps = nominal.n_steps - 1
    data = mujoco.MjData(model)
    grid = sorted({*range(0, steps, stride), steps - 1})
    assert list(linearization_grid(steps, stride)) == grid
    exact = {i: linearize(model, nominal, i, data, 1e-6) for i in range(steps)}
    weights = LqrWeights()
    state_weights = weights.state_weights(layout)
    value = (np.diag(state_weights), np.zeros(2 * model.nv))
    gains, feedforward = np.zeros((steps, model.nu, 2 * model.nv)), np.zeros((steps, model.nu))
    for i in range(steps - 1, -1, -1):
        before, after = max(g for g in grid if g <= i), min(g for g in grid if g >= i)
        share = 0.0 if after == before else (i - before) / (after - before)
        a, b = ((1 - share) * exact[before][k] + share * exact[after][k] for k in range(2))
        gains[i], feedforward[i], value = riccati_step(a, b, exact[i][2], state_weights,
                                                       weights.control, value)  # fmt: skip
    settings = LqrSettings(weights=(weights,), stride=stride)
    for block in (lqr.BLOCK_STEPS, 2):
        monkeypatch.setattr(lqr, "BLOCK_STEPS", block)
        ((got_gains, got_feedforward),) = lqr_gains(model, layout, nominal, settings)
        np.testing.assert_allclose(got_gains, gains, rtol=1e-5, atol=1e-6 * np.abs(gains).max())
        np.testing.assert_allclose(got_feedforward, feedforward, rtol=1e-8,
                                   atol=1e-9 * np.abs(feedforward).max())  # fmt: skip


def test_a_falling_regulator_gives_way_to_the_next() -> None:
    """A first regulator whose feedback is far too strong fells the body, on interpolated
    ``A`` and ``B`` and again with every step linearized; the tracker then computes the next
    one (every step linearized), which holds, keeps it and reports all three. (0.8 s: a
    fall, the pelvis at half its height, takes longer than the other tests' slice.)"""
    rash = LqrWeights(velocity=10.0, control=1e-3, hinge=1e4)
    settings = LqrSettings(weights=(rash, LqrWeights()))
    result = track(walk(), walk_body(), residual=False, duration=0.8,
                   planner=LqrPlanner(settings))  # fmt: skip
    choice = tracking_report(result)["planner_choice"]
    assert choice["kept"] == 3 and not result.fall_step
    first, again, kept = choice["tried"]
    assert first["steps_between_linearizations"] == settings.stride > 1
    assert again["steps_between_linearizations"] == kept["steps_between_linearizations"] == 1
    assert first["velocity"] == again["velocity"] == rash.velocity != kept["velocity"]
    assert first["held_s"] < 0.8 and again["held_s"] < 0.8 and kept["held_s"] == 0.8
    # one held: no regulator on the wider finite-difference step
    assert {t["finite_difference_step"] for t in choice["tried"]} == {settings.epsilon}


def test_a_regulator_that_falls_is_refined() -> None:
    """When every regulator falls, iLQR steps around the one that held longest follow: its
    own run joined to the assisted run where it strayed, linearized again with the cost
    measured from the assisted run; each kept step holds longer or errs less than the one
    before. On the walk with only a far too strong regulator (it falls at 0.67 s, on
    interpolated ``A`` and ``B``, with every step linearized and on the wider
    finite-difference step too), the first step holds the body to the end, and the
    tracker's run is the refined regulator's."""
    rash = LqrWeights(velocity=10.0, control=1e-3, hinge=1e4)
    result = track(walk(), walk_body(), residual=False, duration=0.8,
                   planner=LqrPlanner(LqrSettings(weights=(rash,))))  # fmt: skip
    choice = tracking_report(result)["planner_choice"]
    steps = [(t["steps_between_linearizations"], t["finite_difference_step"])
             for t in choice["tried"]]  # fmt: skip
    assert steps == [(LINEARIZATION_STRIDE, 1e-6), (1, 1e-6), (1, WIDE_EPSILON)]
    held = max(tried["held_s"] for tried in choice["tried"])
    first = choice["refinements"][0]
    assert held < 0.8 and first["kept"] and first["held_s"] == 0.8
    assert 0.0 < first["joined_at_s"] < held
    kept = [r for r in choice["refinements"] if r["kept"]]
    assert choice["refinements"][: len(kept)] == kept  # the steps stop at one not kept
    errors = [r["mean_joint_error_mm"] for r in kept]
    assert errors == sorted(errors, reverse=True) and all(r["held_s"] == 0.8 for r in kept)
    report = tracking_report(result)
    assert not report["fell"] and report["seconds_tracked"] == pytest.approx(0.8, abs=1e-9)


def test_lqr_tracks_the_walk_without_residual() -> None:
    """No external force, no fall, the floor carries the body, and the error stays near the
    assisted run's (the feedback holds the body close to it)."""
    result = _lqr_run()
    report, assisted = tracking_report(result), tracking_report(result.assisted)
    assert not report["fell"] and not report["diverged"]
    assert report["seconds_tracked"] == pytest.approx(SLICE, abs=1e-9)
    assert report["residual_force_mean_pct_bw"] == 0.0
    assert np.all(result.residual == 0.0)
    assert report["mean_joint_error_mm"] < 30.0
    assert report["mean_joint_error_mm"] < assisted["mean_joint_error_mm"] + 12.0
    assert report["ground_force_bw"]["mean_total"] == pytest.approx(1.0, abs=0.15)
    planner = report["controller"]["time-varying LQR around the residual-assisted run"]
    assert planner["finite_difference_step"] < planner[
        "finite_difference_step_where_every_regulator_falls"] == WIDE_EPSILON  # fmt: skip
    assert assisted["residual_assistance"] and assisted["residual_force_mean_pct_bw"] > 0.5
    assert report["assisted_run"]["mean_joint_error_mm"] == assisted["mean_joint_error_mm"]
    # the first regulator holds the walk, so no other is computed, nor refined
    assert report["planner_choice"]["kept"] == 1 and report["planner_choice"]["refinements"] == []
    (tried,) = report["planner_choice"]["tried"]
    assert tried["held_s"] == SLICE and tried["velocity"] == DEFAULT_WEIGHTS[0].velocity


def test_lqr_is_the_default(tmp_path) -> None:
    """A clip is tracked without residual, by the LQR, unless told otherwise."""
    argv = ["track", str(WALK), "--duration", "0.1", "--out", str(tmp_path)]
    assert main(argv) == 0
    reports = list(tmp_path.glob("**/report.json"))
    assert [p.parent.name for p in reports] == ["no_residual"]
    report = json.loads(reports[0].read_text())
    assert not report["residual_assistance"] and "time-varying LQR" in str(report["controller"])


def test_lqr_settings_refuse_nonsense() -> None:
    for bad in ({"control": 0.0}, {"hinge": -1.0}, {"velocity": -1.0}):
        with pytest.raises(ValueError):
            LqrWeights(**bad)
    for bad in ({"threads": 0}, {"epsilon": 0.0}, {"weights": ()}, {"stride": 0}):
        with pytest.raises(ValueError):
            LqrSettings(**bad)
    with pytest.raises(ValueError, match="residual"):
        track(walk(), walk_body(), residual=True, planner=LqrPlanner())

"""The LQR planner: regulators around the residual-assisted run, tried until one holds.

How much feedback keeps the body up depends on the clip (:mod:`.lqr`), so the planner
computes the regulators of its settings' weights one at a time, in order (at most two are
held in memory, whatever the clip's length), and runs each in a closed loop of its own
from the assisted run's first state; the first that holds the body up to the end is kept,
else the one that held it longest. Its policy's ``choice`` says what each tried did.

A regulator is first computed on ``A`` and ``B`` linearized every ``settings.stride`` steps
and interpolated in between (:func:`~.lqr.lqr_gains`), at a fraction of the cost. Where
that one falls, it and every regulator after it are computed again with every step
linearized: the 10 s Hamner run is held by the second regulator linearized at every step,
by none on interpolated ``A`` and ``B``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from skel2mjcf.tracking.falls import diverged, fallen
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.lqr import LqrPolicy, LqrSettings, Nominal, RunLinearizer
from skel2mjcf.tracking.planner import TrackingProblem


@dataclass(frozen=True)
class LqrPlanner:
    """The time-varying LQR planner with ``settings`` (weights in the order tried)."""

    settings: LqrSettings = field(default_factory=LqrSettings)

    def report(self) -> dict:
        return self.settings.report()

    def plan(self, problem: TrackingProblem) -> StabilizedRun:
        return StabilizedRun(problem, self.settings)

    def watch(self, model: mujoco.MjModel) -> RunLinearizer | None:
        """Linearizes the assisted run while it is recorded, on a thread besides the run's
        (None with ``settings.threads`` 1: one thread in all)."""
        return RunLinearizer(model, self.settings) if self.settings.threads > 1 else None


class StabilizedRun:
    """Drives the motors by the kept regulator (see the module docstring); nothing but the
    motors acts on the body."""

    def __init__(self, problem: TrackingProblem, settings: LqrSettings) -> None:
        model, layout, assisted = problem.model, problem.layout, problem.assisted
        nominal = Nominal.from_run(assisted.qpos, assisted.qvel, assisted.ctrl,
                                   assisted.residual, layout)  # fmt: skip
        known = None if problem.watched is None else problem.watched.jacobians(nominal)
        self.layout, dt, tried = layout, model.opt.timestep, []
        say, report, best = problem.say, problem.progress, None
        attempts = deque((index, weights, settings.stride)
                         for index, weights in enumerate(settings.weights))  # fmt: skip
        while attempts:
            index, weights, stride = attempts.popleft()
            number = index + 1
            progress = None if report is None else (
                lambda done, n=number: report(f"regulator {n}: linearized", done,
                                              nominal.n_steps - 1))  # fmt: skip
            self.policy = LqrPolicy(model, layout, nominal,
                                    replace(settings, weights=(weights,), stride=stride),
                                    progress, known)  # fmt: skip
            held, error = self._trial(model, layout, assisted.reference.body_pos)
            tried.append(
                {
                    **weights.report(),
                    "steps_between_linearizations": stride,
                    "held_s": round(held * dt, 4),
                    "mean_joint_error_mm": round(error, 3),
                }
            )
            if say is not None:
                every = f", every {stride} steps linearized" if stride > 1 else ""
                say(f"regulator {number}/{len(settings.weights)} "
                    f"({', '.join(f'{k} {v:g}' for k, v in weights.report().items())}{every}): "
                    f"held {held * dt:.2f}/{self.n_steps * dt:.2f} s, {error:.1f} mm")  # fmt: skip
            if best is None or held > best[0]:
                best = (held, len(tried), self.policy)
            if held == self.n_steps:
                break
            if stride > 1:
                # a regulator on interpolated A and B that falls: this one again and all the
                # others with every step linearized
                attempts = deque([(index, weights, 1)]
                                 + [(i, w, 1) for i, w, _ in attempts])  # fmt: skip
        self.policy = best[2]
        self._choice = {"kept": best[1], "tried": tried}

    def _trial(
        self, model: mujoco.MjModel, layout: ModelLayout, reference_pos: np.ndarray
    ) -> tuple[int, float]:
        """The steps the current regulator runs from the nominal's first state before the
        body falls or the simulation diverges (:attr:`n_steps`: neither), and the mean joint
        position error (mm) against ``reference_pos`` (T, 24, 3) over those steps."""
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = self.policy.nominal.qpos[0], self.policy.nominal.qvel[0]
        total = 0.0
        for i in range(self.n_steps):
            mujoco.mj_step1(model, data)
            body = data.xpos[layout.body_ids]
            if diverged(data) or fallen(body, reference_pos[i]):
                return i, 1000.0 * total / max(i, 1)
            total += float(np.linalg.norm(body - reference_pos[i], axis=1).mean())
            self(data, i)
            mujoco.mj_step2(model, data)
        return self.n_steps, 1000.0 * total / max(self.n_steps, 1)

    @property
    def n_steps(self) -> int:
        """Steps it has controls for (fewer than the reference's when the assisted run fell)."""
        return self.policy.n_steps

    @property
    def choice(self) -> dict:
        """Which regulator was kept (from 1) and how long each tried held."""
        return self._choice

    def __call__(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """Sets the motor controls of step ``step``; returns the torques asked (nu,) N·m
        (before the motors' range)."""
        asked = self.policy(data, step)
        data.ctrl[:] = np.clip(asked, *self.layout.ctrl_range.T)
        return asked * self.layout.gear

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
by none on interpolated ``A`` and ``B``. Where every one of them falls, they are all
computed once more on a wider finite-difference step, :data:`WIDE_EPSILON` instead of the
settings' ``epsilon`` (1e-6). A contact a fraction of a millimetre into its support makes a
step's dynamics stiff and nonsmooth there, and Jacobians taken 1e-6 apart describe that
point alone: on OpenCap subject 4's second drop jump, standing on its box, ``A`` differed
by up to 4e3 between the assisted run's state and the closed loop's 0.3 mm away, the
regulator's own linear model stretched one mode ninefold in a step (the spectral radius of
``A + B·K`` 9.3), and the closed loop kicked the right leg 12 cm off the box within 20 ms.
Taken 1e-4 apart the differences average over the states the closed loop visits, and that
clip's first regulator on the wider step holds; as the first choice the wider step made
three of the same subject's squats and sit-to-stands fall that 1e-6 holds
(docs/experiments.md), so it comes only after.

Where the kept regulator fell, or held but strayed from the assisted run (its bodies
:data:`STRAYED` from the run's on average somewhere), it is refined by iLQR steps
(:data:`REFINEMENTS` at most, each one more linearization of the clip; Li & Todorov 2004,
as in :mod:`.lqr`). Its own closed-loop run, residual-free and so without defects, becomes
the nominal: all of it where it held, else up to where it strayed (or :data:`BEFORE_FALL`
steps before its fall) and the assisted run after that; the cost stays measured from the
assisted run (the ``target`` of :func:`~.lqr.lqr_gains`). The new feed-forward is tried at
the :data:`LINE_STEPS` fractions in turn (a line search); a refinement is kept at the
first that holds longer, or as long with a smaller error, and the steps stop at one that
none does. The policy's ``choice`` lists each refinement: where it joined, its step, how
long it held, its error and whether it was kept; a refinement linearizes on its
regulator's step. OpenCap subject 4's asymmetric sit-to-stand, whose regulators all fell
by 1.64 s, held its first 3 s after one step (68.5 mm) and came to 49.2 mm after three
(docs/corpus.md).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from skel2mjcf.tracking.falls import diverged, fallen
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.lqr import LqrPolicy, LqrSettings, Nominal, RunLinearizer
from skel2mjcf.tracking.planner import TrackingProblem

if TYPE_CHECKING:
    from skel2mjcf.tracking.tracker import TrackingResult

#: iLQR steps at most after the kept regulator fell or strayed, and the steps of the line
#: search on each one's feed-forward.
REFINEMENTS = 3
LINE_STEPS = (1.0, 0.5, 0.25, 0.1)
#: The closed loop has strayed from the assisted run where its bodies are this far (m) from
#: the run's, on average.
STRAYED = 0.03
#: Where a run that fell never strayed, its refinement joins the assisted run this many
#: steps before the fall.
BEFORE_FALL = 50
#: The finite-difference step (tangent-space units and motor controls) of the
#: linearizations tried again where every regulator fell (see the module docstring).
WIDE_EPSILON = 1e-4


@dataclass(frozen=True)
class ClosedLoopRun:
    """A regulator's closed loop from the nominal's first state: ``held`` the steps before
    the body fell (or the policy's steps), ``error`` the mean joint position error (mm)
    against the reference over them, and per step up to there the state ``qpos``,
    ``qvel``, the motor controls ``ctrl`` set and the ``deviation`` (m), the mean distance
    of the bodies from the assisted run's (inf after ``held``)."""

    held: int
    error: float
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    deviation: np.ndarray

    @property
    def strayed(self) -> bool:
        """Whether it fell or strayed from the assisted run (:data:`STRAYED`)."""
        return self.held < len(self.deviation) or bool(np.max(self.deviation) > STRAYED)

    def joined(self, nominal: Nominal) -> tuple[Nominal, int]:
        """This run as the nominal up to where it strayed, all of it where it held (see
        the module docstring), ``nominal`` after that, and the step where the two join."""
        if self.held == len(self.deviation):
            join = self.held  # it held: all of it
        else:
            strayed = np.flatnonzero(self.deviation[: self.held] > STRAYED)
            join = int(strayed[0]) if strayed.size else self.held - BEFORE_FALL
            join = min(max(join, 1), self.held)
        return Nominal(
            np.concatenate([self.qpos[:join], nominal.qpos[join:]]),
            np.concatenate([self.qvel[:join], nominal.qvel[join:]]),
            np.concatenate([self.ctrl[:join], nominal.ctrl[join:]]),
            np.concatenate([np.zeros_like(nominal.applied[:join]), nominal.applied[join:]]),
        ), join


@dataclass(frozen=True)
class LqrPlanner:
    """The time-varying LQR planner with ``settings`` (weights in the order tried)."""

    settings: LqrSettings = field(default_factory=LqrSettings)

    def report(self) -> dict:
        """The settings' report, with the step tried where every regulator falls."""
        report = self.settings.report()
        for planner in report.values():
            planner["finite_difference_step_where_every_regulator_falls"] = WIDE_EPSILON
        return report

    def plan(self, problem: TrackingProblem) -> StabilizedRun:
        return StabilizedRun(problem, self.settings)

    def watch(self, model: mujoco.MjModel) -> RunLinearizer | None:
        """Linearizes the assisted run while it is recorded, on a thread besides the run's
        (None with ``settings.threads`` 1: one thread in all)."""
        return RunLinearizer(model, self.settings) if self.settings.threads > 1 else None


def _linearized(
    report: Callable[[str, int, int], None] | None, what: str, nominal: Nominal
) -> Callable[[int], None] | None:
    """The step-count callback of one linearization of ``nominal``: ``report`` says
    "``what``: linearized" with the steps done (None without ``report``)."""
    if report is None:
        return None
    return lambda done: report(f"{what}: linearized", done, nominal.n_steps - 1)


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
        attempts = deque((index, replace(settings, weights=(weights,)))
                         for index, weights in enumerate(settings.weights))  # fmt: skip
        widened = False
        while attempts:
            index, one = attempts.popleft()
            number, weights, stride = index + 1, one.weights[0], one.stride
            self.policy = LqrPolicy(model, layout, nominal, one,
                                    _linearized(report, f"regulator {number}", nominal),
                                    known if one.epsilon == settings.epsilon else None)  # fmt: skip
            run = self._trial(model, layout, assisted)
            held, error = run.held, run.error
            tried.append(
                {
                    **weights.report(),
                    "steps_between_linearizations": stride,
                    "finite_difference_step": one.epsilon,
                    "held_s": round(held * dt, 4),
                    "mean_joint_error_mm": round(error, 3),
                }
            )
            if say is not None:
                every = f", every {stride} steps linearized" if stride > 1 else ""
                wide = f", step {one.epsilon:g}" if one.epsilon != settings.epsilon else ""
                say(f"regulator {number}/{len(settings.weights)} "
                    f"({', '.join(f'{k} {v:g}' for k, v in weights.report().items())}"
                    f"{every}{wide}): "
                    f"held {held * dt:.2f}/{self.n_steps * dt:.2f} s, {error:.1f} mm")  # fmt: skip
            if best is None or held > best[0].held:
                best = (run, len(tried), self.policy, one)
            if held == self.n_steps:
                break
            if stride > 1:
                # a regulator on interpolated A and B that falls: this one again and all the
                # others with every step linearized
                attempts = deque([(index, replace(one, stride=1))]
                                 + [(i, replace(o, stride=1)) for i, o in attempts])  # fmt: skip
            if not attempts and not widened and settings.epsilon < WIDE_EPSILON:
                # every regulator fell: all of them again on the wider step
                widened = True
                attempts = deque((i, replace(settings, weights=(w,), stride=1,
                                             epsilon=WIDE_EPSILON))
                                 for i, w in enumerate(settings.weights))  # fmt: skip
        run, kept, self.policy, one = best
        refinements: list[dict] = []
        refined = replace(one, stride=1)
        for number in range(1, REFINEMENTS + 1 if run.strayed else 0):
            joined, join = run.joined(nominal)
            progress = _linearized(report, f"refinement {number}", nominal)
            before, self.policy = self.policy, LqrPolicy(model, layout, joined, refined,
                                                         progress, target=nominal)  # fmt: skip
            feedforward = self.policy.feedforward
            for step in LINE_STEPS:
                self.policy.feedforward = step * feedforward
                trial = self._trial(model, layout, assisted)
                better = trial.held > run.held or (
                    trial.held == run.held and trial.error < run.error)  # fmt: skip
                if better:
                    break
            refinements.append({"joined_at_s": round(join * dt, 4), "step": step,
                                "held_s": round(trial.held * dt, 4),
                                "mean_joint_error_mm": round(trial.error, 3),
                                "kept": better})  # fmt: skip
            if say is not None:
                say(f"refinement {number}/{REFINEMENTS} (its run up to {join * dt:.2f} s, "
                    f"step {step:g}): held {trial.held * dt:.2f}/{self.n_steps * dt:.2f} s, "
                    f"{trial.error:.1f} mm" + ("" if better else ", not kept"))  # fmt: skip
            if not better:
                self.policy = before
                break
            run = trial
        self._choice = {"kept": kept, "tried": tried, "refinements": refinements}

    def _trial(
        self, model: mujoco.MjModel, layout: ModelLayout, assisted: TrackingResult
    ) -> ClosedLoopRun:
        """The current regulator's closed loop from the nominal's first state, until the
        body falls or the simulation diverges; the joint error is against the ``assisted``
        run's reference, the deviation against its bodies."""
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = self.policy.nominal.qpos[0], self.policy.nominal.qvel[0]
        n, total = self.n_steps, 0.0
        qpos, qvel = np.zeros((n, model.nq)), np.zeros((n, model.nv))
        ctrl, deviation = np.zeros((n, model.nu)), np.full(n, np.inf)
        reference_pos = assisted.reference.body_pos
        held = n
        for i in range(n):
            mujoco.mj_step1(model, data)
            body = data.xpos[layout.body_ids]
            if diverged(data) or fallen(body, reference_pos[i]):
                held = i
                break
            total += float(np.linalg.norm(body - reference_pos[i], axis=1).mean())
            deviation[i] = np.linalg.norm(body - assisted.body_pos[i], axis=1).mean()
            qpos[i], qvel[i] = data.qpos, data.qvel
            self(data, i)
            ctrl[i] = data.ctrl
            mujoco.mj_step2(model, data)
        return ClosedLoopRun(held, 1000.0 * total / max(held, 1), qpos, qvel, ctrl, deviation)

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

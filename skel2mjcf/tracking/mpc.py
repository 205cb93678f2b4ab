"""Predictive-sampling model-predictive control: tracking with lookahead, no external force.

The greedy inverse-dynamics controller (:mod:`.controller`) sees one step ahead, so it
cannot shift its weight in time to catch a step. This planner looks ``horizon`` seconds
ahead, as MuJoCo MPC's humanoid motion-capture tracking does (Howell et al., "Predictive
Sampling: Real-time Behaviour Synthesis with MuJoCo", 2022):

- **Plant and planning model** are the same servo model (:mod:`.servo`): PD servos with
  feed-forward, the body's own motors, no residual force.
- **Nominal plan**: servo controls that aim at the followed reference with the greedy
  controller's inverse-dynamics torques at the reference states as feed-forward
  (:func:`nominal_controls`).
- **Plan** = nominal + a perturbation of every servo target, a piecewise-linear spline with
  ``knots`` knots over the horizon. Every ``replan_steps`` steps the current best spline
  (shifted to the new time) and ``samples - 1`` Gaussian perturbations of it (standard
  deviation ``noise`` rad, one of them the zero perturbation) are rolled out from the
  plant's state with ``mujoco.rollout`` (C, ``threads`` threads, no Python per step); the
  new best is their cost-weighted average (MPPI-like, Williams et al. 2017) or, at
  temperature 0, the cheapest (predictive sampling proper).
- **Cost** per rollout, summed over the horizon: the mean squared distance of the 24 SKEL
  bodies from the followed reference (m²), ``COM_WEIGHT`` × the squared horizontal
  centre-of-mass error (m²), and ``CONTROL_WEIGHT`` × the mean squared perturbation (rad²).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.reference import ReferenceMotion
from skel2mjcf.tracking.servo import ServoModel

#: Cost weights relative to the bodies' mean squared position error (m²).
COM_WEIGHT = 4.0
CONTROL_WEIGHT = 0.01
#: Every how many horizon steps the cost is evaluated.
COST_STRIDE = 2
#: The joints whose servos the planner perturbs by default: legs and lower back, the ones
#: that move the body over its feet (perturbing the arms as well made them track worse).
PERTURBED_JOINTS = ("hip", "knee", "ankle", "subtalar", "mtp", "lumbar")


@dataclass(frozen=True)
class PlannerSettings:
    """Predictive sampling: ``samples`` rollouts of ``horizon`` s each, replanned every
    ``replan_steps`` simulation steps; the perturbation spline has ``knots`` knots with
    Gaussian noise of ``noise`` rad on the servos of the joints whose names start with one
    of ``perturbed`` (None: all); ``temperature`` > 0 averages the samples with weights
    ``exp(-(cost - best)/(temperature·(median - best)))`` (MPPI-like) instead of keeping
    the best one; ``lead`` steps of each nominal plan follow the greedy controller's own
    prediction (0: the reference's); ``threads`` rollout threads; ``seed`` of the noise."""

    samples: int = 32
    horizon: float = 0.2
    knots: int = 3
    replan_steps: int = 10
    noise: float = 0.1
    threads: int = 2
    seed: int = 0
    temperature: float = 0.3
    lead: int = 0
    perturbed: tuple[str, ...] | None = PERTURBED_JOINTS

    def __post_init__(self) -> None:
        for name in ("samples", "knots", "replan_steps", "threads"):
            if getattr(self, name) < (2 if name in ("samples", "knots") else 1):
                raise ValueError(f"planner {name} too small: {getattr(self, name)}")
        if self.lead < 0:
            raise ValueError(f"planner lead must be >= 0, got {self.lead}")
        if not self.horizon > 0 or self.noise < 0:
            raise ValueError(f"planner horizon must be > 0 and noise >= 0: {self}")

    def report(self) -> dict:
        """The settings as ``report.json`` shows them."""
        return {"predictive sampling": {
            "samples": self.samples, "horizon_s": self.horizon, "knots": self.knots,
            "replan_steps": self.replan_steps, "noise_rad": self.noise,
        }}  # fmt: skip


def nominal_controls(
    servo: ServoModel, layout: ModelLayout, reference: ReferenceMotion, torque: np.ndarray
) -> np.ndarray:
    """Servo controls (T, nu) that reproduce the feed-forward ``torque`` (T, nu) N·m exactly
    when the body is in the followed reference state."""
    hinges_q = servo.model.jnt_qposadr[servo.model.actuator_trnid[:, 0]]
    q, v = reference.qpos[:, hinges_q], reference.qvel[:, layout.actuator_dofs]
    return q + (torque + servo.kd * v) / servo.kp


@dataclass(frozen=True)
class ServoProblem:
    """What a planner over servo rollouts tracks: the planning model ``servo``, the
    followed ``reference``, the MuJoCo ids (24,) of the SKEL bodies ``body_ids``, the
    reference's centre of mass ``com`` (T, 3) m and the ``nominal`` controls (T, nu)
    (:func:`nominal_controls`)."""

    servo: ServoModel
    reference: ReferenceMotion
    body_ids: np.ndarray
    com: np.ndarray
    nominal: np.ndarray


class PredictiveSampler:
    """Plans servo controls for the plant state (see the module docstring)."""

    def __init__(self, problem: ServoProblem, settings: PlannerSettings) -> None:
        servo, reference, nominal = problem.servo, problem.reference, problem.nominal
        body_ids, com = problem.body_ids, problem.com
        self.servo, self.settings, self.nominal = servo, settings, nominal
        s = settings
        model = servo.model
        self.dt = float(model.opt.timestep)
        self.steps = max(settings.replan_steps, round(settings.horizon / self.dt))
        self.knot_times = np.linspace(0.0, self.steps * self.dt, settings.knots)
        self.best = np.zeros((settings.knots, model.nu))
        self.targets = reference.frame_pos[:, body_ids]  # (T, 24, 3)
        self.com = com
        self.rng = np.random.default_rng(settings.seed)
        self.spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state = np.zeros(mujoco.mj_stateSize(model, self.spec))
        self.datas = [mujoco.MjData(model) for _ in range(settings.threads)]
        self.runner = mujoco.rollout.Rollout(nthread=settings.threads)
        self.out_state = np.zeros((settings.samples, self.steps, self.state.size))
        self.out_sensor = np.zeros((settings.samples, self.steps, model.nsensordata))
        self._time = 0.0
        names = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
        chosen = [s.perturbed is None or name.startswith(s.perturbed) for name in names]
        self.noise_scale = s.noise * np.array(chosen, dtype=float)

    def close(self) -> None:
        """Stop the rollout threads."""
        self.runner.close()

    def _spline(self, knots: np.ndarray) -> np.ndarray:
        """Perturbations (..., steps, nu) of the piecewise-linear splines ``knots``
        (..., knots, nu) at every horizon step."""
        times = np.arange(self.steps) * self.dt
        index = np.clip(np.searchsorted(self.knot_times, times, side="right") - 1, 0,
                        len(self.knot_times) - 2)  # fmt: skip
        left, right = self.knot_times[index], self.knot_times[index + 1]
        weight = ((times - left) / (right - left))[:, None]
        return knots[..., index, :] * (1 - weight) + knots[..., index + 1, :] * weight

    def _shifted_best(self, elapsed: float) -> np.ndarray:
        """The best spline's knots moved ``elapsed`` s on (held beyond its end)."""
        times = np.clip(self.knot_times + elapsed, 0.0, self.knot_times[-1])
        return np.stack([np.interp(times, self.knot_times, self.best[:, a])
                         for a in range(self.best.shape[1])], axis=1)  # fmt: skip

    def plan(self, data: mujoco.MjData, step: int, lead: np.ndarray | None = None) -> np.ndarray:
        """Servo controls (replan_steps, nu) from reference step ``step``, the plant in
        ``data`` (its state after ``mj_step1`` or before a step); ``lead`` (k, nu), if
        given, replaces the first k steps of the nominal plan."""
        s, model = self.settings, self.servo.model
        self.best = self._shifted_best(data.time - self._time) if step else self.best
        self._time = data.time
        knots = np.repeat(self.best[None], s.samples, axis=0)
        knots[1:] += self.noise_scale * self.rng.standard_normal(knots[1:].shape)
        perturbation = self._spline(knots)
        frames = np.minimum(step + np.arange(self.steps), len(self.nominal) - 1)
        nominal = self.nominal[frames]
        if lead is not None:
            nominal[: len(lead)] = lead[: self.steps]
        controls = nominal[None] + perturbation
        mujoco.mj_getState(model, data, self.state, self.spec)
        self.runner.rollout([model], self.datas, self.state[None], controls,
                            state=self.out_state, sensordata=self.out_sensor)  # fmt: skip
        cost = self.cost(self.out_sensor, np.minimum(frames + 1, len(self.targets) - 1))
        cost += CONTROL_WEIGHT * np.mean(perturbation**2, axis=(1, 2))
        cost[~np.isfinite(cost)] = np.inf
        best = int(np.argmin(cost))
        if s.temperature > 0 and np.isfinite(cost[best]):
            spread = max(float(np.median(cost) - cost[best]), 1e-12)
            weight = np.exp(-np.minimum((cost - cost[best]) / (s.temperature * spread), 700))
            self.best = np.tensordot(weight / weight.sum(), knots, axes=1)
        else:
            self.best = knots[best]
        return nominal[: s.replan_steps] + self._spline(self.best)[: s.replan_steps]

    def cost(self, sensordata: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Tracking cost (samples,) of rollouts' sensor data (samples, steps, 75) against the
        reference at ``frames`` (steps,)."""
        rows = slice(COST_STRIDE - 1, None, COST_STRIDE)
        sensed = sensordata[:, rows]
        frames = frames[rows]
        bodies = sensed[..., :72].reshape(*sensed.shape[:2], 24, 3)
        body_error = np.mean(np.sum((bodies - self.targets[frames]) ** 2, axis=-1), axis=-1)
        com_error = np.sum((sensed[..., 72:74] - self.com[frames, :2]) ** 2, axis=-1)
        return np.mean(body_error + COM_WEIGHT * com_error, axis=1)

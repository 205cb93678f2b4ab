"""Offline beam search over servo rollouts: tracking a whole clip with no external force.

The predictive sampler (:mod:`.mpc`) replans from the one state the plant is in, so a bad
step taken is a bad step kept. Sampling-based motion control (SAMCON: Liu, Yin, van de
Panne & Guo, "Sampling-based contact-rich motion control", SIGGRAPH 2010; Liu, Yin & Guo,
"Improving sampling-based motion control", Eurographics 2015) instead searches the whole
clip offline and keeps several candidate histories alive:

- **Plant** is the servo model (:mod:`.servo`: PD servos with feed-forward, limited to the
  motors' strength, no residual), with the constraint solver's warm start off, so that a
  step depends on the state alone and any window can be re-simulated bit for bit from the
  state it started in.
- **Windows.** The clip is cut into windows of ``window`` s. ``survivors`` states are kept
  (at the start: the clip's first state). From each survivor ``samples / survivors``
  children are rolled out over the next window, all in one ``mujoco.rollout`` call (C,
  ``threads`` threads, no Python per step), each from its parent's full physics state.
- **Controls** of a child are its parent's nominal controls plus an offset that moves
  linearly over the window from the parent's last offset (times ``decay``) to a new one,
  drawn with a standard deviation of a share of each motor's strength (``noise`` on the
  leg and lower-back servos, ``arm_noise`` elsewhere; divided by the servo's stiffness to
  give target units). The first child of every survivor draws no new noise. The nominal
  controls of a survivor are, with ``lead`` (default), the greedy inverse-dynamics
  controller's own prediction over the window from the survivor's state
  (:class:`~.tracker.GreedyLead`: its torques and states as servo controls; for the
  ``leaders`` cheapest survivors, the others share the cheapest one's, since each lead
  costs a Python-stepped simulation of the window), so the search explores around a
  controller that already balances; without it, the fixed
  nominal plan (:func:`.mpc.nominal_controls`: servo targets at the reference with the
  greedy controller's torques at the reference states as feed-forward).
- **Followed reference.** The clip passes its swing feet a few mm above the floor; the
  followed reference raises them to ``clearance`` in mid-swing (:mod:`.clearance`).
- **Cost** of a window, averaged over its steps (:meth:`BeamSearch.window_cost`): the
  mean squared distance of the 24 SKEL bodies from the followed reference (m²),
  :data:`FOOT_WEIGHT` × that of the six foot bodies, :data:`COM_WEIGHT` × the squared
  horizontal centre-of-mass error, :data:`VELOCITY_WEIGHT` × the squared root velocity
  error ((m/s)²), :data:`ORIENTATION_WEIGHT` × the root orientation error
  (``1 - (q·q_ref)²`` ≈ angle²/4) and :data:`POSE_WEIGHT` × the mean squared hinge angle
  error (rad²). A child that falls (pelvis below half its reference height) or diverges
  costs infinity.
- **Selection.** The ``survivors`` children of a window with the cheapest histories (the
  sum of their windows' costs) survive. Besides the
  beam, the nominal plan alone (no offsets ever) is rolled out along: at the end the
  cheapest history over the whole clip (sum of its windows' costs) is picked among the
  survivors and the nominal one (the fixed nominal plan, no offsets, no lead), so the
  search never ends worse than that plan.

The result is the chosen history's controls, one row per step, and its states: replaying
the controls from the clip's first state on the plant reproduces them exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from skel2mjcf.skeleton import JOINT_NAMES
from skel2mjcf.tracking.mpc import PERTURBED_JOINTS, ServoProblem

#: Cost weights relative to the bodies' mean squared position error (m²).
FOOT_WEIGHT = 1.0
COM_WEIGHT = 4.0
VELOCITY_WEIGHT = 0.02
ORIENTATION_WEIGHT = 1.0
POSE_WEIGHT = 0.05
#: A child falls when its pelvis is below this fraction of the reference height.
FALL_FRACTION = 0.5
FOOT_BODIES = [JOINT_NAMES.index(f"{b}_{s}") for b in ("talus", "calcn", "toes") for s in "rl"]
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class BeamSettings:
    """Beam search over windows of ``window`` s: ``survivors`` states kept, ``samples``
    rollouts per window in all; new offsets per window with a standard deviation of
    ``noise`` × the motor's strength (leg and lower-back servos, the joints whose names
    start with one of ``perturbed``) or ``arm_noise`` × it (the others), in servo target
    units; the parent's offset carried over times ``decay``; ``omega`` rad/s the servos'
    bandwidth; ``clearance`` m the least mid-swing foot height of the followed reference
    (:mod:`.clearance`, 0: the clip's own); ``lead``: the nominal controls of the
    ``leaders`` cheapest survivors are the greedy controller's prediction from their
    states, the others take the cheapest one's (without ``lead``: the fixed nominal plan);
    ``threads`` rollout threads; ``seed`` of the noise."""

    survivors: int = 16
    samples: int = 256
    window: float = 0.1
    noise: float = 0.1
    arm_noise: float = 0.02
    decay: float = 0.9
    omega: float = 40.0
    clearance: float = 0.03
    lead: bool = True
    leaders: int = 1
    threads: int = 2
    seed: int = 0
    perturbed: tuple[str, ...] = PERTURBED_JOINTS

    def __post_init__(self) -> None:
        if self.survivors < 1 or self.threads < 1 or self.leaders < 1:
            raise ValueError(f"beam survivors, leaders and threads must be >= 1: {self}")
        if self.samples < 2 * self.survivors:
            raise ValueError(f"beam samples must be >= 2 x survivors, got {self.samples} "
                             f"for {self.survivors} survivors")  # fmt: skip
        if not self.window > 0 or not self.omega > 0 or self.clearance < 0:
            raise ValueError(f"beam window and omega must be > 0, clearance >= 0: {self}")
        if self.noise < 0 or self.arm_noise < 0 or not 0 <= self.decay <= 1:
            raise ValueError(f"beam noise must be >= 0 and decay in [0, 1]: {self}")

    def report(self) -> dict:
        """The settings as ``report.json`` shows them."""
        return {"beam search": {
            "survivors": self.survivors, "samples_per_window": self.samples,
            "window_s": self.window, "noise_rad": self.noise, "arm_noise_rad": self.arm_noise,
            "decay": self.decay, "servo_omega_rad_s": self.omega,
            "swing_clearance_m": self.clearance, "greedy_lead": self.lead,
            "leaders": self.leaders, "seed": self.seed,
        }}  # fmt: skip


@dataclass(frozen=True)
class BeamPlan:
    """The chosen history: ``controls`` (T-1, nu) servo controls of each step, ``states``
    (T, nstate) the full physics state before each step (``mjSTATE_FULLPHYSICS``; row 0
    the start), ``cost`` its summed window costs and ``nominal_cost`` that of the nominal
    plan, ``chose_nominal`` whether the nominal plan won."""

    controls: np.ndarray
    states: np.ndarray
    cost: float
    nominal_cost: float
    chose_nominal: bool


class BeamSearch:
    """Searches servo controls for a whole reference (see the module docstring)."""

    def __init__(
        self,
        problem: ServoProblem,
        settings: BeamSettings,
        lead: Callable[[np.ndarray, int, int], np.ndarray] | None = None,
    ) -> None:
        """``problem.nominal`` is the fixed nominal plan; ``lead(state, step, count)`` gives
        the nominal controls (count, nu) from a full physics state at reference step
        ``step`` (None: the fixed plan for every survivor)."""
        servo, reference, body_ids = problem.servo, problem.reference, problem.body_ids
        self.servo, self.reference, self.settings, self.lead = servo, reference, settings, lead
        model = servo.model
        if not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART:
            raise ValueError("the beam's plant needs the solver warm start off (servo_model)")
        self.nominal, self.com = problem.nominal, problem.com
        self.targets = reference.frame_pos[:, body_ids]  # (T, 24, 3)
        self.hinges = model.jnt_qposadr[model.actuator_trnid[:, 0]]
        self.steps = max(1, round(settings.window / model.opt.timestep))
        self.nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        names = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
        legs = np.array([name.startswith(settings.perturbed) for name in names])
        # noise as a share of each motor's strength, turned into a servo target offset (rad)
        share = np.where(legs, settings.noise, settings.arm_noise)
        self.noise = share * servo.strength / servo.kp
        self.rng = np.random.default_rng(settings.seed)
        self.datas = [mujoco.MjData(model) for _ in range(settings.threads)]

    def start_state(self) -> np.ndarray:
        """The full physics state (nstate,) of the reference's first frame."""
        model = self.servo.model
        data = mujoco.MjData(model)
        data.qpos[:] = self.reference.qpos[0]
        data.qvel[:] = self.reference.qvel[0]
        state = np.zeros(self.nstate)
        mujoco.mj_getState(model, data, state, STATE_SPEC)
        return state

    def window_cost(self, start: int, states: np.ndarray, sensors: np.ndarray) -> np.ndarray:
        """Cost (n,) of rollouts from reference step ``start``: ``states`` (n, L, nstate)
        after each step and ``sensors`` (n, L, 75) read during each step (of the state
        before it), see the module docstring."""
        n, length = states.shape[:2]
        model, ref = self.servo.model, self.reference
        before = np.arange(start, start + length)  # sensors: the state before each step
        bodies = sensors[..., :72].reshape(n, length, 24, 3) - self.targets[before]
        squared = np.sum(bodies**2, axis=-1)
        cost = squared.mean(axis=-1) + FOOT_WEIGHT * squared[..., FOOT_BODIES].mean(axis=-1)
        cost += COM_WEIGHT * np.sum((sensors[..., 72:74] - self.com[before, :2]) ** 2, axis=-1)
        after = before + 1
        qpos = states[..., 1 : 1 + model.nq]
        qvel = states[..., 1 + model.nq : 1 + model.nq + model.nv]
        cost += VELOCITY_WEIGHT * np.sum((qvel[..., :3] - ref.qvel[after, :3]) ** 2, axis=-1)
        alignment = np.sum(qpos[..., 3:7] * ref.qpos[after, 3:7], axis=-1)
        cost += ORIENTATION_WEIGHT * (1.0 - alignment**2)
        cost += POSE_WEIGHT * np.mean((qpos[..., self.hinges] - ref.qpos[after][:, self.hinges])
                                      ** 2, axis=-1)  # fmt: skip
        total = cost.mean(axis=1)
        fallen = np.any(qpos[..., 2] < FALL_FRACTION * ref.qpos[after, 2], axis=1)
        total[fallen | ~np.all(np.isfinite(states), axis=(1, 2))] = np.inf
        return np.nan_to_num(total, nan=np.inf)

    def search(self, progress: Callable[[float], None] | None = None) -> BeamPlan:
        """Run the search over the whole reference; ``progress`` gets the simulated time
        (s) reached, once per simulated second."""
        s, model = self.settings, self.servo.model
        last = self.reference.n_steps - 1
        k, children = s.survivors, s.samples // s.survivors
        start = self.start_state()
        # the beam's survivors and the nominal history (last row), with their offsets
        states = np.repeat(start[None], k + 1, axis=0)
        offsets = np.zeros((k + 1, model.nu))
        costs = np.zeros(k + 1)
        history: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        per_second = round(1.0 / model.opt.timestep)
        with mujoco.rollout.Rollout(nthread=s.threads) as runner:
            for begin in range(0, last, self.steps):
                length = min(self.steps, last - begin)
                parents = np.append(np.repeat(np.arange(k), children), k)
                new = s.decay * offsets[parents]
                noise = self.rng.standard_normal((len(parents), model.nu)) * self.noise
                noise[::children] = 0.0  # each survivor's first child, and the nominal
                new[:-1] += noise[:-1]
                new[-1] = 0.0
                ramp = (np.arange(1, length + 1) / length)[None, :, None]
                old = offsets[parents][:, None]
                plans = np.repeat(self.nominal[None, begin : begin + length], k + 1, axis=0)
                for row in range(k if self.lead is not None else 0):
                    if row >= s.leaders:  # the cheapest survivor's lead serves the rest
                        plans[row] = plans[0]
                    elif np.isfinite(costs[row]):
                        plans[row] = self.lead(states[row], begin, length)
                controls = plans[parents] + old + (new[:, None] - old) * ramp
                out_states, out_sensors = runner.rollout(
                    [model], self.datas, states[parents], controls, skip_checks=False
                )
                with np.errstate(over="ignore", invalid="ignore"):
                    cost = costs[parents] + self.window_cost(begin, out_states, out_sensors)
                order = np.argsort(cost[:-1], kind="stable")[:k]
                chosen = np.append(order, len(parents) - 1)
                history.append((parents[chosen], controls[chosen], out_states[chosen]))
                states = out_states[chosen, -1]
                offsets, costs = new[chosen], cost[chosen]
                if progress is not None and (begin + length) // per_second > begin // per_second:
                    progress((begin + length) * model.opt.timestep)
        return self._backtrack(history, start, costs)

    def _backtrack(self, history, start: np.ndarray, costs: np.ndarray) -> BeamPlan:
        """The cheapest final history, followed back through its windows' parents."""
        best = int(np.argmin(costs))
        row, controls, states = best, [], []
        for parents, window_controls, window_states in reversed(history):
            controls.append(window_controls[row])
            states.append(window_states[row])
            row = int(parents[row])
        controls.reverse()
        states.reverse()
        return BeamPlan(np.concatenate(controls), np.concatenate([start[None]] + states),
                        float(costs[best]), float(costs[-1]), best == len(costs) - 1)  # fmt: skip

"""Time-varying LQR: tracking without external force, as feedback around an assisted run.

The greedy controller (:mod:`.controller`) with its residual assist tracks a clip closely
with a small root wrench (a few % of body weight on a consistent reference). Its run is an
exact trajectory of the body *plus* that wrench. Taking the wrench away, the body needs
slightly different motor commands and, above all, feedback that keeps its balance; a
linear-quadratic regulator around the run gives both in one backward pass (the
Gauss-Newton step of iLQR / DDP: Li & Todorov, "Iterative linear quadratic regulator
design for nonlinear biological movement systems", ICINCO 2004; Tassa, Erez & Todorov,
"Synthesis and stabilization of complex behaviors through online trajectory
optimization", IROS 2012):

1. **Nominal.** The recorded run: states ``x_t = (qpos, qvel)``, motor controls ``u_t``
   and the residual applied ``r_t`` (:class:`Nominal`).
2. **Linearization** of the plant without residual along it (:func:`linearize`):
   ``δx_{t+1} = A_t·δx_t + B_t·δu_t + d_t``, with ``A_t, B_t`` from
   ``mujoco.mjd_transitionFD`` at ``(x_t, u_t, r_t)`` (forward differences, tangent-space
   states: ``δq`` by ``mj_differentiatePos``, 2·nv rows) and the defect
   ``d_t = step(x_t, u_t, r = 0) ⊖ x_{t+1}``, what removing the residual changes in one
   step. ``A_t, B_t`` are computed every :data:`LINEARIZATION_STRIDE` steps and
   interpolated linearly in between (the defects are every step's own): the walks'
   errors change by 2 % at a stride of 2, where a stride of 4 leaves one walk 5 times as
   far from its reference. Steps are linearized in parallel threads (MuJoCo releases the
   GIL), a block at a time, the next one while the Riccati recursion of the last runs, so
   no more than two blocks of ``A_t`` are ever held.
3. **Riccati recursion** (:func:`riccati_step`), backwards over the clip, of the cost
   ``Σ δxᵀ·Q·δx + δuᵀ·R·δu``: ``Q`` diagonal, per unit² of root translation (m), root
   rotation (rad), hinge angle (rad) and generalized velocity; ``R`` per unit² of motor
   control (a fraction of the motor's strength); the coupled slides, which follow the
   hinges through their equality constraints, cost nothing. It gives the feedback gains
   ``K_t`` and the feed-forward change ``k_t`` (which cancels the defects) of
   ``δu_t = k_t + K_t·δx_t``.
4. **Closed loop** (:class:`LqrPolicy`): at the simulated state ``x``,
   ``u = clip(u_t + k_t + K_t·(x ⊖ x_t), ctrlrange)``, no residual.

How much feedback keeps the body up depends on the clip: stronger feedback pushes the body
further from the run it was linearized along, into contacts that run never made, and on a
marginal clip one set of weights holds where its neighbours fall.
The tracker therefore tries the regulators of a few sets of weights (:data:`DEFAULT_WEIGHTS`)
in turn, one linearization each, until one holds the body up (:class:`LqrSettings`;
:class:`LqrPolicy` is the regulator of one set).
:func:`lqr_gains` can also compute several regulators from one linearization, which
trades memory (one set of gains per regulator) for time.

The gains are stored in float32 (nu × 2·nv = 43 × 138 per step: 1.2 MB per 0.1 s of clip
at 2 ms).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from skel2mjcf.tracking.layout import ModelLayout

#: Linearizations per thread in one block of the backward pass.
BLOCK_STEPS = 32
#: Memory (bytes) for the ``A`` and ``B`` that a :class:`RunLinearizer` computes while the
#: run is recorded: they are held until the backward pass reaches them (the run's first
#: steps, the last it reaches). 256 MiB is about 1,300 steps of the 69-DOF body.
WATCH_BYTES = 256 * 2**20
#: Steps from one linearization to the next.
LINEARIZATION_STRIDE = 2


@dataclass(frozen=True)
class LqrWeights:
    """Cost weights of one regulator (module docstring, item 3), per unit² of the state
    error and of the control change: ``root_position`` (1/m²), ``root_rotation``
    (1/rad²), ``hinge`` (1/rad²), ``velocity`` (1/(m/s)² and 1/(rad/s)²) and ``control``
    (per unit² of ctrl, a fraction of each motor's strength)."""

    root_position: float = 1e4
    root_rotation: float = 1e3
    hinge: float = 1e2
    velocity: float = 0.1
    control: float = 10.0

    def __post_init__(self) -> None:
        if min(self.root_position, self.root_rotation, self.hinge, self.velocity) < 0:
            raise ValueError(f"LQR state weights must be >= 0: {self}")
        if not self.control > 0:
            raise ValueError(f"LQR control weight must be > 0: {self}")

    def state_weights(self, layout: ModelLayout) -> np.ndarray:
        """The diagonal of ``Q`` (2·nv,): position errors (tangent space), then velocity
        errors."""
        weights = np.zeros(2 * layout.nv)
        weights[layout.root_dofs[:3]] = self.root_position
        weights[layout.root_dofs[3:]] = self.root_rotation
        weights[layout.actuator_dofs] = self.hinge
        weights[layout.nv :] = self.velocity
        return weights

    def report(self) -> dict:
        """The weights as ``report.json`` shows them."""
        names = ("root_position", "root_rotation", "hinge", "velocity", "control")
        return {name: getattr(self, name) for name in names}


#: The regulators tried in turn: gentle feedback first (it holds the walks), then its
#: neighbours (a marginal walk holds with one of them), then the gentlest, which a run
#: needs (Hamner's running trial, with the legs 1.5 times as strong).
DEFAULT_WEIGHTS = (
    LqrWeights(),
    LqrWeights(velocity=0.03, control=30.0),
    LqrWeights(velocity=0.3, control=30.0),
    LqrWeights(control=100.0),
    LqrWeights(root_rotation=3e3, hinge=300.0, velocity=0.01, control=200.0),
)


@dataclass(frozen=True)
class LqrSettings:
    """The regulators' cost ``weights``, in the order the tracker tries them (the next when
    the body falls with the one before); ``epsilon`` the finite difference step of the
    linearization; ``threads`` that linearize in parallel; ``stride`` the steps from one
    linearization to the next (``A`` and ``B`` are interpolated in between, the defects
    are every step's own)."""

    weights: tuple[LqrWeights, ...] = DEFAULT_WEIGHTS
    epsilon: float = 1e-6
    threads: int = 2
    stride: int = LINEARIZATION_STRIDE

    def __post_init__(self) -> None:
        if not self.weights:
            raise ValueError("LQR settings need at least one set of weights")
        if not self.epsilon > 0:
            raise ValueError(f"LQR epsilon must be > 0, got {self.epsilon}")
        if self.threads < 1:
            raise ValueError(f"LQR threads must be >= 1, got {self.threads}")
        if self.stride < 1:
            raise ValueError(f"LQR stride must be >= 1, got {self.stride}")

    def report(self) -> dict:
        """The settings as ``report.json`` shows them."""
        return {"time-varying LQR around the residual-assisted run": {
            "weights_in_the_order_tried": [w.report() for w in self.weights],
            "finite_difference_step": self.epsilon,
            "steps_between_linearizations": self.stride,
        }}  # fmt: skip


@dataclass(frozen=True)
class Nominal:
    """The run to stabilize, one row per step: ``qpos`` (T, nq), ``qvel`` (T, nv) the state
    before each step, ``ctrl`` (T, nu) the motor controls and ``applied`` (T, nv) the
    generalized force applied besides them (the residual on the root DOFs), both of each
    step (the last row's are not used)."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    applied: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.qpos.shape[0])

    @classmethod
    def from_run(cls, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray,
                 root_wrench: np.ndarray, layout: ModelLayout) -> Nominal:  # fmt: skip
        """The nominal of a run whose only force besides the motors was a root wrench
        (T, 6) on the free joint's DOFs (world force N, local torque N·m)."""
        applied = np.zeros((len(qpos), layout.nv))
        applied[:, layout.root_dofs] = root_wrench
        return cls(qpos, qvel, ctrl, applied)


def state_difference(
    model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, qpos0: np.ndarray,
    qvel0: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """``(qpos, qvel) ⊖ (qpos0, qvel0)`` (2·nv,): the tangent-space state error of
    ``mjd_transitionFD`` (``mj_differentiatePos`` over 1 s, then the velocity change)."""
    out = np.empty(2 * model.nv)
    mujoco.mj_differentiatePos(model, out[: model.nv], 1.0, qpos0, qpos)
    out[model.nv :] = qvel - qvel0
    return out


def _warm_started(model: mujoco.MjModel, nominal: Nominal, step: int, data: mujoco.MjData) -> None:
    """Puts step ``step`` of ``nominal`` into ``data`` (state, controls, applied force), its
    constraint solver warm-started at the step's own solution, so that what is computed
    from it does not depend on what ``data`` held before."""
    data.qpos[:], data.qvel[:] = nominal.qpos[step], nominal.qvel[step]
    data.ctrl[:], data.qfrc_applied[:] = nominal.ctrl[step], nominal.applied[step]
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
    data.qacc_warmstart[:] = data.qacc


def transition_jacobians(
    model: mujoco.MjModel, nominal: Nominal, step: int, data: mujoco.MjData, epsilon: float
) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (2nv, 2nv) and ``B`` (2nv, nu) of step ``step`` of ``nominal`` (module
    docstring, item 2), using ``data`` as scratch."""
    n = 2 * model.nv
    a, b = np.zeros((n, n)), np.zeros((n, model.nu))
    _warm_started(model, nominal, step, data)
    mujoco.mjd_transitionFD(model, data, epsilon, False, a, b, None, None)
    return a, b


def step_defect(
    model: mujoco.MjModel, nominal: Nominal, step: int, data: mujoco.MjData
) -> np.ndarray:
    """The defect ``d`` (2nv,) of step ``step`` of ``nominal``: where the step ends without
    the applied force, minus the nominal's next state (module docstring, item 2)."""
    _warm_started(model, nominal, step, data)
    data.qfrc_applied[:] = 0.0
    mujoco.mj_step(model, data)
    return state_difference(model, data.qpos, data.qvel, nominal.qpos[step + 1],
                            nominal.qvel[step + 1])  # fmt: skip


def linearize(
    model: mujoco.MjModel, nominal: Nominal, step: int, data: mujoco.MjData, epsilon: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A`` (2nv, 2nv), ``B`` (2nv, nu) and the defect ``d`` (2nv,) of step ``step`` of
    ``nominal`` (module docstring, item 2), using ``data`` as scratch."""
    a, b = transition_jacobians(model, nominal, step, data, epsilon)
    return a, b, step_defect(model, nominal, step, data)


def riccati_step(
    a: np.ndarray,
    b: np.ndarray,
    defect: np.ndarray,
    state_weights: np.ndarray,
    control_weight: float,
    value: tuple[np.ndarray, np.ndarray],
    gradients: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """One backward step of the affine LQR: from the cost-to-go ``½δxᵀPδx + pᵀδx`` of the
    next step (``value`` = (P, p)) to the gains ``K`` (nu, 2nv), ``k`` (nu,) of this step
    and this step's cost-to-go (Q = diag(``state_weights``), R = ``control_weight``·I).
    ``gradients``: the stage cost's linear terms in δx (2nv,) and δu (nu,), for a cost
    measured from a target other than the nominal (an iLQR step); None: zero."""
    state_gradient, control_gradient = gradients if gradients is not None else (0.0, 0.0)
    p_matrix, p_vector = value
    pb = p_matrix @ b
    pa = p_matrix @ a  # Aᵀ(PA) is the step's largest product: PA once, no transposed copy
    control_hessian = b.T @ pb + control_weight * np.eye(b.shape[1])
    cross = b.T @ pa
    ahead = p_matrix @ defect + p_vector
    solved = np.linalg.solve(
        control_hessian, np.column_stack([cross, b.T @ ahead + control_gradient])
    )
    gain, feedforward = -solved[:, :-1], -solved[:, -1]
    p_next = a.T @ pa + cross.T @ gain
    p_next[np.diag_indices_from(p_next)] += state_weights
    p_vector = a.T @ ahead + cross.T @ feedforward + state_gradient
    return gain, feedforward, (0.5 * (p_next + p_next.T), p_vector)


def linearization_grid(steps: int, stride: int) -> np.ndarray:
    """The steps (of ``steps``) linearized with ``stride`` steps between them: every
    ``stride``-th from the first, and the last."""
    return np.union1d(np.arange(0, steps, stride), [steps - 1])


def lqr_gains(
    model: mujoco.MjModel,
    layout: ModelLayout,
    nominal: Nominal,
    settings: LqrSettings,
    progress: Callable[[int], None] | None = None,
    known: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
    target: Nominal | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each set of weights of ``settings`` (in order), the feedback gains ``K``
    (T-1, nu, 2nv) float32 and feed-forward changes ``k`` (T-1, nu) of every step of
    ``nominal`` (module docstring, items 2-3); ``progress`` gets the number of steps done
    after each block. ``A`` and ``B`` are computed on :func:`linearization_grid` (every
    ``settings.stride`` steps) and interpolated linearly in between; each step's defect is
    its own. Each block of steps is shared out over ``settings.threads`` threads (MuJoCo
    releases the GIL), Jacobians and defects alike, the next block while this one's
    Riccati steps run, so two blocks' Jacobians are held at most. ``known``: ``A`` and ``B``
    of grid steps computed before (:class:`RunLinearizer`), not computed again.
    ``target``: a run of the same steps that the cost is measured from, when it is not
    ``nominal`` itself (an iLQR step: the stage costs gain the linear terms of
    :func:`riccati_step`)."""
    known = known or {}
    steps = nominal.n_steps - 1
    out = [(np.zeros((steps, model.nu, 2 * model.nv), dtype=np.float32),
            np.zeros((steps, model.nu))) for _ in settings.weights]  # fmt: skip
    weights = [w.state_weights(layout) for w in settings.weights]
    offsets = None if target is None else target_offsets(model, nominal, target)
    values = [(np.diag(w), np.zeros(2 * model.nv) if offsets is None else w * offsets[0][-1])
              for w in weights]  # fmt: skip
    threads = settings.threads
    datas = [mujoco.MjData(model) for _ in range(threads)]
    grid = linearization_grid(steps, settings.stride)
    block = BLOCK_STEPS * threads * settings.stride
    blocks = [(max(0, end - block), end) for end in range(steps, 0, -block)]
    # each block interpolates between the grid steps from lows[k] to highs[k]; each grid
    # step is linearized in the first block (from the end) that needs it
    lows = [int(grid[np.searchsorted(grid, start, side="right") - 1]) for start, _ in blocks]
    highs = [int(grid[np.searchsorted(grid, end - 1)]) for _, end in blocks]
    owned = [grid[(grid >= low) & (grid <= high) & (grid < (lows[k - 1] if k else steps))]
             for k, (low, high) in enumerate(zip(lows, highs, strict=True))]  # fmt: skip

    def work(tasks: list[tuple[str, int]], data: mujoco.MjData) -> list:
        return [transition_jacobians(model, nominal, i, data, settings.epsilon)
                if kind == "jacobians" else step_defect(model, nominal, i, data)
                for kind, i in tasks]  # fmt: skip

    def submit(k: int) -> list[tuple[list[tuple[str, int]], Future]]:
        """Block ``k``'s Jacobians and defects, shared out over the threads."""
        start, end = blocks[k]
        tasks = [("jacobians", int(g)) for g in owned[k] if int(g) not in known]
        tasks += [("defect", i) for i in range(start, end)]
        shares = [tasks[t::threads] for t in range(threads)]
        return [
            (share, pool.submit(work, share, data))
            for share, data in zip(shares, datas, strict=True)
        ]

    jacobians: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    with ThreadPoolExecutor(threads) as pool:
        pending = submit(0)
        for k, (start, end) in enumerate(blocks):
            done = {task: result for share, future in pending
                    for task, result in zip(share, future.result(), strict=True)}  # fmt: skip
            # the next block is linearized while this one's Riccati steps run
            pending = submit(k + 1) if k + 1 < len(blocks) else []
            jacobians.update({g: known[g] if g in known else done[("jacobians", g)]
                              for g in map(int, owned[k])})  # fmt: skip
            for i in range(end - 1, start - 1, -1):
                a, b = _interpolated(jacobians, grid, i)
                defect = done[("defect", i)]
                for j, cost in enumerate(settings.weights):
                    gradients = None if offsets is None else (
                        weights[j] * offsets[0][i], cost.control * offsets[1][i])  # fmt: skip
                    gain, out[j][1][i], values[j] = riccati_step(
                        a, b, defect, weights[j], cost.control, values[j], gradients)  # fmt: skip
                    out[j][0][i] = gain
            needed = highs[k + 1] if k + 1 < len(blocks) else -1
            for g in [g for g in jacobians if g > needed]:
                del jacobians[g]
            if progress is not None:
                progress(steps - start)
    return out


def target_offsets(
    model: mujoco.MjModel, nominal: Nominal, target: Nominal
) -> tuple[np.ndarray, np.ndarray]:
    """How far each step of ``nominal`` is from ``target`` (same length): the state
    ``x ⊖ x_target`` (T, 2nv), tangent space, and the controls (T, nu)."""
    states = np.array([state_difference(model, nominal.qpos[i], nominal.qvel[i],
                                        target.qpos[i], target.qvel[i])
                       for i in range(nominal.n_steps)])  # fmt: skip
    return states, nominal.ctrl - target.ctrl


def _interpolated(
    jacobians: dict[int, tuple[np.ndarray, np.ndarray]], grid: np.ndarray, step: int
) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``B`` at ``step``, linearly interpolated between the grid steps around it
    (``jacobians``: those grid steps' ``A`` and ``B``)."""
    index = np.searchsorted(grid, step)
    if grid[index] == step:
        return jacobians[int(step)]
    before, after = int(grid[index - 1]), int(grid[index])
    weight = (step - before) / (after - before)
    (a0, b0), (a1, b1) = jacobians[before], jacobians[after]
    return a0 + weight * (a1 - a0), b0 + weight * (b1 - b0)


class LqrPolicy:
    """The closed-loop motor controls around ``nominal`` (module docstring, item 4) of the
    regulator of the first of ``settings.weights``; ``target``: the run its cost is
    measured from when that is not ``nominal`` (:func:`lqr_gains`)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        layout: ModelLayout,
        nominal: Nominal,
        settings: LqrSettings,
        progress: Callable[[int], None] | None = None,
        known: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
        target: Nominal | None = None,
    ) -> None:
        self.model, self.nominal = model, nominal
        first = replace(settings, weights=settings.weights[:1])
        self.gains, self.feedforward = lqr_gains(model, layout, nominal, first, progress,
                                                 known, target)[0]  # fmt: skip

    @property
    def n_steps(self) -> int:
        """Steps with a control (the nominal's steps less its last state)."""
        return self.nominal.n_steps - 1

    def __call__(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """Motor controls (nu,) asked at the state of ``data`` for step ``step`` <
        :attr:`n_steps`, before the motors' ``ctrlrange`` (the caller clips them)."""
        nominal = self.nominal
        error = state_difference(self.model, data.qpos, data.qvel, nominal.qpos[step],
                                 nominal.qvel[step])  # fmt: skip
        return nominal.ctrl[step] + self.feedforward[step] + self.gains[step] @ error


class RunLinearizer:
    """Linearizes the steps of a run while it is being recorded, on a thread of its own:
    while the single-threaded residual-assisted run is simulated, the second core would
    otherwise idle, and the ``A`` and ``B`` of a step depend on that step alone (its state,
    controls and applied force; :func:`transition_jacobians` warm-starts from the step
    itself). Call it at every step of the run, after the step's controls and applied force
    are set and before the physics step; :meth:`jacobians` then gives what it computed.
    Every ``settings.stride``-th step is linearized (the steps that
    :func:`linearization_grid` holds whatever the run's length), up to :data:`WATCH_BYTES`
    of Jacobians."""

    def __init__(self, model: mujoco.MjModel, settings: LqrSettings) -> None:
        self.model, self.settings = model, settings
        self._data = mujoco.MjData(model)
        self._room = WATCH_BYTES // (8 * 2 * model.nv * (2 * model.nv + model.nu))
        self._pool = ThreadPoolExecutor(1)
        #: step -> (its row of the run, the Future of its A and B)
        self._steps: dict[int, tuple[Nominal, Future]] = {}

    def __call__(self, step: int, data: mujoco.MjData) -> None:
        """Records step ``step`` of the run from ``data`` and queues its linearization."""
        if step % self.settings.stride or len(self._steps) >= self._room:
            return
        row = Nominal(data.qpos[None].copy(), data.qvel[None].copy(), data.ctrl[None].copy(),
                      data.qfrc_applied[None].copy())  # fmt: skip
        future = self._pool.submit(transition_jacobians, self.model, row, 0, self._data,
                                   self.settings.epsilon)  # fmt: skip
        self._steps[step] = (row, future)

    def jacobians(self, nominal: Nominal) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """``A`` and ``B`` of the recorded steps that are ``nominal``'s own (same state,
        controls and applied force), of those linearized or begun by now: the rest is
        dropped, to be linearized with all the threads of :func:`lqr_gains`. Call once,
        when the run is over."""
        for _, future in self._steps.values():
            future.cancel()
        self._pool.shutdown(wait=True)
        out = {}
        for step, (row, future) in self._steps.items():
            if future.cancelled() or step >= nominal.n_steps - 1:
                continue
            if all(np.array_equal(getattr(row, name)[0], getattr(nominal, name)[step])
                   for name in ("qpos", "qvel", "ctrl", "applied")):  # fmt: skip
                out[step] = future.result()
        return out

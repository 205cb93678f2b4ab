"""A tracked run as feedback at a coarser control rate: held controls, their LQR gains.

The tracker (:func:`skel2mjcf.tracking.track`) drives the motors every physics step. A
dm_control agent acts once per control step and its action is held for the
``n_substeps`` physics steps in between (zero-order hold). To act like the tracker at that
rate, the tracker's run is turned into a control-rate plan:

1. **Nominal** (:func:`held_nominal`): the run's state at every control step's start
   ``x_k = (qpos, qvel)`` and, as the held control ``u_k``, the mean of the run's motor
   controls over that control step.
2. **Linearization** (:class:`HeldStepLinearizer`) of one control step of the physics
   ``x_{k+1} = F(x_k, u_k)`` (``n_substeps`` ``mj_step``s with ``u_k`` held): ``A_k, B_k``
   by forward finite differences of batched rollouts (``mujoco.rollout``, in C threads;
   tangent-space states, ``δq`` by ``mj_differentiatePos``, 2·nv rows) and the defect
   ``d_k = F(x_k, u_k) ⊖ x_{k+1}``: what holding the control and this model's physics
   (which may differ from the tracker's scene) change over the step.
3. **Riccati recursion** (:func:`held_gains`) of the affine LQR with cost
   ``Σ δxᵀ·Q·δx + δuᵀ·R·δu`` (Q diagonal, R = ``control``·I): gains ``K_k`` and
   feed-forward changes ``k_k`` (which cancel the defects) of ``δu_k = k_k + K_k·δx_k``.
   Both costs sum over control steps instead of physics steps: their ratio, which sets
   the gains, is the tracker's. With a ``target`` run the cost is that of the distance
   from the target, ``(x ⊖ x̂_k)ᵀ·Q·(x ⊖ x̂_k) + (u - û_k)ᵀ·R·(u - û_k)``, expanded around the
   nominal (linear terms ``Q·(x_k ⊖ x̂_k)``, ``R·(u_k - û_k)``): ``k_k`` then also pulls the
   nominal towards the target (the Gauss-Newton step of iLQR).
4. **Closed loop** (:func:`closed_loop`): ``u = clip(u_k + α·k_k + K_k·(x ⊖ x_k),
   ctrlrange)`` once per control step (α = 1 but in a damped iLQR step). Its own run, from
   an episode's start state, is a trajectory of the held-control physics itself (no
   defects): linearized again (items 2-3, the tracker's run as the target) it gives a
   regulator that holds far more robustly under action noise than the first
   (docs/dm_control.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from skel2mjcf.tracking.lqr import riccati_step, state_difference

#: Forward finite-difference step of the linearization (tangent-space state and control).
EPSILON = 1e-6
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class HeldNominal:
    """The control-rate plan of a run (module docstring, item 1): ``qpos`` (K, nq) and
    ``qvel`` (K, nv) at the start of each control step, ``ctrl`` (K, nu) the control held
    over it (the last row's is not used)."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.qpos.shape[0])


def held_nominal(
    qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, n_substeps: int
) -> HeldNominal:
    """The control-rate nominal of a run recorded every physics step (``qpos`` (T, nq),
    ``qvel`` (T, nv), ``ctrl`` (T, nu)) for control steps of ``n_substeps`` physics steps."""
    if n_substeps < 1:
        raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
    starts = np.arange(0, len(qpos), n_substeps)
    held = np.stack([ctrl[s : s + n_substeps].mean(axis=0) for s in starts])
    return HeldNominal(qpos[starts].copy(), qvel[starts].copy(), held)


class HeldStepLinearizer:
    """Linearizes one control step of ``model`` (``n_substeps`` physics steps with the
    control held) by batched rollouts in ``threads`` C threads (module docstring, item 2)."""

    def __init__(self, model: mujoco.MjModel, n_substeps: int, threads: int = 2) -> None:
        self.model, self.n_substeps = model, int(n_substeps)
        self._datas = [mujoco.MjData(model) for _ in range(max(1, threads))]
        self._scratch = mujoco.MjData(model)
        self._state_size = mujoco.mj_stateSize(model, _STATE)

    def _states(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Initial states (1 + 2nv, nstate): the base, then each tangent position and each
        velocity direction moved by :data:`EPSILON`; and the warm start (nv,) at the base."""
        model, data, nv = self.model, self._scratch, self.model.nv
        states = np.empty((1 + 2 * nv, self._state_size))
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(model, data)
        warmstart = data.qacc.copy()
        mujoco.mj_getState(model, data, states[0], _STATE)
        step = np.zeros(nv)
        for i in range(nv):
            step[:] = 0.0
            step[i] = EPSILON
            data.qpos[:] = qpos
            mujoco.mj_integratePos(model, data.qpos, step, 1.0)
            mujoco.mj_getState(model, data, states[1 + i], _STATE)
        data.qpos[:] = qpos
        for i in range(nv):
            data.qvel[:] = qvel
            data.qvel[i] += EPSILON
            mujoco.mj_getState(model, data, states[1 + nv + i], _STATE)
        return states, warmstart

    def __call__(
        self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A`` (2nv, 2nv), ``B`` (2nv, nu) of the control step from ``(qpos, qvel)`` with
        ``ctrl`` held, and the state it reaches (``qpos`` (nq,), ``qvel`` (nv,))."""
        model, nv, nu = self.model, self.model.nv, self.model.nu
        states, warmstart = self._states(qpos, qvel)
        # rows: the base, the 2nv state directions (base control), the nu control directions
        initial = np.concatenate([states, np.repeat(states[:1], nu, axis=0)])
        controls = np.repeat(ctrl[None, None, :], len(initial), axis=0)
        controls[1 + 2 * nv :, 0, :] += EPSILON * np.eye(nu)
        controls = np.repeat(controls, self.n_substeps, axis=1)
        final, _ = rollout.rollout(model, self._datas, initial, controls,
                                   control_spec=mujoco.mjtState.mjSTATE_CTRL,
                                   initial_warmstart=warmstart[None, :])  # fmt: skip
        data = self._scratch
        ends = np.empty((len(initial), 2 * nv))
        mujoco.mj_setState(model, data, final[0, -1], _STATE)
        base_qpos, base_qvel = data.qpos.copy(), data.qvel.copy()
        for row in range(len(initial)):
            mujoco.mj_setState(model, data, final[row, -1], _STATE)
            ends[row] = state_difference(model, data.qpos, data.qvel, base_qpos, base_qvel)
        jacobian = ends[1:].T / EPSILON
        return jacobian[:, : 2 * nv], jacobian[:, 2 * nv :], base_qpos, base_qvel


def held_gains(
    linearizer: HeldStepLinearizer,
    nominal: HeldNominal,
    state_weights: np.ndarray,
    control_weight: float,
    progress: Callable[[int, int], None] | None = None,
    target: HeldNominal | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Gains ``K`` (K-1, nu, 2nv) float32 and feed-forward changes ``k`` (K-1, nu) of every
    control step of ``nominal`` (module docstring, items 2-3), with ``Q`` =
    diag(``state_weights``) (2nv,) and ``R`` = ``control_weight``·I, the cost that of the
    distance from ``target`` (a run of as many steps; None: from ``nominal``);
    ``progress(done, total)`` after each step linearized."""
    model = linearizer.model
    steps = nominal.n_steps - 1

    def gradients(k: int) -> tuple[np.ndarray, np.ndarray] | None:
        if target is None:
            return None
        gap = state_difference(model, nominal.qpos[k], nominal.qvel[k], target.qpos[k],
                               target.qvel[k])  # fmt: skip
        return state_weights * gap, control_weight * (nominal.ctrl[k] - target.ctrl[k])

    gains = np.zeros((steps, model.nu, 2 * model.nv), dtype=np.float32)
    feedforward = np.zeros((steps, model.nu))
    last = gradients(steps)
    value = (np.diag(state_weights), np.zeros(2 * model.nv) if last is None else last[0])
    for k in range(steps - 1, -1, -1):
        a, b, qpos, qvel = linearizer(nominal.qpos[k], nominal.qvel[k], nominal.ctrl[k])
        defect = state_difference(model, qpos, qvel, nominal.qpos[k + 1], nominal.qvel[k + 1])
        gain, feedforward[k], value = riccati_step(a, b, defect, state_weights, control_weight,
                                                   value, gradients(k))  # fmt: skip
        gains[k] = gain
        if progress is not None:
            progress(steps - k, steps)
    return gains, feedforward


def closed_loop(
    model: mujoco.MjModel,
    nominal: HeldNominal,
    gains: np.ndarray,
    feedforward: np.ndarray,
    start: tuple[np.ndarray, np.ndarray],
    n_substeps: int,
    step: float = 1.0,
) -> HeldNominal:
    """The run of the regulator (``gains``, ``step`` × ``feedforward`` around ``nominal``)
    from the state ``start`` (qpos, qvel) for every control step of ``nominal``, the
    controls held ``n_substeps`` physics steps and clipped to the motors' ``ctrlrange``
    (module docstring, item 4): its states and controls as a nominal."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = start
    mujoco.mj_forward(model, data)
    low, high = model.actuator_ctrlrange.T
    qpos, qvel = [data.qpos.copy()], [data.qvel.copy()]
    ctrl = []
    for k in range(nominal.n_steps - 1):
        error = state_difference(model, data.qpos, data.qvel, nominal.qpos[k], nominal.qvel[k])
        asked = nominal.ctrl[k] + step * feedforward[k] + gains[k] @ error
        data.ctrl[:] = np.clip(asked, low, high)
        ctrl.append(data.ctrl.copy())
        mujoco.mj_step(model, data, n_substeps)
        qpos.append(data.qpos.copy())
        qvel.append(data.qvel.copy())
    ctrl.append(ctrl[-1] if ctrl else nominal.ctrl[-1])
    return HeldNominal(np.array(qpos), np.array(qvel), np.array(ctrl))

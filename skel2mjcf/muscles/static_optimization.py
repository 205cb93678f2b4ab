"""Static optimisation: muscle activations that reproduce a motion's joint torques.

Per frame, the generalized force of the muscles on the hinge DOFs they cross is affine in
their activations ``a`` (0..1): ``τ_muscles = A·a + p``, with ``A[d, m] = r_md · G_m``
(``r`` the moment arm through the couplings, :func:`~skel2mjcf.muscles.sampling.coupled_jacobian`;
``G_m`` MuJoCo's active force ``-F·FL(L)·FV(V)`` at the frame's fibre length and velocity)
and ``p`` the muscles' passive force ``Σ r_md · FP_m(L)``. Each crossed DOF also has a
reserve, an ideal torque ``ρ_d`` (N·m) that covers what the muscles cannot make. The
activations solve

    min  Σ_m a_m² + w · Σ_d ρ_d²     subject to   A·a + p + ρ = τ,   0 ≤ a ≤ 1

(``w`` per (N·m)², :data:`RESERVE_WEIGHT`: 1 N·m of reserve costs as much as one muscle
fully active, the convention of OpenSim's reserve actuators of 1 N·m optimal force).
Eliminating ``ρ = τ - p - A·a`` leaves a bounded linear least-squares problem per frame
(``scipy.optimize.lsq_linear``); the matrices of all frames are built at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import lsq_linear

from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.motion.replay import differentiate
from skel2mjcf.muscles.sampling import coupled_jacobian, coupling_folds, tendon_jacobian

RESERVE_WEIGHT = 1.0  # per (N·m)²


@dataclass(frozen=True)
class MuscleMoments:
    """The muscles' joint torques per frame on the DOFs ``dofs`` (SKEL names):
    ``active`` (T, D, M) N·m per unit activation, ``passive`` (T, D) N·m."""

    muscles: tuple[str, ...]
    dofs: tuple[str, ...]
    active: np.ndarray
    passive: np.ndarray

    def torques(self, activations: np.ndarray) -> np.ndarray:
        """Joint torques (T, D) N·m of the muscles at ``activations`` (T, M)."""
        return np.einsum("tdm,tm->td", self.active, activations) + self.passive


@dataclass(frozen=True)
class Activations:
    """Static optimisation's answer: ``activations`` (T, M) in [0, 1] and the reserve
    torques (T, D) N·m, columns as in its :class:`MuscleMoments`."""

    activations: np.ndarray
    reserves: np.ndarray


def muscle_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """The model's muscle actuators (tendon-driven, muscle dynamics), in actuator order."""
    return tuple(
        model.actuator(i).name
        for i in range(model.nu)
        if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_TENDON
        and model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE
    )


def muscle_moments(
    model: mujoco.MjModel,
    mapping: PoseMapping,
    poses: np.ndarray,
    dt: float,
    dofs: tuple[str, ...],
) -> MuscleMoments:
    """The muscles' torque model (see module doc) on the hinge DOFs ``dofs`` over the SKEL
    motion ``poses`` (T, 46) rad sampled every ``dt`` s (velocities by differences)."""
    names = muscle_names(model)
    actuators = np.array([model.actuator(n).id for n in names], dtype=int)
    tendons = model.actuator_trnid[actuators, 0]
    columns = np.array([model.joint(d).dofadr[0] for d in dofs], dtype=int)
    qpos = mapping.qpos_from_skel(poses)
    qvel, _ = differentiate(model, qpos, 1.0 / dt)
    slides, folds = coupling_folds(model, mapping, poses)
    data = mujoco.MjData(model)
    act = model.actuator_actadr[actuators]
    active = np.empty((len(poses), len(dofs), len(names)))
    passive = np.empty((len(poses), len(dofs)))
    for t in range(len(poses)):
        data.qpos[:], data.qvel[:] = qpos[t], qvel[t]
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_fwdVelocity(model, data)
        data.act[act] = 1.0
        mujoco.mj_fwdActuation(model, data)
        full = data.actuator_force[actuators].copy()
        data.act[act] = 0.0
        mujoco.mj_fwdActuation(model, data)
        bias = data.actuator_force[actuators]
        arm = coupled_jacobian(tendon_jacobian(model, data), slides, folds[t])
        arm = arm[np.ix_(tendons, columns)]  # (M, D): generalized force per N of tension
        active[t] = (arm * (full - bias)[:, None]).T
        passive[t] = arm.T @ bias
    return MuscleMoments(names, tuple(dofs), active, passive)


def static_optimization(
    moments: MuscleMoments, torques: np.ndarray, reserve_weight: float = RESERVE_WEIGHT
) -> Activations:
    """Activations reproducing the joint torques ``torques`` (T, D) N·m on
    ``moments.dofs`` (see module doc)."""
    torques = np.asarray(torques, dtype=float)
    if torques.shape != moments.passive.shape:
        raise ValueError(f"torques {torques.shape}: expected {moments.passive.shape}")
    n_frames, _, n_muscles = moments.active.shape
    root = np.sqrt(reserve_weight)
    # rows: √w·(A·a - (τ - p)) (the reserves), then a itself (the activations' cost)
    lhs = np.concatenate([root * moments.active, np.broadcast_to(
        np.eye(n_muscles), (n_frames, n_muscles, n_muscles))], axis=1)  # fmt: skip
    rhs = np.concatenate([root * (torques - moments.passive), np.zeros((n_frames, n_muscles))],
                         axis=1)  # fmt: skip
    activations = np.empty((n_frames, n_muscles))
    for t in range(n_frames):
        activations[t] = lsq_linear(lhs[t], rhs[t], bounds=(0.0, 1.0), method="bvls").x
    return Activations(activations, torques - moments.torques(activations))

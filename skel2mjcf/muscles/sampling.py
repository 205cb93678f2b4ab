"""Tendon lengths over a body's joint ranges: each muscle's lengthrange, and the DOFs it crosses.

MuJoCo can compute a muscle's lengthrange itself (``mj_setLengthRange`` simulates each
actuator pulling one way, then the other), which costs seconds per muscle. Here the
tendon lengths are evaluated kinematically at :data:`SAMPLES` SKEL poses in which every
non-pelvis DOF is, with equal odds, at its lower limit, its upper limit or uniform in its
range (seeded, so a body's model is reproducible), plus the rest pose and SKEL's neutral
pose: the reachable extremes of a muscle lie at joint limits. The same samples give the
moment arms ``ten_J``, and a hinge is *crossed* by a muscle when its moment arm exceeds
:data:`CROSSING_ARM` (m) at some sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_DOFS, NUM_DOFS

SAMPLES = 1500
SEED = 0
CROSSING_ARM = 1e-4  # m
_SLOPE_STEP = 1e-5  # rad


@dataclass(frozen=True)
class TendonSweep:
    """Per tendon (rows, in ``names`` order): length at the neutral pose, min and max over
    the samples (m), and the hinge DOFs (SKEL names) it crosses."""

    names: tuple[str, ...]
    neutral: np.ndarray
    minimum: np.ndarray
    maximum: np.ndarray
    crossed: tuple[tuple[str, ...], ...]


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense ``∂ten_length/∂qvel`` (ntendon, nv) after ``mj_fwdPosition``: minus the moment
    arms, m per rad of each DOF (MuJoCo stores it sparse, its pattern in ``model``)."""
    dense = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(
        dense, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind
    )
    return dense


def coupling_folds(
    model: mujoco.MjModel, pose_mapping: PoseMapping, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """How each coupled joint's Jacobian column folds into the hinges that drive it, at SKEL
    ``poses`` (N, 46): the joints' dof addresses (S,) and the folds (N, S, nv), so that
    ``J + J[:, dofs] @ fold`` (:func:`coupled_jacobian`) is the chain rule through the
    exact couplings. A tendon over the coupled patella then shows its moment arm about
    the knee, one over the spine's slides about the spine's hinges (in the simulation those
    forces reach the hinges through the equality constraints)."""
    slides = pose_mapping.slides
    dofs = np.array([model.joint(slide.name).dofadr[0] for slide in slides], dtype=int)
    fold = np.zeros((len(poses), len(slides), model.nv))
    for i, slide in enumerate(slides):
        s = slide.driver_value(poses)
        slope = (slide.offset(s + _SLOPE_STEP) - slide.offset(s - _SLOPE_STEP)) / (2 * _SLOPE_STEP)
        for dof, c in slide.driver:
            if pose_mapping.hinge_adr[dof] >= 0:
                hinge = model.joint(DOF_NAMES[dof]).dofadr[0]
                fold[:, i, hinge] += c * slope / pose_mapping.hinge_scale[dof]
    return dofs, fold


def coupled_jacobian(jacobian: np.ndarray, dofs: np.ndarray, fold: np.ndarray) -> np.ndarray:
    """``jacobian`` (ntendon, nv) with the coupled joints folded in (:func:`coupling_folds`,
    one pose's ``fold`` (S, nv))."""
    return jacobian + jacobian[:, dofs] @ fold


def sample_poses(neutral_pose: np.ndarray, samples: int = SAMPLES) -> np.ndarray:
    """SKEL poses (samples + 2, 46): neutral, rest, then the samples (see module doc)."""
    rng = np.random.default_rng(SEED)
    lo, hi = DOF_RANGES[:, 0], DOF_RANGES[:, 1]
    choice = rng.integers(0, 3, size=(samples, NUM_DOFS))
    uniform = rng.uniform(lo, hi, size=(samples, NUM_DOFS))
    poses = np.where(choice == 0, lo, np.where(choice == 1, hi, uniform))
    poses[:, list(JOINT_DOFS[0])] = 0.0
    rest = np.clip(np.zeros(NUM_DOFS), lo, hi)
    return np.vstack([neutral_pose, rest, poses])


def sweep_tendons(
    model: mujoco.MjModel,
    pose_mapping: PoseMapping,
    names: tuple[str, ...],
    neutral_pose: np.ndarray,
    samples: int = SAMPLES,
) -> TendonSweep:
    """Lengths and crossed DOFs of the tendons ``names`` of ``model`` (see module doc)."""
    data = mujoco.MjData(model)
    ids = np.array([model.tendon(n).id for n in names])
    poses = sample_poses(neutral_pose, samples)
    qpos = pose_mapping.qpos_from_skel(poses)
    dofs, folds = coupling_folds(model, pose_mapping, poses)
    lengths = np.empty((len(qpos), len(ids)))
    arm = np.zeros((len(ids), model.nv))
    for row, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        lengths[row] = data.ten_length[ids]
        jacobian = coupled_jacobian(tendon_jacobian(model, data), dofs, folds[row])
        np.maximum(arm, np.abs(jacobian[ids]), out=arm)
    hinges = [
        (DOF_NAMES[k], model.joint(DOF_NAMES[k]).dofadr[0])
        for k in range(NUM_DOFS)
        if pose_mapping.hinge_adr[k] >= 0
    ]
    crossed = tuple(
        tuple(name for name, adr in hinges if arm[i, adr] > CROSSING_ARM) for i in range(len(ids))
    )
    return TendonSweep(tuple(names), lengths[0], lengths.min(axis=0), lengths.max(axis=0), crossed)

"""The converter fits the body first and the arms after, from the shoulder angles that
point each humerus: raised arms are found at every frame, and an arm SKEL cannot follow
never turns the trunk."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.convert.fit import HIPS, Targets
from skel2mjcf.convert.opensim_fit import (
    FITTED_ARM_DOFS,
    LONG_BONES,
    J,
    fit_body_then_arms,
    orientation_errors,
    shoulder_angles,
)
from skel2mjcf.skel.forward import SkelReference, axis_angle_rotation
from skel2mjcf.skel.skeleton import DOF_RANGES, JOINT_NAMES, NUM_DOFS

#: The bones the OpenSim conversion fits (radius and hand are not).
BONES = np.array(
    [J[name] for name in JOINT_NAMES if not name.startswith(("radius", "hand", "lumbar"))]
)
PAIRS = np.array([(J[a], J[b]) for _, a, b in LONG_BONES])
#: The DOFs the conversion fits for a model with arms: root, legs, spine, head, shoulder
#: and elbow.
FREE = np.array(sorted(set(range(26)) | {k for s in "rl" for k in FITTED_ARM_DOFS[s]}))


@pytest.fixture(scope="module")
def reference(synthetic_male) -> SkelReference:
    return SkelReference(synthetic_male)


def _arm_swing(rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses (n, 46): the body still (mid-range), each shoulder angle swinging through ±80°
    and the elbow through 20-120° on its own phase."""
    low, high = DOF_RANGES[:, 0], DOF_RANGES[:, 1]
    poses = np.repeat(low + (high - low) * rng.uniform(0.35, 0.65, (1, NUM_DOFS)), n, axis=0)
    phase = np.linspace(0.0, 2.0 * np.pi, n)[:, None]
    for side in "rl":
        shoulder, elbow = list(FITTED_ARM_DOFS[side][:3]), FITTED_ARM_DOFS[side][3]
        offsets = rng.uniform(0.0, 2.0 * np.pi, 4)
        poses[:, shoulder] = np.deg2rad(80.0) * np.sin(phase * [1, 2, 1] + offsets[:3])
        poses[:, elbow] = np.deg2rad(70.0 + 50.0 * np.sin(phase[:, 0] + offsets[3]))
    return poses


def _targets(reference: SkelReference, poses: np.ndarray) -> Targets:
    """SKEL's own bone orientations, long-bone directions and hip midpoint at ``poses``;
    the fitted DOFs start at 0, the others (scapulae, forearms) as posed."""
    out = reference.forward(poses, np.zeros(10), skin=False, skeleton_mesh=False)
    vec = out.joints[:, PAIRS[:, 1]] - out.joints[:, PAIRS[:, 0]]
    base = poses.copy()
    base[:, FREE] = 0.0
    return Targets(BONES, out.joints_ori[:, BONES], PAIRS,
                   vec / np.linalg.norm(vec, axis=-1, keepdims=True),
                   out.joints[:, list(HIPS)].mean(axis=1), base, FREE)  # fmt: skip


def _orientation_errors(reference: SkelReference, targets: Targets, solution) -> np.ndarray:
    """Angle (N, bones) deg between each fitted bone and its target."""
    out = reference.forward(solution.poses, np.zeros(10), solution.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    return orientation_errors(out.joints_ori, targets)


def test_shoulder_angles_invert_the_forward_pass(reference) -> None:
    """Anywhere inside the ranges, with a random β, the shoulder angles recovered from the
    humerus's orientation are the posed ones to 1e-9 rad (the inverse is closed form)."""
    rng = np.random.default_rng(0)
    low, high = DOF_RANGES[:, 0], DOF_RANGES[:, 1]
    poses = low + (high - low) * rng.uniform(0.02, 0.98, (200, NUM_DOFS))
    betas = 0.5 * rng.normal(size=10)
    out = reference.forward(poses, betas[None], skin=False, skeleton_mesh=False)
    humeri = {side: out.joints_ori[:, J[f"humerus_{side}"]] for side in "rl"}
    for side, got in shoulder_angles(reference, betas, poses, humeri).items():
        assert np.abs(got - poses[:, list(FITTED_ARM_DOFS[side][:3])]).max() < 1e-9


def test_swinging_arms_are_fitted_at_every_frame(reference) -> None:
    """Arms swinging through ±80° on all three shoulder angles (120 frames, three
    motions): every bone, arms included, within 0.1° of SKEL's own pose at every frame.
    Fitted together from the neutral pose (one ``fit_poses``), the same motions came out
    up to 178-179° off, the thorax turned 20-35° to point the arms."""
    for seed in range(3):
        targets = _targets(reference, _arm_swing(np.random.default_rng(seed), 120))
        initial = np.concatenate([targets.base, np.zeros((120, 3))], axis=1)
        solution = fit_body_then_arms(reference, np.zeros(10), targets, initial)
        assert _orientation_errors(reference, targets, solution).max() < 0.1


def test_an_arm_beyond_the_shoulder_ranges_leaves_the_trunk_alone(reference) -> None:
    """Each humerus's target turned 150° further about the world's z axis, beyond
    what the shoulder reaches: the trunk, head and legs still fit to 0.1°, and only the
    arms are off."""
    targets = _targets(reference, _arm_swing(np.random.default_rng(3), 40))
    turn = np.broadcast_to(axis_angle_rotation(np.array([0.0, 0.0, 1.0]),
                                               np.deg2rad([150.0])), (40, 3, 3))  # fmt: skip
    rotations = targets.rotations.copy()
    arms = np.isin(targets.bones, [J[f"{b}_{s}"] for s in "rl" for b in ("humerus", "ulna")])
    rotations[:, arms] = turn[:, None] @ rotations[:, arms]
    turned = Targets(targets.bones, rotations, targets.pairs, targets.directions,
                     targets.root, targets.base, targets.free)  # fmt: skip
    initial = np.concatenate([targets.base, np.zeros((40, 3))], axis=1)
    errors = _orientation_errors(
        reference, turned, fit_body_then_arms(reference, np.zeros(10), turned, initial)
    )
    assert errors[:, ~arms].max() < 0.1
    assert errors[:, arms].max() > 10.0

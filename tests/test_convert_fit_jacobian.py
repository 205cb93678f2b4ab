"""The pose fit of the converter: its analytic Jacobian against finite differences, its
documented residual weights, the free root, the clipped-DOF count and the warm start."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.convert import fit as fit_module
from skel2mjcf.convert.fit import (
    COARSE_STRIDE,
    HIPS,
    LUMBAR,
    ROOT_DOFS,
    THORAX,
    PoseFit,
    Targets,
    clipped_dofs,
    dof_bounds,
    fit_poses,
)
from skel2mjcf.convert.opensim_fit import LONG_BONES, J
from skel2mjcf.convert.solver import least_squares
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, NUM_DOFS

BETAS = np.zeros(10)
#: The bones and long-bone directions the OpenSim conversion fits.
BONES = np.arange(24)
PAIRS = np.array([(J[a], J[b]) for _, a, b in LONG_BONES])


@pytest.fixture(scope="module")
def reference(synthetic_male) -> SkelReference:
    return SkelReference(synthetic_male)


def _random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses (n, 46) well inside every DOF's range (20-80 % of it)."""
    low, high = DOF_RANGES[:, 0], DOF_RANGES[:, 1]
    return low + (high - low) * rng.uniform(0.2, 0.8, (n, NUM_DOFS))


def _targets(reference, poses, trans, free, base=None) -> Targets:
    """The targets SKEL itself gives at ``poses``, ``trans`` (every bone's orientation, the
    long bones' directions, the hip midpoint); ``base`` defaults to zero poses."""
    out = reference.forward(poses, BETAS, trans, skin=False, skeleton_mesh=False)
    vec = out.joints[:, PAIRS[:, 1]] - out.joints[:, PAIRS[:, 0]]
    return Targets(
        BONES, out.joints_ori[:, BONES], PAIRS, vec / np.linalg.norm(vec, axis=-1)[..., None],
        out.joints[:, list(HIPS)].mean(axis=1),
        np.zeros((len(poses), NUM_DOFS)) if base is None else base, np.asarray(free),
    )  # fmt: skip


def test_analytic_jacobian_matches_central_differences(reference) -> None:
    """Every column of ``PoseFit.jacobian`` (all 46 DOFs free and ``trans``; orientation
    errors far from zero, so the error-dependent linearization of ``vee(skew(T·Rᵀ))``
    counts) equals the central difference of ``PoseFit.residual``, to 1e-6 of the
    column's largest entry. Central differences with a step of 1e-6 are accurate to
    ~h²·|r'''| ≈ 1e-12 plus round-off ~1e-16·|r|/h ≈ 1e-9 (residuals are O(10)), so 1e-6
    leaves a margin of 1000 over their own error yet is far below any missing or wrong
    term (which is O(1) of the column). The spine and scapula translations the Jacobian
    leaves out move whole subtrees rigidly, so they change none of these residuals (no
    fitted long bone spans a spine or scapula joint)."""
    rng = np.random.default_rng(11)
    free = np.arange(NUM_DOFS)
    n = 3
    targets = _targets(reference, _random_poses(rng, n), rng.normal(size=(n, 3)), free,
                       base=_random_poses(rng, n))  # fmt: skip
    fit = PoseFit(reference, BETAS, targets)
    assert len(fit.tie) == 3
    x = np.concatenate([_random_poses(rng, n), rng.normal(size=(n, 3))], axis=1)
    rows = np.arange(n)
    analytic = fit.jacobian(x, rows)
    step = 1e-6
    numeric = np.empty_like(analytic)
    for p in range(x.shape[1]):
        up, down = x.copy(), x.copy()
        up[:, p] += step
        down[:, p] -= step
        numeric[:, :, p] = (fit.residual(up, rows) - fit.residual(down, rows)) / (2 * step)
    scale = np.abs(numeric).max(axis=1, keepdims=True)
    assert np.all(scale > 1e-3)  # every parameter moves some residual
    worst = (np.abs(analytic - numeric) / scale).max(axis=(0, 1))
    names = [*DOF_NAMES, "trans_x", "trans_y", "trans_z"]
    bad = {names[p]: f"{worst[p]:.1e}" for p in np.flatnonzero(worst > 1e-6)}
    assert not bad, bad


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    cross = np.cross(np.eye(3), axis)
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def test_residual_weights_are_the_documented_ones(reference) -> None:
    """The weights the module documents: an orientation error of θ about ``a`` gives
    ``sin θ·a`` (1 per rad), the hip midpoint 10 per m, the lumbar = thorax tie 0.3 per
    rad of their difference, the prior 0.01 per rad, in that order after the directions."""
    rng = np.random.default_rng(4)
    free = np.arange(NUM_DOFS)
    poses, trans = _random_poses(rng, 1), rng.normal(size=(1, 3))
    base = _random_poses(rng, 1)
    targets = _targets(reference, poses, trans, free, base)
    axis, angle, bone = np.array([0.3, -0.5, 0.8]), 0.4, 7
    rotations = targets.rotations.copy()
    rotations[0, bone] = _rotation(axis, angle) @ rotations[0, bone]
    offset = np.array([0.01, -0.02, 0.03])
    targets = Targets(targets.bones, rotations, targets.pairs, targets.directions,
                      targets.root + offset, base, free)  # fmt: skip
    fit = PoseFit(reference, BETAS, targets)
    residual = fit.residual(np.concatenate([poses, trans], axis=1), np.arange(1))[0]
    n_rot, n_dir = 3 * len(BONES), 3 * len(PAIRS)
    rot = residual[:n_rot].reshape(-1, 3)
    expected = np.zeros_like(rot)
    expected[bone] = np.sin(angle) * axis / np.linalg.norm(axis)
    np.testing.assert_allclose(rot, expected, atol=1e-12)
    np.testing.assert_allclose(residual[n_rot : n_rot + n_dir], 0.0, atol=1e-12)
    start = n_rot + n_dir
    np.testing.assert_allclose(residual[start : start + 3], -10.0 * offset, atol=1e-12)
    tie = residual[start + 3 : start + 6]
    np.testing.assert_allclose(tie, 0.3 * (poses[0, list(LUMBAR)] - poses[0, list(THORAX)]),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(residual[start + 6 :], 0.01 * (poses[0] - base[0]), atol=1e-12)


def test_the_root_is_free_and_the_other_dofs_keep_their_ranges(reference) -> None:
    """``dof_bounds``: the pelvis angles and ``trans`` are unbounded, every other DOF has
    SKEL's range; a subject turned to face backwards (pelvis rotation 2.8 rad, outside the
    ±π/2 of SKEL's pelvis range) is fitted there (within 0.1 deg)."""
    free = np.r_[0:17]
    lower, upper = dof_bounds(free)
    root = np.r_[list(ROOT_DOFS), len(free) + np.arange(3)]
    assert np.all(np.isneginf(lower[root])) and np.all(np.isposinf(upper[root]))
    joints = np.setdiff1d(np.arange(len(free)), ROOT_DOFS)
    np.testing.assert_array_equal(lower[joints], DOF_RANGES[free[joints], 0])
    np.testing.assert_array_equal(upper[joints], DOF_RANGES[free[joints], 1])
    assert DOF_RANGES[2, 1] < 2.8

    rng = np.random.default_rng(5)
    poses = np.zeros((3, NUM_DOFS))
    poses[:, free] = _random_poses(rng, 3)[:, free]
    poses[:, :3] = [0.2, -0.1, 2.8]
    trans = rng.normal(size=(3, 3))
    targets = _targets(reference, poses, trans, free)
    start = np.zeros((3, NUM_DOFS + 3))
    start[:, 2] = 2.6  # near the subject's heading, as the converter starts it
    solved = fit_poses(reference, BETAS, targets, start, iterations=40)
    np.testing.assert_allclose(solved.poses[:, :3], poses[:, :3], atol=np.radians(0.1))


def test_clipped_dofs_counts_the_frames_on_each_bound() -> None:
    """A DOF counts as clipped in a frame within ``tolerance`` of either end of its range
    (not beyond it); DOFs never there, and the free root, are not listed."""
    knee, hip = DOF_NAMES.index("knee_angle_r"), DOF_NAMES.index("hip_flexion_r")
    free = np.array([0, 1, 2, hip, knee])
    low, high = DOF_RANGES[knee]
    poses = np.zeros((6, NUM_DOFS))
    poses[:, :3] = DOF_RANGES[0, 1]  # the root at SKEL's pelvis range end: not clipped
    poses[:, hip] = np.mean(DOF_RANGES[hip])
    poses[:, knee] = [low, low + 5e-7, low + 2e-6, high - 5e-7, high - 2e-6, high]
    assert clipped_dofs(poses, free) == {"knee_angle_r": 4}
    assert clipped_dofs(poses, free, tolerance=1e-5) == {"knee_angle_r": 6}
    assert clipped_dofs(poses[[2, 4]], free) == {}


def _walk_like(reference, n: int, rng: np.random.Generator):
    """Poses (n, 46) moving linearly between two random ones (so that interpolating every
    ``COARSE_STRIDE``-th frame gives the others exactly), a translation (n, 3) with a 2 cm
    zigzag between consecutive frames (which that interpolation misses), and the targets
    they give, with the poses as the prior (so that they are the exact solution)."""
    free = np.r_[0:17, 29:33, 39:43]
    ends = _random_poses(rng, 2)
    ramp = np.linspace(0.0, 1.0, n)[:, None]
    poses = np.zeros((n, NUM_DOFS))
    poses[:, free] = (ends[0] + (ends[1] - ends[0]) * ramp)[:, free]
    trans = ramp * rng.normal(scale=0.5, size=3)
    trans += 0.02 * np.where(np.arange(n) % 2, 1.0, -1.0)[:, None] * [1.0, 0.5, -1.0]
    return poses, trans, _targets(reference, poses, trans, free, base=poses.copy())


def test_warm_start_keeps_each_frames_own_translation(reference) -> None:
    """The coarse pass's solution, interpolated, starts every frame, with each frame's own
    translation detail from ``initial`` added back: started at the exact solution, one
    iteration leaves every frame there (to 1e-8), zigzag and all."""
    n = 4 * COARSE_STRIDE + 1  # the last frame is a coarse one: nothing is extrapolated
    poses, trans, targets = _walk_like(reference, n, np.random.default_rng(3))
    solved = fit_poses(reference, BETAS, targets, np.concatenate([poses, trans], axis=1),
                       iterations=1)  # fmt: skip
    np.testing.assert_allclose(solved.trans, trans, atol=1e-8)
    np.testing.assert_allclose(solved.poses, poses, atol=1e-8)


def test_coarse_pass_warm_starts_the_pass_over_all_frames(reference) -> None:
    """From a start up to 17 deg off in every frame, one iteration of the coarse pass and
    one of the pass over all frames it starts leave less than a quarter of the error that
    one iteration over all frames from that start leaves (measured: 0.6 against 10 deg)."""
    rng = np.random.default_rng(3)
    n = 5 * COARSE_STRIDE + 1
    poses, trans, targets = _walk_like(reference, n, rng)
    free = targets.free
    start = np.concatenate([poses, trans], axis=1)
    low, high = DOF_RANGES[free].T
    start[:, free] = np.clip(poses[:, free] + rng.uniform(-0.3, 0.3, len(free)), low, high)
    warm = fit_poses(reference, BETAS, targets, start, iterations=1)
    fit = PoseFit(reference, BETAS, targets)
    lower, upper = dof_bounds(free)
    x0 = np.concatenate([start[:, free], start[:, NUM_DOFS:]], axis=1)
    cold = least_squares(fit.residual, x0, lower, upper, iterations=1, jacobian=fit.jacobian)
    warm_error = np.abs(warm.poses[:, free] - poses[:, free]).max()
    cold_error = np.abs(cold.x[:, : len(free)] - poses[:, free]).max()
    assert cold_error > np.radians(3.0)  # one iteration is not enough from that start
    assert warm_error < 0.25 * cold_error


def test_windows_solve_each_frame_as_all_frames_at_once(reference, monkeypatch) -> None:
    """Frames are independent problems: solved two frames at a time (five windows, the last
    one short), every frame comes out exactly as when all are solved together."""
    rng = np.random.default_rng(4)
    n = 3 * COARSE_STRIDE + 1
    poses, trans, targets = _walk_like(reference, n, rng)
    start = np.concatenate([poses, trans], axis=1)
    start[:, targets.free] += rng.uniform(-0.05, 0.05, len(targets.free))
    together = fit_poses(reference, BETAS, targets, start, iterations=5)
    monkeypatch.setattr(fit_module, "WINDOW", 2)
    windowed = fit_poses(reference, BETAS, targets, start, iterations=5)
    np.testing.assert_array_equal(windowed.poses, together.poses)
    np.testing.assert_array_equal(windowed.trans, together.trans)

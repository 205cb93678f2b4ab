"""The pose fit's parts on small fixtures, on the random test model (generic geometry and
joint frames, cheap to load): the analytic Jacobian with only some DOFs fitted, the
residual of a fit that leaves DOFs out, the joint-centre Jacobians by hand, the bounds and
the warm start with no iteration."""

from __future__ import annotations

import numpy as np
import pytest
from test_convert_fit_jacobian import BETAS, _random_poses, _rotation, _targets

from skel2mjcf.convert.fit import (
    COARSE_STRIDE,
    ROOT_DOFS,
    PoseFit,
    axis_jacobian,
    clipped_dofs,
    direction_jacobian,
    dof_bounds,
    fit_poses,
    point_jacobian,
    vee_skew,
)
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, NUM_DOFS

#: Fitted DOFs: pelvis, both legs, part of the spine (lumbar bending and extension, thorax
#: extension and twist: only the extensions make a lumbar = thorax pair) and the right
#: shoulder and elbow.
FREE = np.r_[0:17, 17, 18, 21, 22, 29:33]


def _numeric_jacobian(fit: PoseFit, x: np.ndarray, rows: np.ndarray, step: float) -> np.ndarray:
    """Central differences of ``fit.residual`` (B, M, P)."""
    numeric = np.empty((len(rows), fit.residual(x, rows).shape[1], x.shape[1]))
    for p in range(x.shape[1]):
        up, down = x.copy(), x.copy()
        up[:, p] += step
        down[:, p] -= step
        numeric[:, :, p] = (fit.residual(up, rows) - fit.residual(down, rows)) / (2 * step)
    return numeric


@pytest.mark.parametrize("partial", [True, False])
def test_jacobian_on_generic_geometry(random_reference: SkelReference, partial: bool) -> None:
    """On a model whose joint frames are random rotations, with some or all DOFs fitted,
    each column of the analytic Jacobian is the central difference of the residual, to
    1e-7 of the column's largest entry (measured: 4e-9); the lumbar = thorax tie binds
    only the pairs whose DOFs are both fitted (extension only, or all three)."""
    rng = np.random.default_rng(1)
    n = 2
    free = FREE if partial else np.arange(NUM_DOFS)
    targets = _targets(random_reference, _random_poses(rng, n), rng.normal(size=(n, 3)), free,
                       base=_random_poses(rng, n))  # fmt: skip
    fit = PoseFit(random_reference, BETAS, targets)
    tied = [("lumbar_extension", "thorax_extension")] if partial else [
        (f"lumbar_{name}", f"thorax_{name}") for name in ("bending", "extension", "twist")
    ]  # fmt: skip
    assert [(DOF_NAMES[a], DOF_NAMES[b]) for a, b in fit.tie] == tied
    x = np.concatenate([_random_poses(rng, n)[:, free], rng.normal(size=(n, 3))], axis=1)
    rows = np.arange(n)
    analytic = fit.jacobian(x, rows)
    numeric = _numeric_jacobian(fit, x, rows, 1e-6)
    assert analytic.shape == numeric.shape
    scale = np.abs(numeric).max(axis=1, keepdims=True)
    assert np.all(scale > 1e-3)
    assert (np.abs(analytic - numeric) / scale).max() < 1e-7


def test_the_tie_binds_two_spine_dofs_fitted_alone(random_reference: SkelReference) -> None:
    """Fitting only lumbar and thorax twist, the two are still tied."""
    poses = _random_poses(np.random.default_rng(8), 1)
    free = np.array([DOF_NAMES.index("lumbar_twist"), DOF_NAMES.index("thorax_twist")])
    fit = PoseFit(random_reference, BETAS, _targets(random_reference, poses, np.zeros((1, 3)),
                                                    free, base=poses))  # fmt: skip
    assert fit.tie == [tuple(free)]


def test_vee_skew_by_hand() -> None:
    """``vee((A - Aᵀ)/2)``: (6, 3, 2) for a matrix worked out by hand, ``sin θ·axis`` for a
    rotation by θ = 0.4 rad about a unit axis (the orientation residual, 1 per rad for small
    errors), over any leading batch axes."""
    matrix = np.array([[0.0, -3.0, 2.0], [1.0, 0.0, -5.0], [-4.0, 7.0, 0.0]])
    np.testing.assert_allclose(vee_skew(matrix), [6.0, 3.0, 2.0], atol=1e-15)
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    batch = np.broadcast_to(_rotation(axis, 0.4), (2, 4, 3, 3))
    np.testing.assert_allclose(vee_skew(batch), np.broadcast_to(np.sin(0.4) * axis, (2, 4, 3)),
                               atol=1e-15)  # fmt: skip


def test_residual_of_a_partial_fit(random_reference: SkelReference) -> None:
    """At the pose the targets come from, only the tie and the prior are left: the DOFs not
    fitted come from ``base``, the tie is 0.3 × (lumbar - thorax extension) and the prior
    0.01 × (q - base) over the fitted DOFs only, in that order after the 3·S orientation,
    3·D direction and 3 hip-midpoint rows."""
    rng = np.random.default_rng(2)
    poses, trans = _random_poses(rng, 1), rng.normal(size=(1, 3))
    base = poses.copy()
    base[:, FREE] += rng.uniform(-0.3, 0.3, len(FREE))
    targets = _targets(random_reference, poses, trans, FREE, base=base)
    fit = PoseFit(random_reference, BETAS, targets)
    x = np.concatenate([poses[:, FREE], trans], axis=1)
    rows = np.arange(1)
    np.testing.assert_array_equal(fit.poses(x, rows), poses)
    residual = fit.residual(x, rows)[0]
    start = 3 * len(targets.bones) + 3 * len(targets.pairs) + 3
    assert residual.shape == (start + 1 + len(FREE),)
    np.testing.assert_allclose(residual[:start], 0.0, atol=1e-12)
    lumbar, thorax = DOF_NAMES.index("lumbar_extension"), DOF_NAMES.index("thorax_extension")
    assert residual[start] == pytest.approx(0.3 * (poses[0, lumbar] - poses[0, thorax]))
    np.testing.assert_allclose(residual[start + 1 :], 0.01 * (poses - base)[0, FREE], atol=1e-15)


def test_axis_jacobian_matches_central_differences(random_reference: SkelReference) -> None:
    """``axis_jacobian``: the derivative of each hinge's unit world axis by the fitted
    DOFs equals the central difference of the normalised ``world_dof_axes`` (to 1e-8,
    measured 1e-10); the axes move only with the DOFs above them (the pelvis, the hip for
    the knee) and the later DOFs of their own joint (hip adduction and rotation for hip
    flexion, lumbar twist for lumbar extension): 7 of the 23 columns. The length of an
    axis (world_dof_axes are not normalised) does not change its unit axis's derivative."""
    names = ("hip_flexion_r", "hip_rotation_r", "knee_angle_r", "lumbar_extension")
    dofs = np.array([DOF_NAMES.index(name) for name in names])
    free = np.r_[0:23]
    poses = _random_poses(np.random.default_rng(3), 2)

    def unit_axes(q: np.ndarray) -> np.ndarray:
        axes = random_reference.world_dof_axes(BETAS, q)[:, dofs]
        return axes / np.linalg.norm(axes, axis=-1, keepdims=True)

    analytic = axis_jacobian(random_reference.world_dof_axes(BETAS, poses), dofs, free)
    numeric = np.empty_like(analytic)
    step = 1e-6
    for column, k in enumerate(free):
        up, down = poses.copy(), poses.copy()
        up[:, k] += step
        down[:, k] -= step
        numeric[..., column] = (unit_axes(up) - unit_axes(down)) / (2 * step)
    np.testing.assert_allclose(analytic, numeric, atol=1e-8)
    moving = [DOF_NAMES[k] for k in free[np.abs(numeric).max(axis=(0, 1, 2)) > 1e-6]]
    assert moving == ["pelvis_tilt", "pelvis_list", "pelvis_rotation", "hip_flexion_r",
                      "hip_adduction_r", "hip_rotation_r", "lumbar_twist"]  # fmt: skip
    omega = random_reference.world_dof_axes(BETAS, poses)
    knee = dofs[2:3]
    longer = omega.copy()
    longer[:, knee] *= 3.0  # a longer knee axis: the same unit axis, moving the same way
    np.testing.assert_allclose(axis_jacobian(longer, knee, free),
                               axis_jacobian(omega, knee, free), atol=1e-12)  # fmt: skip


def test_joint_centre_jacobians_by_hand() -> None:
    """A hip at the origin, its knee 0.4 m below: turning the hip about +Z at 1 rad/s
    moves the knee at (0.4, 0, 0) m/s but not the hip itself, and turns the thigh's unit
    direction (0, -1, 0) at (1, 0, 0) per second; a DOF of the other leg moves neither."""
    joints = np.zeros((1, 24, 3))
    joints[0, 2] = [0.0, -0.4, 0.0]  # the right knee below the right hip (joint 1)
    joints[0, 7] = [0.2, -0.4, 0.0]  # the left knee
    omega = np.array([[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]])  # (1, F=2, 3)
    owner = np.array([1, 6])  # the right hip, the left hip
    moved = point_jacobian(joints, omega, owner, np.array([1, 2]))  # (1, 2, 3, 2)
    np.testing.assert_allclose(moved[0, :, :, 0], [[0.0, 0.0, 0.0], [0.4, 0.0, 0.0]])
    np.testing.assert_allclose(moved[..., 1], 0.0)
    turned = direction_jacobian(joints, omega, owner, np.array([[1, 2]]))  # (1, 1, 3, 2)
    np.testing.assert_allclose(turned[0, 0], [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]], atol=1e-15)


def test_bounds_free_the_root_wherever_it_sits_in_the_fitted_dofs() -> None:
    """``dof_bounds`` of DOFs listed out of order: the pelvis angles (wherever they come)
    and ``trans`` (last) are unbounded, the others keep SKEL's ranges."""
    free = np.array([3, 0, 9, 2])
    lower, upper = dof_bounds(free)
    np.testing.assert_array_equal(lower, [DOF_RANGES[3, 0], -np.inf, DOF_RANGES[9, 0],
                                          -np.inf, -np.inf, -np.inf, -np.inf])  # fmt: skip
    np.testing.assert_array_equal(upper, [DOF_RANGES[3, 1], np.inf, DOF_RANGES[9, 1],
                                          np.inf, np.inf, np.inf, np.inf])  # fmt: skip


def test_clipped_dofs_include_the_tolerance_itself() -> None:
    """A DOF exactly ``tolerance`` inside either end of its range counts as on the bound."""
    knee = DOF_NAMES.index("knee_angle_r")
    low, high = DOF_RANGES[knee]
    poses = np.zeros((3, NUM_DOFS))
    poses[:, knee] = [low + 1e-6, high - 1e-6, 0.5 * (low + high)]
    assert clipped_dofs(poses, np.array([0, knee]), tolerance=1e-6) == {"knee_angle_r": 2}


def _zigzag_start(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Targets-free start (n, 46 + 3): a zigzag of 0.1 rad on the fitted DOFs about the
    middle of their ranges, the pelvis turned to 2.8 rad (beyond SKEL's ±π/2 pelvis range),
    in frame 8 the right knee started below its range and the left hip's flexion above
    its range, and a translation zigzag; with the ids of the fitted DOFs."""
    free = np.r_[0:17]
    start = np.zeros((n, NUM_DOFS + 3))
    zigzag = np.where(np.arange(n) % 2, 0.1, -0.1)[:, None]
    start[:, free] = DOF_RANGES[free].mean(axis=1) + zigzag
    start[:, 2] = 2.8
    knee, hip = DOF_NAMES.index("knee_angle_r"), DOF_NAMES.index("hip_flexion_l")
    start[8, knee], start[8, hip] = DOF_RANGES[knee, 0] - 0.5, DOF_RANGES[hip, 1] + 0.5
    start[:, NUM_DOFS:] = np.arange(n)[:, None] * [0.01, 0.0, 0.02] + zigzag * [0.0, 0.03, 0.0]
    return start, free


@pytest.mark.parametrize("n", [2 * COARSE_STRIDE, 2 * COARSE_STRIDE + 1])
def test_no_iteration_returns_the_warm_start(random_reference: SkelReference, n: int) -> None:
    """With no iteration the fit returns its start: for a clip of ``2·COARSE_STRIDE``
    frames the given one, kept in bounds (the knee's range, not the pelvis's: the root is
    free); one frame more and the coarse pass (frames 0, 8 and 16) starts every frame, its
    poses interpolated between them, each frame's own translation kept. DOFs not fitted
    stay at ``base``; 0 iterations are reported."""
    start, free = _zigzag_start(n)
    poses = _random_poses(np.random.default_rng(6), n)
    targets = _targets(random_reference, poses, start[:, NUM_DOFS:], free, base=poses)
    solved = fit_poses(random_reference, BETAS, targets, start, iterations=0)
    assert solved.iterations == 0
    low, high = DOF_RANGES[free].T
    low[list(ROOT_DOFS)], high[list(ROOT_DOFS)] = -np.inf, np.inf
    kept = np.clip(start[:, free], low, high)
    if n > 2 * COARSE_STRIDE:
        coarse = np.arange(0, n, COARSE_STRIDE)
        kept = np.stack([np.interp(np.arange(n), coarse, kept[coarse, c])
                         for c in range(len(free))], axis=1)  # fmt: skip
    np.testing.assert_allclose(solved.poses[:, free], kept, atol=1e-12)
    np.testing.assert_allclose(solved.trans, start[:, NUM_DOFS:], atol=1e-12)
    others = np.setdiff1d(np.arange(NUM_DOFS), free)
    np.testing.assert_array_equal(solved.poses[:, others], poses[:, others])


def test_fit_recovers_the_pose_and_reports_its_iterations(random_reference) -> None:
    """From 0.05 rad and 5 cm off, the fit finds the poses and translation the targets
    came from (to 1e-5; tied lumbar and thorax extension, so that nothing pulls away from
    them) on generic geometry, using fewer iterations than allowed and saying how many;
    given one iteration it uses one."""
    rng = np.random.default_rng(7)
    n = 3
    poses, trans = _random_poses(rng, n), rng.normal(size=(n, 3))
    poses[:, DOF_NAMES.index("thorax_extension")] = poses[:, DOF_NAMES.index("lumbar_extension")]
    targets = _targets(random_reference, poses, trans, FREE, base=poses)
    start = np.concatenate([poses, trans], axis=1)
    start[:, FREE] += 0.05
    start[:, NUM_DOFS:] -= 0.05
    solved = fit_poses(random_reference, BETAS, targets, start, iterations=25)
    np.testing.assert_allclose(solved.poses, poses, atol=1e-5)
    np.testing.assert_allclose(solved.trans, trans, atol=1e-5)
    assert 1 < solved.iterations < 25
    assert fit_poses(random_reference, BETAS, targets, start, iterations=1).iterations == 1

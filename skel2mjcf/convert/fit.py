"""Fit SKEL's 46 angles and ``trans`` to target bone orientations and directions.

The targets (:class:`Targets`, SKEL world, metres, radians) say, per frame, where SKEL's
bones should point: a full orientation for each mapped bone (SKEL's ``joints_ori``), the
unit direction from one joint centre to another for the long bones, and where the
midpoint of the hip centres should be. :func:`fit_poses` solves many frames at once with
the batched Levenberg-Marquardt of :mod:`skel2mjcf.convert.solver`, keeping every DOF in
:data:`skel2mjcf.skel.skeleton.DOF_RANGES` (the root is free). Its Jacobian is analytic: a
DOF ``k`` turns every bone below it with angular velocity ``ω_k``
(:meth:`SkelReference.world_dof_axes`) and moves a joint centre ``p`` by ``ω_k × (p -
o_k)``; the small translations of the spine and scapula joints are left out of the
Jacobian (not of the residual). Frames are warm-started: a coarse pass over every
``COARSE_STRIDE``-th frame, interpolated, starts the pass over all frames. Both passes
solve ``WINDOW`` frames at a time, so that a long clip's memory stays bounded.

Residuals and weights (per frame): orientation ``vee(skew(T·Rᵀ))`` (≈ sin of the angle
error, 1 per rad), direction difference (5 per unit vector), hip-midpoint position (10
per m, so 1 cm weighs like 0.1 rad), lumbar = thorax tie (0.3) that shares a trunk
rotation between the two spine joints, and a weak pull to the prior pose (0.01) that
fixes DOFs nothing observes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from skel2mjcf.convert.solver import RowMemo, least_squares
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_JOINT, DOF_NAMES, DOF_RANGES, NUM_DOFS, PARENTS

W_ROT, W_DIR, W_ROOT, W_TIE, W_PRIOR = 1.0, 5.0, 10.0, 0.3, 0.01
COARSE_STRIDE = 8
#: Frames solved together: a window's Jacobians take ~45 MB.
WINDOW = 1024
ROOT_DOFS = (0, 1, 2)
HIPS = (1, 6)
LUMBAR, THORAX = (17, 18, 19), (20, 21, 22)


def _ancestry() -> np.ndarray:
    """``above[j, i]``: joint i is joint j or one of its ancestors (24, 24)."""
    above = np.zeros((len(PARENTS), len(PARENTS)), dtype=bool)
    for j in range(len(PARENTS)):
        i = j
        while i >= 0:
            above[j, i] = True
            i = PARENTS[i]
    return above


_ABOVE = _ancestry()
#: ``[e_i]×`` for the three unit axes.
_CROSS = np.cross(np.eye(3)[:, None, :], -np.eye(3)[None])


@dataclass(frozen=True)
class Targets:
    """Per-frame targets in SKEL's world.

    ``bones`` (S,) SKEL joint ids with target orientations ``rotations`` (N, S, 3, 3);
    ``pairs`` (D, 2) joint ids (from, to) with target unit ``directions`` (N, D, 3);
    ``root`` (N, 3) the hip-centre midpoint, m; ``base`` (N, 46) the pose of the DOFs that
    are not fitted (and the prior of those that are); ``free`` the fitted DOF ids.
    """

    bones: np.ndarray
    rotations: np.ndarray
    pairs: np.ndarray
    directions: np.ndarray
    root: np.ndarray
    base: np.ndarray
    free: np.ndarray

    def part(
        self, bones: np.ndarray, pairs: np.ndarray, free: np.ndarray, base: np.ndarray
    ) -> Targets:
        """The targets of the ``bones`` and ``pairs`` (bool masks over this one's) only,
        fitting the DOFs ``free`` from the pose ``base`` (N, 46)."""
        return Targets(self.bones[bones], self.rotations[:, bones], self.pairs[pairs],
                       self.directions[:, pairs], self.root, base, np.asarray(free))  # fmt: skip


def vee_skew(matrix: np.ndarray) -> np.ndarray:
    """``vee((A - Aᵀ)/2)`` of (..., 3, 3): ``sin(θ)·axis`` for a rotation A."""
    return 0.5 * np.stack(
        [
            matrix[..., 2, 1] - matrix[..., 1, 2],
            matrix[..., 0, 2] - matrix[..., 2, 0],
            matrix[..., 1, 0] - matrix[..., 0, 1],
        ],
        axis=-1,
    )


class Kinematics(NamedTuple):
    """What the fit uses of a forward pass: ``joints`` (B, 24, 3) m, ``joints_ori``
    (B, 24, 3, 3) and ``joint_transforms`` (B, 24, 4, 4), SKEL world."""

    joints: np.ndarray
    joints_ori: np.ndarray
    joint_transforms: np.ndarray


class PoseFit:
    """Residuals and analytic Jacobian of SKEL poses against :class:`Targets`."""

    def __init__(self, reference: SkelReference, betas: np.ndarray, targets: Targets) -> None:
        self.reference = reference
        self.betas = np.asarray(betas, dtype=np.float64)[None]
        self.targets = targets
        self.free = np.asarray(targets.free)
        free_set = set(self.free.tolist())
        self.tie = [(a, b) for a, b in zip(LUMBAR, THORAX, strict=True) if {a, b} <= free_set]
        self._kinematics = RowMemo(len(targets.root), len(self.free) + 3, self._compute)

    def poses(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q = self.targets.base[rows].copy()
        q[:, self.free] = x[:, : len(self.free)]
        return q

    def _compute(self, x: np.ndarray, rows: np.ndarray) -> Kinematics:
        out = self.reference.forward(
            self.poses(x, rows), self.betas, x[:, -3:], skin=False, skeleton_mesh=False
        )
        return Kinematics(out.joints, out.joints_ori, out.joint_transforms)

    def _forward(self, x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, Kinematics]:
        """Poses and kinematics of parameters ``x`` of frames ``rows``."""
        return self.poses(x, rows), Kinematics(*self._kinematics(x, rows))

    def residual(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q, out = self._forward(x, rows)
        t = self.targets
        parts = [
            W_ROT * vee_skew(t.rotations[rows] @ np.swapaxes(out.joints_ori[:, t.bones], -1, -2)),
            W_DIR * (self._directions(out.joints) - t.directions[rows]),
            W_ROOT * (out.joints[:, list(HIPS)].mean(axis=1) - t.root[rows])[:, None],
        ]
        flat = [p.reshape(len(rows), -1) for p in parts]
        if self.tie:
            a, b = np.array(self.tie).T
            flat.append(W_TIE * (q[:, a] - q[:, b]))
        flat.append(W_PRIOR * (q[:, self.free] - t.base[rows][:, self.free]))
        return np.concatenate(flat, axis=1)

    def _directions(self, joints: np.ndarray) -> np.ndarray:
        pairs = self.targets.pairs
        vec = joints[:, pairs[:, 1]] - joints[:, pairs[:, 0]]
        return vec / np.linalg.norm(vec, axis=-1, keepdims=True)

    def jacobian(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q, out = self._forward(x, rows)
        t, free = self.targets, self.free
        omega = self.reference.world_dof_axes(self.betas, q, out.joint_transforms)[:, free]
        owner = DOF_JOINT[free]
        batch, n_free = len(rows), len(free)
        blocks = []
        # Orientations: turning a bone by δω changes A = T·Rᵀ into A·exp(-[δω]), so the
        # residual moves by -L(A)·ω_k with L(A)·e_i = vee_skew(A·[e_i]×).
        mask = _ABOVE[t.bones][:, owner].astype(float)  # (S, F)
        error = t.rotations[rows] @ np.swapaxes(out.joints_ori[:, t.bones], -1, -2)
        lin = np.stack([vee_skew(error @ _CROSS[i]) for i in range(3)], axis=-1)  # (B, S, 3, 3)
        rot = -W_ROT * (lin @ np.swapaxes(omega, 1, 2)[:, None]) * mask[None, :, None]
        blocks.append(np.concatenate([rot, np.zeros(rot.shape[:3] + (3,))], axis=-1))
        # Directions: d(unit)/dq through ω_k × (p - o_k) at both ends.
        direc = W_DIR * direction_jacobian(out.joints, omega, owner, t.pairs)
        blocks.append(np.concatenate([direc, np.zeros(direc.shape[:3] + (3,))], axis=-1))
        # Hip midpoint: the root DOFs move it; trans moves it one to one.
        hips = np.array(HIPS)
        root = point_jacobian(out.joints, omega, owner, hips).mean(axis=1)[:, None]
        root_full = np.concatenate([root, np.broadcast_to(np.eye(3), (batch, 1, 3, 3))], -1)
        blocks.append(W_ROOT * root_full)
        flat = [b.reshape(batch, -1, n_free + 3) for b in blocks]
        column = {k: c for c, k in enumerate(free)}
        if self.tie:
            tie = np.zeros((batch, len(self.tie), n_free + 3))
            for row, (a, b) in enumerate(self.tie):
                tie[:, row, column[a]], tie[:, row, column[b]] = W_TIE, -W_TIE
            flat.append(tie)
        prior = np.zeros((batch, n_free, n_free + 3))
        prior[:, np.arange(n_free), np.arange(n_free)] = W_PRIOR
        flat.append(prior)
        return np.concatenate(flat, axis=1)


def point_jacobian(
    joints: np.ndarray, omega: np.ndarray, owner: np.ndarray, joint_ids: np.ndarray
) -> np.ndarray:
    """d(joint centre)/dq (B, D, 3, F) of joints ``joint_ids`` (D,) for DOFs with world
    axes ``omega`` (B, F, 3) turning about joints ``owner`` (F,): ``ω_k × (p - o_k)`` for
    each DOF above the joint (a joint's own DOFs do not move its centre); ``joints``
    (B, 24, 3) m."""
    strict = _ABOVE[joint_ids][:, owner] & (owner[None] != joint_ids[:, None])
    arm = joints[:, joint_ids][:, :, None] - joints[:, owner][:, None]  # (B, D, F, 3)
    return np.swapaxes(np.cross(omega[:, None], arm), -1, -2) * strict[None, :, None]


def direction_jacobian(
    joints: np.ndarray, omega: np.ndarray, owner: np.ndarray, pairs: np.ndarray
) -> np.ndarray:
    """d(unit direction from joint a to joint b)/dq (B, D, 3, F) for ``pairs`` (D, 2),
    with the DOFs of :func:`point_jacobian`."""
    vec = joints[:, pairs[:, 1]] - joints[:, pairs[:, 0]]
    length = np.linalg.norm(vec, axis=-1, keepdims=True)
    unit = vec / length
    delta = point_jacobian(joints, omega, owner, pairs[:, 1]) - point_jacobian(
        joints, omega, owner, pairs[:, 0]
    )
    project = (np.eye(3) - unit[..., :, None] * unit[..., None, :]) / length[..., None]
    return project @ delta


def axis_jacobian(omega: np.ndarray, dofs: np.ndarray, free: np.ndarray) -> np.ndarray:
    """d(unit world axis of each DOF in ``dofs``)/dq (B, H, 3, F) for the DOFs ``free``,
    from every DOF's world axis ``omega`` (B, 46, 3). DOF ``m`` turns the axis of DOF
    ``k`` (by ``ω_m × ω_k``) when it belongs to a joint above ``k``'s, or to the same joint
    and comes after ``k`` (SkelReference.world_dof_axes)."""
    joint_k, joint_m = DOF_JOINT[dofs][:, None], DOF_JOINT[free][None]
    above = _ABOVE[joint_k, joint_m] & (joint_k != joint_m)
    turns = above | ((joint_k == joint_m) & (free[None] > dofs[:, None]))  # (H, F)
    raw = omega[:, dofs]  # (B, H, 3)
    norm = np.linalg.norm(raw, axis=-1, keepdims=True)
    unit = raw / norm
    moved = np.swapaxes(np.cross(omega[:, None, free], raw[:, :, None]), -1, -2)  # (B,H,3,F)
    project = (np.eye(3) - unit[..., :, None] * unit[..., None, :]) / norm[..., None]
    return project @ (moved * turns[None, :, None])


def dof_bounds(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the parameters ``[q_free, trans]``: SKEL's ranges, the root free."""
    lower = np.r_[DOF_RANGES[free, 0], np.full(3, -np.inf)]
    upper = np.r_[DOF_RANGES[free, 1], np.full(3, np.inf)]
    root = np.isin(free, ROOT_DOFS)
    lower[: len(free)][root], upper[: len(free)][root] = -np.inf, np.inf
    return lower, upper


@dataclass(frozen=True)
class PoseSolution:
    """Fitted ``poses`` (N, 46) rad and ``trans`` (N, 3) m, and the iterations used."""

    poses: np.ndarray
    trans: np.ndarray
    iterations: int


def _frames_of(targets: Targets, frames: np.ndarray) -> Targets:
    """The targets of ``frames`` only."""
    return Targets(
        targets.bones, targets.rotations[frames], targets.pairs, targets.directions[frames],
        targets.root[frames], targets.base[frames], targets.free,
    )  # fmt: skip


def _solve(
    reference: SkelReference,
    betas: np.ndarray,
    targets: Targets,
    frames: np.ndarray,
    x0: np.ndarray,
    iterations: int,
) -> tuple[np.ndarray, int]:
    """Parameters ``[q_free, trans]`` of ``frames`` solved from ``x0`` (one row per frame),
    :data:`WINDOW` frames at a time, and the most iterations a window used. Frames are
    independent problems, so the windows only bound the memory and keep it in cache."""
    lower, upper = dof_bounds(np.asarray(targets.free))
    x, used = np.empty_like(x0), 0
    for start in range(0, len(frames), WINDOW):
        window = slice(start, start + WINDOW)
        fit = PoseFit(reference, betas, _frames_of(targets, frames[window]))
        solution = least_squares(fit.residual, x0[window], lower, upper,
                                 iterations=iterations, jacobian=fit.jacobian)  # fmt: skip
        x[window], used = solution.x, max(used, solution.iterations)
    return x, used


def fit_poses(
    reference: SkelReference,
    betas: np.ndarray,
    targets: Targets,
    initial: np.ndarray,
    *,
    iterations: int = 25,
    coarse_pass: bool = True,
) -> PoseSolution:
    """Solve every frame (see module doc); ``initial`` (N, 46 + 3) is ``[q, trans]``.
    ``coarse_pass=False`` starts every frame from its own row of ``initial`` (a start that
    is already good frame by frame)."""
    free = np.asarray(targets.free)
    x0 = np.concatenate([initial[:, free], initial[:, NUM_DOFS:]], axis=1)
    n = x0.shape[0]
    frames = np.arange(n)
    coarse = np.arange(0, n, COARSE_STRIDE)
    if coarse_pass and len(coarse) > 2 and n > 2 * COARSE_STRIDE:
        solved = _solve(reference, betas, targets, coarse, x0[coarse], iterations)[0]
        x0 = np.stack([np.interp(frames, coarse, solved[:, c]) for c in range(x0.shape[1])], 1)
        x0[:, -3:] += initial[:, NUM_DOFS:] - np.stack(
            [np.interp(frames, coarse, initial[coarse, NUM_DOFS + c]) for c in range(3)], 1
        )
    x, used = _solve(reference, betas, targets, frames, x0, iterations)
    poses = PoseFit(reference, betas, targets).poses(x, frames)
    return PoseSolution(poses, x[:, -3:], used)


def clipped_dofs(poses: np.ndarray, free: np.ndarray, tolerance: float = 1e-6) -> dict[str, int]:
    """Frames in which each fitted DOF sits on a bound of its range (name → count)."""
    out = {}
    for k in free:
        if k in ROOT_DOFS:
            continue
        low, high = DOF_RANGES[k]
        count = int(np.sum((poses[:, k] <= low + tolerance) | (poses[:, k] >= high - tolerance)))
        if count:
            out[DOF_NAMES[k]] = count
    return out

"""Fit SKEL's 46 angles and ``trans`` to target bone orientations and directions.

The targets (:class:`Targets`, SKEL world, metres, radians) say, per frame, where SKEL's
bones should point: a full orientation for each mapped bone (SKEL's ``joints_ori``), the
unit direction from one joint centre to another for the long bones, and where the
midpoint of the hip centres should be. :func:`fit_poses` solves all frames at once with
the batched Levenberg-Marquardt of :mod:`skel2mjcf.convert.solver`, keeping every DOF in
:data:`skel2mjcf.skel.skeleton.DOF_RANGES` (the root is free). Its Jacobian is analytic: a
DOF ``k`` turns every bone below it with angular velocity ``ω_k``
(:meth:`SkelReference.world_dof_axes`) and moves a joint centre ``p`` by ``ω_k × (p -
o_k)``; the small translations of the spine and scapula joints are left out of the
Jacobian (not of the residual). Frames are warm-started: a coarse pass over every
``COARSE_STRIDE``-th frame, interpolated, starts the pass over all frames.

Residuals and weights (per frame): orientation ``vee(skew(T·Rᵀ))`` (≈ sin of the angle
error, 1 per rad), direction difference (5 per unit vector), hip-midpoint position (10
per m, so 1 cm weighs like 0.1 rad), lumbar = thorax tie (0.3) that shares a trunk
rotation between the two spine joints, and a weak pull to the prior pose (0.01) that
fixes DOFs nothing observes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skel2mjcf.convert.solver import least_squares
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_JOINT, DOF_NAMES, DOF_RANGES, NUM_DOFS, PARENTS

W_ROT, W_DIR, W_ROOT, W_TIE, W_PRIOR = 1.0, 5.0, 10.0, 0.3, 0.01
COARSE_STRIDE = 8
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


class PoseFit:
    """Residuals and analytic Jacobian of SKEL poses against :class:`Targets`."""

    def __init__(self, reference: SkelReference, betas: np.ndarray, targets: Targets) -> None:
        self.reference = reference
        self.betas = np.asarray(betas, dtype=np.float64)[None]
        self.targets = targets
        self.free = np.asarray(targets.free)
        free_set = set(self.free.tolist())
        self.tie = [(a, b) for a, b in zip(LUMBAR, THORAX, strict=True) if {a, b} <= free_set]

    def poses(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q = self.targets.base[rows].copy()
        q[:, self.free] = x[:, : len(self.free)]
        return q

    def _forward(self, x: np.ndarray, rows: np.ndarray):
        q = self.poses(x, rows)
        return q, self.reference.forward(q, self.betas, x[:, -3:], skin=False, skeleton_mesh=False)

    def residual(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q, out = self._forward(x, rows)
        t = self.targets
        parts = [
            W_ROT * vee_skew(t.rotations[rows] @ np.swapaxes(out.joints_ori[:, t.bones], -1, -2)),
            W_DIR * (self._directions(out.joints)[0] - t.directions[rows]),
            W_ROOT * (out.joints[:, list(HIPS)].mean(axis=1) - t.root[rows])[:, None],
        ]
        flat = [p.reshape(len(rows), -1) for p in parts]
        if self.tie:
            a, b = np.array(self.tie).T
            flat.append(W_TIE * (q[:, a] - q[:, b]))
        flat.append(W_PRIOR * (q[:, self.free] - t.base[rows][:, self.free]))
        return np.concatenate(flat, axis=1)

    def _directions(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pairs = self.targets.pairs
        vec = joints[:, pairs[:, 1]] - joints[:, pairs[:, 0]]
        length = np.linalg.norm(vec, axis=-1, keepdims=True)
        return vec / length, length

    def jacobian(self, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        q, out = self._forward(x, rows)
        t, free = self.targets, self.free
        omega = self.reference.world_dof_axes(self.betas, q, out.joint_transforms)[:, free]
        owner = DOF_JOINT[free]
        origin = out.joints[:, owner]  # (B, F, 3) joint each free DOF turns about
        batch, n_free = len(rows), len(free)
        blocks = []
        # Orientations: turning a bone by δω changes A = T·Rᵀ into A·exp(-[δω]), so the
        # residual moves by -L(A)·ω_k with L(A)·e_i = vee_skew(A·[e_i]×).
        mask = _ABOVE[t.bones][:, owner].astype(float)  # (S, F)
        error = t.rotations[rows] @ np.swapaxes(out.joints_ori[:, t.bones], -1, -2)
        lin = np.stack([vee_skew(error @ _CROSS[i]) for i in range(3)], axis=-1)  # (B, S, 3, 3)
        rot = -W_ROT * np.einsum("bsci,sf,bfi->bscf", lin, mask, omega)
        blocks.append(np.concatenate([rot, np.zeros(rot.shape[:3] + (3,))], axis=-1))
        # Directions: d(unit)/dq through ω_k × (p - o_k) at both ends.
        unit, length = self._directions(out.joints)

        def moved(joint_ids: np.ndarray) -> np.ndarray:  # (B, D, 3, F)
            strict = _ABOVE[joint_ids][:, owner] & (owner[None] != joint_ids[:, None])
            arm = out.joints[:, joint_ids][:, :, None] - origin[:, None]  # (B, D, F, 3)
            return np.swapaxes(np.cross(omega[:, None], arm), -1, -2) * strict[None, :, None]

        pairs = t.pairs
        delta = moved(pairs[:, 1]) - moved(pairs[:, 0])
        project = (np.eye(3) - unit[..., :, None] * unit[..., None, :]) / length[..., None]
        direc = W_DIR * np.einsum("bdij,bdjf->bdif", project, delta)
        blocks.append(np.concatenate([direc, np.zeros(direc.shape[:3] + (3,))], axis=-1))
        # Hip midpoint: the root DOFs move it; trans moves it one to one.
        hips = np.array(HIPS)
        root = moved(hips).mean(axis=1)[:, None]  # (B, 1, 3, F)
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


def fit_poses(
    reference: SkelReference,
    betas: np.ndarray,
    targets: Targets,
    initial: np.ndarray,
    *,
    iterations: int = 25,
) -> PoseSolution:
    """Solve every frame (see module doc); ``initial`` (N, 46 + 3) is ``[q, trans]``."""
    fit = PoseFit(reference, betas, targets)
    free = fit.free
    lower, upper = dof_bounds(free)
    x0 = np.concatenate([initial[:, free], initial[:, NUM_DOFS:]], axis=1)
    n = x0.shape[0]
    coarse = np.arange(0, n, COARSE_STRIDE)
    if len(coarse) > 2 and n > 2 * COARSE_STRIDE:
        sub = Targets(
            targets.bones, targets.rotations[coarse], targets.pairs, targets.directions[coarse],
            targets.root[coarse], targets.base[coarse], free,
        )  # fmt: skip
        sub_fit = PoseFit(reference, betas, sub)
        solved = least_squares(
            sub_fit.residual, x0[coarse], lower, upper, iterations=iterations,
            jacobian=sub_fit.jacobian,
        ).x  # fmt: skip
        frames = np.arange(n)
        x0 = np.stack([np.interp(frames, coarse, solved[:, c]) for c in range(x0.shape[1])], 1)
        x0[:, -3:] += initial[:, NUM_DOFS:] - np.stack(
            [np.interp(frames, coarse, initial[coarse, NUM_DOFS + c]) for c in range(3)], 1
        )
    solution = least_squares(
        fit.residual, x0, lower, upper, iterations=iterations, jacobian=fit.jacobian
    )
    rows = np.arange(n)
    return PoseSolution(fit.poses(solution.x, rows), solution.x[:, -3:], solution.iterations)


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

"""A sideways root shift that puts a reference's zero-moment point over its support.

Without a residual wrench only the floor can hold the body up, so the ground reaction must
pass through the support (the planted foot). A clip need not respect that: a synthetic or
retargeted walk whose pelvis does not sway over the stance foot asks for a ground reaction
outside it, and tracking it faithfully tips the body over the swing side. For a body
moving as a whole (the linear inverted pendulum of Kajita et al., "Biped walking pattern
generation by using preview control of zero-moment point", ICRA 2003) the zero-moment
point is ``p = c - h·c̈/(g + z̈)`` (``c`` the horizontal centre of mass, ``h`` its height);
shifting the root by ``Δ(t)`` moves it by ``Δ - h·Δ̈/(g + z̈)``. :func:`lateral_shift`
finds the smooth ``Δ`` that brings ``p`` to the centre of the planted feet, by sparse least
squares over the whole clip (weights: :data:`SHIFT_COST` on ``Δ``, :data:`JERK_COST` on
``Δ̈``), along the MuJoCo world's x axis (the body's left-right at the start of the clip;
SKEL's x too). The feet must stay where the clip puts them, so :func:`keep_feet` then
re-solves the leg joints (hip, knee, ankle, subtalar) of each frame by damped
least-squares inverse kinematics until each calcaneus has its unshifted pose again.
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from skel2mjcf.mjcf.scene import colliding_geoms
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES
from skel2mjcf.tracking.chain import BodyChain, quat_matrix

#: Least-squares weights relative to the ZMP error (m): a shift of 5 cm costs as much as
#: 1 cm of ZMP error, a shift acceleration of 1 m/s² as much as 1 cm.
SHIFT_COST = (0.01 / 0.05) ** 2
JERK_COST = 0.01**2
LATERAL_AXIS = 0  # MuJoCo world x = SKEL x
SIDES = ("r", "l")
#: The bodies of a foot that touch the floor.
FOOT = ("calcn", "toes")
#: The leg DOFs the inverse kinematics moves, and its iterations and damping (m², rad²).
IK_LEG_DOFS = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle",
            "subtalar_angle")  # fmt: skip
IK_ITERATIONS = 8
IK_DAMPING = 1e-6
#: The damping for the larger root offsets of the residual reduction (a few cm, through a
#: nearly straight stance knee, where the leg's Jacobian loses rank): enough that such a
#: knee is not thrown to a joint limit by one step.
OFFSET_IK_DAMPING = 1e-4


def centre_of_mass(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass (T, 3), MuJoCo world, for each row of ``qpos``."""
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), 3))
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        out[i] = data.subtree_com[0]
    return out


def zero_moment_point(com: np.ndarray, dt: float, gravity: float) -> tuple[np.ndarray, ...]:
    """Horizontal zero-moment point (T, 2) of a centre-of-mass path (T, 3) sampled every
    ``dt`` s, and the factor ``h/(g + z̈)`` (T,) that maps a horizontal shift's acceleration
    onto it."""
    acc = np.gradient(np.gradient(com, dt, axis=0), dt, axis=0)
    factor = com[:, 2] / np.maximum(gravity + acc[:, 2], 0.1 * gravity)
    return com[:, :2] - factor[:, None] * acc[:, :2], factor


def support_centres(
    model: mujoco.MjModel, qpos: np.ndarray, clearance: np.ndarray, planted: float
) -> tuple[np.ndarray, np.ndarray]:
    """Mean horizontal position (T, 2) of the colliding geoms of the bodies within
    ``planted`` m of the floor (``clearance`` (T, nbody)), and whether any is (T,)."""
    data = mujoco.MjData(model)
    colliding = colliding_geoms(model)
    centres = np.zeros((len(qpos), 2))
    supported = np.zeros(len(qpos), dtype=bool)
    for i, row in enumerate(qpos):
        geoms = colliding[clearance[i, model.geom_bodyid[colliding]] < planted]
        if geoms.size == 0:
            continue
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        centres[i] = data.geom_xpos[geoms, :2].mean(axis=0)
        supported[i] = True
    return centres, supported


def second_difference(n: int, dt: float) -> scipy.sparse.csr_matrix:
    """The (n, n) sparse operator of the second derivative of ``n`` ≥ 3 samples ``dt`` s
    apart (central differences; the end rows repeat their neighbours')."""
    second = (
        scipy.sparse.diags(
            [np.ones(n - 2), -2 * np.ones(n - 2), np.ones(n - 2)], [0, 1, 2], shape=(n - 2, n)
        ).tocsr()
        / dt**2
    )
    return scipy.sparse.vstack([second[:1], second, second[-1:]]).tocsr()


def lateral_shift(
    zmp: np.ndarray, factor: np.ndarray, centres: np.ndarray, supported: np.ndarray, dt: float
) -> np.ndarray:
    """The smooth sideways shift Δ (T,) m minimising, over the clip,
    ``Σ_supported (p + Δ - factor·Δ̈ - centre)² + SHIFT_COST·Δ² + JERK_COST·Δ̈²``."""
    n = len(zmp)
    if n < 3:
        return np.zeros(n)
    second = second_difference(n, dt)
    weight = scipy.sparse.diags(supported.astype(float))
    zmp_rows = weight @ (scipy.sparse.identity(n) - scipy.sparse.diags(factor) @ second)
    lhs = scipy.sparse.vstack([
        zmp_rows, np.sqrt(SHIFT_COST) * scipy.sparse.identity(n), np.sqrt(JERK_COST) * second
    ]).tocsc()  # fmt: skip
    target = supported * (centres[:, LATERAL_AXIS] - zmp[:, LATERAL_AXIS])
    rhs = np.concatenate([target, np.zeros(2 * n)])
    return scipy.sparse.linalg.spsolve((lhs.T @ lhs).tocsc(), lhs.T @ rhs)


def quat_difference(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """The rotation (..., 3) rad, axis times angle in ``qb``'s frame, that turns the unit
    quaternions ``qb`` (..., 4) into ``qa`` (..., 4): ``mju_subQuat`` for many at once
    (the shorter way round)."""
    w = qb[..., :1] * qa[..., :1] + (qb[..., 1:] * qa[..., 1:]).sum(axis=-1, keepdims=True)
    axis = (
        qb[..., :1] * qa[..., 1:] - qa[..., :1] * qb[..., 1:] - np.cross(qb[..., 1:], qa[..., 1:])
    )
    sine = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = 2 * np.arctan2(sine, w)
    angle = np.where(angle > np.pi, angle - 2 * np.pi, angle)
    return np.where(sine > 1e-15, axis * angle / np.maximum(sine, 1e-15), 0.0)


class LegSolver:
    """Damped least-squares inverse kinematics of one leg (hip, knee, ankle, subtalar:
    :data:`IK_LEG_DOFS`, within the joint ranges) that brings its calcaneus body to a world
    pose, the root and every other joint held; ``damping`` m², rad²."""

    def __init__(
        self, model: mujoco.MjModel, mapping, side: str, damping: float = IK_DAMPING
    ) -> None:
        self.damping = damping
        dofs = [DOF_NAMES.index(f"{name}_{side}") for name in IK_LEG_DOFS]
        self.adr = mapping.hinge_adr[dofs]
        self.vel = np.array([model.joint(DOF_NAMES[k]).dofadr[0] for k in dofs])
        self.low, self.high = (DOF_RANGES[dofs] * mapping.hinge_scale[dofs, None]).T
        self.body = model.body(f"calcn_{side}").id
        self.chain = BodyChain.to_body(model, self.body)

    def solve(
        self, qpos: np.ndarray, position: np.ndarray, quat: np.ndarray, iterations: int
    ) -> np.ndarray:
        """``qpos`` (n, nq), each row with this leg's hinges moved, in ``iterations``
        Gauss-Newton steps, toward the calcaneus at world ``position`` (n, 3) m with
        orientation ``quat`` (n, 4) (:func:`solve_legs` of this leg alone)."""
        return solve_legs([self], qpos, position[None], quat[None], iterations)


def solve_legs(
    legs: list[LegSolver],
    qpos: np.ndarray,
    position: np.ndarray,
    quat: np.ndarray,
    iterations: int,
) -> np.ndarray:
    """``qpos`` (n, nq), each row with the hinges of each of ``legs`` (of one model, on
    different legs) moved, in ``iterations`` Gauss-Newton steps, toward its calcaneus at
    world ``position`` (L, n, 3) m with orientation ``quat`` (L, n, 4). The rows, and the
    legs, are independent (one leg's hinges do not move the other's calcaneus): each
    iteration computes each leg's calcaneus frame and Jacobian for all rows at once
    (:class:`~skel2mjcf.tracking.chain.BodyChain`) and solves every row's damped normal
    equations at once."""
    out = np.array(qpos, dtype=float)
    for _ in range(iterations):
        for k, leg in enumerate(legs):
            frame_pos, frame_quat, axes = leg.chain.frames(out)
            moved = leg.chain.jacobian(frame_pos, axes, leg.vel)
            turn = quat_matrix(frame_quat) @ quat_difference(quat[k], frame_quat)[..., None]
            error = np.concatenate([position[k] - frame_pos, turn[..., 0]], axis=1)
            transposed = moved.transpose(0, 2, 1)
            normal = transposed @ moved + leg.damping * np.eye(leg.vel.size)
            step = np.linalg.solve(normal, transposed @ error[..., None])[..., 0]
            out[:, leg.adr] = np.clip(out[:, leg.adr] + step, leg.low, leg.high)
    return out


def keep_feet(
    model: mujoco.MjModel,
    mapping,
    qpos: np.ndarray,
    targets: np.ndarray,
    damping: float = IK_DAMPING,
) -> np.ndarray:
    """``qpos`` (T, nq) with the leg hinges changed so that each calcaneus body has the pose
    it has in ``targets`` (T, nq) (:class:`LegSolver`, :data:`IK_ITERATIONS` steps of
    ``damping``)."""
    legs = [LegSolver(model, mapping, side, damping) for side in SIDES]
    goals = [leg.chain.frames(np.asarray(targets, dtype=float))[:2] for leg in legs]
    position, quat = (np.stack([goal[k] for goal in goals]) for k in range(2))
    return solve_legs(legs, qpos, position, quat, IK_ITERATIONS)

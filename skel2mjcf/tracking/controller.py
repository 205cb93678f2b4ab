"""The tracking controller: inverse dynamics with PD feedback and contact-force distribution.

Each control step, at the simulated state ``(q, v)``:

1. **Desired acceleration** (computed-torque control): ``a = a_ref + kp·(q_ref ⊖ q) +
   kd·(v_ref - v)`` on every DOF (root included), ``kp = ω²``, ``kd = 2ζω``. Feeding ``a``
   through the inverse dynamics multiplies the PD gains by the joint-space inertia matrix
   ``M(q)``: every joint gets the same closed-loop bandwidth ω whatever it carries, the
   consistent form of inertia-scaled PD gains (Craig, *Introduction to Robotics*, ch. 10).
   At the reference state ``a = a_ref``: the inverse-dynamics feedforward of the reference.
2. **Inverse dynamics** with the coupling constraints: ``mujoco.mj_inverse`` (contacts and
   joint limits off, the spine/scapula equality constraints on) gives
   ``τ(a) = M·a + c - passive - J_eqᵀ·f_eq(a)``, affine in ``a`` with slope
   ``H = M + J_eqᵀ·D·J_eq`` (MuJoCo's soft equality force is ``f_eq = -D·(J_eq·a - a_ref)``).
   The unactuated slides must need no force, so their accelerations are solved from
   ``τ_slides(a) = 0`` (a 20×20 linear system): the remaining ``τ`` is exactly what the
   simulation's own soft couplings need from the hinges and the root.
3. **Contact forces.** The root rows of ``τ`` are the 6-D wrench the ground must supply.
   It is distributed over the current floor contacts (MuJoCo reports them from
   ``CONTACT_GAP`` away, without force until they touch) of the bodies the reference
   has on the floor too (clearance below ``PLANTED_HEIGHT``, before the reference's
   lift out of the floor), by non-negative least
   squares on a 4-sided friction pyramid per contact (friction scaled by ``friction_margin`` < 1 to
   stay inside the real cone), weighing the root wrench error (in units of
   ``ROOT_TOLERANCE`` body weights) against each motor's torque relative to its strength,
   so the load goes where the motors can carry it (static optimisation's effort
   criterion). The hinge torques become ``τ_h - J_hᵀ·f``: the joints push against the
   ground the way those contact forces need ("contact-consistent" inverse dynamics).
4. **Residual.** What the contacts cannot supply, ``τ_root - J_rootᵀ·f``, is the residual
   root wrench (the residual forces of OpenSim's RRA, Delp et al. 2007): applied on the
   free joint in residual mode, penalised (the contacts carry all they can first, step 3),
   capped (:func:`capped_residual`: at most 1 BW, never pulling the body down) and
   low-passed (:meth:`TrackingController.applied_residual`); what is not applied changes
   the root's acceleration as below.
   **Without residual** steps 3-4 are one whole-body least-squares problem instead (a
   contact-consistent inverse dynamics, as in the task-space QP controllers of humanoid
   robotics): unknowns are the changes ``x`` of the root and hinge accelerations from
   step 1, the friction-pyramid weights ``w ≥ 0`` of the floor contacts of the bodies the
   reference has planted or that touch the floor, and the motor torques ``τ_m`` within
   their ranges. Rows: the equations of motion of the root and hinges,
   ``τ(a) + H·x - Jᵀ·w = Sᵀ·τ_m`` (root rows: no force, weighted as in step 3);
   each motor's torque relative to its strength; ``x`` itself (root: per
   ``ROOT_LINEAR_ACCELERATION``/``ROOT_ANGULAR_ACCELERATION``, hinges: per
   ``HINGE_ACCELERATION`` or per ``HINGE_TORQUE`` of the generalized force it needs,
   ``M_ii·x_i``, whichever is stricter, so that the trunk, which moves the most mass, bends
   least); and the touching contact points' acceleration ``J·(a + x) + J̇·v``, which should
   stop their sliding (``-CONTACT_DAMPING·v_c``, per ``SLIP_ACCELERATION``). A contact
   reported from ``CONTACT_GAP`` away that does not touch yet gets no such row: holding
   its point still would brake a landing heel above the floor, which then takes no load
   and leaves the push-off foot alone with the body's weight, its ankle saturating and
   its load rocking between toe corners step to step. The body balances
   by what the floor can push, and the joints give way where that costs least. Whatever
   root force is still left changes the root acceleration (by ``-H_rr⁻¹·left``, ``H_rr``
   the root block of the slope of ``τ(a)``; the hinges are corrected for it).
5. **Motors.** ``ctrl = τ/gear`` clipped to ``ctrlrange`` (saturation is reported).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import nnls

from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.reference import PLANTED_HEIGHT, ReferenceMotion
from skel2mjcf.tracking.supports import is_support

#: Root wrench error (fraction of body weight) that costs as much as a motor at full strength
#: when the contact forces are chosen.
ROOT_TOLERANCE = 0.001
#: Contacts are detected (without force) from this far above the floor (m).
CONTACT_GAP = 0.01
#: Without residual (step 4): the acceleration changes that cost as much as a motor at full
#: strength (root linear m/s², root angular rad/s², hinges rad/s², hinges by the
#: generalized force of the change N·m), the acceleration of a supporting contact point
#: (m/s²) that costs as much, and the damping (1/s) that stops its sliding.
ROOT_LINEAR_ACCELERATION = 2.0
ROOT_ANGULAR_ACCELERATION = 0.5
HINGE_ACCELERATION = 20.0
HINGE_TORQUE = 20.0
SLIP_ACCELERATION = 0.05
CONTACT_DAMPING = 60.0
#: How many times the torques out of their motors' range are fixed and the rest re-solved.
TORQUE_PASSES = 4
#: Residual mode's bounds: the residual force at most this many body weights, its torque
#: at most this many body weights times one metre.
RESIDUAL_FORCE_CAP = 1.0
RESIDUAL_TORQUE_CAP = 0.25
#: Time constant (s) of the first-order low-pass through which the applied residual follows
#: the capped one.
RESIDUAL_TIME = 0.01


def capped_residual(wrench: np.ndarray, weight: float) -> np.ndarray:
    """The root wrench (6,) (force N, torque N·m, world z up) with its vertical force made
    one-sided (it may hold the body up, never pull it toward the floor: a clip whose root
    falls faster than gravity, as the bundled walk's does for 50 ms before each heel
    strike, is followed only as fast as gravity takes the body), then scaled down, force
    and torque separately, to at most :data:`RESIDUAL_FORCE_CAP` ``weight`` (N) and
    :data:`RESIDUAL_TORQUE_CAP` ``weight``·1 m: the residual assist stays bounded, and
    what it cannot give changes the root's acceleration instead."""
    out = np.array(wrench, dtype=float)
    out[2] = max(out[2], 0.0)
    for part, cap in ((slice(0, 3), RESIDUAL_FORCE_CAP), (slice(3, 6), RESIDUAL_TORQUE_CAP)):
        size = float(np.linalg.norm(out[part]))
        if size > cap * weight:
            out[part] *= cap * weight / size
    return out


@dataclass(frozen=True)
class Gains:
    """Feedback gains: natural frequency ``omega`` (rad/s) and damping ratio of the error
    dynamics of every joint; ``root_omega`` for the root (default: ``omega``)."""

    omega: float = 30.0
    damping: float = 1.0
    root_omega: float | None = None
    friction_margin: float = 0.7

    def __post_init__(self) -> None:
        for name in ("omega", "damping", "friction_margin"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.root_omega is not None and self.root_omega < 0:
            raise ValueError(f"root_omega must be >= 0, got {self.root_omega}")


@dataclass(frozen=True)
class Command:
    """One control step: motor ``ctrl`` (nu,), the torque asked of each motor (nu,) N·m,
    the root residual wrench (6,) (world force N, local torque N·m), the planned total
    contact force (3,) N, world frame, and the planned accelerations (nv,) (those of step 1,
    changed by step 4 without residual; the slides' are not planned)."""

    ctrl: np.ndarray
    torque: np.ndarray
    residual: np.ndarray
    contact_force: np.ndarray
    acceleration: np.ndarray


def floor_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, floor: int | np.ndarray
) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float, float]]:
    """Contacts in ``data`` with the ``floor`` geom (or any of several support geoms: the
    floor and the props, :func:`~.supports.support_geoms`): (body, point (3,), normal (3,)
    out of the support, tangents (2, 3), friction coefficient, distance (m, < 0:
    penetrating)), world frame."""
    contacts = data.contact
    geoms = contacts.geom
    index = np.flatnonzero(is_support(geoms, floor).any(axis=1))
    if index.size == 0:
        return []
    foot_is_second = is_support(geoms[index, 0], floor)
    other = np.where(foot_is_second, geoms[index, 1], geoms[index, 0])
    frames = contacts.frame[index].reshape(-1, 3, 3)
    normals = np.where(foot_is_second[:, None], frames[:, 0], -frames[:, 0])
    return [(int(body), point, normal, tangents, float(friction), float(distance))
            for body, point, normal, tangents, friction, distance in zip(
                model.geom_bodyid[other], contacts.pos[index], normals, frames[:, 1:],
                contacts.friction[index, 0], contacts.dist[index], strict=True)]  # fmt: skip


def contact_basis(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    contacts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]],
    friction_margin: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces (nv, 4·n) of unit forces along the friction-pyramid edges of each
    contact, and the world directions of those edges (4·n, 3)."""
    if not contacts:
        return np.zeros((model.nv, 0)), np.zeros((0, 3))
    columns, directions = [], []
    jacp = np.zeros((3, model.nv))
    edges = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    for body, point, normal, tangents, friction, _ in contacts:
        mujoco.mj_jac(model, data, jacp, None, point, body)
        edge = normal + friction_margin * friction * (edges @ tangents)
        directions.append(edge)
        columns.append(jacp.T @ edge.T)
    return np.concatenate(columns, axis=1), np.concatenate(directions)


class TrackingController:
    """Computes the motor commands that track ``reference`` (see the module docstring)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        layout: ModelLayout,
        reference: ReferenceMotion,
        floor: int | np.ndarray,
        gains: Gains | None = None,
        residual: bool = True,
    ) -> None:
        self.model = model
        self.residual = residual
        self.layout = layout
        self.reference = reference
        self.floor = floor
        self.gains = gains or Gains()
        self.inverse_model = copy.copy(model)
        off = mujoco.mjtDisableBit
        self.inverse_model.opt.disableflags |= (
            off.mjDSBL_CONTACT | off.mjDSBL_LIMIT | off.mjDSBL_FRICTIONLOSS
        )
        self.inverse_model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.inverse_data = mujoco.MjData(self.inverse_model)
        g = self.gains
        root_omega = g.omega if g.root_omega is None else g.root_omega
        self.kp = np.full(model.nv, g.omega**2)
        self.kd = np.full(model.nv, 2 * g.damping * g.omega)
        self.kp[layout.root_dofs] = root_omega**2
        self.kd[layout.root_dofs] = 2 * g.damping * root_omega
        self.gravity = float(np.linalg.norm(model.opt.gravity))
        #: the DOFs whose accelerations the controller chooses: root, then the hinges
        self.free_dofs = np.concatenate([layout.root_dofs, layout.actuator_dofs])
        #: the slide-slide and slide-free blocks of the inverse dynamics' slope
        self._slide_blocks = (np.ix_(layout.slide_dofs, layout.slide_dofs),
                              np.ix_(layout.slide_dofs, self.free_dofs))  # fmt: skip
        self._root_weight = 1.0 / np.repeat(
            [ROOT_LINEAR_ACCELERATION, ROOT_ANGULAR_ACCELERATION], 3
        )
        self._error = np.zeros(model.nv)
        self._mass_matrix = np.zeros((model.nv, model.nv))
        #: the residual applied at the last step (residual mode's low-pass state)
        self._applied = np.zeros(6)

    def desired_acceleration(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """``a_ref + kp·(q_ref ⊖ q) + kd·(v_ref - v)`` (nv,) at reference step ``step``."""
        ref = self.reference
        mujoco.mj_differentiatePos(self.model, self._error, 1.0, data.qpos, ref.qpos[step])
        return ref.qacc[step] + self.kp * self._error + self.kd * (ref.qvel[step] - data.qvel)

    def inverse_dynamics(
        self, data: mujoco.MjData, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Generalized force (nv,) that gives the hinge and root accelerations ``acc`` at the
        state of ``data`` with zero force on the coupled slides (step 2 of the module doc),
        and its slope (nv, 6 + nu) with respect to the root and hinge accelerations (slides
        re-solved)."""
        model, inv, layout = self.inverse_model, self.inverse_data, self.layout
        inv.qpos[:] = data.qpos
        inv.qvel[:] = data.qvel
        inv.qacc[:] = acc
        mujoco.mj_inverse(model, inv)
        force = inv.qfrc_inverse.copy()
        mujoco.mj_fullM(model, inv, self._mass_matrix)
        jac = inv.efc_J[: inv.nefc * model.nv].reshape(inv.nefc, model.nv)
        slope = self._mass_matrix + jac.T @ (inv.efc_D[: inv.nefc, None] * jac)
        slides, free = layout.slide_dofs, self.free_dofs
        free_slope = slope[:, free]
        if slides.size:
            slide_slide, slide_free = self._slide_blocks
            solve = np.linalg.solve(
                slope[slide_slide], np.column_stack([-force[slides], -slope[slide_free]])
            )
            force += slope[:, slides] @ solve[:, 0]
            free_slope = free_slope + slope[:, slides] @ solve[:, 1:]
            force[slides] = 0.0
            free_slope[slides] = 0.0
        return force, free_slope

    def planned_contacts(
        self, data: mujoco.MjData, step: int
    ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float, float]]:
        """The floor contacts the plan may lean on: those of bodies that the clip has on
        the floor too (clearance below :data:`PLANTED_HEIGHT` before the reference's lift
        out of the floor, which raises the whole body by the deepest foot's geoms and so
        leaves the other foot hovering a few mm in double support; a body lowered onto its
        standing feet is not raised back for this); a foot the clip lifts or swings gets no
        planned load."""
        clearance = self.reference.clearance[step] - max(self.reference.lift[step], 0.0)
        return [c for c in floor_contacts(self.model, data, self.floor)
                if clearance[c[0]] < PLANTED_HEIGHT]  # fmt: skip

    def distribute(
        self, data: mujoco.MjData, step: int, force: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Contact forces for the root wrench in ``force``: returns ``force - Jᵀf`` (nv,)
        and the total contact force (3,) N, world frame."""
        contacts = self.planned_contacts(data, step)
        basis, directions = contact_basis(self.model, data, contacts, self.gains.friction_margin)
        if basis.shape[1] == 0:
            return force, np.zeros(3)
        layout = self.layout
        # rows: the root wrench in units of ROOT_TOLERANCE·m·g, then each motor's torque
        # in units of its strength (so f also minimises the motors' relative effort)
        root_scale = 1.0 / (ROOT_TOLERANCE * layout.mass * self.gravity)
        effort = 1.0 / layout.gear[:, None]
        lhs = np.vstack([root_scale * basis[layout.root_dofs],
                         effort * basis[layout.actuator_dofs]])  # fmt: skip
        rhs = np.concatenate([root_scale * force[layout.root_dofs],
                              effort[:, 0] * force[layout.actuator_dofs]])  # fmt: skip
        weights, _ = nnls(lhs, rhs, maxiter=50 * basis.shape[1])
        return force - basis @ weights, directions.T @ weights

    def acceleration_weight(self) -> np.ndarray:
        """Weights (6 + nu,) of the root and hinge acceleration changes in step 4: the root's
        fixed, each hinge's the larger of ``1/HINGE_ACCELERATION`` and its inertia (the mass
        matrix's diagonal at the state of the last :meth:`inverse_dynamics`) over
        :data:`HINGE_TORQUE`, so that a hinge moving much mass is changed least."""
        hinges = self.layout.actuator_dofs
        inertia = self._mass_matrix[hinges, hinges]
        return np.concatenate(
            [self._root_weight, np.maximum(inertia / HINGE_TORQUE, 1.0 / HINGE_ACCELERATION)]
        )

    def contact_motion(
        self, data: mujoco.MjData, contacts: list
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Of each contact point (3·n rows, world frame): the Jacobian (3n, nv), the
        velocity-product acceleration ``J̇·v`` (3n,) and the velocity (3n,)."""
        jacp, jacdot = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        jac, bias = [], []
        for body, point, *_ in contacts:
            mujoco.mj_jac(self.model, data, jacp, None, point, body)
            mujoco.mj_jacDot(self.model, data, jacdot, None, point, body)
            jac.append(jacp.copy())
            bias.append(jacdot @ data.qvel)
        jac = np.vstack(jac)
        return jac, np.concatenate(bias), jac @ data.qvel

    def balance(
        self,
        data: mujoco.MjData,
        step: int,
        acc: np.ndarray,
        force: np.ndarray,
        slope: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Contact forces and acceleration changes without residual (step 4 of the module
        doc): returns the generalized force (nv,) left after the contacts, the planned
        accelerations (nv, slides excepted), the root wrench that the desired accelerations
        ask and the contacts do not supply (6,), and the total contact force (3,)."""
        layout, free = self.layout, self.free_dofs
        root = layout.root_dofs
        clearance = self.reference.clearance[step]
        contacts = [c for c in floor_contacts(self.model, data, self.floor)
                    if clearance[c[0]] < PLANTED_HEIGHT or c[5] <= 0]  # fmt: skip
        basis, directions = contact_basis(self.model, data, contacts, self.gains.friction_margin)
        nx, nw, nu = free.size, basis.shape[1], layout.actuator_dofs.size
        scale = 1.0 / (ROOT_TOLERANCE * layout.mass * self.gravity)
        # bounded least squares in z = (change of the free accelerations, contact weights,
        # motor torques): the dynamics of the free DOFs (scaled as the root wrench), the
        # motors' relative effort, small changes, supporting contacts not sliding
        motor = np.zeros((nx, nu))
        motor[root.size :] = np.eye(nu)
        rows = [
            np.hstack([scale * slope[free], -scale * basis[free], -scale * motor]),
            np.hstack([np.zeros((nu, nx + nw)), np.diag(1.0 / layout.gear)]),
            np.hstack([np.diag(self.acceleration_weight()), np.zeros((nx, nw + nu))]),
        ]
        rhs = [-scale * force[free], np.zeros(nu), np.zeros(nx)]
        touching = [c for c in contacts if c[5] <= 0]
        if touching:
            jac, bias, velocity = self.contact_motion(data, touching)
            rows.append(np.hstack([jac[:, free], np.zeros((jac.shape[0], nw + nu))])
                        / SLIP_ACCELERATION)  # fmt: skip
            rhs.append((-CONTACT_DAMPING * velocity - bias - jac @ acc) / SLIP_ACCELERATION)
        lhs, rhs = np.vstack(rows), np.concatenate(rhs)
        change, weights = self._solve_bounded(lhs, rhs, nx, nw)
        unmet = force[root] - basis[root] @ weights
        force = force + slope @ change - basis @ weights
        planned = acc.copy()
        planned[free] += change
        return force, planned, unmet, directions.T @ weights

    def residual_wrench(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """The root wrench (6,) that the floor contacts cannot supply for the desired
        accelerations (steps 1-4 of the module doc, residual mode), whichever mode the
        controller runs in."""
        force, _ = self.inverse_dynamics(data, self.desired_acceleration(data, step))
        return self.distribute(data, step, force)[0][self.layout.root_dofs]

    def applied_residual(self, wrench: np.ndarray) -> np.ndarray:
        """The residual (6,) applied this step for the root ``wrench`` (6,) the contacts
        leave: :func:`capped_residual`, through a first-order low-pass of
        :data:`RESIDUAL_TIME` s (penalising quick changes: a one-step spike, such as a
        contact's bounce, is not met by a one-step push, and what is not applied changes
        the root's acceleration instead, as what the cap leaves does). Call once per
        simulated step, in order."""
        capped = capped_residual(wrench, self.layout.mass * self.gravity)
        rate = min(1.0, self.model.opt.timestep / RESIDUAL_TIME)
        self._applied += rate * (capped - self._applied)
        return self._applied.copy()

    def _solve_bounded(
        self, lhs: np.ndarray, rhs: np.ndarray, nx: int, nw: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``min |lhs·z - rhs|`` over z = (accelerations (nx,), contact weights (nw,) ≥ 0,
        motor torques within their ranges): the accelerations and free torques are
        eliminated (``z_u = lhs_u⁺·(rhs - lhs_w·w)``), non-negative least squares gives the
        weights; torques found out of range are fixed at the range's end and the rest is
        solved again (at most :data:`TORQUE_PASSES` times)."""
        layout = self.layout
        lo, hi = layout.torque_limits.T
        lhs_w, lhs_t = lhs[:, nx : nx + nw], lhs[:, nx + nw :]
        fixed = np.zeros(lo.size, dtype=bool)
        torque = np.zeros(lo.size)
        for _ in range(TORQUE_PASSES):
            lhs_u = np.hstack([lhs[:, :nx], lhs_t[:, ~fixed]])
            target = rhs - lhs_t[:, fixed] @ torque[fixed]
            weights = np.zeros(nw)
            if nw:
                span = np.linalg.qr(lhs_u)[0]
                weights = nnls(lhs_w - span @ (span.T @ lhs_w), target - span @ (span.T @ target),
                               maxiter=50 * nw)[0]  # fmt: skip
            free = np.linalg.lstsq(lhs_u, target - lhs_w @ weights, rcond=None)[0]
            torque[~fixed] = free[nx:]
            out = ~fixed & ((torque < lo) | (torque > hi))
            if not out.any():
                break
            torque[out] = np.clip(torque[out], lo[out], hi[out])
            fixed |= out
        return free[:nx], weights

    def __call__(self, data: mujoco.MjData, step: int) -> Command:
        """The command at reference step ``step`` for the state in ``data`` (after
        ``mj_step1``: kinematics and contacts of the current state are computed)."""
        acc = self.desired_acceleration(data, step)
        force, slope = self.inverse_dynamics(data, acc)
        root = self.layout.root_dofs
        if self.residual:
            force, contact = self.distribute(data, step, force)
            residual = self.applied_residual(force[root])
            force[root] -= residual
        else:
            force, acc, residual, contact = self.balance(data, step, acc, force, slope)
        # what the contacts (and the capped residual) still cannot give changes the root's
        # acceleration
        root_slope = slope[:, : root.size]
        change = np.linalg.solve(root_slope[root], -force[root])
        force += root_slope @ change
        acc[root] += change
        torque = force[self.layout.actuator_dofs]
        lo, hi = self.layout.ctrl_range.T
        ctrl = np.clip(torque / self.layout.gear, lo, hi)
        return Command(ctrl, torque, residual, contact, acc)

"""Kinematics of one body's chain for many poses at once: ``mj_kinematics`` and
``mj_jacBody`` of that body, batched in numpy.

The reference's inverse kinematics (:func:`~skel2mjcf.tracking.balance.solve_legs`) needs the
calcaneus frame and its Jacobian for every frame of a clip, several times over. Done pose by
pose through MuJoCo, nearly all of the time is Python's per-call overhead; the few bodies
from the root to the calcaneus, composed for all poses at once, give the same frames (to
round-off) in a few numpy operations. The composition is MuJoCo's own (``mj_kinematics``):
a body's frame is its parent's moved by ``body_pos``, turned by ``body_quat``, then by each
of its joints in order (a hinge about its axis through its anchor, a slide along its axis,
by ``qpos - qpos0``; a ball by its quaternion; a free joint sets the frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_FREE, _BALL, _SLIDE, _HINGE = (int(kind) for kind in (
    mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL, mujoco.mjtJoint.mjJNT_SLIDE,
    mujoco.mjtJoint.mjJNT_HINGE))  # fmt: skip


def _multiply(a: tuple, b: tuple) -> tuple:
    """Quaternion product ``a·b``, each a tuple (w, x, y, z) of arrays or scalars (the
    poses' components side by side: no small axis for numpy to loop over)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _rotate(quat: tuple, vector: np.ndarray) -> tuple:
    """The vector (3,) turned by the unit quaternions ``quat`` ((w, x, y, z) arrays), as a
    tuple of its (x, y, z) arrays: ``v + w·t + u×t`` with ``t = 2·u×v``."""
    w, x, y, z = quat
    tx, ty, tz = (2 * (y * vector[2] - z * vector[1]), 2 * (z * vector[0] - x * vector[2]),
                  2 * (x * vector[1] - y * vector[0]))  # fmt: skip
    return (vector[0] + w * tx + y * tz - z * ty, vector[1] + w * ty + z * tx - x * tz,
            vector[2] + w * tz + x * ty - y * tx)  # fmt: skip


def _normalized(quat: tuple) -> tuple:
    norm = np.sqrt(sum(c * c for c in quat))
    return tuple(c / norm for c in quat)


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (w, x, y, z), as
    ``mju_quat2Mat``."""
    w, x, y, z = np.moveaxis(quat, -1, 0)
    return np.stack(
        [
            np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
        ],
        axis=-2,
    )


@dataclass(frozen=True)
class BodyChain:
    """The bodies from the root of ``model``'s tree to ``body`` (root first), for
    :meth:`frames` and :meth:`jacobian` of ``body`` over many poses."""

    model: mujoco.MjModel
    body: int
    bodies: tuple[int, ...]

    @classmethod
    def to_body(cls, model: mujoco.MjModel, body: int) -> BodyChain:
        chain = []
        while body > 0:
            chain.append(body)
            body = int(model.body_parentid[body])
        return cls(model, chain[0], tuple(reversed(chain)))

    def frames(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, tuple]]:
        """For each row of ``qpos`` (n, nq): the body's world position (n, 3) m and unit
        quaternion (n, 4), and per hinge or slide DOF of the chain (its ``dofadr``) the
        joint's world anchor (n, 3) m and axis (n, 3), as ``mj_kinematics`` leaves them in
        ``xanchor`` and ``xaxis``."""
        model, n = self.model, len(qpos)
        pos: tuple = (np.zeros(n),) * 3
        quat: tuple = (np.ones(n), *(np.zeros(n),) * 3)
        axes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for body in self.bodies:
            first, count = model.body_jntadr[body], model.body_jntnum[body]
            if count == 1 and model.jnt_type[first] == _FREE:
                adr = model.jnt_qposadr[first]
                pos = tuple(qpos[:, adr + i] for i in range(3))
                quat = _normalized(tuple(qpos[:, adr + 3 + i] for i in range(4)))
                continue
            pos = tuple(p + r for p, r in zip(pos, _rotate(quat, model.body_pos[body]),
                                              strict=True))  # fmt: skip
            quat = _multiply(quat, tuple(model.body_quat[body]))
            for joint in range(first, first + count):
                kind, adr = int(model.jnt_type[joint]), model.jnt_qposadr[joint]
                offset = model.jnt_pos[joint]
                axis = _rotate(quat, model.jnt_axis[joint])
                anchor = tuple(p + r for p, r in zip(pos, _rotate(quat, offset), strict=True))
                if kind == _SLIDE:
                    amount = qpos[:, adr] - model.qpos0[adr]
                    pos = tuple(p + a * amount for p, a in zip(pos, axis, strict=True))
                elif kind == _HINGE:
                    half = 0.5 * (qpos[:, adr] - model.qpos0[adr])
                    sine = np.sin(half)
                    quat = _multiply(
                        quat, (np.cos(half), *(sine * c for c in model.jnt_axis[joint]))
                    )
                elif kind == _BALL:
                    quat = _multiply(quat, _normalized(tuple(qpos[:, adr + i] for i in range(4))))
                else:
                    raise ValueError(f"joint {joint}: a free joint below the root")
                if kind in (_HINGE, _BALL):
                    pos = tuple(a - r for a, r in zip(anchor, _rotate(quat, offset), strict=True))
                if kind != _BALL:
                    axes[int(model.jnt_dofadr[joint])] = (np.stack(anchor, -1), np.stack(axis, -1))
            quat = _normalized(quat)
        return np.stack(pos, -1), np.stack(quat, -1), axes

    def jacobian(
        self, pos: np.ndarray, axes: dict[int, tuple[np.ndarray, np.ndarray]], dofs: np.ndarray
    ) -> np.ndarray:
        """The Jacobian (n, 6, len(dofs)) of the body's frame origin at ``pos`` (n, 3)
        (translation rows, then rotation rows; world frame) with respect to the hinge and
        slide DOFs ``dofs`` (``mj_jacBody``'s columns of those DOFs), from :meth:`frames`'
        ``axes``; a DOF off the chain moves nothing (a zero column)."""
        out = np.zeros((len(pos), 6, len(dofs)))
        for column, dof in enumerate(dofs):
            if int(dof) not in axes:
                continue
            anchor, axis = axes[int(dof)]
            joint = self.model.dof_jntid[dof]
            if self.model.jnt_type[joint] == _SLIDE:
                out[:, :3, column] = axis
            else:
                out[:, :3, column] = np.cross(axis, pos - anchor)
                out[:, 3:, column] = axis
        return out

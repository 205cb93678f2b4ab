"""Exact conversion between SKEL poses ``(q, trans)`` and MuJoCo ``qpos`` of a built model.

- Hinges: MuJoCo angle = SKEL angle × ``|M_i·a_k|`` (SKEL rotates by the axis-angle
  ``q·a`` without normalising ``a``; MuJoCo normalises hinge axes).
- Coupled slides (spine, scapula): filled with their exact values from the reference's
  offset formulas. Equality constraints act only in ``mj_step``, so kinematic posing
  (``mj_kinematics``/``mj_forward``) needs them set here.
- Free root: position ``SKEL_TO_MUJOCO · (J_0 + trans)`` (``trans`` is in the Y-up SKEL
  world) and orientation ``SKEL_TO_MUJOCO · R_0(q_0, q_1, q_2)``, ``R_0`` SKEL's pelvis
  rotation. The inverse splits the pelvis rotation into its three angles: for orthonormal
  pelvis axes ``b_0, b_1, b_2`` an Euler decomposition (unique for the middle angle within
  ±π/2 and the others within ±π), refined by Newton steps for nearly orthonormal ones.
- Fixed root: the pelvis is pinned where the model puts it (its rest position, maybe
  lifted to stand on the floor): ``trans`` has no place in ``qpos``, and the pinned
  position's ``trans`` is :attr:`PoseMapping.fixed_trans`.

Everything is vectorised over a leading batch dimension B.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.mjcf.couplings import CoupledSlide
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME, SKEL_TO_MUJOCO, hinge_scales
from skel2mjcf.skel.forward import pelvis_angles, pelvis_rotation
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_DOFS, JOINT_NAMES, NUM_DOFS
from skel2mjcf.validation import finite_batch

_PELVIS_DOFS = JOINT_DOFS[0]
#: Largest |b̂_i·b̂_j - δ_ij| of the pelvis axes for which the inverse mapping is defined.
_ORTHONORMAL_TOL = 1e-3
# scipy quaternions are (x, y, z, w), MuJoCo's (w, x, y, z).
_WXYZ = [3, 0, 1, 2]
_XYZW = [1, 2, 3, 0]


@dataclass(frozen=True)
class PoseMapping:
    """SKEL ``(poses (B, 46), trans (B, 3))`` ↔ MuJoCo ``qpos (B, nq)`` for one built model.

    ``hinge_adr[k]`` is the qpos address of DOF k's hinge (-1 for the pelvis DOFs with a free
    root), ``hinge_scale[k] = |M_i·a_k|``, ``dof_axes`` (46, 3) the SKEL axes ``M_i·a_k``
    (SKEL world frame), ``root_joint`` the rest pelvis centre ``J_0`` (SKEL world, m),
    ``fixed_trans`` the SKEL ``trans`` (m) of a fixed root's pinned pelvis (zeros if free).
    """

    nq: int
    root: str
    hinge_adr: np.ndarray
    hinge_scale: np.ndarray
    dof_axes: np.ndarray
    root_joint: np.ndarray
    free_adr: int
    slides: tuple[CoupledSlide, ...]
    slide_adr: np.ndarray
    fixed_trans: np.ndarray

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        root: str,
        dof_axes: np.ndarray,
        root_joint: np.ndarray,
        slides: list[CoupledSlide],
    ) -> PoseMapping:
        """Read the qpos addresses of the named joints of a compiled model."""
        dof_axes = np.asarray(dof_axes, dtype=np.float64)
        scale = hinge_scales(dof_axes)
        hinge_adr = np.full(NUM_DOFS, -1)
        for k, name in enumerate(DOF_NAMES):
            if root == "free" and k in _PELVIS_DOFS:
                continue
            hinge_adr[k] = model.joint(name).qposadr[0]
        free_adr = int(model.joint(FREE_JOINT_NAME).qposadr[0]) if root == "free" else -1
        if root == "free":
            gram = _pelvis_frame(dof_axes).T @ _pelvis_frame(dof_axes)
            if np.max(np.abs(gram - np.eye(3))) > _ORTHONORMAL_TOL:
                raise ValueError(
                    "the pelvis DOF axes are far from orthonormal: no Euler decomposition"
                )
        slide_adr = np.array([model.joint(s.name).qposadr[0] for s in slides], dtype=int)
        root_joint = np.asarray(root_joint, dtype=np.float64)
        fixed_trans = np.zeros(3)
        if root == "fixed":
            fixed_trans = model.body(JOINT_NAMES[0]).pos @ SKEL_TO_MUJOCO - root_joint
        return cls(
            int(model.nq), root, hinge_adr, scale, dof_axes, root_joint, free_adr,
            tuple(slides), slide_adr, fixed_trans,
        )  # fmt: skip

    # ----------------------------------------------------------------------- forward
    def qpos_from_skel(self, poses: np.ndarray, trans: np.ndarray | None = None) -> np.ndarray:
        """MuJoCo ``qpos`` (B, nq) for SKEL ``poses`` (B, 46) rad and ``trans`` (B, 3) m.

        ``trans`` defaults to zeros; with a fixed root it is ignored (the pelvis is pinned).
        """
        poses = finite_batch("poses", poses, NUM_DOFS)
        batch = poses.shape[0]
        trans = np.zeros((batch, 3)) if trans is None else finite_batch("trans", trans, 3, batch)
        qpos = np.zeros((batch, self.nq))
        hinges = np.flatnonzero(self.hinge_adr >= 0)
        qpos[:, self.hinge_adr[hinges]] = poses[:, hinges] * self.hinge_scale[hinges]
        for slide, adr in zip(self.slides, self.slide_adr, strict=True):
            qpos[:, adr] = slide.exact(poses)
        if self.root == "free":
            rotation = SKEL_TO_MUJOCO @ self.pelvis_rotation(poses)
            adr = self.free_adr
            qpos[:, adr : adr + 3] = (self.root_joint + trans) @ SKEL_TO_MUJOCO.T
            qpos[:, adr + 3 : adr + 7] = Rotation.from_matrix(rotation).as_quat()[:, _WXYZ]
        return qpos

    def pelvis_rotation(self, poses: np.ndarray) -> np.ndarray:
        """SKEL's pelvis rotation ``R(a_2, q_2)·R(a_1, q_1)·R(a_0, q_0)`` (B, 3, 3), SKEL world."""
        return pelvis_rotation(self.dof_axes[list(_PELVIS_DOFS)], poses[:, list(_PELVIS_DOFS)])

    # ----------------------------------------------------------------------- inverse
    def skel_from_qpos(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """SKEL ``(poses (B, 46), trans (B, 3))`` from MuJoCo ``qpos`` (B, nq).

        The coupled slides are not read (they follow from the angles). With a fixed root
        ``trans`` is :attr:`fixed_trans`.
        """
        qpos = finite_batch("qpos", qpos, self.nq)
        batch = qpos.shape[0]
        poses = np.zeros((batch, NUM_DOFS))
        hinges = np.flatnonzero(self.hinge_adr >= 0)
        poses[:, hinges] = qpos[:, self.hinge_adr[hinges]] / self.hinge_scale[hinges]
        trans = np.tile(self.fixed_trans, (batch, 1))
        if self.root == "free":
            adr = self.free_adr
            trans = qpos[:, adr : adr + 3] @ SKEL_TO_MUJOCO - self.root_joint
            world = Rotation.from_quat(qpos[:, adr + 3 : adr + 7][:, _XYZW]).as_matrix()
            poses[:, list(_PELVIS_DOFS)] = pelvis_angles(
                self.dof_axes[list(_PELVIS_DOFS)], SKEL_TO_MUJOCO.T @ world
            )
        return poses, trans


def _pelvis_frame(dof_axes: np.ndarray) -> np.ndarray:
    """Columns ``b̂_0, b̂_1, b̂_2``: the pelvis DOF axes, normalised (3, 3)."""
    axes = np.asarray(dof_axes, dtype=np.float64)[list(_PELVIS_DOFS)]
    return (axes / np.linalg.norm(axes, axis=-1, keepdims=True)).T

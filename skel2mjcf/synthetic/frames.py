"""Joint frames of the synthetic stand-in: ``per_joint_rot`` and ``apose_rel_transfo``.

SKEL turns each DOF's table axis ``a_k`` into the rest-frame axis ``M_i·a_k`` with
``M_i = Rk_i·Ra_iᵀ`` and ``Rk_i = align(R_base_i·osim_vect_i, bone_vect_i)·R_base_i``
(SKEL_MATH.md 4.3-4.4). The stand-in first decides ``M_i`` for every joint (which way each
DOF turns the body, below), picks ``R_base_i`` as the segment's own anatomical frame (so
``R_base_i·osim_vect_i`` is parallel to ``bone_vect_i`` at β = 0), and then solves
``Ra_i = M_iᵀ·Rk_i(β=0)``. The BSM offsets ``a_i`` are the stand-in's own joint offsets at
β = 0 in an OpenSim-style anatomical pose (arms hanging, palms forward), expressed in the
parent's frame, so every bone-length ratio ``L_i/|a_i|`` is 1 at β = 0.

Conventions (OpenSim's, the world being SKEL's: Y up, facing +Z, left +X). Joint frames
are OpenSim body frames (x forward, y up, z to the right) mapped into the world, carried
along with the limb into the T pose. With "right"/"left" the body's sides, positive angles:

* pelvis_tilt: posterior tilt (trunk back); pelvis_list: trunk toward the right;
  pelvis_rotation: turns to face the left.
* hip_flexion: thigh forward; hip_adduction: toward the midline; hip_rotation: internal.
* knee_angle: flexion (shank backward); ankle_angle: dorsiflexion (toes up);
  subtalar_angle: inversion (sole turns toward the midline); mtp_angle: toes up.
* lumbar/thorax/head bending: toward the right (the constant-curvature offset of
  SKEL_MATH.md 4.5 moves the child toward -X); extension: backward (the offset moves the
  child toward -Z); twist: turns to face the left.
* scapula_abduction_r: protraction (forward around the rib cage); scapula_elevation_r:
  the scapula slides down and out along the frontal ellipse of 4.5 and its glenoid turns
  down, exactly as the ellipsoid offset moves it (the offset's height falls as the angle
  rises); scapula_upward_rot_r: rotation about the lateral axis. The left scapula's offset
  formula negates both angles (``S_l(ab, el)`` mirrors ``S_r(-ab, -el)``), so its rotations
  follow that formula: positive left abduction is retraction, positive left elevation
  raises the left scapula.
* shoulder_x: adduction (arm down from the T pose); shoulder_y: internal rotation;
  shoulder_z: horizontal flexion (arm forward).
* elbow_flexion: hand forward; pro_sup: pronation; wrist_flexion: fingers toward the palm
  (down); wrist_deviation: ulnar (toward the little finger).

Every left DOF except scapula abduction and elevation moves the left side as the
same-named right DOF moves the right side, mirrored.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.forward import align_vectors, rest_bone_orientations
from skel2mjcf.skel.skeleton import (
    CHILDREN,
    DOF_AXIS_LOCAL,
    JOINT_DOFS,
    NUM_JOINTS,
    PARENTS,
)

#: OpenSim body frame (x forward, y up, z right) in the SKEL world frame (columns).
OSIM_TO_WORLD = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
_MIRROR_X = np.diag([-1.0, 1.0, 1.0])  # world mirror left <-> right
_MIRROR_OSIM = np.diag([1.0, 1.0, -1.0])  # the same mirror in OpenSim coordinates
RIGHT_TO_LEFT = {1: 6, 2: 7, 3: 8, 4: 9, 5: 10, 14: 19, 15: 20, 16: 21, 17: 22, 18: 23}


def _rot(axis: int, degrees: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = np.eye(3)
    out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
    return out


#: T-pose rotation of the right arm (anatomical pose -> T pose): abduct 90° in the frontal
#: plane (palm forward); the hand is also pronated 90° about the forearm (palm down).
ARM_R = _rot(2, -90.0)
HAND_R = _rot(0, 90.0) @ ARM_R


def _segment_rotation(joint: int) -> np.ndarray:
    """Rotation of the segment from the anatomical pose to the T pose (world frame)."""
    right = {15: ARM_R, 16: ARM_R, 17: ARM_R, 18: HAND_R}
    left = {RIGHT_TO_LEFT[k]: _MIRROR_X @ v @ _MIRROR_X for k, v in right.items()}
    return {**right, **left}.get(joint, np.eye(3))


def base_rotations() -> np.ndarray:
    """``R_base_i`` (24, 3, 3): the segment's OpenSim-style frame in the T pose."""
    return np.array([_segment_rotation(i) @ OSIM_TO_WORLD for i in range(NUM_JOINTS)])


def _right_and_centre_frames() -> dict[int, np.ndarray]:
    """Desired ``M_i`` for the pelvis, spine and right-side joints (see module docstring)."""
    frames = {i: _segment_rotation(i) @ OSIM_TO_WORLD for i in (0, 1, 2, 3, 4, 11, 12, 13)}
    frames.update({i: ARM_R @ OSIM_TO_WORLD for i in (15, 16, 17)})
    # mtp: SKEL's table axis points medially-backward; turn it so that positive lifts the toes.
    frames[5] = OSIM_TO_WORLD @ _rot(0, 180.0)
    # scapula: abduction about +Y, elevation about +Z (frontal ellipse), upward rot about +X.
    frames[14] = _rot(1, 180.0)
    # wrist: flexion about +Z (fingers down), deviation about -Y (toward the little finger).
    frames[18] = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    return frames


def _rotation_between(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rotation taking the axes ``src`` (n, 3) onto ``dst`` (n, 3) (exact for n = 1)."""
    if len(src) == 1:
        return align_vectors(src[0], dst[0])
    rotation, _ = Rotation.align_vectors(dst, src)
    return rotation.as_matrix()


def joint_frames() -> np.ndarray:
    """Desired ``M_i = Rk_i·Ra_iᵀ`` at β = 0 (24, 3, 3), left side mirrored from the right.

    A left DOF k' mirrors the right DOF k when ``M_l·a_k' = -S·M_r·a_k`` (an axis is a
    pseudo-vector: mirrored by ``-S``, ``S`` the world X mirror), which with the rotation
    ``B`` taking the left table axes onto the right ones gives ``M_l = -S·M_r·B``. The
    scapula instead uses the mirrored frame ``S·M_r·S_osim``, as its offset formula does.
    """
    frames = _right_and_centre_frames()
    for right, left in RIGHT_TO_LEFT.items():
        m_r = frames[right]
        if right == 14:
            frames[left] = _MIRROR_X @ m_r @ _MIRROR_OSIM
            continue
        a_r = DOF_AXIS_LOCAL[list(JOINT_DOFS[right])]
        a_l = DOF_AXIS_LOCAL[list(JOINT_DOFS[left])]
        a_r = a_r / np.linalg.norm(a_r, axis=1, keepdims=True)
        a_l = a_l / np.linalg.norm(a_l, axis=1, keepdims=True)
        frames[left] = -_MIRROR_X @ m_r @ _rotation_between(a_l, a_r)
    return np.array([frames[i] for i in range(NUM_JOINTS)])


def bsm_offsets(joints: np.ndarray, base: np.ndarray) -> np.ndarray:
    """BSM offsets ``a_i`` (24, 3): ``J_i - J_parent`` at β = 0 in the parent's frame."""
    offsets = joints.copy()
    offsets[1:] -= joints[PARENTS[1:]]
    out = np.empty_like(offsets)
    out[0] = base[0].T @ offsets[0]
    for i in range(1, NUM_JOINTS):
        out[i] = base[PARENTS[i]].T @ offsets[i]
    return out


def bone_orientations(joints: np.ndarray, base: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``Rk_i`` at the rest joints ``joints`` (SKEL_MATH.md 4.3, quirks included)."""
    local = joints.copy()
    local[1:] -= joints[PARENTS[1:]]
    return rest_bone_orientations(local, offsets, base, CHILDREN)


def _transform(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(rot), 1, 1))
    out[:, :3, :3] = rot
    out[:, :3, 3] = trans
    return out


def _chain(relative: np.ndarray) -> np.ndarray:
    glob = relative.copy()
    for i in range(1, NUM_JOINTS):
        glob[i] = glob[PARENTS[i]] @ relative[i]
    return glob


def frame_arrays(joints: np.ndarray) -> dict[str, np.ndarray]:
    """``per_joint_rot``, ``apose_rel_transfo``, ``apose_transfo``, ``tpose_transfo``.

    ``joints`` are the model's rest joints at β = 0 (``J_regressor_osim · T``). The global
    ``apose_transfo`` / ``tpose_transfo`` (not used by the forward pass) chain the relative
    BSM transforms, resp. the T-pose bone frames ``Rk_i`` at the rest joints.
    """
    base = base_rotations()
    offsets = bsm_offsets(joints, base)
    rk = bone_orientations(joints, base, offsets)
    apose_rot = np.einsum("jba,jbc->jac", joint_frames(), rk)  # Ra = Mᵀ·Rk
    apose_rel = _transform(apose_rot, offsets)
    return {
        "per_joint_rot": base,
        "apose_rel_transfo": apose_rel,
        "apose_transfo": _chain(apose_rel),
        "tpose_transfo": _transform(rk, joints),
    }

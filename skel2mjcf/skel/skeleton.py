"""SKEL's kinematic tree, degrees of freedom, joint axes and joint ranges.

Everything here is a constant of the SKEL model definition (skel2mjcf/SKEL_MATH.md §2-3),
independent of any model file. Frames: the SKEL/SMPL world frame, Y up, the body faces +Z,
the body's left is +X. Angles in radians.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r",
    "femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l",
    "lumbar_body", "thorax", "head",
    "scapula_r", "humerus_r", "ulna_r", "radius_r", "hand_r",
    "scapula_l", "humerus_l", "ulna_l", "radius_l", "hand_l",
)  # fmt: skip

DOF_NAMES: tuple[str, ...] = (
    "pelvis_tilt", "pelvis_list", "pelvis_rotation",
    "hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r",
    "ankle_angle_r", "subtalar_angle_r", "mtp_angle_r",
    "hip_flexion_l", "hip_adduction_l", "hip_rotation_l", "knee_angle_l",
    "ankle_angle_l", "subtalar_angle_l", "mtp_angle_l",
    "lumbar_bending", "lumbar_extension", "lumbar_twist",
    "thorax_bending", "thorax_extension", "thorax_twist",
    "head_bending", "head_extension", "head_twist",
    "scapula_abduction_r", "scapula_elevation_r", "scapula_upward_rot_r",
    "shoulder_r_x", "shoulder_r_y", "shoulder_r_z",
    "elbow_flexion_r", "pro_sup_r", "wrist_flexion_r", "wrist_deviation_r",
    "scapula_abduction_l", "scapula_elevation_l", "scapula_upward_rot_l",
    "shoulder_l_x", "shoulder_l_y", "shoulder_l_z",
    "elbow_flexion_l", "pro_sup_l", "wrist_flexion_l", "wrist_deviation_l",
)  # fmt: skip

NUM_JOINTS = len(JOINT_NAMES)  # 24
NUM_DOFS = len(DOF_NAMES)  # 46
NUM_BETAS = 10

#: Parent joint of each joint (-1 for the root), as computed from ``osim_kintree_table``.
PARENTS = np.array(
    [-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 12, 14, 15, 16, 17, 12, 19, 20, 21, 22]
)


def first_children(parents: np.ndarray) -> np.ndarray:
    """``child[i]``: the first joint whose parent is ``i``, or 0 when ``i`` is a leaf."""
    children = np.zeros(len(parents), dtype=int)
    for i in range(len(parents) - 1, 0, -1):
        children[parents[i]] = i
    return children


CHILDREN = first_children(PARENTS)
LEAF_JOINTS = (5, 10, 13, 18, 23)
#: Joints whose bone orientation is not aligned to the child (``Gk = I``).
FIXED_BONE_JOINTS = (0, 5, 10, 13, 18, 23)
#: Constant-curvature spine joints (lumbar_body, thorax, head) and the ellipsoid scapulae.
SPINE_JOINTS = (11, 12, 13)
SCAPULA_JOINTS = (14, 19)
#: SMPL joint whose pose-corrective slot each SKEL joint writes (a later write wins).
SMPL_CORRESP = np.array(
    [0, 2, 5, 8, 8, 11, 1, 4, 7, 7, 10, 3, 6, 15, 14, 17, 19, 0, 21, 13, 16, 18, 0, 20]
)


def _euler_xyz_z(a: float, b: float, c: float) -> np.ndarray:
    """``E(a, b, c) · ez`` with ``E = Rx(a)·Ry(b)·Rz(c)`` (intrinsic XYZ Euler angles)."""
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    # Rz(c) leaves ez unchanged; Ry(b)·ez = (sb, 0, cb); then Rx(a).
    return np.array([sb, -sa * cb, ca * cb])


_X, _Y, _Z = np.eye(3)

#: (joint id, flipped axis a_k in the joint's own frame) for each of the 46 DOFs, in DOF order.
_DOF_TABLE: tuple[tuple[int, np.ndarray], ...] = (
    (0, _Z), (0, _X), (0, _Y),
    (1, _Z), (1, _X), (1, _Y),
    (2, -_Z),
    (3, _euler_xyz_z(0.175895, -0.105208, 0.0186622)),
    (4, _euler_xyz_z(-1.76818999, 0.906223, 1.8196000)),
    (5, _euler_xyz_z(-3.141589999, 0.6199010, 0.0)),
    (6, _Z), (6, -_X), (6, -_Y),
    (7, -_Z),
    (8, _euler_xyz_z(0.175895, -0.105208, 0.0186622)),
    (9, _euler_xyz_z(1.768189999, -0.906223, 1.8196000)),
    (10, _euler_xyz_z(-3.141589999, -0.6199010, 0.0)),
    (11, _X), (11, _Z), (11, _Y),
    (12, _X), (12, _Z), (12, _Y),
    (13, _X), (13, _Z), (13, _Y),
    (14, _Y), (14, -_Z), (14, -_X),
    (15, _X), (15, _Y), (15, _Z),
    (16, np.array([0.0494, 0.0366, 0.99810825])),
    (17, np.array([-0.01716099, 0.99266564, -0.11966796])),
    (18, _X), (18, -_Z),
    (19, _Y), (19, _Z), (19, _X),
    (20, _X), (20, _Y), (20, _Z),
    (21, np.array([-0.0494, -0.0366, 0.99810825])),
    (22, np.array([0.01716099, -0.99266564, -0.11966796])),
    (23, -_X), (23, -_Z),
)  # fmt: skip

#: Joint id of each DOF, shape (46,).
DOF_JOINT = np.array([joint for joint, _ in _DOF_TABLE])
#: The flipped axis ``a_k`` of each DOF in its joint's own (BSM) frame, shape (46, 3).
#: Not re-normalised: SKEL rotates by the axis-angle vector ``q·a_k``.
DOF_AXIS_LOCAL = np.array([axis for _, axis in _DOF_TABLE])
#: DOF ids of each joint, in DOF order (the first DOF is applied first).
JOINT_DOFS: tuple[tuple[int, ...], ...] = tuple(
    tuple(int(k) for k in np.flatnonzero(DOF_JOINT == j)) for j in range(NUM_JOINTS)
)

# ---------------------------------------------------------------------------------------
# Joint ranges (radians). Published SKEL ranges where they exist, anatomical ones elsewhere.
# ---------------------------------------------------------------------------------------
_PI = np.pi
_SKEL = "SKEL (published pose limits)"
_RAJAGOPAL = "Rajagopal et al. 2016, IEEE TBME 63(10):2068-2079, full-body model coordinate range"
_SHOULDER = (
    "chosen: +-90 deg about each axis from SKEL's T-pose rest, covering the normal "
    "glenohumeral range of motion (AAOS: flexion 180, abduction 180, rotation +-90 deg)"
)
_PELVIS = "chosen: +-90 deg (pelvis orientation; only a hinge with --root fixed)"

_RANGES: dict[str, tuple[float, float, str]] = {
    "pelvis_tilt": (-_PI / 2, _PI / 2, _PELVIS),
    "pelvis_list": (-_PI / 2, _PI / 2, _PELVIS),
    "pelvis_rotation": (-_PI / 2, _PI / 2, _PELVIS),
    "hip_flexion": (-0.5236, 2.0944, _RAJAGOPAL),
    "hip_adduction": (-0.8727, 0.5236, _RAJAGOPAL),
    "hip_rotation": (-0.6981, 0.6981, _RAJAGOPAL),
    "knee_angle": (0.0, 3 * _PI / 4, _SKEL),
    "ankle_angle": (-_PI / 4, _PI / 4, _SKEL),
    "subtalar_angle": (-_PI / 4, _PI / 4, _SKEL),
    "mtp_angle": (-_PI / 4, _PI / 4, _SKEL),
    "lumbar_bending": (-_PI / 6, _PI / 6, _SKEL),
    "lumbar_extension": (-_PI / 4, _PI / 4, _SKEL),
    "lumbar_twist": (-_PI / 4, _PI / 4, _SKEL),
    "thorax_bending": (-_PI / 4, _PI / 4, _SKEL),
    "thorax_extension": (-_PI / 4, _PI / 4, _SKEL),
    "thorax_twist": (-_PI / 4, _PI / 4, _SKEL),
    "head_bending": (-_PI / 4, _PI / 4, _SKEL),
    "head_extension": (-_PI / 4, _PI / 4, _SKEL),
    "head_twist": (-_PI / 4, _PI / 4, _SKEL),
    "scapula_abduction": (-0.628, 0.628, _SKEL),
    "scapula_elevation_r": (-0.4, -0.1, _SKEL),
    "scapula_elevation_l": (-0.4, -0.1, _SKEL + ", published reversed as [-0.1, -0.4]; sorted"),
    "scapula_upward_rot_r": (-0.190, 0.319, _SKEL),
    "scapula_upward_rot_l": (-0.210, 0.219, _SKEL),
    "shoulder_x": (-_PI / 2, _PI / 2, _SHOULDER),
    "shoulder_r_y": (-_PI / 2, _PI / 2, _SKEL),
    "shoulder_l_y": (-_PI / 2, _PI / 2, _SHOULDER + "; mirrors SKEL's published shoulder_r_y"),
    "shoulder_z": (-_PI / 2, _PI / 2, _SHOULDER),
    "elbow_flexion": (0.0, 3 * _PI / 4, _SKEL),
    "pro_sup_r": (-3 * _PI / 8, 3 * _PI / 8, _SKEL),
    "pro_sup_l": (-_PI / 2, _PI / 2, _SKEL),
    "wrist_flexion": (-_PI / 2, _PI / 2, _SKEL),
    "wrist_deviation": (-_PI / 4, _PI / 4, _SKEL),
}


def sideless_key(dof: str, table: Mapping[str, object]) -> str:
    """The key of ``table`` for a DOF name: the full name if present, else the name with its
    side removed (the ``_r``/``_l`` suffix, or the ``_r_``/``_l_`` infix of the shoulders)."""
    if dof in table:
        return dof
    for side in ("_r", "_l"):
        if dof.endswith(side) and dof[: -len(side)] in table:
            return dof[: -len(side)]
        if f"{side}_" in dof and dof.replace(f"{side}_", "_") in table:
            return dof.replace(f"{side}_", "_")
    raise KeyError(f"no entry for DOF {dof!r}")


#: (46, 2) lower and upper limit of each DOF in radians.
DOF_RANGES = np.array([_RANGES[sideless_key(d, _RANGES)][:2] for d in DOF_NAMES])
#: Where each DOF's range comes from.
DOF_RANGE_SOURCES: dict[str, str] = {d: _RANGES[sideless_key(d, _RANGES)][2] for d in DOF_NAMES}


#: SKEL bodies of each foot, by side ("r", "l"): talus, calcaneus, toes.
FOOT_JOINTS: dict[str, tuple[str, ...]] = {
    side: tuple(f"{bone}_{side}" for bone in ("talus", "calcn", "toes")) for side in ("r", "l")
}
#: The SKEL joints of a leg, hip to toes (the prefix of their DOF names).
_LEG_JOINTS = ("hip", "knee", "ankle", "subtalar", "mtp")
#: SKEL DOF ids of each leg, hip to toes, by side ("r", "l").
LEG_DOFS: dict[str, tuple[int, ...]] = {
    side: tuple(
        i
        for i, name in enumerate(DOF_NAMES)
        if name.endswith(f"_{side}") and name.split("_")[0] in _LEG_JOINTS
    )
    for side in ("r", "l")
}

"""A second SKEL forward function, written from ``skel2mjcf/SKEL_MATH.md`` alone, for tests.

It shares no code with the package: the DOF table is retyped from the document, the tree is
read from the file's ``osim_kintree_table``, and every step is a plain loop over joints and
DOFs, one frame at a time (numpy only across vertices). The model is a mapping with the
official file's keys; sparse matrices are accepted. SKEL world frame (Y up, facing +Z, left
+X), metres, radians.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

_EX, _EY, _EZ = np.eye(3)


def _dense(value: Any) -> np.ndarray:
    return np.asarray(value.toarray() if hasattr(value, "toarray") else value, dtype=np.float64)


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _pin(a: float, b: float, c: float) -> np.ndarray:
    """``E(a, b, c)·ez`` with ``E = Rx(a)·Ry(b)·Rz(c)`` (section 3)."""
    return _rx(a) @ _ry(b) @ _rz(c) @ _EZ


#: Axes (after flip) of each joint's DOFs, in order; the DOF indices follow consecutively.
JOINT_AXES: tuple[tuple[np.ndarray, ...], ...] = (
    (_EZ, _EX, _EY),  # pelvis
    (_EZ, _EX, _EY),  # femur_r
    (-_EZ,),  # tibia_r
    (_pin(0.175895, -0.105208, 0.0186622),),  # talus_r
    (_pin(-1.76818999, 0.906223, 1.8196000),),  # calcn_r
    (_pin(-3.141589999, 0.6199010, 0.0),),  # toes_r
    (_EZ, -_EX, -_EY),  # femur_l
    (-_EZ,),  # tibia_l
    (_pin(0.175895, -0.105208, 0.0186622),),  # talus_l
    (_pin(1.768189999, -0.906223, 1.8196000),),  # calcn_l
    (_pin(-3.141589999, -0.6199010, 0.0),),  # toes_l
    (_EX, _EZ, _EY),  # lumbar_body
    (_EX, _EZ, _EY),  # thorax
    (_EX, _EZ, _EY),  # head
    (_EY, -_EZ, -_EX),  # scapula_r
    (_EX, _EY, _EZ),  # humerus_r
    (np.array([0.0494, 0.0366, 0.99810825]),),  # ulna_r
    (np.array([-0.01716099, 0.99266564, -0.11966796]),),  # radius_r
    (_EX, -_EZ),  # hand_r
    (_EY, _EZ, _EX),  # scapula_l
    (_EX, _EY, _EZ),  # humerus_l
    (np.array([-0.0494, -0.0366, 0.99810825]),),  # ulna_l
    (np.array([0.01716099, -0.99266564, -0.11966796]),),  # radius_l
    (-_EX, -_EZ),  # hand_l
)
FIXED_JOINTS = (0, 5, 10, 13, 18, 23)
SMPL_SLOT = (0, 2, 5, 8, 8, 11, 1, 4, 7, 7, 10, 3, 6, 15, 14, 17, 19, 0, 21, 13, 16, 18, 0, 20)
#: (joint, bone axis, world axis, v1, v2) of the skin-measured bone scales (section 4.9).
VERTEX_SCALES = (
    (13, 0, 2, 410, 384),
    (13, 1, 1, 414, 384),
    (13, 2, 0, 196, 3708),
    (18, 0, 1, 6179, 6137),
    (18, 1, 0, 5670, 5906),
    (23, 0, 1, 6179, 6137),
    (23, 1, 0, 5670, 5906),
)


def rodrigues(vector: np.ndarray) -> np.ndarray:
    """The rotation by the axis-angle vector ``vector`` (angle = its length)."""
    theta = float(np.sqrt(vector @ vector))
    if theta == 0.0:
        return np.eye(3)
    x, y, z = vector / theta
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SKEL's ``align(a, b)``, NaN entries set to 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        a_hat, b_hat = a / np.sqrt(a @ a), b / np.sqrt(b @ b)
        v = np.cross(a_hat, b_hat)
        c = a_hat @ b_hat
        s = np.sqrt(v @ v) + 2.220446e-16
        k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
        out = np.eye(3) + k + (k @ k) * (1.0 - c) / s**2
    out[np.isnan(out)] = 0.0
    return out


def tree(kintree: np.ndarray) -> tuple[list[int], list[int]]:
    """``parent`` (root: -1) and first ``child`` (leaf: 0) from ``osim_kintree_table``."""
    ids = [int(v) for v in kintree[1]]
    parent = [-1] + [ids.index(int(kintree[0, i])) for i in range(1, len(ids))]
    child = []
    for i in range(len(ids)):
        kids = [j for j in range(1, len(ids)) if parent[j] == i]
        child.append(kids[0] if kids else 0)
    return parent, child


def blend(weights: np.ndarray, transforms: list[np.ndarray], points: np.ndarray) -> np.ndarray:
    """``Σ_i weights[v, i] · transforms[i] · [points[v]; 1]``, one joint at a time."""
    out = np.zeros_like(points)
    for i, transform in enumerate(transforms):
        moved = points @ transform[:3, :3].T + transform[:3, 3]
        out += weights[:, i : i + 1] * moved
    return out


def _arc(alpha: float, length: float) -> tuple[float, float]:
    if abs(alpha) < 1e-5:
        return length * alpha / 2.0, length * (1.0 - alpha**2 / 6.0)
    return length / alpha * (1.0 - np.cos(alpha)), length / alpha * np.sin(alpha)


def _curve(bend: float, ext: float, length: float) -> np.ndarray:
    xb, yb = _arc(bend, length)
    xe, ye = _arc(ext, length)
    return np.array([-xb, yb + ye, -xe])


def forward(
    model: Mapping[str, Any], q: np.ndarray, beta: np.ndarray, trans: np.ndarray
) -> dict[str, Any]:
    """Every SKEL output for one frame: ``q`` (46,), ``beta`` (10,), ``trans`` (3,)."""
    template = _dense(model["skin_template_v"])
    shapedirs = _dense(model["shapedirs"])[:, :, :10]
    v_shaped = template + shapedirs @ beta
    joints = _dense(model["J_regressor_osim"]) @ v_shaped
    parent, child = tree(np.asarray(model["osim_kintree_table"]))
    n = len(parent)
    offset = [joints[0]] + [joints[i] - joints[parent[i]] for i in range(1, n)]
    apose = _dense(model["apose_rel_transfo"])
    a = [apose[i, :3, 3] for i in range(n)]
    ra = [apose[i, :3, :3] for i in range(n)]
    base = _dense(model["per_joint_rot"])

    # 4.3 bone orientations in the T pose
    bone_vect = [offset[child[i]].copy() for i in range(n)]
    bone_vect[16] = bone_vect[16] + bone_vect[17]
    bone_vect[21] = bone_vect[21] + bone_vect[22]
    bone_vect[12] = bone_vect[11]
    osim_vect = [a[child[i]].copy() for i in range(n)]
    osim_vect[16] = osim_vect[16] + osim_vect[17]
    osim_vect[21] = osim_vect[21] + osim_vect[22]
    rk = []
    for i in range(n):
        gk = np.eye(3) if i in FIXED_JOINTS else align(base[i] @ osim_vect[i], bone_vect[i])
        rk.append(gk @ base[i])

    # 4.4 local rotations; 4.5 local translations
    rot, axes, dof = [], [], 0
    for i in range(n):
        rp = np.eye(3)
        for axis in JOINT_AXES[i]:
            rp = rodrigues(q[dof] * axis) @ rp
            axes.append(rk[i] @ ra[i].T @ axis)
            dof += 1
        rot.append(rk[i] @ ra[i].T @ rp @ ra[i] @ rk[i].T)
    t = [o.copy() for o in offset]
    w = np.linalg.norm(joints[19] - joints[14])
    h = np.linalg.norm(joints[12] - joints[11])

    def s_r(ab: float, el: float) -> np.ndarray:
        return np.array(
            [
                -(w / 4) * np.cos(el - np.pi / 4) * np.cos(ab),
                -(h / 2) * np.sin(el - np.pi / 4),
                (w / 4) * np.sin(ab),
            ]
        )

    def s_l(ab: float, el: float) -> np.ndarray:
        return np.array(
            [
                (w / 4) * np.cos(-el - np.pi / 4) * np.cos(-ab),
                -(h / 2) * np.sin(-el - np.pi / 4),
                (w / 4) * np.sin(-ab),
            ]
        )

    t[14] = t[14] + s_r(q[26], q[27]) - s_r(0.0, 0.0)
    t[19] = t[19] + s_l(q[36], q[37]) - s_l(0.0, 0.0)
    arcs = []
    for joint, below, bend, ext in ((11, 0, 17, 18), (12, 11, 20, 21), (13, 12, 23, 24)):
        length = abs(joints[joint][1] - joints[below][1])
        arcs.append(length)
        t[joint] = t[joint] + _curve(q[bend], q[ext], length) - _curve(0.0, 0.0, length)

    # 4.6 chain
    glob = []
    for i in range(n):
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = rot[i], t[i]
        glob.append(local if i == 0 else glob[parent[i]] @ local)

    # 4.7 pose correctives; 4.8 skin
    smpl = [np.eye(3) for _ in range(n)]
    for i in range(n):
        smpl[SMPL_SLOT[i]] = rot[i]
    feature = np.concatenate([(m - np.eye(3)).ravel() for m in smpl[1:]])
    posedirs = _dense(model["posedirs"])
    pose_offsets = (posedirs.reshape(-1, posedirs.shape[-1]) @ feature).reshape(-1, 3)
    skinning = []
    for i in range(n):
        m = glob[i].copy()
        m[:3, 3] = glob[i][:3, 3] - glob[i][:3, :3] @ joints[i]
        skinning.append(m)
    skin_weights = _dense(model["skin_weights"])
    skin = blend(skin_weights, skinning, v_shaped + pose_offsets) + trans
    skin_plain = blend(skin_weights, skinning, v_shaped) + trans

    # 4.9 skeleton mesh: bone scales, alignment to the T pose, posing
    ratio = [np.linalg.norm(offset[i]) / np.linalg.norm(a[i]) for i in range(n)]
    scale1 = [ratio[child[i]] if child[i] != 0 else 1.0 for i in range(n)]
    scale1[16] = scale1[17]
    scale1[21] = scale1[22]
    scale1[12] = scale1[11]
    scale1[11] = abs(offset[11][1]) / abs(a[11][1])
    scale = np.array([[s, s, s] for s in scale1])

    def ratio_along(v1: int, v2: int, axis: int) -> float:
        return (v_shaped[v1] - v_shaped[v2])[axis] / (template[v1] - template[v2])[axis]

    for joint, bone_axis, world_axis, v1, v2 in VERTEX_SCALES:
        scale[joint, bone_axis] = ratio_along(v1, v2, world_axis)
    scale[12, 0] = min(ratio_along(3027, 3495, 2), ratio_along(3027, 3506, 2))
    scale[11, 0] = scale[12, 0]
    to_tpose = []
    for i in range(n):
        k = np.eye(4)
        k[:3, :3], k[:3, 3] = rk[i], joints[i]
        to_tpose.append(k @ np.diag([*scale[i], 1.0]))
    bone_template = _dense(model["skel_template_v"])
    aligned = blend(_dense(model["skel_weights_rigid"]), to_tpose, bone_template)
    skel = blend(_dense(model["skel_weights"]), skinning, aligned) + trans

    return {
        "v_shaped": v_shaped,
        "rest_joints": joints,
        "bone_orientations": np.array(rk),
        "dof_axes": np.array(axes),
        "spine_arc_lengths": np.array(arcs),
        "scapula_dims": np.array([w, h]),
        "bone_scales": scale,
        "local_rotations": np.array(rot),
        "joint_transforms": np.array(glob),
        "joints": np.array([g[:3, 3] for g in glob]) + trans,
        "joints_ori": np.array([glob[i][:3, :3] @ rk[i] for i in range(n)]),
        "skin_verts": skin,
        "skin_verts_no_correctives": skin_plain,
        "aligned_skeleton": aligned,
        "skel_verts": skel,
    }

"""The SKEL forward function in plain numpy: the project's reference for correctness.

Implements skel2mjcf/SKEL_MATH.md §4 exactly, quirks included, in float64 (or, on request,
with the vertices in float32) and vectorised over a batch of frames (no Python loop over
frames). Frames and units: the SKEL world frame (Y up, the body faces +Z, its left is +X),
metres, radians. The skin is blended over only the bones that weigh on each block of
vertices (:class:`~skel2mjcf.skel.blending.BlockWeights`) and the skeleton mesh is posed by
gathering its vertices by bone (:class:`~skel2mjcf.skel.blending.BoneMeshPlan`), not by
dense blending.

Besides :meth:`SkelReference.forward`, the shape-only quantities the MJCF builder needs
(rest joints, bone orientations ``Rk``, per-DOF joint axes, spine arc lengths, scapula
dimensions, bone scales) and the spine / scapula offset formulas are exposed here, so no
other module re-derives SKEL math. This module never imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.blending import BlockWeights, BoneMeshPlan, blend_chunk, chunk_frames
from skel2mjcf.skel.model import NUM_POSE_FEATURES, NUM_SKIN_VERTS, SkelModel
from skel2mjcf.skel.skeleton import (
    DOF_AXIS_LOCAL,
    DOF_JOINT,
    FIXED_BONE_JOINTS,
    JOINT_DOFS,
    LEAF_JOINTS,
    NUM_BETAS,
    NUM_DOFS,
    NUM_JOINTS,
    SMPL_CORRESP,
)
from skel2mjcf.validation import InputError, finite_batch

_EPS_ALIGN = 2.220446e-16
_EYE3 = np.eye(3)
#: ``v @ _SKEW_BASIS``, reshaped to (3, 3), is the cross-product matrix ``[v]×`` of ``v``.
_SKEW_BASIS = np.cross(_EYE3[:, None, :], -_EYE3[None]).reshape(3, 9)
_SPINE_SMALL_ANGLE = 1e-5
_FIXED_BONE_JOINTS = list(FIXED_BONE_JOINTS)
_PELVIS_NEWTON_STEPS = 3
_NEXT, _PREV = np.array([1, 2, 0]), np.array([2, 0, 1])  # cyclic successor / predecessor
#: Bytes of rest-pose skins ``v_pd`` made by one product with the corrective basis (about
#: 150 float64 frames): large groups read the basis rarely, and bound peak memory.
_REST_GROUP_BYTES = 24 * 2**20
#: The float dtypes :meth:`SkelReference.forward` computes in.
FORWARD_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))

# Bone-scale overrides measured on the skin (skel2mjcf/SKEL_MATH.md §4.9):
# (joint, bone axis, world axis, vertex 1, vertex 2).
_VERTEX_SCALES = (
    (13, 0, 2, 410, 384),  # head depth: between the eyes - back of the head
    (13, 1, 1, 414, 384),  # head height: top - back of the head
    (13, 2, 0, 196, 3708),  # head width: the two sides of the head
    (18, 0, 1, 6179, 6137),  # right hand: little-finger tip - middle-finger tip
    (18, 1, 0, 5670, 5906),  # right hand: wrist middle - middle fingertip
    (23, 0, 1, 6179, 6137),
    (23, 1, 0, 5670, 5906),
)
_VERTEX_SCALE_JOINTS = [joint for joint, *_ in _VERTEX_SCALES]
_VERTEX_SCALE_AXES = [bone_axis for _, bone_axis, *_ in _VERTEX_SCALES]
_THORAX_DEPTH = (3027, 3495, 3506)  # upper back, chest front, sternum
# Every measured ratio as (vertex 1, vertex 2, world axis): the overrides above, then the
# thorax depths back - chest front and back - sternum.
_SCALE_PAIRS = [(a, b, axis) for *_, axis, a, b in _VERTEX_SCALES] + [
    (_THORAX_DEPTH[0], _THORAX_DEPTH[1], 2),
    (_THORAX_DEPTH[0], _THORAX_DEPTH[2], 2),
]
_LEAF_JOINTS = list(LEAF_JOINTS)
# Later writes win: the last SKEL joint that writes each SMPL slot (skel2mjcf/SKEL_MATH.md
# §4.7). The SMPL slots written, sorted (the first is the pelvis's, 0, which has no pose
# features), and their joints:
_SLOT_JOINT = {int(slot): joint for joint, slot in enumerate(SMPL_CORRESP)}
_SMPL_SLOTS = np.array(sorted(_SLOT_JOINT))
_SMPL_SLOT_JOINTS = np.array([_SLOT_JOINT[slot] for slot in _SMPL_SLOTS])


def axis_angle_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices for the axis-angle vectors ``angle · axis`` (Rodrigues, §3 of
    skel2mjcf/SKEL_MATH.md).

    ``axis`` (..., 3) is *not* re-normalised: the rotation angle is ``angle·|axis|``, as in
    SKEL. Broadcasts ``axis`` against ``angle`` (...,); returns (..., 3, 3).
    """
    vec = np.asarray(angle, dtype=np.float64)[..., None] * np.asarray(axis, dtype=np.float64)
    theta = np.linalg.norm(vec, axis=-1)
    safe = np.where(theta > 0.0, theta, 1.0)
    cross = _skew(vec / safe[..., None])
    sin, one_minus_cos = np.sin(theta)[..., None, None], (1.0 - np.cos(theta))[..., None, None]
    return _EYE3 + sin * cross + one_minus_cos * (cross @ cross)


def _norm(x: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Euclidean norms over the last axis: ``np.linalg.norm``'s sums, without its overhead."""
    return np.sqrt(np.add.reduce(x * x, axis=-1, keepdims=keepdims))


def _vectors(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The vectors (..., 3) of coordinates ``x``, ``y``, ``z`` (broadcast together)."""
    out = np.empty(np.broadcast(x, y, z).shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


def _skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrices ``[v]×`` (..., 3, 3) of vectors ``v`` (..., 3), exactly."""
    return (v @ _SKEW_BASIS).reshape(v.shape[:-1] + (3, 3))


def pelvis_rotation(pelvis_axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """SKEL's pelvis rotation ``R(a_2, q_2)·R(a_1, q_1)·R(a_0, q_0)`` (B, 3, 3), world frame.

    ``pelvis_axes`` (3, 3) or (B, 3, 3): rows ``a_0, a_1, a_2``, the world-frame axes
    ``M_0·a_k`` of pelvis_tilt, pelvis_list and pelvis_rotation (as :meth:`SkelReference.
    dof_axes` gives them, not normalised); ``angles`` (B, 3) radians.
    """
    axes = np.asarray(pelvis_axes, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    rotation = np.broadcast_to(np.eye(3), (angles.shape[0], 3, 3))
    for k in range(3):
        rotation = axis_angle_rotation(axes[..., k, :], angles[:, k]) @ rotation
    return rotation


def pelvis_angles(pelvis_axes: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pelvis_rotation`: the pelvis angles (B, 3) of rotations (B, 3, 3).

    Initial guess: with ``Q`` the proper orthonormal frame closest to the unit axes
    ``[b̂_0 b̂_1 b̂_2]`` (QR), ``Qᵀ·rotation·Q = Rz(γ)·Ry(β)·Rx(α)`` gives scipy's intrinsic
    'ZYX' Euler angles (exact for orthonormal axes). Newton steps on the rotation residual
    then make it exact for axes that are orthogonal only to round-off (e.g. float32 model
    files): with ``A_k = R(b̂_k, θ_k)`` the body-frame Jacobian of ``A_2·A_1·A_0`` is
    ``[b̂_0, A_0ᵀ·b̂_1, (A_1·A_0)ᵀ·b̂_2]``. SKEL's angle is ``q_k = θ_k / |a_k|``.
    """
    rotation = np.asarray(rotation, dtype=np.float64)
    axes = np.broadcast_to(np.asarray(pelvis_axes, dtype=np.float64), rotation.shape)
    norms = np.linalg.norm(axes, axis=-1)  # (B, 3)
    unit = np.swapaxes(axes / norms[..., None], -1, -2)  # columns b̂_k
    frame, upper = np.linalg.qr(unit)
    frame = frame * np.sign(np.diagonal(upper, axis1=-2, axis2=-1))[..., None, :]
    sign = np.sign(np.linalg.det(frame))
    frame[..., :, 2] *= sign[..., None]
    local = np.swapaxes(frame, -1, -2) @ rotation @ frame
    gamma, beta, alpha = Rotation.from_matrix(local).as_euler("ZYX").T
    angles = np.stack([alpha, beta, sign * gamma], axis=-1)
    for _ in range(_PELVIS_NEWTON_STEPS):
        steps = [axis_angle_rotation(unit[..., :, k], angles[:, k]) for k in range(3)]
        current = steps[2] @ steps[1] @ steps[0]
        residual = Rotation.from_matrix(np.swapaxes(current, -1, -2) @ rotation).as_rotvec()
        jacobian = np.stack(
            [
                unit[..., :, 0],
                np.einsum("bji,bj->bi", steps[0], unit[..., :, 1]),
                np.einsum("bji,bj->bi", steps[1] @ steps[0], unit[..., :, 2]),
            ],
            axis=-1,
        )
        angles = angles + np.linalg.solve(jacobian, residual[..., None])[..., 0]
    return angles / norms


def align_vectors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SKEL's ``align(a, b)`` (skel2mjcf/SKEL_MATH.md §4.3): ``a`` onto ``b`` (..., 3, 3).

    ``I + K + K²(1-c)/s²`` with ``v = â×b̂``, ``c = â·b̂``, ``s = |v| + 2.220446e-16``;
    NaN entries (from zero-length vectors) become 0, as in SKEL.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        a_hat = a / _norm(a, keepdims=True)
        b_hat = b / _norm(b, keepdims=True)
        # â×b̂ component by component (as np.cross computes it, without its overhead).
        a_next, a_prev = a_hat.take(_NEXT, -1), a_hat.take(_PREV, -1)
        v = a_next * b_hat.take(_PREV, -1) - a_prev * b_hat.take(_NEXT, -1)
        c = np.add.reduce(a_hat * b_hat, axis=-1)
        s = _norm(v) + _EPS_ALIGN
        k = _skew(v)
        rot = _EYE3 + k + (k @ k) * ((1.0 - c) / s**2)[..., None, None]
    rot[np.isnan(rot)] = 0.0
    return rot


def rest_bone_orientations(
    local_offsets: np.ndarray, apose_offsets: np.ndarray, base_rot: np.ndarray, children: np.ndarray
) -> np.ndarray:
    """``Rk_i = align(R_base_i·osim_vect_i, bone_vect_i)·R_base_i`` (skel2mjcf/SKEL_MATH.md
    §4.3).

    ``local_offsets`` (..., 24, 3) are ``J_`` (``J_0``, else ``J_i - J_parent``), the
    ``apose_offsets`` (24, 3) the BSM translations ``a_i``, ``base_rot`` (24, 3, 3) the
    ``per_joint_rot`` and ``children`` the first child of each joint. Quirks included: the
    forearm sums for 16 and 21, the thorax override of ``bone_vect`` and ``Gk = I`` for
    the fixed joints. Returns (..., 24, 3, 3).
    """
    base_vect = _base_vectors(apose_offsets, base_rot, children)
    return _bone_orientations(_bone_vectors(local_offsets, children), base_vect, base_rot)


def _base_vectors(
    apose_offsets: np.ndarray, base_rot: np.ndarray, children: np.ndarray
) -> np.ndarray:
    """``R_base_i·osim_vect_i`` (24, 3): the BSM bone directions that :func:`align_vectors`
    turns onto the shaped ones."""
    return np.einsum("jab,jb->ja", base_rot, _child_vectors(apose_offsets, children))


def _child_vectors(offsets: np.ndarray, children: np.ndarray) -> np.ndarray:
    """Each joint's offset to its first child (..., 24, 3), the forearms' (16, 21) summed
    over their two bones (SKEL's ``osim_vect``, and ``bone_vect`` before its thorax
    override). Linear in ``offsets``."""
    vect = offsets[..., children, :]
    vect[..., 16, :] += vect[..., 17, :]
    vect[..., 21, :] += vect[..., 22, :]
    return vect


def _bone_vectors(local_offsets: np.ndarray, children: np.ndarray) -> np.ndarray:
    """SKEL's ``bone_vect`` (..., 24, 3) of the local offsets ``J_``: the child vectors with
    the thorax (12) taking the lumbar's (11). Linear in ``local_offsets``."""
    vect = _child_vectors(local_offsets, children)
    vect[..., 12, :] = vect[..., 11, :]
    return vect


def _bone_orientations(
    bone_vect: np.ndarray, base_vect: np.ndarray, base_rot: np.ndarray
) -> np.ndarray:
    """``Rk = align(base_vect, bone_vect)·R_base`` (..., 24, 3, 3), ``Gk = I`` for the fixed
    joints; ``base_vect`` (24, 3) are the ``R_base_i·osim_vect_i``."""
    align = align_vectors(base_vect, bone_vect)
    align[..., _FIXED_BONE_JOINTS, :, :] = _EYE3
    return align @ base_rot


def _local_offsets(joints: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """``J_`` (..., 24, 3): ``J_0``, else ``J_i - J_parent(i)``. Linear in ``joints``."""
    offsets = joints.copy()
    offsets[..., 1:, :] -= joints[..., parents[1:], :]
    return offsets


def _arc(alpha: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant-curvature arc end point ``(x(α), y(α))`` for arc length ``length``; SKEL's
    series where ``|α| < 1e-5``."""
    alpha = np.asarray(alpha, dtype=np.float64)
    small = np.abs(alpha) < _SPINE_SMALL_ANGLE
    ratio = length / np.where(small, 1.0, alpha)
    x, y = ratio * (1.0 - np.cos(alpha)), ratio * np.sin(alpha)
    if small.any():  # rare: the series terms replace those angles' values
        x = np.where(small, length * alpha / 2.0, x)
        y = np.where(small, length * (1.0 - alpha**2 / 6.0), y)
    return x, y


def spine_offset(alpha_bend: np.ndarray, alpha_ext: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Translation of a constant-curvature spine joint, ``C(α_b, α_e, l) - C(0, 0, l)``.

    In the parent joint's frame, metres, shape (..., 3). ``C = (-x(α_b), y(α_b)+y(α_e),
    -x(α_e))`` (skel2mjcf/SKEL_MATH.md §4.5); zero at α = 0. Twist does not move the joint.
    """
    alphas = np.stack(np.broadcast_arrays(alpha_bend, alpha_ext), axis=-1)
    return _spine_offsets(alphas, np.asarray(length, dtype=np.float64))


def _spine_offsets(alphas: np.ndarray, length: np.ndarray) -> np.ndarray:
    """:func:`spine_offset` of the angles ``alphas`` (..., 2): (bending, extension)."""
    x, y = _arc(alphas, length[..., None])
    return _vectors(-x[..., 0], y[..., 0] + y[..., 1] - 2.0 * length, -x[..., 1])


#: The sign of each scapula side in :func:`_scapula_offsets`.
_SCAPULA_SIGNS = {"r": 1.0, "l": -1.0}
_COS_45 = np.cos(np.pi / 4)  # = -sin(-π/4), the rest pose's terms


def scapula_offset(
    side: str, abduction: np.ndarray, elevation: np.ndarray, width: np.ndarray, height: np.ndarray
) -> np.ndarray:
    """Translation of the scapula joint on its ellipsoid, ``S(ab, el) - S(0, 0)`` (..., 3)
    (skel2mjcf/SKEL_MATH.md §4.5).

    ``side`` is ``'r'`` or ``'l'``; ``width`` = |J19 - J14| and ``height`` = |J12 - J11|
    (metres). In the parent (thorax) frame. Upward rotation does not move the joint.
    """
    if side not in _SCAPULA_SIGNS:
        raise ValueError(f"scapula side must be 'r' or 'l', got {side!r}")
    return _scapula_offsets(_SCAPULA_SIGNS[side], abduction, elevation, width, height)


def _scapula_offsets(
    sign: np.ndarray | float,
    abduction: np.ndarray,
    elevation: np.ndarray,
    width: np.ndarray,
    height: np.ndarray,
) -> np.ndarray:
    """:func:`scapula_offset` of the sides of ``sign`` (+1 right, -1 left), broadcasting all
    arguments: the left ellipsoid ``S_l(ab, el)`` is the right one ``S_r(-ab, -el)``
    mirrored in x."""
    ab = sign * np.asarray(abduction, dtype=np.float64)
    el = sign * np.asarray(elevation, dtype=np.float64) - np.pi / 4
    quarter = width / 4.0
    x = quarter * (_COS_45 - np.cos(el) * np.cos(ab))
    y = (height / 2.0) * (-_COS_45 - np.sin(el))
    return _vectors(sign * x, y, quarter * np.sin(ab))


#: (joint, bending DOF, extension DOF) of the three constant-curvature spine joints.
SPINE_OFFSET_DOFS = ((11, 17, 18), (12, 20, 21), (13, 23, 24))
#: (side, joint, abduction DOF, elevation DOF) of the two scapula joints.
SCAPULA_OFFSET_DOFS = (("r", 14, 26, 27), ("l", 19, 36, 37))
_SPINE_JOINTS = [joint for joint, *_ in SPINE_OFFSET_DOFS]
_SPINE_ANGLES = np.array([dofs for _, *dofs in SPINE_OFFSET_DOFS])  # (bending, extension) per joint
_SCAPULA_JOINTS = [joint for _, joint, *_ in SCAPULA_OFFSET_DOFS]
_OFFSET_JOINTS = _SPINE_JOINTS + _SCAPULA_JOINTS  # the joints moved by their DOFs
#: The abduction (row 0) and elevation (row 1) DOFs of each scapula (columns).
_SCAPULA_ANGLES = np.array([(ab, el) for _, _, ab, el in SCAPULA_OFFSET_DOFS]).T
_SCAPULA_SIDE_SIGNS = np.array([_SCAPULA_SIGNS[side] for side, *_ in SCAPULA_OFFSET_DOFS])


def _spine_arc_lengths(joints: np.ndarray) -> np.ndarray:
    """``l = |J_child.y - J_parent.y|`` for lumbar_body, thorax and head (B, 3)."""
    return np.abs(joints[:, [11, 12, 13], 1] - joints[:, [0, 11, 12], 1])


def _scapula_dims(joints: np.ndarray) -> np.ndarray:
    """Scapula ellipsoid width ``|J19 - J14|`` and height ``|J12 - J11|`` (B, 2)."""
    return _norm(joints[:, [19, 12]] - joints[:, [14, 11]])


def _depth_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Joint ids grouped by depth in the tree (root excluded), parents before children."""
    depth = np.zeros(len(parents), dtype=int)
    for i in range(1, len(parents)):
        depth[i] = depth[parents[i]] + 1
    return [np.flatnonzero(depth == d) for d in range(1, depth.max() + 1)]


def _rows(array: np.ndarray, batch: int) -> np.ndarray:
    """``array`` (1 or ``batch``, ...) with ``batch`` rows, the one row broadcast."""
    return array if len(array) == batch else np.broadcast_to(array, (batch, *array.shape[1:]))


def _homogeneous(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """(..., 3, 4) affine transforms ``[rot | trans]``."""
    return np.concatenate([rot, trans[..., None]], axis=-1)


@dataclass(frozen=True)
class ShapeState:
    """Shape-dependent (pose-free) quantities for a batch of β, in the SKEL world frame."""

    betas: np.ndarray  # (B, 10)
    rest_joints: np.ndarray  # (B, 24, 3) J
    local_offsets: np.ndarray  # (B, 24, 3) J_ (J_0 = J_0, else J_i - J_parent)
    bone_orientations: np.ndarray  # (B, 24, 3, 3) Rk
    joint_frames: np.ndarray  # (B, 24, 3, 3) M = Rk · Raᵀ


@dataclass(frozen=True)
class _VertexBases:
    """The model's per-vertex arrays in one float dtype, coordinate-major (index ``c·V + v``
    for coordinate ``c`` of vertex ``v``), so that blending works on contiguous planes."""

    template: np.ndarray  # (3, 6890) the skin template T, m
    shapedirs: np.ndarray  # (10, 3·6890) the shape basis
    posedirs: np.ndarray  # (F, 3·6890) the corrective basis of the used pose features
    skin_weights: BlockWeights  # (24, 6890) the skin weights
    bones: BoneMeshPlan  # the skeleton mesh

    def astype(self, dtype: np.dtype) -> _VertexBases:
        """The same arrays in ``dtype``."""
        return _VertexBases(
            template=self.template.astype(dtype),
            shapedirs=self.shapedirs.astype(dtype),
            posedirs=self.posedirs.astype(dtype),
            skin_weights=self.skin_weights.astype(dtype),
            bones=self.bones.astype(dtype),
        )


def forward_dtype(dtype: object) -> np.dtype:
    """``dtype`` as one of :data:`FORWARD_DTYPES`; raises :class:`InputError` otherwise."""
    message = f"dtype must be float64 or float32, got {dtype!r}"
    try:
        resolved = np.dtype(dtype)
    except TypeError as exc:
        raise InputError(message) from exc
    if resolved not in FORWARD_DTYPES:
        raise InputError(message)
    return resolved


@dataclass(frozen=True)
class SkelOutput:
    """Result of :meth:`SkelReference.forward`. Positions in metres, SKEL world frame.

    ``joint_transforms`` are the global transforms ``G_i`` (without ``trans``);
    ``local_rotations`` the local joint rotations ``R_i``. ``skin_verts`` / ``skel_verts``
    are None when not requested.
    """

    joints: np.ndarray  # (B, 24, 3)
    joints_ori: np.ndarray  # (B, 24, 3, 3)
    joint_transforms: np.ndarray  # (B, 24, 4, 4)
    local_rotations: np.ndarray  # (B, 24, 3, 3)
    rest_joints: np.ndarray  # (B, 24, 3)
    v_shaped: np.ndarray | None  # (B, 6890, 3)
    skin_verts: np.ndarray | None  # (B, 6890, 3)
    skel_verts: np.ndarray | None  # (B, Nk, 3)


class SkelReference:
    """The SKEL forward function for one :class:`~skel2mjcf.skel.model.SkelModel`."""

    def __init__(self, model: SkelModel) -> None:
        self.model = model
        self.parents = model.parents
        self.children = model.children
        self._levels = [(joints, self.parents[joints]) for joints in _depth_levels(self.parents)]
        template = model.skin_template_v
        shapedirs = model.shapedirs
        shapedirs_t = shapedirs.transpose(2, 1, 0).reshape(NUM_BETAS, -1)
        # J, J_ and SKEL's bone_vect are linear in β: one product gives all three.
        joint_template = model.J_regressor_osim @ template  # (24, 3)
        joint_dirs = np.einsum("jv,vcb->bjc", model.J_regressor_osim, shapedirs)  # (10, 24, 3)
        self._rest_template = self._rest_vectors(joint_template).reshape(-1)
        self._rest_dirs = self._rest_vectors(joint_dirs).reshape(NUM_BETAS, -1)
        # SMPL slots no SKEL joint writes keep Rs = I: their features are always zero.
        self._feature_columns = np.concatenate(
            [np.arange(9 * (s - 1), 9 * s) for s in _SMPL_SLOTS[1:]]
        )
        posedirs_t = model.posedirs.transpose(2, 1, 0).reshape(NUM_POSE_FEATURES, -1)
        wide = _VertexBases(
            template=np.ascontiguousarray(template.T),
            shapedirs=np.ascontiguousarray(shapedirs_t),
            posedirs=np.ascontiguousarray(posedirs_t[self._feature_columns]),
            skin_weights=BlockWeights.build(model.skin_weights.T),
            bones=BoneMeshPlan.build(
                model.skel_template_v, model.skel_weights, model.skel_weights_rigid
            ),
        )
        # float32 copies are made on first use.
        self._bases: dict[np.dtype, _VertexBases] = {FORWARD_DTYPES[0]: wide}
        self._apose_rot_t = np.swapaxes(model.apose_rel_transfo[:, :3, :3], -1, -2)
        self._apose_trans = model.apose_rel_transfo[:, :3, 3]
        self._base_rot = model.per_joint_rot
        self._base_vect = _base_vectors(self._apose_trans, self._base_rot, self.children)
        self._apose_lengths = np.linalg.norm(self._apose_trans, axis=-1)
        # The measured skin distances are linear in β: rest values (9,) and β basis (10, 9).
        first, second, axes = (list(c) for c in zip(*_SCALE_PAIRS, strict=True))
        self._scale_rest = template[first, axes] - template[second, axes]
        self._scale_dirs = (shapedirs[first, axes] - shapedirs[second, axes]).T
        # [â]× of each DOF's unit axis, and of a 47th with none (a rotation by it is I).
        norms = np.linalg.norm(DOF_AXIS_LOCAL, axis=-1)
        cross = _skew(DOF_AXIS_LOCAL / norms[:, None])
        self._axis_norms = np.append(norms, 1.0)
        self._axis_cross = np.concatenate([cross, np.zeros((1, 3, 3))])
        self._axis_cross_sq = self._axis_cross @ self._axis_cross
        # Each joint's DOFs in the order they rotate (3, 24), padded with that 47th.
        self._joint_dof_slots = np.array([d + (NUM_DOFS,) * (3 - len(d)) for d in JOINT_DOFS]).T

    # ----------------------------------------------------------------------- shape only
    def _betas(self, betas: np.ndarray, batch: int | None = None) -> np.ndarray:
        return finite_batch("betas", betas, NUM_BETAS, batch)

    def shaped_vertices(self, betas: np.ndarray) -> np.ndarray:
        """``v_shaped = T + shapedirs · β`` (B, 6890, 3) (skel2mjcf/SKEL_MATH.md §4.1)."""
        return self._shaped_soa(self._betas(betas), self._vertex_bases()).transpose(0, 2, 1)

    def _vertex_bases(self, dtype: np.dtype = FORWARD_DTYPES[0]) -> _VertexBases:
        """The per-vertex arrays in ``dtype`` (one of :data:`FORWARD_DTYPES`)."""
        if dtype not in self._bases:
            self._bases[dtype] = self._bases[FORWARD_DTYPES[0]].astype(dtype)
        return self._bases[dtype]

    @staticmethod
    def _shaped_soa(betas: np.ndarray, bases: _VertexBases) -> np.ndarray:
        """``v_shaped`` coordinate-major, (B, 3, 6890), in the dtype of ``bases``."""
        shaped = (betas.astype(bases.shapedirs.dtype, copy=False) @ bases.shapedirs).reshape(
            -1, 3, NUM_SKIN_VERTS
        )
        shaped += bases.template
        return shaped

    def rest_joints(self, betas: np.ndarray) -> np.ndarray:
        """Rest joints ``J = J_regressor_osim · v_shaped`` (B, 24, 3) (SKEL_MATH.md §4.2)."""
        return self._rest_joints(self._betas(betas))

    def _rest_joints(self, betas: np.ndarray) -> np.ndarray:
        """:meth:`rest_joints` of validated (B, 10) ``betas``."""
        return self._rest_vectors_of(betas)[:, 0]

    def _rest_vectors(self, joints: np.ndarray) -> np.ndarray:
        """``J``, ``J_`` and ``bone_vect`` of rest joints ``J`` (..., 24, 3) as (..., 3, 24, 3);
        linear in ``J``."""
        offsets = _local_offsets(joints, self.parents)
        return np.stack([joints, offsets, _bone_vectors(offsets, self.children)], axis=-3)

    def _rest_vectors_of(self, betas: np.ndarray) -> np.ndarray:
        """:meth:`_rest_vectors` of the rest joints of validated (B, 10) ``betas``."""
        vectors = self._rest_template + betas @ self._rest_dirs
        return vectors.reshape(len(betas), 3, NUM_JOINTS, 3)

    def shape_state(self, betas: np.ndarray) -> ShapeState:
        """All shape-dependent kinematic quantities for a batch of β."""
        return self._shape_state(self._betas(betas))

    def _shape_state(self, betas: np.ndarray) -> ShapeState:
        """:meth:`shape_state` of validated (B, 10) ``betas``."""
        joints, offsets, bone_vect = self._rest_vectors_of(betas).swapaxes(0, 1)
        rk = _bone_orientations(bone_vect, self._base_vect, self._base_rot)
        return ShapeState(betas, joints, offsets, rk, rk @ self._apose_rot_t)

    def bone_orientations(self, betas: np.ndarray) -> np.ndarray:
        """``Rk_i``, the bone orientations in the T pose (B, 24, 3, 3)."""
        return self.shape_state(betas).bone_orientations

    def dof_axes(self, betas: np.ndarray) -> np.ndarray:
        """Each DOF's rotation axis ``M_i · a_k`` in the rest (SKEL world) frame (B, 46, 3).

        Not re-normalised: SKEL rotates by the axis-angle vector ``q · a_k``.
        """
        frames = self.shape_state(betas).joint_frames[:, DOF_JOINT]
        return np.einsum("bkij,kj->bki", frames, DOF_AXIS_LOCAL)

    def spine_arc_lengths(self, betas: np.ndarray) -> np.ndarray:
        """Arc lengths ``l11, l12, l13`` of the lumbar, thorax and head joints (B, 3), m."""
        return _spine_arc_lengths(self.rest_joints(betas))

    def scapula_dims(self, betas: np.ndarray) -> np.ndarray:
        """Scapula ellipsoid ``(w, h)`` = (|J19 - J14|, |J12 - J11|) per β (B, 2), m."""
        return _scapula_dims(self.rest_joints(betas))

    def bone_scales(self, betas: np.ndarray) -> np.ndarray:
        """Per-bone, per-axis scale ``s`` of the skeleton mesh (B, 24, 3).

        skel2mjcf/SKEL_MATH.md §4.9: shaped over BSM bone lengths, with the head, hand and
        thorax-depth axes measured between skin vertices.
        """
        state = self.shape_state(betas)
        return self._bone_scales(state)

    def _bone_scales(self, state: ShapeState) -> np.ndarray:
        ratio = _norm(state.local_offsets) / self._apose_lengths  # (B, 24)
        scale = ratio.take(self.children, axis=1)
        scale[:, _LEAF_JOINTS] = 1.0
        scale[:, 16] = scale[:, 17]
        scale[:, 21] = scale[:, 22]
        scale[:, 12] = scale[:, 11]
        scale[:, 11] = np.abs(state.local_offsets[:, 11, 1]) / np.abs(self._apose_trans[11, 1])
        scale = np.repeat(scale[..., None], 3, axis=-1)
        ratios = (self._scale_rest + state.betas @ self._scale_dirs) / self._scale_rest
        count = len(_VERTEX_SCALES)
        scale[:, _VERTEX_SCALE_JOINTS, _VERTEX_SCALE_AXES] = ratios[:, :count]
        scale[:, 12, 0] = np.minimum(ratios[:, count], ratios[:, count + 1])
        scale[:, 11, 0] = scale[:, 12, 0]
        return scale

    def _align_transforms(self, state: ShapeState) -> np.ndarray:
        """``K_i = [[Rk_i, J_i], [0, 1]] · diag(s_i, 1)`` as (B, 24, 3, 4)."""
        scale = self._bone_scales(state)
        return _homogeneous(state.bone_orientations * scale[:, :, None, :], state.rest_joints)

    def aligned_skeleton(self, betas: np.ndarray) -> np.ndarray:
        """The skeleton mesh aligned to the T pose (q = 0) for each β (B, Nk, 3) (§4.9)."""
        state = self.shape_state(betas)
        return self._aligned_skeleton_soa(state).transpose(0, 2, 1)

    def _aligned_skeleton_soa(self, state: ShapeState) -> np.ndarray:
        """``v_align`` coordinate-major, (B, 3, Nk)."""
        return self._vertex_bases().bones.pose(self._align_transforms(state), None)

    # ------------------------------------------------------------------------- posing
    def local_rotations(self, state: ShapeState, poses: np.ndarray) -> np.ndarray:
        """``R_i = M_i · Rp_i(q) · M_iᵀ`` per joint (B, 24, 3, 3) (SKEL_MATH.md §3, §4.4)."""
        # Rodrigues with the constant axes: R = I + sin(q|a|)·K + (1 - cos(q|a|))·K², for
        # every DOF and the padding one (angle 0).
        angle = np.concatenate([poses, np.zeros((len(poses), 1))], axis=1) * self._axis_norms
        dof_rot = (
            _EYE3
            + np.sin(angle)[..., None, None] * self._axis_cross
            + (1.0 - np.cos(angle))[..., None, None] * self._axis_cross_sq
        )  # (B, 47, 3, 3)
        first, second, third = self._joint_dof_slots
        joint_rot = dof_rot.take(third, axis=1) @ (
            dof_rot.take(second, axis=1) @ dof_rot.take(first, axis=1)
        )
        frames = state.joint_frames
        return frames @ joint_rot @ np.swapaxes(frames, -1, -2)

    def local_translations(self, state: ShapeState, poses: np.ndarray) -> np.ndarray:
        """``t_i = J_i`` plus the spine and scapula offsets (B, 24, 3), parent frame (§4.5)."""
        trans = np.empty((len(poses), NUM_JOINTS, 3))
        trans[:] = state.local_offsets
        lengths = _spine_arc_lengths(state.rest_joints)
        spine = _spine_offsets(poses.take(_SPINE_ANGLES, axis=1), lengths)
        dims = _scapula_dims(state.rest_joints)
        abductions, elevations = poses.take(_SCAPULA_ANGLES, axis=1).swapaxes(0, 1)
        scapulae = _scapula_offsets(
            _SCAPULA_SIDE_SIGNS, abductions, elevations, dims[:, :1], dims[:, 1:]
        )
        trans[:, _OFFSET_JOINTS] += np.concatenate([spine, scapulae], axis=1)
        return trans

    def world_dof_axes(
        self, betas: np.ndarray, poses: np.ndarray, joint_transforms: np.ndarray | None = None
    ) -> np.ndarray:
        """Each DOF's rotation axis in the posed world frame (B, 46, 3), not normalised.

        ``d(joint orientation)/dq_k`` as an angular velocity: for DOF ``k`` of joint ``j``
        with axes ``b_i = M_j·a_i``, ``ω_k = G_parent(j) · R(b_n, q_n)···R(b_{k+1},
        q_{k+1}) · b_k`` (the later DOFs of the joint are applied after it). The basis of
        analytic Jacobians of joint orientations and positions. ``joint_transforms``: the
        ``G`` of :meth:`forward` for these poses, when already computed.
        """
        poses = finite_batch("poses", poses, NUM_DOFS)
        state = self._shape_state(self._betas(betas, poses.shape[0]))
        glob = joint_transforms
        if glob is None:
            glob = self.global_transforms(
                self.local_rotations(state, poses), self.local_translations(state, poses)
            )
        axes = np.broadcast_to(
            np.einsum("bkij,kj->bki", state.joint_frames[:, DOF_JOINT], DOF_AXIS_LOCAL),
            poses.shape + (3,),
        )
        out = np.empty(poses.shape + (3,))
        for joint, dofs in enumerate(JOINT_DOFS):
            parent = self.parents[joint]
            after = np.broadcast_to(
                np.eye(3) if parent < 0 else glob[:, parent, :3, :3], (poses.shape[0], 3, 3)
            )
            for k in reversed(dofs):
                out[:, k] = np.einsum("bij,bj->bi", after, axes[:, k])
                after = after @ axis_angle_rotation(axes[:, k], poses[:, k])
        return out

    def global_transforms(self, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """Chain the local transforms: ``G_i = G_parent(i) · G_local_i`` (SKEL_MATH.md §4.6)."""
        # Joint-major (24, B, 4, 4): each level gathers and scatters whole blocks.
        local = np.zeros((rot.shape[1], rot.shape[0], 4, 4))
        local[..., :3, :3] = rot.swapaxes(0, 1)
        local[..., :3, 3] = trans.swapaxes(0, 1)
        local[..., 3, 3] = 1.0
        glob = local.copy()
        for joints, parents in self._levels:
            glob[joints] = glob.take(parents, axis=0) @ local.take(joints, axis=0)
        return np.ascontiguousarray(glob.swapaxes(0, 1))

    def pose_features(self, rot: np.ndarray) -> np.ndarray:
        """The 207 pose-corrective features ``(Rs[1:] - I).flatten()`` (B, 207) (§4.7)."""
        features = np.zeros((len(rot), NUM_POSE_FEATURES))
        features[:, self._feature_columns] = self._used_features(rot)
        return features

    def _used_features(self, rot: np.ndarray) -> np.ndarray:
        """The pose features that can be nonzero (B, F), in the order of the basis rows: those
        of the SMPL slots a SKEL joint writes, except the pelvis's (slot 0)."""
        return (rot.take(_SMPL_SLOT_JOINTS[1:], axis=1) - _EYE3).reshape(len(rot), -1)

    @staticmethod
    def _corrected_soa(shaped: np.ndarray, features: np.ndarray, bases: _VertexBases) -> np.ndarray:
        """``v_pd = v_shaped + posedirs·features`` coordinate-major (b, 3, 6890), in the dtype
        of ``bases``. ``shaped`` (b or 1, 3, 6890); ``features`` (b, F) from
        :meth:`_used_features`."""
        rest = features.astype(bases.posedirs.dtype, copy=False) @ bases.posedirs
        rest = rest.reshape(-1, 3, NUM_SKIN_VERTS)
        rest += shaped
        return rest

    def _skin_soa(
        self,
        shaped: np.ndarray,
        features: np.ndarray | None,
        skinning: np.ndarray,
        bases: _VertexBases,
        trans: np.ndarray | None,
    ) -> np.ndarray:
        """The posed skin (B, 3, 6890) plus ``trans`` (B, 3) when given, in the dtype of
        ``bases``, from ``v_shaped`` (B or 1, 3, 6890) and the corrective ``features``
        (B, F), or None for none. Groups of frames build their ``v_pd`` with one product
        against the corrective basis, then blend it in cache-sized chunks; no (B, 3, 6890)
        intermediate is stored."""
        batch = skinning.shape[0]
        dtype = bases.template.dtype
        out = np.empty((batch, 3, NUM_SKIN_VERTS), dtype=dtype)
        skinning = skinning.astype(dtype, copy=False)
        group_bytes = NUM_SKIN_VERTS * 3 * dtype.itemsize
        group = batch if features is None else max(1, _REST_GROUP_BYTES // group_bytes)
        chunk = chunk_frames(NUM_SKIN_VERTS, dtype.itemsize)
        for first in range(0, batch, group):
            rows = slice(first, min(batch, first + group))
            rest = shaped[rows] if len(shaped) > 1 else shaped
            if features is not None:
                rest = self._corrected_soa(rest, features[rows], bases)
            for start in range(first, rows.stop, chunk):
                stop = min(rows.stop, start + chunk)
                points = rest if len(rest) == 1 else rest[start - first : stop - first]
                blend_chunk(
                    bases.skin_weights,
                    skinning[start:stop],
                    points,
                    out[start:stop],
                    None if trans is None else trans[start:stop],
                )
        return out

    def corrected_vertices(self, poses: np.ndarray, betas: np.ndarray) -> np.ndarray:
        """``v_pd = v_shaped + pose_offsets``: the rest-pose skin carrying each pose's
        correctives (B, 6890, 3), SKEL rest frame, metres (skel2mjcf/SKEL_MATH.md §4.7).

        Linear blend skinning of ``v_pd`` with the pose's transforms is SKEL's skin; this is
        what a display skin binds to reproduce SKEL's correctives exactly.
        """
        poses = finite_batch("poses", poses, NUM_DOFS)
        betas = self._betas(betas, poses.shape[0])
        rot = self.local_rotations(self._shape_state(betas), poses)
        bases = self._vertex_bases()
        shaped = self._shaped_soa(betas, bases)
        return self._corrected_soa(shaped, self._used_features(rot), bases).transpose(0, 2, 1)

    def forward(
        self,
        poses: np.ndarray,
        betas: np.ndarray,
        trans: np.ndarray | None = None,
        *,
        pose_correctives: bool = True,
        skeleton_mesh: bool = True,
        skin: bool = True,
        dtype: object = np.float64,
    ) -> SkelOutput:
        """Pose the model: ``poses`` (B, 46) rad, ``betas`` (10,) or (B, 10), ``trans`` (B, 3) m.

        Inputs of any float dtype are accepted. ``skin=False`` skips the skin (joints only);
        ``skeleton_mesh=False`` skips the bone mesh. ``dtype``: ``np.float64`` (the
        default) computes everything in float64. ``np.float32`` trades the last digits for
        speed: the kinematic chain (24 transforms per frame) is still computed in float64,
        the vertices (shape and corrective products, skinning, bone mesh) in float32, and
        every output array is float32; positions stay within 1e-5 m of float64 (at most
        5.3e-7 m on the bundled stand-in, both genders, over 1024 poses within
        ``DOF_RANGES``, β ~ N(0, 2²) and ``trans`` ~ N(0, 1) m); rotations within 3e-8.
        """
        dtype = forward_dtype(dtype)
        bases = self._vertex_bases(dtype)
        poses = finite_batch("poses", poses, NUM_DOFS, None)
        batch = poses.shape[0]
        betas = self._betas(betas, batch)
        if len(betas) > 1 and np.all(betas == betas[0]):
            betas = betas[:1]  # one body shape: compute the shape-dependent part once
        if trans is not None:
            trans = _rows(finite_batch("trans", trans, 3, batch), batch)
        state = self._shape_state(betas)
        rot = self.local_rotations(state, poses)
        glob = self.global_transforms(rot, self.local_translations(state, poses))
        glob_rot, glob_pos = glob[..., :3, :3], glob[..., :3, 3]
        # A_i = G_i · Translate(-J_i): moves rest-pose points with bone i.
        skinning = glob[..., :3, :].copy()
        skinning[..., 3] -= (glob_rot @ state.rest_joints[..., None])[..., 0]

        v_shaped = skin_verts = skel_verts = None
        if skin:
            shaped = self._shaped_soa(betas, bases)
            v_shaped = _rows(shaped, batch).transpose(0, 2, 1)
            features = self._used_features(rot) if pose_correctives else None
            skin_verts = self._skin_soa(shaped, features, skinning, bases, trans).transpose(0, 2, 1)
        if skeleton_mesh:
            skel = bases.bones.pose(self._align_transforms(state), skinning, trans)
            skel_verts = skel.transpose(0, 2, 1)
        joints = glob_pos if trans is None else glob_pos + trans[:, None]
        return SkelOutput(
            joints=joints.astype(dtype),
            joints_ori=(glob_rot @ state.bone_orientations).astype(dtype, copy=False),
            joint_transforms=glob.astype(dtype, copy=False),
            local_rotations=rot.astype(dtype, copy=False),
            rest_joints=_rows(state.rest_joints, batch).astype(dtype, copy=False),
            v_shaped=v_shaped,
            skin_verts=skin_verts,
            skel_verts=skel_verts,
        )

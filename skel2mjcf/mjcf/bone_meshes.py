"""The skeleton's bone meshes: rigid mesh geoms per body, plus one skin for blended bones.

SKEL poses its bone mesh with ``skel_weights``, which are one-hot (rigid) except on the
spine and rib cage, where they interpolate between neighbouring joints. A rigid bone is an
exact fit for a MuJoCo mesh geom on its body. A blended vertex is not, so every bone group
(the vertices a joint owns in ``skel_weights_rigid``) holding one blended vertex goes into
a second ``<skin>``, ``bones_blended``, bound with the ``skel_weights`` themselves: that is
SKEL's own formula (``P_i = G_i · Translate(-J_i)`` applied to the aligned mesh), so the
whole skeleton mesh is reproduced exactly rather than approximated by the dominant bone.

Vertices come from the reference's aligned skeleton (``q = 0``) for the model's β; a rigid
mesh is stored in its body's frame (aligned with the SKEL world rest frame, origin ``J_i``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.skin import add_lbs_skin
from skel2mjcf.skel.skeleton import JOINT_NAMES

#: Name of the skin carrying the bone groups with blended weights.
BLENDED_SKIN_NAME = "bones_blended"
_ONE_HOT_TOL = 1e-9


def bone_mesh_name(joint: int) -> str:
    """Mesh asset name of the rigid bone group of SKEL joint ``joint``."""
    return f"bone_{JOINT_NAMES[joint]}"


def bone_geom_name(joint: int) -> str:
    """Geom name of the rigid bone group of SKEL joint ``joint``."""
    return f"{JOINT_NAMES[joint]}_bone"


@dataclass(frozen=True)
class BoneSplit:
    """How the skeleton mesh is split: ``rigid[j]`` the vertex ids (into the skeleton mesh)
    of joint j's rigid mesh, ``rigid_faces[j]`` its faces re-indexed into those vertices;
    ``blended`` the vertex ids in the blended skin and ``blended_faces`` its faces."""

    rigid: dict[int, np.ndarray]
    rigid_faces: dict[int, np.ndarray]
    blended: np.ndarray
    blended_faces: np.ndarray


def _reindex(faces: np.ndarray, vertex_ids: np.ndarray, num_vertices: int) -> np.ndarray:
    lookup = np.full(num_vertices, -1)
    lookup[vertex_ids] = np.arange(len(vertex_ids))
    return lookup[faces]


def split_bones(faces: np.ndarray, weights: np.ndarray, weights_rigid: np.ndarray) -> BoneSplit:
    """Split the skeleton mesh (faces (F, 3), ``skel_weights`` and ``skel_weights_rigid``,
    both (Nk, 24)) into rigid per-joint groups and the blended group.

    A group is rigid when each of its vertices has ``skel_weights`` one-hot on the owning
    joint; a face whose vertices have different owners sends those owners' groups to the
    blended skin too (no face is ever dropped).
    """
    weights = np.asarray(weights, dtype=float)
    owner = np.argmax(np.asarray(weights_rigid), axis=1)
    rows = np.arange(len(owner))
    one_hot = (np.abs(weights[rows, owner] - 1.0) <= _ONE_HOT_TOL) & (
        np.abs(weights.sum(axis=1) - 1.0) <= _ONE_HOT_TOL
    )
    faces = np.asarray(faces, dtype=int)
    face_owner = owner[faces]
    mixed = np.any(face_owner != face_owner[:, :1], axis=1)
    blended_joints = set(owner[~one_hot].tolist()) | set(face_owner[mixed].ravel().tolist())
    is_blended = np.isin(owner, sorted(blended_joints))
    blended = np.flatnonzero(is_blended)
    blended_face_mask = np.all(is_blended[faces], axis=1)
    rigid, rigid_faces = {}, {}
    for joint in range(len(JOINT_NAMES)):
        if joint in blended_joints:
            continue
        ids = np.flatnonzero(owner == joint)
        if len(ids) == 0:
            continue
        mask = np.all(face_owner == joint, axis=1)
        rigid[joint] = ids
        rigid_faces[joint] = _reindex(faces[mask], ids, len(owner))
    return BoneSplit(
        rigid, rigid_faces, blended, _reindex(faces[blended_face_mask], blended, len(owner))
    )


def add_bone_meshes(
    spec: mujoco.MjSpec,
    bodies: list[mujoco.MjsBody],
    aligned: np.ndarray,
    split: BoneSplit,
    weights: np.ndarray,
    rest_joints: np.ndarray,
    *,
    bone_class: mujoco.MjsDefault | None = None,
    skin_group: int = 1,
    skin_rgba: tuple[float, float, float, float] | None = None,
) -> None:
    """Add the rigid bone meshes (one mesh asset + visual geom per joint, class ``bone``)
    and the blended-bone skin. ``aligned`` (Nk, 3) is the aligned skeleton mesh for the β,
    ``weights`` the ``skel_weights`` (Nk, 24), ``rest_joints`` (24, 3) the joint centres,
    all in the SKEL world rest frame.
    """
    for joint, ids in split.rigid.items():
        local = aligned[ids] - rest_joints[joint]
        spec.add_mesh(
            name=bone_mesh_name(joint),
            uservert=local.ravel().tolist(),
            userface=split.rigid_faces[joint].ravel().tolist(),
        )
        bodies[joint].add_geom(
            default=bone_class,
            name=bone_geom_name(joint),
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=bone_mesh_name(joint),
        )
    if len(split.blended):
        add_lbs_skin(
            spec,
            BLENDED_SKIN_NAME,
            aligned[split.blended],
            split.blended_faces,
            np.asarray(weights)[split.blended],
            rest_joints,
            group=skin_group,
            rgba=skin_rgba,
        )

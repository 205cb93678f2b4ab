"""Assemble the synthetic stand-in into the official model-file dict (SKEL_MATH.md 1).

The meshed skin (``skel2mjcf/data/synthetic/skin_<gender>.npz``, made by :mod:`.meshing`) and
the pose correctives fitted to the recipe (``correctives_<gender>.npz``, made by
:mod:`.correctives`, too slow to fit at load time) are the only stored data; everything else
is computed here with numpy/scipy from the recipe: shape directions, the NNLS joint
regressor, skinning weights, joint frames and bones.
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import scipy.sparse

from skel2mjcf.io.bundled import synthetic_correctives_path, synthetic_skin_path
from skel2mjcf.skel.model import GENDERS, SUPPORTED_VERSION, ModelFileError
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES, NUM_JOINTS, PARENTS
from skel2mjcf.synthetic import bones, correctives, frames, recipe, regressor, shape, weights


def load_skin_mesh(gender: str) -> tuple[np.ndarray, np.ndarray]:
    """The stand-in's skin (6890, 3) float64 and faces (13776, 3) int64 for ``gender``."""
    path = synthetic_skin_path(gender)
    if not path.is_file():
        raise ModelFileError(
            f"{path}: the synthetic stand-in's skin mesh is missing from the installed "
            "package; reinstall skel2mjcf"
        )
    with np.load(path) as data:
        return data["vertices"].astype(np.float64), data["faces"].astype(np.int64)


def load_correctives(gender: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """The stand-in's stored pose-corrective blocks for ``gender`` (see :mod:`.correctives`)."""
    path = synthetic_correctives_path(gender)
    if not path.is_file():
        raise ModelFileError(
            f"{path}: the synthetic stand-in's pose correctives are missing from the installed "
            "package; reinstall skel2mjcf"
        )
    return correctives.load_blocks(path)


def build_model_dict(
    gender: str,
    verts: np.ndarray,
    faces: np.ndarray,
    corrective_blocks: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
) -> dict:
    """The model dict for ``gender`` around the skin mesh ``verts`` / ``faces``, with the
    pose correctives ``corrective_blocks`` (None: zero ``posedirs``, as the fit starts)."""
    body = recipe.body(gender)
    shapedirs, joint_dirs = shape.shape_directions(gender, verts, faces)
    reg = regressor.fit_regressor(verts, shapedirs, body.joints, joint_dirs)
    rest_joints = reg @ verts
    frame = frames.frame_arrays(rest_joints)
    rk = frame["tpose_transfo"][:, :3, :3]
    skeleton = bones.skeleton_arrays(body, rest_joints, rk)
    kintree = np.stack([np.where(PARENTS < 0, -1, PARENTS), np.arange(NUM_JOINTS)])
    sparse = scipy.sparse.coo_matrix
    return {
        "version": SUPPORTED_VERSION,
        "joints_name": list(JOINT_NAMES),
        "pose_params_name": list(DOF_NAMES),
        "bone_names": skeleton["bone_names"],
        "skin_template_v": verts,
        "skin_template_f": faces,
        "shapedirs": shapedirs,
        "posedirs": (
            np.zeros(verts.shape + (207,))
            if corrective_blocks is None
            else correctives.dense_posedirs(corrective_blocks)
        ),
        "J_regressor": sparse(reg),
        "J_regressor_osim": sparse(reg),
        "skin_weights": sparse(weights.skin_weights(verts, faces, body)),
        "skel_template_v": skeleton["skel_template_v"],
        "skel_template_f": skeleton["skel_template_f"],
        "skel_weights": sparse(skeleton["skel_weights"]),
        "skel_weights_rigid": sparse(skeleton["skel_weights_rigid"]),
        "per_joint_rot": frame["per_joint_rot"],
        "apose_rel_transfo": frame["apose_rel_transfo"],
        "apose_transfo": frame["apose_transfo"],
        "tpose_transfo": frame["tpose_transfo"],
        "osim_kintree_table": kintree.astype(np.int64),
        "parameter_mapping": np.arange(len(DOF_NAMES), dtype=np.int64),
    }


@functools.cache
def _cached(gender: str) -> dict:
    return build_model_dict(gender, *load_skin_mesh(gender), load_correctives(gender))


def synthetic_model_dict(gender: str) -> dict:
    """The synthetic stand-in as the dict an official ``skel_<gender>.pkl`` unpickles to.

    All keys of SKEL_MATH.md section 1, sparse keys as ``scipy.sparse.coo_matrix``,
    version '1.1.1'. ``gender`` is 'male' or 'female'. Built once per process (cached);
    each call returns an independent copy.
    """
    if gender not in GENDERS:
        raise ValueError(f"gender must be one of {', '.join(GENDERS)}, got {gender!r}")
    return copy.deepcopy(_cached(gender))

"""A random but well-formed model dict in the official SKEL file format, for tests.

Generic geometry (a random blob of points, random rotations) exercises every code path
of the loader and the reference without assuming anything about a particular body.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
from scipy.spatial.transform import Rotation

from skel2mjcf.skel.model import NUM_SKIN_VERTS
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES, NUM_JOINTS, PARENTS


def _sparse_rows(rng: np.random.Generator, rows: int, cols: int, per_row: int) -> np.ndarray:
    dense = np.zeros((rows, cols))
    for r in range(rows):
        idx = rng.choice(cols, size=per_row, replace=False)
        dense[r, idx] = rng.uniform(0.1, 1.0, size=per_row)
    return dense / dense.sum(axis=1, keepdims=True)


def random_model_dict(seed: int = 0, num_skel_verts: int = 600) -> dict:
    """A model dict with random geometry, sparse weights and random joint frames."""
    rng = np.random.default_rng(seed)
    template = rng.normal(scale=0.3, size=(NUM_SKIN_VERTS, 3))
    regressor = _sparse_rows(rng, NUM_JOINTS, NUM_SKIN_VERTS, 30)
    rest = regressor @ template
    offsets = rest.copy()
    offsets[1:] -= rest[PARENTS[1:]]
    apose = np.tile(np.eye(4), (NUM_JOINTS, 1, 1))
    apose[:, :3, :3] = Rotation.random(NUM_JOINTS, random_state=seed).as_matrix()
    apose[:, :3, 3] = offsets * rng.uniform(0.8, 1.2, size=(NUM_JOINTS, 1))
    owner = rng.integers(0, NUM_JOINTS, size=num_skel_verts)
    rigid = np.zeros((num_skel_verts, NUM_JOINTS))
    rigid[np.arange(num_skel_verts), owner] = 1.0
    blended = rigid.copy()
    spine = np.flatnonzero(np.isin(owner, (11, 12)))
    mix = rng.uniform(size=len(spine))
    blended[spine, 11], blended[spine, 12] = mix, 1.0 - mix
    faces = rng.integers(0, NUM_SKIN_VERTS, size=(13776, 3))
    kintree = np.stack([np.where(PARENTS < 0, -1, PARENTS), np.arange(NUM_JOINTS)])
    return {
        "version": "1.1.1",
        "joints_name": list(JOINT_NAMES),
        "pose_params_name": list(DOF_NAMES),
        "bone_names": [f"bone_{j}" for j in JOINT_NAMES],
        "skin_template_v": template,
        "skin_template_f": faces,
        "shapedirs": rng.normal(scale=0.01, size=(NUM_SKIN_VERTS, 3, 16)),
        "posedirs": rng.normal(scale=0.001, size=(NUM_SKIN_VERTS, 3, 207)),
        "J_regressor": scipy.sparse.coo_matrix(regressor),
        "J_regressor_osim": scipy.sparse.coo_matrix(regressor),
        "skin_weights": scipy.sparse.coo_matrix(_sparse_rows(rng, NUM_SKIN_VERTS, NUM_JOINTS, 4)),
        "skel_template_v": rng.normal(scale=0.05, size=(num_skel_verts, 3)),
        "skel_template_f": rng.integers(0, num_skel_verts, size=(2 * num_skel_verts, 3)),
        "skel_weights": scipy.sparse.coo_matrix(blended),
        "skel_weights_rigid": scipy.sparse.coo_matrix(rigid),
        "per_joint_rot": Rotation.random(NUM_JOINTS, random_state=seed + 1).as_matrix(),
        "apose_rel_transfo": apose,
        "apose_transfo": apose.copy(),
        "tpose_transfo": apose.copy(),
        "osim_kintree_table": kintree,
        "parameter_mapping": np.arange(46),
    }

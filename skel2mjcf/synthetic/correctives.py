"""Pose correctives of the synthetic stand-in (``posedirs``), fitted to its own recipe.

Linear blend skinning of the rest skin loses volume where a joint bends (the inside of a
knee or elbow collapses) and thins limbs that twist. The recipe knows the body's shape in
any pose: each skin primitive moves rigidly with the joint that carries it, and their
smooth union is the posed skin. For sampled angles of each corrected joint (each DOF swept
over its range, plus random combinations of the joint's DOFs; every other joint at rest),
the LBS vertices near the joint are projected onto that posed surface, and the offsets,
taken back to the rest frame, are fitted by least squares as linear functions of the
joint's 9 pose features ``R - I``. That is SKEL's ``posedirs`` layout (skel2mjcf/SKEL_MATH.md §4.7):
one block of 9 columns per corrected joint, zero for every other joint and vertex.

Offsets are in the SKEL rest frame, metres; the fit is at β = 0 (``posedirs`` do not
depend on β). Pure numpy; the result is stored compactly by :mod:`.rebuild`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import NUM_POSE_FEATURES, NUM_SKIN_VERTS, SkelModel
from skel2mjcf.skel.skeleton import DOF_RANGES, JOINT_DOFS, NUM_DOFS, SMPL_CORRESP
from skel2mjcf.synthetic import implicit
from skel2mjcf.synthetic.recipe import Body

#: Corrected SKEL joint -> radius (m) around its centre within which vertices are corrected:
#: hips, knees, lumbar and thorax, shoulders, elbows, wrists.
CORRECTED_JOINTS: dict[int, float] = {
    1: 0.20, 6: 0.20, 2: 0.14, 7: 0.14, 11: 0.22, 12: 0.22,
    15: 0.17, 20: 0.17, 16: 0.12, 21: 0.12, 18: 0.08, 23: 0.08,
}  # fmt: skip
#: Sampled angles stay within this many radians of rest (arms and legs would otherwise
#: pass through the trunk, where the posed recipe has no meaningful skin).
MAX_ANGLE = 2.1
SWEEP_STEPS = 6
RANDOM_COMBINATIONS = 8
PROJECTION_STEPS = 6
#: Rest-frame offsets are clipped to this length (m) before fitting (guards the fit
#: against a vertex projected onto a far surface).
MAX_OFFSET = 0.04
#: Offsets below this (m) over all samples are dropped: the vertex stays uncorrected.
MIN_OFFSET = 2e-5
#: Ridge weight (per sample) of the least-squares fit: it shrinks the feature directions
#: the samples barely excite, which mixes of DOFs would otherwise amplify.
_RIDGE = 1e-2
_SEED = 0


def feature_columns(joint: int) -> np.ndarray:
    """The 9 posedirs columns of ``joint``'s pose features (its SMPL slot ``s``: 9·(s-1)...)."""
    slot = int(SMPL_CORRESP[joint])
    if slot == 0 or int(np.flatnonzero(SMPL_CORRESP == slot).max()) != joint:
        raise ValueError(f"joint {joint} has no pose features of its own")
    return np.arange(9 * (slot - 1), 9 * slot)


def sample_poses(joint: int, rng: np.random.Generator) -> np.ndarray:
    """Poses (n, 46) that move only ``joint``: sweeps of each DOF, then random mixes."""
    dofs = list(JOINT_DOFS[joint])
    low = np.maximum(DOF_RANGES[dofs, 0], -MAX_ANGLE)
    high = np.minimum(DOF_RANGES[dofs, 1], MAX_ANGLE)
    rows = []
    for k, dof in enumerate(dofs):
        for angle in np.linspace(low[k], high[k], SWEEP_STEPS + 1):
            if abs(angle) > 1e-3:
                pose = np.zeros(NUM_DOFS)
                pose[dof] = angle
                rows.append(pose)
    mixes = np.zeros((RANDOM_COMBINATIONS, NUM_DOFS))
    mixes[:, dofs] = rng.uniform(low, high, size=(RANDOM_COMBINATIONS, len(dofs)))
    return np.concatenate([np.array(rows), mixes])


def _skinning_transforms(glob: np.ndarray, rest_joints: np.ndarray) -> np.ndarray:
    """``A_i = G_i · Translate(-J_i)`` (B, 24, 3, 4) from the global transforms (B, 24, 4, 4)."""
    rot = glob[..., :3, :3]
    shift = glob[..., :3, 3] - np.einsum("bjxy,jy->bjx", rot, rest_joints)
    return np.concatenate([rot, shift[..., None]], axis=-1)


def recipe_distance(model: SkelModel, body: Body, pose: np.ndarray) -> np.ndarray:
    """How far (m) each skin vertex of ``model`` posed at ``pose`` (46,) with its own
    correctives lies from the recipe's skin in that pose (|implicit function|), (6890,)."""
    out = SkelReference(model).forward(pose, np.zeros(10), skeleton_mesh=False)
    transforms = _skinning_transforms(out.joint_transforms, out.rest_joints[0])[0]
    return np.abs(_posed_field(body, transforms)(out.skin_verts[0]))


def _posed_field(body: Body, transforms: np.ndarray):
    """The posed recipe skin's implicit function: each primitive moved by the LBS transform
    ``transforms[j]`` (24, 3, 4), rigid, of the joint that carries it."""
    prims = body.primitives
    owners = implicit.primitive_joints(prims)
    groups = [(implicit.subset(prims, np.flatnonzero(owners == j)), transforms[j])
              for j in np.unique(owners)]  # fmt: skip

    def value(points: np.ndarray) -> np.ndarray:
        # A point x of the posed body is A_j⁻¹·x = Rᵀ(x - c) in primitive j's rest frame.
        dists = [implicit.primitive_distances(p, (points - a[:, 3]) @ a[:, :3]) for p, a in groups]
        return implicit.smooth_union(np.concatenate(dists, axis=1))

    return value


def fit_posedirs(
    model: SkelModel, body: Body, joints: tuple[int, ...] | None = None
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Correctives per corrected joint: ``joint -> (vertex ids (n,), dirs (n, 3, 9))``.

    ``model`` is the stand-in with zero ``posedirs``; ``body`` its recipe at β = 0;
    ``joints`` a subset of :data:`CORRECTED_JOINTS` (default all; each joint's samples are
    seeded by the joint, so a subset reproduces those joints' blocks exactly).
    ``dirs[v, c, k]`` is the rest-frame offset of vertex ``ids[v]``, coordinate ``c``, per
    unit of the joint's pose feature ``k`` (``(R - I).ravel()[k]``).
    """
    ref = SkelReference(model)
    rest = model.skin_template_v
    centres = ref.rest_joints(np.zeros(10))[0]
    result = {}
    for joint in CORRECTED_JOINTS if joints is None else joints:
        radius = CORRECTED_JOINTS[joint]
        rng = np.random.default_rng([_SEED, joint])
        ids = np.flatnonzero(np.linalg.norm(rest - centres[joint], axis=1) < radius)
        rest_bias = implicit.project(body.primitives, rest[ids], PROJECTION_STEPS) - rest[ids]
        poses = sample_poses(joint, rng)
        out = ref.forward(poses, np.zeros(10), pose_correctives=False, skeleton_mesh=False)
        transforms = _skinning_transforms(out.joint_transforms, centres)
        blended = np.einsum("vj,bjxy->bvxy", model.skin_weights[ids], transforms[..., :3])
        offsets = np.empty((len(poses), len(ids), 3))
        for b in range(len(poses)):
            lbs = out.skin_verts[b, ids]
            target = implicit.project_to_zero(
                _posed_field(body, transforms[b]), lbs, PROJECTION_STEPS
            )
            offsets[b] = np.linalg.solve(blended[b], (target - lbs)[..., None])[..., 0]
        offsets -= rest_bias
        length = np.linalg.norm(offsets, axis=-1, keepdims=True)
        offsets *= np.minimum(1.0, MAX_OFFSET / np.maximum(length, 1e-12))
        features = ref.pose_features(out.local_rotations)[:, feature_columns(joint)]
        gram = features.T @ features + _RIDGE * len(poses) * np.eye(9)
        dirs = np.linalg.solve(gram, features.T @ offsets.reshape(len(poses), -1))
        dirs = dirs.reshape(9, len(ids), 3).transpose(1, 2, 0)
        keep = np.abs(np.einsum("bk,vck->bvc", features, dirs)).max(axis=(0, 2)) > MIN_OFFSET
        result[joint] = (ids[keep], dirs[keep])
    return result


def save_blocks(blocks: dict[int, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """Store the blocks compactly: int16 vertex ids and float32 directions per joint."""
    arrays = {}
    for joint, (ids, dirs) in blocks.items():
        arrays[f"joint_{joint}_ids"] = ids.astype(np.int16)
        arrays[f"joint_{joint}_dirs"] = dirs.astype(np.float32)
    np.savez_compressed(path, **arrays)
    return path


def load_blocks(path: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """The blocks stored by :func:`save_blocks` (ids int64, directions float64)."""
    with np.load(path) as data:
        joints = sorted(int(key.split("_")[1]) for key in data if key.endswith("_ids"))
        return {
            j: (data[f"joint_{j}_ids"].astype(np.int64), data[f"joint_{j}_dirs"].astype(np.float64))
            for j in joints
        }


def dense_posedirs(blocks: dict[int, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The (6890, 3, 207) ``posedirs`` array of the model file from per-joint blocks."""
    posedirs = np.zeros((NUM_SKIN_VERTS, 3, NUM_POSE_FEATURES))
    for joint, (ids, dirs) in blocks.items():
        posedirs[ids[:, None, None], np.arange(3)[None, :, None], feature_columns(joint)] = dirs
    return posedirs

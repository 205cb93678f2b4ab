"""Linear-blend skins bound to the skeleton's bodies (``<skin>`` in MJCF).

A MuJoCo skin stores its vertices in the bind frame, here the model's rest pose (``qpos0``)
in the MuJoCo world: ``SKEL_TO_MUJOCO · v`` for a SKEL rest-frame vertex ``v``. Each
``<bone>`` gives its body's world pose at bind time: ``bindpos = SKEL_TO_MUJOCO · J_i`` and
``bindquat`` = the root rotation (every body's rest frame is the SKEL world frame). MuJoCo
then moves a vertex by ``Σ_i w_i · X_i · X_i(bind)⁻¹``: exactly SKEL's LBS with
``A_i = G_i · Translate(-J_i)`` (no pose correctives: MuJoCo skins have none).
"""

from __future__ import annotations

import mujoco
import numpy as np

from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO, SKEL_TO_MUJOCO_QUAT
from skel2mjcf.skel.skeleton import JOINT_NAMES

#: Name of the body's skin (the shaped SKEL skin, bound with ``skin_weights``).
BODY_SKIN_NAME = "skin"
#: Weights at or below this are dropped from a skin (the rest are re-normalised by MuJoCo).
WEIGHT_EPS = 1e-12


def add_lbs_skin(
    spec: mujoco.MjSpec,
    name: str,
    vertices: np.ndarray,
    faces: np.ndarray,
    weights: np.ndarray,
    rest_joints: np.ndarray,
    *,
    group: int = 0,
    rgba: tuple[float, float, float, float] | None = None,
    inflate: float = 0.0,
) -> mujoco.MjsSkin:
    """Add a skin of ``vertices`` (N, 3, SKEL rest frame, m) and ``faces`` (F, 3) blended by
    ``weights`` (N, 24) over the SKEL bodies; ``rest_joints`` (24, 3) are the bind positions.

    Only bodies with a nonzero weight become bones. Every vertex needs a positive total
    weight (MuJoCo refuses unbound vertices).
    """
    vertices = np.asarray(vertices, dtype=float)
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (len(vertices), len(JOINT_NAMES)):
        raise ValueError(f"skin {name!r}: weights {weights.shape} for {len(vertices)} vertices")
    if np.any(weights.sum(axis=1) <= WEIGHT_EPS):
        raise ValueError(f"skin {name!r}: some vertices have no positive weight")
    bones = [j for j in range(len(JOINT_NAMES)) if np.any(weights[:, j] > WEIGHT_EPS)]
    vertid, vertweight = [], []
    for j in bones:
        ids = np.flatnonzero(weights[:, j] > WEIGHT_EPS)
        vertid.append(ids.tolist())
        vertweight.append(weights[ids, j].tolist())
    skin = spec.add_skin(
        name=name,
        vert=(vertices @ SKEL_TO_MUJOCO.T).ravel().tolist(),
        face=np.asarray(faces, dtype=int).ravel().tolist(),
        bodyname=[JOINT_NAMES[j] for j in bones],
        bindpos=(np.asarray(rest_joints, dtype=float)[bones] @ SKEL_TO_MUJOCO.T).ravel().tolist(),
        bindquat=np.tile(SKEL_TO_MUJOCO_QUAT, len(bones)).tolist(),
        vertid=vertid,
        vertweight=vertweight,
        group=group,
        inflate=inflate,
    )
    if rgba is not None:
        skin.rgba = list(rgba)
    return skin


def skin_vertices(
    model: mujoco.MjModel, data: mujoco.MjData, scene: mujoco.MjvScene, option: mujoco.MjvOption
) -> list[np.ndarray]:
    """The posed vertices (N, 3) of every skin, MuJoCo world frame, as MuJoCo computes them.

    Runs ``mjv_updateScene`` (CPU only, no OpenGL context) on poses already set in ``data``
    (call ``mj_kinematics`` first); all skin groups must be enabled in ``option``.
    """
    camera = mujoco.MjvCamera()
    mujoco.mjv_updateScene(model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
    flat = np.asarray(scene.skinvert, dtype=np.float64)
    return [
        flat[
            3 * model.skin_vertadr[k] : 3 * (model.skin_vertadr[k] + model.skin_vertnum[k])
        ].reshape(-1, 3)
        for k in range(model.nskin)
    ]

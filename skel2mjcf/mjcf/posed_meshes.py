"""The posed skin and bones of a compiled model as MuJoCo places them, in SKEL vertex order.

The skin comes from MuJoCo's own skinning (``scene.skinvert`` after ``mjv_updateScene``,
CPU only, no OpenGL context); the bones from the rigid bone meshes (``geom_xpos/xmat``
and the compiled ``mesh_vert``) and the blended-bone skin, put back into the order of
SKEL's ``skel_template_v``. Positions are in the MuJoCo world frame, metres.
"""

from __future__ import annotations

import mujoco
import numpy as np

from skel2mjcf.mjcf.bone_meshes import BLENDED_SKIN_NAME, bone_geom_name
from skel2mjcf.mjcf.skin import BODY_SKIN_NAME, skin_vertices

_SCENE_MAXGEOM = 1000


class PosedMeshes:
    """Reads the posed skin (6890, 3) and skeleton mesh (Nk, 3) of ``model``, compiled from
    the :class:`~skel2mjcf.mjcf.BuiltModel` ``built``, for the pose held in an ``MjData``.

    ``has_skin`` / ``has_bones`` say what the model carries; ``rigid_ids`` and
    ``blended_ids`` are the skeleton-mesh vertex ids MuJoCo places rigidly / by skinning.
    """

    def __init__(self, built, model: mujoco.MjModel) -> None:
        self.model = model
        self._option = mujoco.MjvOption()
        self._option.skingroup[:] = 1
        self._scene = mujoco.MjvScene(model, maxgeom=_SCENE_MAXGEOM)
        skins = {model.skin(k).name: k for k in range(model.nskin)}
        self._skin = skins.get(BODY_SKIN_NAME)
        split = built.bone_split
        self._blended = skins.get(BLENDED_SKIN_NAME) if split is not None else None
        self.has_skin = self._skin is not None
        self.has_bones = split is not None
        self.num_bone_verts = built.skel_model.num_skel_verts
        self._rigid = []
        if split is not None:
            for joint, ids in split.rigid.items():
                geom = model.geom(bone_geom_name(joint))
                mesh = int(model.geom_dataid[geom.id])
                adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
                if num != len(ids):
                    raise RuntimeError(f"MuJoCo changed the vertex count of {geom.name}")
                local = np.asarray(model.mesh_vert[adr : adr + num], dtype=np.float64)
                self._rigid.append((geom.id, ids, local))
        self.rigid_ids = np.concatenate([ids for _, ids, _ in self._rigid] or [np.zeros(0, int)])
        self.blended_ids = split.blended if self._blended is not None else np.zeros(0, int)

    def read(self, data: mujoco.MjData) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``(skin, bones)`` for the pose in ``data`` (run ``mj_kinematics`` first); None for
        what the model lacks. Runs ``mjv_updateScene`` only when the model has skins."""
        skins = (
            skin_vertices(self.model, data, self._scene, self._option) if self.model.nskin else []
        )
        skin = skins[self._skin].copy() if self._skin is not None else None
        bones = None
        if self.has_bones:
            bones = np.full((self.num_bone_verts, 3), np.nan)
            for geom_id, ids, local in self._rigid:
                bones[ids] = (
                    local @ data.geom_xmat[geom_id].reshape(3, 3).T + data.geom_xpos[geom_id]
                )
            if self._blended is not None:
                bones[self.blended_ids] = skins[self._blended]
        return skin, bones

"""SKEL's exact skin in MuJoCo: the body skin's bind vertices carry each pose's correctives.

MuJoCo's ``<skin>`` is plain linear blend skinning of its bind-pose vertices
(``MjModel.skin_vert``, the model's rest pose in the MuJoCo world, ``SKEL_TO_MUJOCO · v``).
SKEL blends ``v_pd = v_shaped + pose_offsets(q)`` instead (skel2mjcf/SKEL_MATH.md §4.7–4.8). Writing
``SKEL_TO_MUJOCO · v_pd`` for the current pose into ``skin_vert`` before MuJoCo updates the
scene makes MuJoCo's skin exactly SKEL's skin, correctives included (float32 round-off).
``skin_vert`` is read on every ``mjv_updateScene``, so this works in any viewer loop::

    import mujoco.viewer
    import skel2mjcf
    from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin

    built = skel2mjcf.build(betas, gender="female")
    model = built.compile()
    data = mujoco.MjData(model)
    skin = CorrectiveSkin(built, model)
    with mujoco.viewer.launch_passive(model, data) as viewer:
        while viewer.is_running():
            mujoco.mj_step(model, data)
            skin.update(data.qpos)  # before the viewer copies the scene
            viewer.sync()
"""

from __future__ import annotations

import mujoco
import numpy as np

from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.skin import BODY_SKIN_NAME
from skel2mjcf.skel.forward import SkelReference


class CorrectiveSkin:
    """Keeps the body skin of ``model`` (compiled from ``built``) on SKEL's corrected skin.

    ``built`` is the :class:`~skel2mjcf.mjcf.BuiltModel` the model was compiled from (its
    pose mapping, SKEL model and β); ``model`` any compiled model with the same joints and
    the body skin (e.g. ``built.compile()`` or the tracking scene). The pose is read from
    ``qpos`` through the exact mapping: hinge angles give SKEL's pose, whose correctives
    depend on the joint rotations only.
    """

    def __init__(self, built, model: mujoco.MjModel) -> None:
        try:
            skin_id = model.skin(BODY_SKIN_NAME).id
        except KeyError as exc:
            raise ValueError(f"the model has no body skin named {BODY_SKIN_NAME!r}") from exc
        self.model = model
        self._mapping = built.mapping
        self._betas = np.asarray(built.betas, dtype=np.float64)
        self._reference = SkelReference(built.skel_model)
        adr = int(model.skin_vertadr[skin_id])
        self._rows = slice(adr, adr + int(model.skin_vertnum[skin_id]))

    def bind_vertices(self, qpos: np.ndarray) -> np.ndarray:
        """``SKEL_TO_MUJOCO · v_pd`` for each row of ``qpos`` (B, nq): (B, 6890, 3), m."""
        poses, _ = self._mapping.skel_from_qpos(qpos)
        return self._reference.corrected_vertices(poses, self._betas) @ SKEL_TO_MUJOCO.T

    def update(self, qpos: np.ndarray) -> None:
        """Write the bind vertices of the pose ``qpos`` (nq,) into ``model.skin_vert``."""
        self.set_bind_vertices(self.bind_vertices(np.asarray(qpos)[None])[0])

    def set_bind_vertices(self, vertices: np.ndarray) -> None:
        """Write precomputed bind vertices (6890, 3) (from :meth:`bind_vertices`)."""
        self.model.skin_vert[self._rows] = vertices

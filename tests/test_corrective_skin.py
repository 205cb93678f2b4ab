"""CorrectiveSkin: MuJoCo's own skinning of the corrected bind vertices is SKEL's skin."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import built

from skel2mjcf.checks.match_report import random_poses
from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.posed_meshes import PosedMeshes
from skel2mjcf.skel.forward import SkelReference


def test_viewer_loop_update_shows_skel_skin_with_correctives() -> None:
    b = built("female", "random")
    model = b.compile()
    data = mujoco.MjData(model)
    skin, meshes = CorrectiveSkin(b, model), PosedMeshes(b, model)
    poses, trans = random_poses(3, seed=4)
    ref = SkelReference(b.skel_model)
    exact = ref.forward(poses, b.betas, trans, skeleton_mesh=False).skin_verts
    plain = ref.forward(poses, b.betas, trans, pose_correctives=False, skeleton_mesh=False)
    for row, qpos in enumerate(b.mapping.qpos_from_skel(poses, trans)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        skin.update(data.qpos)
        shown = meshes.read(data)[0] @ SKEL_TO_MUJOCO  # back to the SKEL world
        np.testing.assert_allclose(shown, exact[row], atol=1e-6, rtol=0)
        assert np.abs(shown - plain.skin_verts[row]).max() > 1e-3  # the correctives show


def test_a_model_without_skin_is_refused() -> None:
    b = built("male", "zero")
    spec = b.spec.copy()
    for skin in list(spec.skins):
        spec.delete(skin)
    with pytest.raises(ValueError, match="no body skin"):
        CorrectiveSkin(b, spec.compile())

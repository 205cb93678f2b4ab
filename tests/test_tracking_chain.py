"""The batched kinematics of one body's chain give MuJoCo's own ``mj_kinematics`` frames and
``mj_jacBody`` columns, pose by pose, for every joint type below a free root (hinges and
slides off their body's origin and with a reference position, a ball, turned body frames)
and for the walk body's calcanei."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from tracking_fixtures import walk_body

from skel2mjcf.tracking.chain import BodyChain, quat_matrix
from skel2mjcf.tracking.tracker import scene_model

#: A free root, then a ball, an off-centre hinge with a reference angle, a slide with a
#: reference position and two hinges in one body, each body turned and offset.
CHAIN = """
<mujoco>
  <worldbody>
    <body name="root" pos="0.1 0 1">
      <freejoint/>
      <geom size="0.05"/>
      <body name="a" pos="0.1 0.2 -0.1" quat="0.9 0.1 0.3 -0.2">
        <joint name="ball" type="ball"/>
        <geom size="0.05"/>
        <body name="b" pos="0 -0.3 0.05" euler="10 -20 30">
          <joint name="hinge" type="hinge" axis="0.3 1 -0.2" pos="0.02 -0.05 0.1" ref="0.4"/>
          <geom size="0.05"/>
          <body name="c" pos="0.05 0 -0.2">
            <joint name="slide" type="slide" axis="1 0.5 0" ref="0.1"/>
            <joint name="twist" type="hinge" axis="0 0 1" pos="0 0.03 0"/>
            <joint name="bend" type="hinge" axis="1 0 0"/>
            <geom size="0.05"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _random_poses(model: mujoco.MjModel, count: int, seed: int) -> np.ndarray:
    """Poses around ``qpos0``: every hinge and slide moved, free and ball quaternions
    random (not normalized, as a caller may pass them)."""
    rng = np.random.default_rng(seed)
    qpos = np.tile(model.qpos0, (count, 1)) + rng.uniform(-0.9, 0.9, (count, model.nq))
    for joint in range(model.njnt):
        adr = model.jnt_qposadr[joint]
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
            qpos[:, adr + 3 : adr + 7] = rng.normal(size=(count, 4))
        elif model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_BALL:
            qpos[:, adr : adr + 4] = rng.normal(size=(count, 4))
    return qpos


@pytest.mark.parametrize("which", ["chain", "calcn_r", "calcn_l"])
def test_frames_and_jacobian_are_mujocos(which: str) -> None:
    if which == "chain":
        model, body = mujoco.MjModel.from_xml_string(CHAIN), "c"
    else:
        model, body = scene_model(walk_body())[0], which
    body = model.body(body).id
    chain = BodyChain.to_body(model, body)
    qpos = _random_poses(model, 30, seed=len(which))
    pos, quat, axes = chain.frames(qpos)
    dofs = np.arange(model.nv)
    jacobian = chain.jacobian(pos, axes, dofs)
    data = mujoco.MjData(model)
    one_axis = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    on_chain = [d for d in dofs if model.dof_bodyid[d] in chain.bodies]
    assert sorted(axes) == [d for d in on_chain if model.jnt_type[model.dof_jntid[d]] in one_axis]
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        np.testing.assert_allclose(pos[i], data.xpos[body], atol=1e-13)
        np.testing.assert_allclose(quat[i], data.xquat[body], atol=1e-13)
        np.testing.assert_allclose(quat_matrix(quat[i]), data.xmat[body].reshape(3, 3), atol=1e-13)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, jacp, jacr, body)
        expected = np.vstack([jacp, jacr])
        for dof, (anchor, axis) in axes.items():
            joint = model.dof_jntid[dof]
            np.testing.assert_allclose(anchor[i], data.xanchor[joint], atol=1e-13)
            np.testing.assert_allclose(axis[i], data.xaxis[joint], atol=1e-13)
            np.testing.assert_allclose(jacobian[i, :, dof], expected[:, dof], atol=1e-12)
    # the DOFs of another branch do not move the body
    off_chain = [d for d in dofs if d not in on_chain]
    assert len(off_chain) == (0 if which == "chain" else model.nv - 6 - 6)
    assert not jacobian[:, :, off_chain].any()

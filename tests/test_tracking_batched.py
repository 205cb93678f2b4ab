"""The reference's helpers that work on many poses at once give what their one-pose
counterparts give: the lowest point of each geom type, the quaternion difference, and the
legs' inverse kinematics solved for both legs together."""

from __future__ import annotations

import mujoco
import numpy as np
from tracking_fixtures import walk_body

from skel2mjcf.mjcf.scene import geom_lowest_z
from skel2mjcf.tracking.balance import IK_ITERATIONS, SIDES, LegSolver, quat_difference, solve_legs
from skel2mjcf.tracking.reference import body_frames, geoms_lowest_z
from skel2mjcf.tracking.tracker import scene_model

#: One free body with a geom of each shape (a tetrahedron for the mesh), off its centre.
SHAPES = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.12 0  0 0 0.15"/>
  </asset>
  <worldbody>
    <body name="thing">
      <freejoint/>
      <geom type="sphere" size="0.05" pos="0.1 0 0"/>
      <geom type="capsule" size="0.03 0.1" pos="0 0.2 0" euler="30 10 0"/>
      <geom type="box" size="0.05 0.08 0.02" pos="0 0 0.2" euler="0 45 20"/>
      <geom type="cylinder" size="0.04 0.06" pos="-0.2 0 0" euler="60 0 0"/>
      <geom type="ellipsoid" size="0.03 0.05 0.07" pos="0 -0.2 0"/>
      <geom type="mesh" mesh="tetra" pos="0.1 0.1 0.1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _random_poses(model: mujoco.MjModel, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    qpos = np.zeros((count, model.nq))
    qpos[:, :3] = rng.normal(size=(count, 3))
    quat = rng.normal(size=(count, 4))
    qpos[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return qpos


def test_lowest_points_of_every_geom_type_match_the_one_pose_function() -> None:
    """For random poses of a body with one geom of each type, the lowest z of each geom
    (and each body's clearance, the lowest of its geoms) is what ``geom_lowest_z`` gives
    pose by pose."""
    model = mujoco.MjModel.from_xml_string(SHAPES)
    data = mujoco.MjData(model)
    qpos = _random_poses(model, 20, 0)
    geoms = np.arange(model.ngeom)
    positions, matrices = np.empty((20, model.ngeom, 3)), np.empty((20, model.ngeom, 3, 3))
    expected = np.empty((20, model.ngeom))
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        positions[i], matrices[i] = data.geom_xpos, data.geom_xmat.reshape(-1, 3, 3)
        expected[i] = [geom_lowest_z(model, data, g) for g in geoms]
    np.testing.assert_allclose(geoms_lowest_z(model, geoms, positions, matrices), expected,
                               rtol=0, atol=1e-12)  # fmt: skip
    clearance = body_frames(model, qpos)[2]
    np.testing.assert_allclose(clearance[:, 1], expected.min(axis=1), rtol=0, atol=1e-12)
    assert np.all(np.isinf(clearance[:, 0]))  # the world body has no colliding geom


def test_quaternion_difference_matches_mujoco() -> None:
    """``quat_difference`` is ``mju_subQuat`` row by row, the shorter way round, also for
    equal and opposite quaternions (no rotation)."""
    rng = np.random.default_rng(1)
    qa, qb = rng.normal(size=(2, 200, 4))
    qa /= np.linalg.norm(qa, axis=1, keepdims=True)
    qb /= np.linalg.norm(qb, axis=1, keepdims=True)
    qb[0], qb[1] = qa[0], -qa[1]
    expected = np.zeros((200, 3))
    for row, (a, b) in enumerate(zip(qa, qb, strict=True)):
        mujoco.mju_subQuat(expected[row], a, b)
    got = quat_difference(qa, qb)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.all(np.linalg.norm(got, axis=1) <= np.pi + 1e-12)
    np.testing.assert_array_equal(got[:2], 0.0)


def test_both_legs_solved_together_as_each_alone_and_reach_their_targets() -> None:
    """Solving both legs in one pass over the rows gives each leg's own solution (one leg's
    hinges do not move the other's calcaneus), and the calcanei reach target poses that the
    legs can reach (those of a bent-legged pose, from the standing one) to 1e-6 m."""
    body = walk_body()
    model, _ = scene_model(body)
    stand = body.compile().key("stand").qpos
    legs = [LegSolver(model, body.mapping, side, damping=1e-8) for side in SIDES]
    rng = np.random.default_rng(2)
    targets = np.repeat(stand[None], 4, axis=0)
    for leg in legs:
        targets[:, leg.adr] += rng.uniform(-0.2, 0.2, size=(4, leg.adr.size))
    targets[:, [a for leg in legs for a in leg.adr[3:4]]] = 0.5  # knees bent
    data = mujoco.MjData(model)
    position, quat = np.empty((2, 4, 3)), np.empty((2, 4, 4))
    for i, row in enumerate(targets):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        for k, leg in enumerate(legs):
            position[k, i], quat[k, i] = data.xpos[leg.body], data.xquat[leg.body]
    start = np.repeat(stand[None], 4, axis=0)
    both = solve_legs(legs, start, position, quat, 3 * IK_ITERATIONS)
    alone = start
    for k, leg in enumerate(legs):
        alone = leg.solve(alone, position[k], quat[k], 3 * IK_ITERATIONS)
    np.testing.assert_allclose(both, alone, rtol=0, atol=1e-12)
    for i, row in enumerate(both):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        for k, leg in enumerate(legs):
            assert np.linalg.norm(data.xpos[leg.body] - position[k, i]) < 1e-6

"""The generated MJCF: structure, frames, joint order and ranges; loads in MuJoCo, dm_control."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import BETA_SET, built, synthetic
from dm_control import mjcf

import skel2mjcf
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO, offset_body_name
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import (
    DOF_NAMES,
    DOF_RANGES,
    JOINT_DOFS,
    JOINT_NAMES,
    PARENTS,
    SCAPULA_JOINTS,
    SPINE_JOINTS,
)

GENDERS = ("male", "female")


@pytest.mark.parametrize("gender", GENDERS)
@pytest.mark.parametrize("root, nq", [("free", 7 + 43 + 20), ("fixed", 46 + 20)])
def test_structure(gender: str, root: str, nq: int) -> None:
    model = built(gender, "zero", root).compile()
    assert model.nq == nq
    assert model.nbody == 1 + len(JOINT_NAMES) + len(SPINE_JOINTS) + len(SCAPULA_JOINTS)
    assert model.neq == 20 and model.nskin == 2
    for j, name in enumerate(JOINT_NAMES[1:], start=1):
        parent = model.body(name).parentid[0]
        if j in SPINE_JOINTS + SCAPULA_JOINTS:
            assert model.body(parent).name == offset_body_name(j)
            parent = model.body(parent).parentid[0]
        assert model.body(parent).name == JOINT_NAMES[PARENTS[j]]


@pytest.mark.parametrize("gender", GENDERS)
def test_rest_frames_and_hinges(gender: str) -> None:
    """Body world pose at qpos0 = (Rx90·J_i, Rx90); hinges in reverse DOF order, axes M·a/|a|,
    ranges DOF_RANGES·|a|, limited."""
    b = built(gender, "+2e0", "fixed")
    model = b.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ref = SkelReference(synthetic(gender))
    joints = ref.rest_joints(b.betas)[0]
    axes = ref.dof_axes(b.betas)[0]
    for j, name in enumerate(JOINT_NAMES):
        body = model.body(name)
        np.testing.assert_allclose(data.xpos[body.id], SKEL_TO_MUJOCO @ joints[j], atol=1e-12)
        np.testing.assert_allclose(data.xmat[body.id].reshape(3, 3), SKEL_TO_MUJOCO, atol=1e-12)
        hinge_ids = [k for k in range(model.njnt) if model.jnt_bodyid[k] == body.id]
        assert [model.joint(k).name for k in hinge_ids] == [
            DOF_NAMES[d] for d in reversed(JOINT_DOFS[j])
        ]
    for d, name in enumerate(DOF_NAMES):
        joint = model.joint(name)
        scale = np.linalg.norm(axes[d])
        assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.jnt_limited[joint.id]
        np.testing.assert_allclose(joint.axis, axes[d] / scale, atol=1e-12)
        np.testing.assert_allclose(joint.range, DOF_RANGES[d] * scale, atol=1e-12)


def test_classes_used() -> None:
    xml = built("male", "zero").xml
    for fragment in ('class="hinge"', 'class="coupled_slide"', 'class="coupling"', 'class="bone"'):
        assert fragment in xml


@pytest.mark.parametrize("gender", GENDERS)
def test_xml_is_exact_and_loads_in_mujoco_and_dm_control(gender: str) -> None:
    b = built(gender, "random", "free", full=True)
    xml = b.xml
    from_spec = b.compile()
    from_xml = mujoco.MjModel.from_xml_string(xml)
    for field in ("body_pos", "body_quat", "jnt_axis", "jnt_range", "eq_data", "body_inertia"):
        np.testing.assert_allclose(
            getattr(from_xml, field), getattr(from_spec, field), atol=1e-12, err_msg=field
        )
    root = mjcf.from_xml_string(xml)
    physics = mjcf.Physics.from_mjcf_model(root)
    assert physics.model.nq == from_spec.nq
    assert physics.model.nkey == 2


def test_bad_arguments() -> None:
    model = synthetic("male")
    with pytest.raises(ValueError, match="root"):
        build_from_model(np.zeros(10), model=model, root="floating")
    with pytest.raises(ValueError, match="betas"):
        build_from_model(np.zeros(3), model=model)
    with pytest.raises(ValueError, match="NaN"):
        build_from_model(np.full(10, np.nan), model=model)
    with pytest.raises(TypeError, match="build"):
        build_from_model(np.zeros(10), model=model, colour="red")
    with pytest.raises(ValueError, match="gender"):
        skel2mjcf.build(np.zeros(10), gender="female", model=model)


def test_beta_changes_the_model() -> None:
    """The build follows β: body offsets change exactly as the reference's rest joints do."""
    ref = SkelReference(synthetic("male"))
    base = built("male", "zero").compile().body_pos.copy()
    moved = 0
    for key, betas in BETA_SET.items():
        change = np.abs(ref.rest_joints(betas) - ref.rest_joints(np.zeros(10))).max()
        diff = np.abs(built("male", key).compile().body_pos - base).max()
        assert (diff > 1e-4) == (change > 1e-4), key
        moved += change > 1e-4
    assert moved >= 3


def test_bone_split_keeps_every_face() -> None:
    """Rigid meshes for one-hot bone groups, the blended skin for the spine/rib cage groups
    (interpolated skel_weights); every skeleton vertex and face is used exactly once."""
    b = built("female", "zero")
    split, model = b.bone_split, b.skel_model
    owner = np.argmax(model.skel_weights_rigid, axis=1)
    interpolated = np.unique(owner[np.abs(model.skel_weights.max(axis=1) - 1.0) > 1e-9])
    assert len(interpolated) > 0
    assert set(np.unique(owner[split.blended])) == set(interpolated.tolist())
    assert not set(split.rigid) & set(interpolated.tolist())
    used = np.concatenate([split.blended, *split.rigid.values()])
    assert np.array_equal(np.sort(used), np.arange(model.num_skel_verts))
    faces = len(split.blended_faces) + sum(len(f) for f in split.rigid_faces.values())
    assert faces == len(model.skel_template_f)
    compiled = b.compile()
    for joint in split.rigid:
        geom = compiled.geom(f"{JOINT_NAMES[joint]}_bone")
        assert compiled.body(int(geom.bodyid[0])).name == JOINT_NAMES[joint]
        assert geom.contype[0] == 0 and geom.conaffinity[0] == 0

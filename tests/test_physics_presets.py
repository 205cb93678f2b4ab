"""The physics presets: ``exact`` (coupled slides) and ``fast`` (hinge anchors, frictionless
contacts except under the feet and hands): what each builds, its contacts, and the pose error
the fast preset states."""

import mujoco
import numpy as np
import pytest
from built_models import synthetic
from dm_control import mjcf
from dm_control.locomotion.arenas import floors

import skel2mjcf
from skel2mjcf.checks.match_report import (
    FAST_POSITION_TARGET_M,
    TARGETS,
    match_report,
    pose_error,
    random_poses,
)
from skel2mjcf.checks.physics import scene_model
from skel2mjcf.dm_control import SkelWalker
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.mjcf.collision import (
    FRICTION_CONDIM,
    FRICTION_JOINTS,
    FRICTIONLESS_CONDIM,
    FRICTIONLESS_PRIORITY,
)
from skel2mjcf.mjcf.couplings import coupled_slides, fit_hinge_anchors
from skel2mjcf.mjcf.kinematic_tree import OFFSET_JOINTS
from skel2mjcf.mjcf.scene import PHYSICS_PRESETS
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES, SCAPULA_JOINTS

LEGS_AND_PELVIS = [n for n in JOINT_NAMES if n == "pelvis" or n[:-2] in
                   ("femur", "tibia", "talus", "calcn", "toes")]  # fmt: skip


@pytest.fixture(scope="module")
def presets():
    """Both presets of the male stand-in at β = 0, without skin and bone meshes."""
    model = synthetic("male")
    return {p: build_from_model(np.zeros(10), model=model, skin=False, bones=False, physics=p)
            for p in PHYSICS_PRESETS}  # fmt: skip


def test_unknown_preset_is_refused():
    with pytest.raises(ValueError, match="physics='slow'"):
        build_from_model(np.zeros(10), model=synthetic("male"), physics="slow")


def test_fast_preset_has_no_slides_or_equalities_and_loads_in_mujoco_and_dm_control(presets):
    exact, fast = presets["exact"].compile(), presets["fast"].compile()
    assert fast.neq == 0 and fast.ntendon == 0
    assert not np.any(fast.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)
    assert exact.nv - fast.nv == 20 and exact.neq == 20
    assert presets["fast"].couplings == [] and presets["fast"].mapping.slides == ()
    assert np.linalg.norm(presets["fast"].spec.joint("lumbar_bending").pos) > 0.01  # anchored
    from_xml = mujoco.MjModel.from_xml_string(presets["fast"].xml)
    assert (from_xml.neq, from_xml.nq) == (0, fast.nq)

    walker = SkelWalker(built=presets["fast"])
    assert walker.physics_preset == "fast"
    arena = floors.Floor()
    walker.create_root_joints(arena.attach(walker))
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    assert physics.model.neq == 0
    walker.set_qpos(physics, walker.standing_qpos())
    for _ in range(200):
        physics.step()
    assert np.all(np.isfinite(physics.data.qpos))


def test_fast_walker_from_betas_and_from_a_model_folder(presets, tmp_path):
    walker = SkelWalker(physics="fast", skin=False, bones=False)
    assert walker.physics_preset == "fast"
    assert all(j.type != "slide" for j in walker.mocap_joints)
    assert SkelWalker(skin=False, bones=False).physics_preset == "exact"
    folder = skel2mjcf.write(presets["fast"], tmp_path / "fast")
    from_folder = SkelWalker(model_folder=folder)
    assert from_folder.physics_preset == "fast"
    poses = random_poses(5, seed=1)[0]
    expected = presets["fast"].mapping.qpos_from_skel(poses)
    np.testing.assert_allclose(from_folder.mapping.qpos_from_skel(poses), expected, atol=1e-9)
    with pytest.raises(ValueError, match="physics='exact', but the given body is 'fast'"):
        SkelWalker(built=presets["fast"], physics="exact")


def test_pose_error_is_the_distance_to_the_exact_models_bodies(presets):
    """The exact model poses bodies as SKEL does (the match report's 1e-9 m), so the fast
    model's stated error must be its distance to the exact model's bodies."""
    poses, trans = random_poses(30, seed=3)
    stated = pose_error(presets["fast"], poses, trans)
    distance = []
    for built in (presets["exact"], presets["fast"]):
        model = built.compile()
        data = mujoco.MjData(model)
        ids = [model.body(name).id for name in JOINT_NAMES]
        placed = []
        for qpos in built.mapping.qpos_from_skel(poses, trans):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            placed.append(data.xpos[ids].copy())
        distance.append(np.array(placed))
    mm = 1e3 * np.linalg.norm(distance[1] - distance[0], axis=2)
    assert stated.n_poses == 30
    for b, name in enumerate(JOINT_NAMES):
        assert stated.max_mm[name] == pytest.approx(mm[:, b].max(), abs=1e-5)
        assert stated.mean_mm[name] == pytest.approx(mm[:, b].mean(), abs=1e-5)
    assert max(stated.max_mm[n] for n in LEGS_AND_PELVIS) < 1e-6
    assert min(stated.max_mm[n] for n in JOINT_NAMES if n not in LEGS_AND_PELVIS) > 1.0
    assert stated.worst_mm == max(stated.max_mm.values()) < 1e3 * FAST_POSITION_TARGET_M
    assert pose_error(presets["exact"], poses, trans).worst_mm < 1e-6
    assert pose_error(presets["fast"], np.zeros((1, 46))).worst_mm < 1e-9  # rest pose: exact


def test_hinge_anchors_place_the_joints_closer_than_no_slides(presets):
    reference = SkelReference(synthetic("male"))
    slides = coupled_slides(reference.spine_arc_lengths(np.zeros((1, 10)))[0],
                            reference.scapula_dims(np.zeros((1, 10)))[0])  # fmt: skip
    spec, scale = presets["fast"].spec, presets["fast"].mapping.hinge_scale
    axes = np.array([spec.joint(n).axis if spec.joint(n) else np.zeros(3) for n in DOF_NAMES])
    poses = random_poses(500, seed=2)[0]
    for joint in OFFSET_JOINTS:
        fit = fit_hinge_anchors(joint, slides, axes, scale)
        offset = sum(np.outer(s.exact(poses), s.axis) for s in slides if s.joint == joint)
        without = np.sqrt(np.mean(np.sum(offset**2, axis=1)))
        assert fit.rms_error_m < 0.6 * without, JOINT_NAMES[joint]
        assert fit.max_error_m >= fit.rms_error_m
        np.testing.assert_allclose([spec.joint(h).pos for h in fit.hinges], fit.anchors)
        if joint in SCAPULA_JOINTS:
            assert fit.max_error_m < 0.006


def test_match_report_of_the_fast_preset_states_its_pose_error():
    built = build_from_model(np.zeros(10), model=synthetic("female"), physics="fast")
    report = match_report(built, n_poses=8)
    assert report.physics == "fast" and report.pose_error.n_poses == 8
    assert report.targets["joint_position_m"] == FAST_POSITION_TARGET_M
    assert report.targets["skin_vertex_m"] == FAST_POSITION_TARGET_M
    assert report.targets["joint_orientation_rad"] == TARGETS["joint_orientation_rad"]
    assert report.joint_orientation_rad < 1e-8  # the anchors move joints, never turn bodies
    assert report.passed
    assert report.joint_position_m <= 1e-3 * report.pose_error.worst_mm + 1e-12
    table = report.format_table()
    assert "physics=fast" in table and "pose error against SKEL" in table
    assert "head" in table and "exact (< 0.001 mm): pelvis" in table
    assert report.to_dict()["pose_error"]["max_mm"]["head"] == report.pose_error.max_mm["head"]


def _fallen_contact_dims(built) -> dict[str, set[int]]:
    """condims of the floor contacts of each body geom after a 2.5 s passive fall."""
    model = scene_model(built.spec)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    for _ in range(1250):
        mujoco.mj_step(model, data)
    dims: dict[str, set[int]] = {}
    for contact in data.contact[: data.ncon]:
        geom = next(g for g in (contact.geom1, contact.geom2) if model.geom_bodyid[g] > 0)
        dims.setdefault(model.geom(geom).name, set()).add(int(contact.dim))
    return dims


def test_contact_settings_of_each_preset(presets):
    friction = {f"{JOINT_NAMES[j]}_collision" for j in FRICTION_JOINTS}
    for preset, built in presets.items():
        model = built.compile()
        assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_DENSE
        geoms = [g for g in range(model.ngeom) if model.geom_contype[g]]
        assert {model.geom(g).name for g in geoms} >= friction
        for g in geoms:
            grips = model.geom(g).name in friction
            assert model.geom_condim[g] == (FRICTION_CONDIM if grips else FRICTIONLESS_CONDIM)
            expected = 0 if grips or preset == "exact" else FRICTIONLESS_PRIORITY
            assert model.geom_priority[g] == expected
    # on a default floor (condim 3, priority 0) the exact body keeps friction on every
    # segment; the fast one only under its feet and hands
    for preset, built in presets.items():
        dims = _fallen_contact_dims(built)
        trunk = {name: d for name, d in dims.items() if name not in friction}
        assert trunk, dims  # the fallen body lies on more than its feet and hands
        expected = {3} if preset == "exact" else {1}
        assert all(d == expected for d in trunk.values()), (preset, dims)
        assert all(d == {3} for name, d in dims.items() if name in friction), (preset, dims)

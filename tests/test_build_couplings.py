"""Coupled spine/scapula slides: exact decomposition of SKEL's offsets, quartic fits, MJCF."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import BETA_SET, built, synthetic
from scipy.spatial.transform import Rotation

from skel2mjcf.checks.match_report import random_poses
from skel2mjcf.mjcf.couplings import (
    FIT_MARGIN,
    add_couplings,
    coupled_slides,
    driver_tendon_name,
    fit_quartic,
    slide_tendon_name,
)
from skel2mjcf.mjcf.kinematic_tree import add_kinematic_tree
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.skel.forward import SkelReference, scapula_offset, spine_offset
from skel2mjcf.skel.skeleton import (
    DOF_NAMES,
    JOINT_DOFS,
    JOINT_NAMES,
    NUM_DOFS,
    SCAPULA_JOINTS,
    SPINE_JOINTS,
)

FIT_TARGET = 2e-5  # m (0.02 mm)


def _slides(gender: str, beta_key: str):
    ref = SkelReference(synthetic(gender))
    betas = BETA_SET[beta_key]
    lengths, dims = ref.spine_arc_lengths(betas)[0], ref.scapula_dims(betas)[0]
    return coupled_slides(lengths, dims), lengths, dims


@pytest.mark.parametrize("gender", ["male", "female"])
def test_slides_sum_to_the_reference_offsets(gender: str) -> None:
    """Per joint and axis, the exact slide values add up to SKEL's offset (no fit involved)."""
    slides, lengths, (width, height) = _slides(gender, "random")
    poses, _ = random_poses(200, seed=3)
    for column, joint in enumerate(SPINE_JOINTS + SCAPULA_JOINTS):
        bend, ext = JOINT_DOFS[joint][:2]
        if joint in SPINE_JOINTS:
            expected = spine_offset(poses[:, bend], poses[:, ext], lengths[column])
        else:
            side = "r" if joint == SCAPULA_JOINTS[0] else "l"
            expected = scapula_offset(side, poses[:, bend], poses[:, ext], width, height)
        total = sum(s.exact(poses)[:, None] * s.axis for s in slides if s.joint == joint)
        np.testing.assert_allclose(total, expected, atol=1e-15, rtol=0)
        # the offsets move the joints by centimetres: the test is not vacuous
        assert np.abs(expected).max() > 5e-3


@pytest.mark.parametrize("gender", ["male", "female"])
@pytest.mark.parametrize("scale", [1.0, 0.8])
def test_quartic_fit_of_each_slide(gender: str, scale: float) -> None:
    """``fit_quartic`` on its own: c0 = 0, fitted over the driver range widened by the margin,
    the stated worst error is what independent points show (and within the target), and the
    polynomial's variable is ``scale · s`` (MuJoCo's hinge angle)."""
    slides, _, _ = _slides(gender, "random")
    rng = np.random.default_rng(7)
    for slide in slides:
        fit = fit_quartic(slide, scale)
        lo, hi = slide.driver_range()
        margin = FIT_MARGIN * (hi - lo)
        assert fit.fit_range == pytest.approx((lo - margin, hi + margin), abs=1e-15)
        assert fit.polycoef[0] == 0.0 and 0.0 < fit.max_error <= FIT_TARGET, slide.name
        s = np.concatenate([[lo, hi], rng.uniform(lo, hi, 2000)])
        error = np.abs(fit.evaluate(s) - slide.offset(s)).max()
        assert 0.8 * fit.max_error <= error <= fit.max_error * 1.01 + 1e-12, slide.name
        by_hand = sum(c * (scale * s) ** k for k, c in enumerate(fit.polycoef))
        np.testing.assert_allclose(fit.evaluate(s), by_hand, atol=1e-15)


@pytest.mark.parametrize("gender", ["male", "female"])
@pytest.mark.parametrize("beta_key", list(BETA_SET))
def test_quartic_fits(gender: str, beta_key: str) -> None:
    b = built(gender, beta_key)
    assert len(b.couplings) == 20
    for fit in b.couplings:
        assert fit.polycoef[0] == 0.0  # every slide is 0 at qpos0
        assert fit.max_error <= FIT_TARGET, (fit.slide.name, fit.max_error)
        # an independent check of the stated error on other points
        lo, hi = fit.slide.driver_range()
        s = np.random.default_rng(1).uniform(lo, hi, 500)
        assert np.abs(fit.evaluate(s) - fit.slide.offset(s)).max() <= fit.max_error * 1.01 + 1e-12


def test_equalities_and_tendons_in_the_model() -> None:
    """Joint equalities for one-angle drivers, tendon equalities for el±ab, coefficients as
    fitted, tendon lengths = the driver in SKEL radians."""
    b = built("female", "+2e1")
    model = b.compile()
    data = mujoco.MjData(model)
    poses, trans = random_poses(5, seed=11)
    qpos = b.mapping.qpos_from_skel(poses, trans)
    for fit in b.couplings:
        eq = model.equality(f"{fit.slide.name}_coupling")
        np.testing.assert_allclose(eq.data[:5], fit.polycoef, rtol=0, atol=0)
        np.testing.assert_allclose(eq.solref, [0.004, 1.0])
        if len(fit.slide.driver) == 1:
            assert eq.type[0] == mujoco.mjtEq.mjEQ_JOINT
            assert model.joint(int(eq.obj2id[0])).name == DOF_NAMES[fit.slide.driver[0][0]]
        else:
            assert eq.type[0] == mujoco.mjtEq.mjEQ_TENDON
            for k in range(len(poses)):
                data.qpos[:] = qpos[k]
                mujoco.mj_forward(model, data)
                length = data.ten_length[model.tendon(driver_tendon_name(fit.slide)).id]
                own = data.ten_length[model.tendon(slide_tendon_name(fit.slide)).id]
                np.testing.assert_allclose(length, fit.slide.driver_value(poses[k]), atol=1e-12)
                np.testing.assert_allclose(own, fit.slide.exact(poses[k]), atol=1e-15)


def test_constraints_hold_at_exact_poses() -> None:
    """With the exact slides set by the mapping the equality violations are the fit errors."""
    b = built("male", "-2e0")
    model = b.compile()
    data = mujoco.MjData(model)
    worst = max(fit.max_error for fit in b.couplings)
    for qpos in b.mapping.qpos_from_skel(*random_poses(10, seed=5)):
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        eq_rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq_rows.sum() == 20
        assert np.abs(data.efc_pos[eq_rows]).max() <= worst + 1e-12


def test_couplings_on_a_bare_tree() -> None:
    """``add_couplings`` on a bare kinematic tree with axes of norm ≠ 1 (no full build): each
    slide sits on its offset body along its axis, with the classes' settings; one-angle
    drivers get a joint equality on the hinge, el±ab a tendon equality whose driver tendon's
    length is the driver in SKEL radians; at exact poses MuJoCo's equality violations are
    within the fit errors."""
    rng = np.random.default_rng(21)
    axes = Rotation.random(NUM_DOFS, random_state=21).apply([0.0, 0.0, 1.0])
    axes *= rng.uniform(0.6, 1.4, size=(NUM_DOFS, 1))
    joints = rng.normal(scale=0.2, size=(len(JOINT_NAMES), 3))
    spec = mujoco.MjSpec()
    tree = add_kinematic_tree(spec, joints, axes, root="fixed")
    for body in tree.bodies + list(tree.offset_bodies.values()):
        body.mass, body.ipos, body.inertia = 1.0, [0.0, 0.0, 0.0], [0.01] * 3
    slide_class = spec.add_default("slide", spec.default)
    slide_class.joint.armature = 0.03
    equality_class = spec.add_default("coupling", spec.default)
    equality_class.equality.solref = [0.006, 0.9]
    slides = coupled_slides(np.array([0.10, 0.12, 0.09]), np.array([0.12, 0.16]))
    fits = add_couplings(spec, tree, slides, slide_class=slide_class, equality_class=equality_class)
    model = spec.compile()
    assert [fit.slide for fit in fits] == slides and model.neq == len(slides) == 20
    poses, _ = random_poses(6, seed=4)
    mapping = PoseMapping.from_model(model, "fixed", axes, joints[0], slides)
    qpos = mapping.qpos_from_skel(poses)
    data = mujoco.MjData(model)
    for fit in fits:
        slide, joint = fit.slide, model.joint(fit.slide.name)
        assert joint.type[0] == mujoco.mjtJoint.mjJNT_SLIDE
        assert model.body(int(joint.bodyid[0])).name == f"{JOINT_NAMES[slide.joint]}_offset"
        np.testing.assert_allclose(model.jnt_axis[joint.id], slide.axis)
        assert joint.armature[0] == pytest.approx(0.03)
        eq = model.equality(f"{slide.name}_coupling")
        np.testing.assert_allclose(eq.data[:5], fit.polycoef, rtol=0, atol=0)
        np.testing.assert_allclose(eq.solref, [0.006, 0.9])
        assert int(eq.obj1id[0]) == (joint.id if len(slide.driver) == 1 else
                                     model.tendon(slide_tendon_name(slide)).id)  # fmt: skip
        if len(slide.driver) == 1:
            ((dof, _),) = slide.driver
            assert eq.type[0] == mujoco.mjtEq.mjEQ_JOINT
            assert model.joint(int(eq.obj2id[0])).name == DOF_NAMES[dof]
            continue
        assert eq.type[0] == mujoco.mjtEq.mjEQ_TENDON
        assert int(eq.obj2id[0]) == model.tendon(driver_tendon_name(slide)).id
        (elev, _), (abd, sign) = slide.driver
        for k in range(len(poses)):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            length = data.ten_length[model.tendon(driver_tendon_name(slide)).id]
            own = data.ten_length[model.tendon(slide_tendon_name(slide)).id]
            np.testing.assert_allclose(length, poses[k, elev] + sign * poses[k, abd], atol=1e-12)
            np.testing.assert_allclose(own, qpos[k, joint.qposadr[0]], atol=1e-15)
    worst = max(fit.max_error for fit in fits)
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        eq_rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq_rows.sum() == 20
        assert np.abs(data.efc_pos[eq_rows]).max() <= worst + 1e-12

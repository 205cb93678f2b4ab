"""The tracking controller's dynamics: exact computed torque, contact-force distribution."""

from __future__ import annotations

import copy
import functools

import mujoco
import numpy as np
import pytest
from tracking_fixtures import standing_clip, walk, walk_body

from skel2mjcf.tracking.controller import CONTACT_DAMPING, TrackingController, floor_contacts
from skel2mjcf.tracking.layout import ModelLayout
from skel2mjcf.tracking.reference import PLANTED_HEIGHT, reference_motion
from skel2mjcf.tracking.tracker import scene_model, track


@functools.cache
def _setup(clip_name: str):
    body = walk_body()
    model, floor = scene_model(body)
    clip = walk().slice(0, 25) if clip_name == "walk" else standing_clip(0.2)
    reference = reference_motion(clip, body, model, model.opt.timestep)
    return body, model, floor, ModelLayout.from_model(model, body.mapping), reference


def _state(model: mujoco.MjModel, reference, step: int, disturb: float = 0.0) -> mujoco.MjData:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(step)
    data.qpos[:] = reference.qpos[step]
    data.qvel[:] = reference.qvel[step] + disturb * rng.normal(size=model.nv)
    mujoco.mj_step1(model, data)
    return data


@pytest.mark.parametrize("residual", [True, False])
def test_commanded_forces_give_the_planned_accelerations(residual: bool) -> None:
    """Without contacts, the commanded torques (and the residual, when applied) produce the
    planned hinge and root accelerations in MuJoCo's forward dynamics, coupled slides and
    their soft equality constraints included: with residual the desired ones (the root's
    within the residual's cap); without, what the root needed is reported unmet."""
    _, model, floor, layout, reference = _setup("walk")
    free = copy.copy(model)
    free.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    controller = TrackingController(free, layout, reference, floor, residual=residual)
    data = _state(free, reference, 40, disturb=0.2)
    wanted = controller.desired_acceleration(data, 40)
    command = controller(data, 40)
    data.qfrc_applied[layout.actuator_dofs] = command.torque  # unclipped: test the dynamics
    if residual:
        data.qfrc_applied[layout.root_dofs] = command.residual
    mujoco.mj_forward(free, data)
    dofs = controller.free_dofs
    scale = np.abs(wanted[dofs]).max()
    assert np.abs(data.qacc[dofs] - command.acceleration[dofs]).max() < 1e-6 * scale
    if residual:  # the hinges' exactly; the root's as far as the 1 BW residual cap allows
        hinges = layout.actuator_dofs
        np.testing.assert_array_equal(command.acceleration[hinges], wanted[hinges])
        assert np.linalg.norm(command.residual[:3]) <= (1 + 1e-9) * layout.mass * 9.81
    else:  # nothing holds the body up: the root force it asked for is left unmet
        assert np.linalg.norm(command.residual[:3]) > 0.9 * layout.mass * 9.81


def test_standing_weight_goes_to_the_feet() -> None:
    """Standing still without residual, once the soft couplings have settled, the planned
    ground force carries the body weight and little is left over for a residual (the plan
    asks a few % more: the root PD pushes against the soft contacts' ~1 mm penetration;
    measured 1.4 % BW left: the balance plan gives way in the root's acceleration instead)."""
    result = track(standing_clip(0.4), walk_body(), residual=False)
    settled = slice(result.n_steps // 2, result.n_steps - 1)
    weight = result.mass * result.gravity
    np.testing.assert_allclose(result.contact_force[settled, 2], weight, rtol=0.08)
    assert np.linalg.norm(result.residual[settled, :3], axis=1).max() < 0.02 * weight
    assert not result.saturated.any()


def test_layout_reads_the_generated_model() -> None:
    body, model, _, layout, _ = _setup("stand")
    assert len(layout.root_dofs) == 6 and len(layout.slide_dofs) == 20
    assert len(layout.actuator_dofs) == model.nu == 43
    assert np.all(layout.gear > 0)
    assert layout.mass == pytest.approx(float(model.body_subtreemass[1]))
    with pytest.raises(ValueError, match="motor"):
        from skel2mjcf.mjcf import build_from_model

        servo = build_from_model(body.betas, model=body.skel_model, skin=False, bones=False,
                      actuators="position")  # fmt: skip
        ModelLayout.from_model(servo.compile(), servo.mapping)


def test_hovering_contacts_are_not_braked() -> None:
    """A planted foot's contact reported from CONTACT_GAP away, not touching yet, gets no
    slip-stop row: at the walk's reference states the plan moves such a point (landing
    heel, rising toe) as the reference does, not by the braking ``-CONTACT_DAMPING·v_n``
    that held the heel above the floor at heel strike and the toe on it at push-off (which
    made the push-off load rock step to step). Bound: the plan's normal acceleration of
    the point moves from the reference's toward the braking by less than a quarter of the
    braking's distance (away from it the balance may move it, where the floor cannot give
    what the reference asks)."""
    _, model, floor, layout, reference = _setup("walk")
    controller = TrackingController(model, layout, reference, floor, residual=False)
    jac, jac_dot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    checked = 0
    for step in range(12, 36, 4):
        data = _state(model, reference, step)
        command = controller(data, step)
        planted = reference.clearance[step] < PLANTED_HEIGHT
        for body, point, normal, _, _, dist in floor_contacts(model, data, floor):
            mujoco.mj_jac(model, data, jac, None, point, body)
            speed = normal @ jac @ data.qvel
            if not planted[body] or dist <= 0.001 or abs(speed) < 0.1:
                continue
            mujoco.mj_jacDot(model, data, jac_dot, None, point, body)
            planned = normal @ (jac @ command.acceleration + jac_dot @ data.qvel)
            wanted = normal @ (jac @ reference.qacc[step] + jac_dot @ data.qvel)
            braking = -CONTACT_DAMPING * speed
            assert (planned - wanted) * (braking - wanted) < 0.25 * (braking - wanted) ** 2
            checked += 1
    assert checked >= 3

"""A standing body's feet flat on their support: the feet of a body standing still on both
are turned until their collision boxes lie flat, and lowered onto the floor when they
hover; a walk's brief double support is left alone; a seated body sits on its seat with
its feet on the floor; a prop's top is the surface a body over it stands on, and its
contacts carry the controller's plan."""

from __future__ import annotations

import mujoco
import numpy as np
from activity_fixtures import sit_to_stand
from tracking_fixtures import walk_body

from skel2mjcf.convert.postprocess import foot_heights
from skel2mjcf.convert.props import find_props
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.motion.clip import Prop
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES
from skel2mjcf.tracking.balance import FOOT, SIDES
from skel2mjcf.tracking.controller import floor_contacts
from skel2mjcf.tracking.reference import SEATED_BODIES, body_frames, floor_lift, followed_path
from skel2mjcf.tracking.stance import (
    PLANTED_HEIGHT,
    STANCE_HEIGHT,
    STANDING_TIME,
    _box_normal,
    _foot_box,
    level_feet,
    standing_still,
)
from skel2mjcf.tracking.supports import PROP_REACH, support_geoms, support_heights
from skel2mjcf.tracking.tracker import scene_model

DT = 0.01


def _turned_stand(steps: int, subtalar: float, ankle: float) -> tuple[mujoco.MjModel, np.ndarray]:
    """The walk body's stand keyframe with both feet rolled (``subtalar`` rad) and pitched
    toes up (``ankle`` rad), held for ``steps`` rows, its lowest point on the floor."""
    body = walk_body()
    model, _ = scene_model(body)
    qpos = body.compile().key("stand").qpos.copy()
    for side in SIDES:
        for dof, angle in ((f"subtalar_angle_{side}", subtalar), (f"ankle_angle_{side}", ankle)):
            k = DOF_NAMES.index(dof)
            qpos[body.mapping.hinge_adr[k]] = angle * body.mapping.hinge_scale[k]
    qpos = np.repeat(qpos[None], steps, axis=0)
    qpos[:, 2] -= body_frames(model, qpos[:1])[2].min()
    return model, qpos


def _box_tilts(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """The angle (rad) of each calcaneus box's bottom face to the floor at ``qpos`` (nq,)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    normals = [_box_normal(data.geom_xmat[_foot_box(model, model.body(f"calcn_{s}").id)]
                           .reshape(3, 3)) for s in SIDES]  # fmt: skip
    return np.arccos(np.clip(np.array(normals)[:, 2], -1.0, 1.0))


def test_a_standing_body_gets_its_feet_flat_and_a_brief_stand_does_not() -> None:
    """Feet rolled 15° and pitched 6° toes up stand on a heel corner; standing still for
    longer than ``STANDING_TIME`` they are turned flat (within 0.5°); standing for less
    (a walk's double support) they are left as they were."""
    body = walk_body()
    steps = round(1.5 * STANDING_TIME / DT)
    model, qpos = _turned_stand(steps, np.radians(-15.0), np.radians(6.0))
    frames = body_frames(model, qpos)
    assert _box_tilts(model, qpos[0]).min() > np.radians(10.0)
    levelled = level_feet(model, body.mapping, qpos, frames, DT)
    assert _box_tilts(model, levelled[steps // 2]).max() < np.radians(0.5)
    brief = round(0.5 * STANDING_TIME / DT)
    feet = [[model.body(f"{b}_{side}").id for b in FOOT] for side in SIDES]
    assert not standing_still(frames[2][:brief], frames[0][:brief], feet, DT).any()
    short = level_feet(model, body.mapping, qpos[:brief], body_frames(model, qpos[:brief]), DT)
    np.testing.assert_array_equal(short, qpos[:brief])


def test_a_stand_on_the_toes_is_levelled_only_where_it_stays_standing() -> None:
    """Heels raised 9° (a push-off's start), standing on the toes: on the floor the feet are
    turned flat about the ankles, which lifts their lowest point by 2-3 cm, within
    ``STANCE_HEIGHT``; 1 cm above it (the IK's feet before a jump) the same turn would
    lift them out of every stance test, and the feet are left as they were. Feet on their
    heels (toes 9° up) 2.5 cm above the floor are turned flat though that lifts them
    past ``STANCE_HEIGHT``: the standing body is lowered onto them afterwards."""
    body = walk_body()
    steps = round(1.5 * STANDING_TIME / DT)
    model, qpos = _turned_stand(steps, 0.0, np.radians(-9.0))
    feet = [model.body(f"{b}_{side}").id for b in FOOT for side in SIDES]
    assert _box_tilts(model, qpos[0]).min() > np.radians(8.0)
    levelled = level_feet(model, body.mapping, qpos, body_frames(model, qpos), DT)
    assert _box_tilts(model, levelled[steps // 2]).max() < np.radians(0.5)
    lifted = body_frames(model, levelled)[2][steps // 2, feet].min()
    assert 0.02 < lifted < STANCE_HEIGHT
    qpos[:, 2] += 0.01
    np.testing.assert_array_equal(
        level_feet(model, body.mapping, qpos, body_frames(model, qpos), DT), qpos
    )
    model, qpos = _turned_stand(steps, 0.0, np.radians(9.0))
    qpos[:, 2] += 0.025
    levelled = level_feet(model, body.mapping, qpos, body_frames(model, qpos), DT)
    assert _box_tilts(model, levelled[steps // 2]).max() < np.radians(0.5)
    assert body_frames(model, levelled)[2][steps // 2, feet].min() > STANCE_HEIGHT


def test_a_body_standing_above_the_floor_is_lowered_onto_it() -> None:
    """Standing still 8 mm above the floor, the body is lowered by 8 mm (away from the
    ends, which the smoothing blends); a body in the floor is still lifted out of it."""
    steps = round(3 * STANDING_TIME / DT)
    model, qpos = _turned_stand(steps, 0.0, 0.0)
    qpos[:, 2] += 0.008
    lift = floor_lift(model, qpos, DT, lower_standing=True)
    np.testing.assert_allclose(lift[steps // 3 : -steps // 3], -0.008, atol=2e-4)
    np.testing.assert_array_equal(floor_lift(model, qpos, DT), 0.0)
    qpos[:, 2] -= 0.016
    assert floor_lift(model, qpos, DT, lower_standing=True)[steps // 2] > 0.0075


def test_a_prop_top_is_the_surface_under_a_body_over_it() -> None:
    """Over a 30 cm box the surface is its top, beside it (beyond ``PROP_REACH``) or
    further below it than that, the floor; a body standing on the box top gets its
    contacts with the box among the controller's floor contacts."""
    body = walk_body()
    box = Prop("box", np.array([0.0, 0.15, 0.0]), np.array([0.3, 0.15, 0.3]),
               np.array([1.0, 0.0, 0.0, 0.0]))  # fmt: skip
    model, floor = scene_model(body, props=(box,))
    over, beside = [0.1, 0.1, 0.35], [0.3 + PROP_REACH + 0.01, 0.0, 0.35]
    below = [0.0, 0.0, 0.3 - PROP_REACH - 0.01]
    np.testing.assert_allclose(support_heights(model, np.array([over, beside, below])),
                               [0.3, 0.0, 0.0], atol=1e-9)  # fmt: skip
    qpos = body.compile().key("stand").qpos.copy()
    qpos[:2] = 0.0
    qpos[2] += 0.3 - lowest_collision_z(scene_model(body)[0], qpos)  # on the box top
    assert abs(body_frames(model, qpos[None])[2].min()) < 1e-6
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    supports = support_geoms(model, floor)
    bodies = {model.body(c[0]).name for c in floor_contacts(model, data, supports)}
    assert {"calcn_r", "calcn_l"} <= bodies
    assert not floor_contacts(model, data, floor)  # the floor alone is 30 cm below


def test_a_seated_body_sits_on_its_seat_with_its_feet_on_the_floor() -> None:
    """The sit-to-stand's first 0.5 s, seated on the seat conversion found: the followed
    reference keeps a thigh or the pelvis on the seat and both feet on the floor (within
    ``PLANTED_HEIGHT`` of it, above or in it)."""
    body = walk_body()
    reference = SkelReference(body.skel_model)
    clip = sit_to_stand(reference)
    found = find_props(clip, reference.model, foot_heights(clip, reference.model))
    clip = clip.replace(props=tuple(f.prop for f in found)).slice(0, round(0.5 * clip.fps) + 1)
    assert [p.kind for p in clip.props] == ["seat"]
    model, _ = scene_model(body, props=clip.props)
    path = followed_path(clip, body, model, DT)
    clearance = body_frames(model, body.mapping.qpos_from_skel(path.followed.poses, path.trans))[2]
    middle = slice(len(clearance) // 4, -len(clearance) // 4)
    seat = [model.body(b).id for b in SEATED_BODIES]
    assert clearance[middle][:, seat].min(axis=1).max() < PLANTED_HEIGHT
    for side in SIDES:
        feet = clearance[middle][:, [model.body(f"{b}_{side}").id for b in FOOT]].min(axis=1)
        assert np.abs(feet).max() < PLANTED_HEIGHT

"""Stance feet on the floor, the rules at their edges: which foot stands, the corners a foot
stands on, a planted foot held in both horizontal directions, and the smoothing of the
leg changes."""

from __future__ import annotations

import mujoco
import numpy as np
from tracking_fixtures import crouch, walk_body

from skel2mjcf.tracking.balance import FOOT, SIDES
from skel2mjcf.tracking.reference import body_frames
from skel2mjcf.tracking.stance import (
    PLANTED_HEIGHT,
    SLIDE_SPEED,
    STANCE_HEIGHT,
    STANCE_SPEED,
    body_corners,
    planted_stance,
    slide,
    sole_velocity,
    stance_mask,
)
from skel2mjcf.tracking.tracker import scene_model


def test_stance_takes_ties_the_slower_body_and_horizontal_speed_only() -> None:
    """A foot stands when it is no higher than the other (two feet at the same height both
    stand), when the slower of its bodies is slow (a heel standing while the toes swing
    past at 3 m/s), whatever they do vertically (a foot rising at 2 m/s without moving
    sideways), and only strictly within ``STANCE_HEIGHT``."""
    steps, dt = 5, 0.01
    clearance = np.full((steps, 4), 0.01)  # feet A (bodies 0, 1) and B (2, 3) level
    pos = np.zeros((steps, 4, 3))
    standing = stance_mask(clearance, pos, [[0, 1], [2, 3]], dt)
    np.testing.assert_array_equal(standing, True)
    pos[:, 1, 0] = 3.0 * dt * np.arange(steps)  # A's second body swings past
    pos[:, 2:, 2] = 2.0 * dt * np.arange(steps)[:, None]  # B rises
    assert 3.0 > STANCE_SPEED and 2.0 > STANCE_SPEED
    standing = stance_mask(clearance, pos, [[0, 1], [2, 3]], dt)
    np.testing.assert_array_equal(standing, True)
    clearance[:] = STANCE_HEIGHT
    np.testing.assert_array_equal(stance_mask(clearance, pos, [[0, 1], [2, 3]], dt), False)


def test_a_standing_foot_at_the_slide_speed_is_not_sliding() -> None:
    """A standing foot's sole moving at ``SLIDE_SPEED`` or faster lands or pushes off: it
    adds nothing to the slide; just below, it does."""
    dt, steps = 0.01, 10
    stands = np.ones(steps, dtype=bool)
    at = np.tile([SLIDE_SPEED, 0.0], (steps, 1))
    np.testing.assert_array_equal(slide(at, stands, dt), 0.0)
    below = at * (1 - 1e-9)
    np.testing.assert_allclose(slide(below, stands, dt)[-1], [steps * below[0, 0] * dt, 0.0],
                               rtol=1e-12)  # fmt: skip


def test_body_corners_are_those_of_its_colliding_geoms() -> None:
    """The points a body's colliding geoms reach, in the body frame: a turned box's eight
    corners (a geom colliding through its ``conaffinity`` alone counts), a mesh's vertices
    where the body has them (MuJoCo recentres the mesh in its geom frame), and nothing of a
    geom that collides with nothing."""
    model = mujoco.MjModel.from_xml_string("""
    <mujoco><asset><mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.2 0  0 0 0.3"/></asset>
    <worldbody><body name="foot" pos="0 0 1">
      <geom type="box" size="0.1 0.2 0.3" pos="0.5 0 0" euler="0 0 30" contype="0"
            conaffinity="1"/>
      <geom type="box" size="1 1 1" contype="0" conaffinity="0"/>
      <geom type="mesh" mesh="tet" pos="0 1 0" contype="1" conaffinity="0"/>
    </body></worldbody></mujoco>""")
    corners = body_corners(model, model.body("foot").id)
    turn = np.radians(30.0)
    rotation = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0],
                         [0.0, 0.0, 1.0]])  # fmt: skip
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    box = [0.5, 0.0, 0.0] + (signs * [0.1, 0.2, 0.3]) @ rotation.T
    tet = [0.0, 1.0, 0.0] + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]])
    expected = np.concatenate([box, tet])
    assert corners.shape == expected.shape
    distance = np.linalg.norm(corners[:, None] - expected[None], axis=2)
    assert distance.min(axis=0).max() < 1e-6 and distance.min(axis=1).max() < 1e-6


def test_a_tilted_foot_turning_about_its_lowest_corner_has_no_sole_velocity() -> None:
    """A foot tilted so that one corner alone is lowest (the others, the highest too, off
    the vertical through it), turning about that vertical: the corner it stands on does
    not move, so neither does its sole."""
    body = walk_body()
    model, _ = scene_model(body)
    frames = body_frames(model, body.compile().key("stand").qpos[None])
    calcn, steps, dt = model.body("calcn_r").id, 40, 0.01
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    cross = np.cross(np.eye(3), axis)
    tilt = np.eye(3) + np.sin(0.2) * cross + (1 - np.cos(0.2)) * cross @ cross
    origin, mat = frames[0][0, calcn], tilt @ frames[1][0, calcn]
    corners = origin + body_corners(model, calcn) @ mat.T
    heights = np.sort(corners[:, 2])
    assert heights[1] - heights[0] > 0.005  # one corner alone is lowest
    pivot, top = corners[corners[:, 2].argmin()], corners[corners[:, 2].argmax()]
    assert np.linalg.norm((top - pivot)[:2]) > 0.02
    pos = np.repeat(frames[0], steps, axis=0)
    mats = np.repeat(frames[1], steps, axis=0)
    for i, angle in enumerate(2.0 * dt * np.arange(steps)):
        cos, sin = np.cos(angle), np.sin(angle)
        turn = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
        pos[i, calcn] = pivot + turn @ (origin - pivot)
        mats[i, calcn] = turn @ mat
    np.testing.assert_allclose(sole_velocity(model, pos, mats, [calcn], dt), 0.0, atol=1e-9)


def test_a_planted_foot_sliding_sideways_is_held_where_it_stood() -> None:
    """A standing foot already on the floor (2 mm up, within ``PLANTED_HEIGHT``: it is not
    lowered) that slides at 30 mm/s forward and 40 mm/s sideways is still held where it
    stood, in both directions (within 1 mm over 0.12 s, where the clip's slides 6 mm)."""
    body = walk_body()
    model, _ = scene_model(body)
    dt, steps = model.opt.timestep, 60
    assert 0.002 < PLANTED_HEIGHT
    qpos = crouch(0.002, steps)
    qpos[:, 0] += 0.03 * dt * np.arange(steps)  # the free joint's x and y
    qpos[:, 1] += 0.04 * dt * np.arange(steps)
    frames = body_frames(model, qpos)
    held = body_frames(model, planted_stance(model, body.mapping, qpos, frames, dt))[0]
    right = model.body("calcn_r").id
    assert np.linalg.norm(frames[0][-1, right, :2] - frames[0][0, right, :2]) > 0.0055
    assert np.abs(held[:, right, :2] - held[0, right, :2]).max() < 1e-3


def test_a_foot_is_lowered_onto_the_floor_gradually() -> None:
    """A crouch whose lower foot is 40 mm up (too high to stand) for 0.1 s and then 15 mm
    up (standing, so lowered by 15 mm) is followed with that foot lowered gradually: the
    leg changes are smoothed over ``SMOOTHING``, so no step lowers it by more than 2 mm,
    and it is on the floor (within 1 mm) once the smoothing has passed."""
    body = walk_body()
    model, _ = scene_model(body)
    dt, half = model.opt.timestep, 50
    qpos = np.concatenate([crouch(0.04, half), crouch(0.015, half)])
    frames = body_frames(model, qpos)
    planted = planted_stance(model, body.mapping, qpos, frames, dt)
    foot = [model.body(f"{b}_{SIDES[0]}").id for b in FOOT]
    before = frames[2][:, foot].min(axis=1)
    after = body_frames(model, planted)[2][:, foot].min(axis=1)
    assert before[0] > STANCE_HEIGHT and before[-1] < STANCE_HEIGHT
    lowered = before - after
    assert np.abs(np.diff(lowered)).max() < 0.002
    assert np.abs(after[-20:]).max() < 1e-3
    assert np.abs(lowered[:10]).max() < 1e-4  # far from the stance, nothing changes

"""The bundled synthetic walking clip: faithful to Winter's table, regenerable, anatomically
signed, inside the joint ranges, and with feet that neither slide nor sink."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_skel_motion
from skel2mjcf.motion.contact import contact_report, foot_vertices, skin_positions
from skel2mjcf.motion.gait import ANKLE, KNEE, THIGH, WalkSettings, foot_points, generate_walk
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES
from skel2mjcf.skel.source import load_model

BUNDLED = demo_walk_path()
DOF = {name: k for k, name in enumerate(DOF_NAMES)}
JOINT = {name: j for j, name in enumerate(JOINT_NAMES)}


@functools.cache
def _male():
    return load_model(None, "male")


@functools.cache
def _bundled():
    return read_skel_motion(BUNDLED)


# (Winter 2009 Appendix A frame, thigh segment angle - 90°, knee, ankle), degrees, from
# Tables A.3(c) and A.4: heel contact, loading, pre-swing, toe-off, swing, terminal swing.
WINTER_ROWS = (
    (28, 19.6, -0.6, -0.4),
    (38, 14.5, 16.3, -1.8),
    (62, -16.9, 13.3, 3.2),
    (70, -7.5, 47.6, -20.1),
    (77, 13.6, 66.6, -9.9),
    (86, 25.7, 34.5, -1.3),
)


def test_fourier_curves_reproduce_winter_table() -> None:
    for frame, thigh, knee, ankle in WINTER_ROWS:
        phase = (frame - 28) / 69
        assert THIGH(phase)[0] == pytest.approx(thigh, abs=0.6)
        assert KNEE(phase)[0] == pytest.approx(knee, abs=0.5)
        assert ANKLE(phase)[0] == pytest.approx(ankle, abs=0.7)


def test_bundled_clip_file() -> None:
    clip = _bundled()
    assert BUNDLED.stat().st_size < 1_000_000
    assert clip.duration >= 4.0 and clip.fps == 120.0 and clip.gender == "male"
    assert np.all(clip.betas == 0)
    inside = (clip.poses >= DOF_RANGES[:, 0] - 1e-12) & (clip.poses <= DOF_RANGES[:, 1] + 1e-12)
    outside = sorted({DOF_NAMES[k] for k in np.argwhere(~inside)[:, 1]})
    assert not outside, f"DOFs leave their ranges: {outside}"


def test_bundled_clip_regenerates() -> None:
    assert generate_walk(WalkSettings(), _male()).allclose(_bundled(), atol=1e-7)


def test_walk_feet_do_not_slide_or_sink() -> None:
    clip, model = _bundled(), _male()
    report = contact_report(clip, model)
    assert len(report.steps) >= 8
    assert report.max_skating < 0.0075, report.summary()  # README: 0.73 cm
    assert report.penetration < 1e-9
    verts = skin_positions(SkelReference(model), clip)
    feet = np.concatenate(list(foot_vertices(model).values()))
    # a foot (its skin or a collision box of it) is always on the floor; the skin, which
    # is rounder than the boxes, at most ~1 cm above it
    _, points = foot_points(SkelReference(model), clip.poses)
    lowest = np.minimum(*(pts[..., 1].min(axis=1) for pts in points.values())) + clip.trans[:, 1]
    assert np.max(np.abs(lowest)) < 1e-9
    skin = verts[:, feet, 1].min(axis=1)
    assert skin.min() >= 0.0 and skin.max() < 0.015
    speed = (clip.trans[-1, 2] - clip.trans[0, 2]) / clip.duration
    assert 1.0 < speed < 1.8, speed  # walks forward (+Z) at a walking speed, m/s


def test_walk_sways_over_the_stance_foot_and_rolls_over_the_toes() -> None:
    """In single support the pelvis is shifted toward the supporting foot (left is +X), and
    the toes extend at push-off while the heel is up (the toe boxes stay on the floor)."""
    clip, model = _bundled(), _male()
    reference = SkelReference(model)
    out, points = foot_points(reference, clip.poses)
    height = {side: pts[..., 1].min(axis=1) + clip.trans[:, 1] for side, pts in points.items()}
    right_only = (height["r"] < 1e-3) & (height["l"] > 0.01)
    left_only = (height["l"] < 1e-3) & (height["r"] > 0.01)
    pelvis = out.joints[:, JOINT["pelvis"], 0] + clip.trans[:, 0]
    foot = {s: out.joints[:, JOINT[f"calcn_{s}"], 0] + clip.trans[:, 0] for s in "rl"}
    # the pelvis is closer to the stance foot than to the swing foot
    assert np.mean(np.abs(pelvis - foot["r"])[right_only]) < np.mean(
        np.abs(pelvis - foot["l"])[right_only]
    )
    assert np.mean(np.abs(pelvis - foot["l"])[left_only]) < np.mean(
        np.abs(pelvis - foot["r"])[left_only]
    )
    assert np.mean(pelvis[right_only]) < np.mean(pelvis[left_only]) - 0.02
    for side in "rl":
        mtp = clip.poses[:, DOF[f"mtp_angle_{side}"]]
        assert np.rad2deg(mtp.max()) > 30.0  # toes bend at push-off
        assert np.rad2deg(mtp.min()) > -1e-6  # only ever extended


def test_dof_signs_are_anatomical() -> None:
    """Each DOF the walk uses moves the stand-in the anatomical way (SKEL's convention)."""
    reference = SkelReference(_male())

    def joints(**angles: float) -> np.ndarray:
        pose = np.zeros((1, 46))
        for name, value in angles.items():
            pose[0, DOF[name]] = value
        return reference.forward(pose, np.zeros(10), skin=False, skeleton_mesh=False).joints[0]

    rest = joints()
    for side, medial in (("r", 1.0), ("l", -1.0)):
        knee, ankle, toes = JOINT[f"tibia_{side}"], JOINT[f"talus_{side}"], JOINT[f"toes_{side}"]
        assert joints(**{f"hip_flexion_{side}": 0.3})[knee, 2] > rest[knee, 2] + 0.05
        flexed = joints(**{f"knee_angle_{side}": 0.5})
        assert flexed[ankle, 2] < rest[ankle, 2] - 0.05  # the shank swings back
        assert joints(**{f"ankle_angle_{side}": 0.3})[toes, 1] > rest[toes, 1] + 0.01
        adducted = joints(**{f"hip_adduction_{side}": 0.2})
        assert medial * (adducted[ankle, 0] - rest[ankle, 0]) > 0.03
    hip_r, hip_l = JOINT["femur_r"], JOINT["femur_l"]
    listed = joints(pelvis_list=0.1)
    assert listed[hip_l, 1] > listed[hip_r, 1]  # + raises the left hip
    turned = joints(pelvis_rotation=0.1)
    assert turned[hip_r, 2] > turned[hip_l, 2]  # + brings the right hip forward
    tilted = joints(pelvis_tilt=0.2)
    assert tilted[JOINT["lumbar_body"], 2] < rest[JOINT["lumbar_body"], 2]  # + tilts back


def test_walk_posture() -> None:
    """Arms hang and swing against the legs; the swing foot clears the stance foot."""
    clip, reference = _bundled(), SkelReference(_male())
    out = reference.forward(clip.poses, clip.betas, clip.trans, skin=False, skeleton_mesh=False)
    j = out.joints
    for side in "rl":
        upper = j[:, JOINT[f"ulna_{side}"]] - j[:, JOINT[f"humerus_{side}"]]
        upper /= np.linalg.norm(upper, axis=-1, keepdims=True)
        assert np.all(upper[:, 1] < -0.9)  # within ~25° of hanging straight down
    arm = j[:, JOINT["hand_r"], 2] - j[:, JOINT["femur_r"], 2]
    leg = j[:, JOINT["talus_r"], 2] - j[:, JOINT["femur_r"], 2]
    assert np.corrcoef(arm, leg)[0, 1] < -0.5  # right arm forward while the right leg is back
    gap = np.abs(j[:, JOINT["talus_r"], 0] - j[:, JOINT["talus_l"], 0])
    assert gap.min() > 0.08  # ankles never cross

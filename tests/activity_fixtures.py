"""SKEL clips written by the tests: a squat in place, a drop from a box, a sit-to-stand
from a chair, leg lifts while standing, a treadmill walk and a turning walk, each as an IK
result of such a trial would give it.

Every clip is built on the stand-in body (β = 0, 100 Hz unless said otherwise, SKEL world:
Y up, facing +Z) from joint angles alone; the root translation is then solved so that the
supporting feet stand where the activity says (on the floor at y = 0, or on a box) without
sliding. What real IK results add on top, and what a converter must survive, is added on
purpose: a slow vertical wobble of the whole body (IK and marker error, ±``WOBBLE`` m) and a
slowly drifting pelvic obliquity, so that the two feet are never at exactly the same height
and each one's lowest point falls at a different time.
"""

from __future__ import annotations

import numpy as np

from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.motion.contact import foot_vertices
from skel2mjcf.motion.gait import WalkSettings, base_pose, foot_pitch
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES

FPS = 100.0
DOF = {name: k for k, name in enumerate(DOF_NAMES)}
CALCN = {side: JOINT_NAMES.index(f"calcn_{side}") for side in "rl"}
#: Amplitude of the vertical IK error added to every clip, m.
WOBBLE = 0.004
#: How much higher IK puts a body standing on one leg than on two, m.
RAISED = 0.025
#: Largest pelvic obliquity of that error, rad (about 0.6°: a few mm between the feet).
OBLIQUITY = 0.01


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, C¹ in between."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _pulse(t: np.ndarray, start: float, rise: float, hold: float) -> np.ndarray:
    """0 → 1 over ``rise`` s from ``start``, 1 for ``hold`` s, back to 0 over ``rise`` s."""
    up = smoothstep((t - start) / rise)
    down = smoothstep((t - start - rise - hold) / rise)
    return up - down


def _flat_feet(reference: SkelReference, poses: np.ndarray) -> np.ndarray:
    """``poses`` with each ankle turned so that its foot keeps its standing orientation's
    pitch (a flat foot on the floor, whatever the hip and knee do)."""
    poses = np.array(poses)
    settings = WalkSettings()
    for _ in range(3):  # the ankle axis is oblique: repeat until the pitch is gone
        pitch = foot_pitch(reference, poses, settings)
        for side in "rl":
            poses[:, DOF[f"ankle_angle_{side}"]] += pitch[side]
    return poses


def _ik_error(poses: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``poses`` with a slowly drifting pelvic obliquity (one foot a few mm lower than the
    other, first the right, then the left)."""
    poses = np.array(poses)
    poses[:, DOF["pelvis_list"]] += OBLIQUITY * (2.0 * t / t[-1] - 1.0)
    return poses


def _lowest(reference: SkelReference, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest skin point height of each foot (N, 2) and the calcaneus joints (N, 2, 3),
    right then left, without root translation."""
    out = reference.forward(poses, np.zeros(10), pose_correctives=False, skeleton_mesh=False)
    ids = foot_vertices(reference.model)
    heights = np.stack([out.skin_verts[:, ids[s], 1].min(axis=1) for s in "rl"], axis=1)
    return heights, out.joints[:, [CALCN["r"], CALCN["l"]]]


def standing_root(
    reference: SkelReference, poses: np.ndarray, support: np.ndarray, where: np.ndarray
) -> np.ndarray:
    """Root translation (N, 3) that puts the lowest point of the supporting feet at height
    ``where[:, 1]`` and their calcanei's horizontal midpoint at ``where[:, [0, 2]]``.

    ``support`` (N, 2) weighs the right and left foot (1: the foot carries the body, 0: it
    is free); rows sum to more than 0.
    """
    heights, calcn = _lowest(reference, poses)
    weight = support / support.sum(axis=1, keepdims=True)
    low = np.where(support > 0, heights, np.inf).min(axis=1)
    mid = np.einsum("nf,nfc->nc", weight, calcn)
    return np.column_stack([where[:, 0] - mid[:, 0], where[:, 1] - low, where[:, 2] - mid[:, 2]])


def _wobble(t: np.ndarray) -> np.ndarray:
    """The vertical IK error (N, 3) added to a clip's translation, m."""
    vertical = WOBBLE * np.sin(2 * np.pi * 0.37 * t + 1.0) * np.cos(2 * np.pi * 0.11 * t)
    return vertical[:, None] * [0.0, 1.0, 0.0]


def _standing(n: int) -> np.ndarray:
    """``n`` frames (N, 46) of the walk's standing pose (all 0 but the scapulae)."""
    return np.tile(base_pose(WalkSettings()), (n, 1))


def _squat_pose(poses: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Hips and knees flexed by ``depth`` (N,) of a deep squat (hips 105°, knees 125°), the
    lumbar and thoracic spine bent by 0.6 and 0.3 rad at the deepest."""
    poses = np.array(poses)
    for side in "rl":
        poses[:, DOF[f"hip_flexion_{side}"]] = 1.83 * depth
        poses[:, DOF[f"knee_angle_{side}"]] = 2.18 * depth
    poses[:, DOF["lumbar_extension"]] = -0.6 * depth
    poses[:, DOF["thorax_extension"]] = -0.3 * depth
    return poses


def squat_in_place(reference: SkelReference, fps: float = FPS) -> MotionClip:
    """Two deep squats (1.8 s down and up each) between 1 s stands, feet flat and still on
    the floor all along, 6 s."""
    t = np.arange(round(6.0 * fps) + 1) / fps
    depth = _pulse(t, 1.0, 0.9, 0.2) + _pulse(t, 3.8, 0.9, 0.2)
    poses = _flat_feet(reference, _ik_error(_squat_pose(_standing(len(t)), depth), t))
    support = np.ones((len(t), 2))
    trans = standing_root(reference, poses, support, np.zeros((len(t), 3)))
    return MotionClip(poses, trans + _wobble(t), np.zeros(10), fps, "male", "squat in place")


#: Flight of the box drop: from leaving the box to landing, s, and how far forward, m.
DROP_FLIGHT_S, DROP_FORWARD = 0.35, 0.6


def box_drop(reference: SkelReference, box: float = 0.30, fps: float = FPS) -> MotionClip:
    """Standing on a ``box`` m high box for 1.2 s, a jump forward off it (``DROP_FORWARD``
    m forward in ``DROP_FLIGHT_S`` s of free flight, about 4 cm up first, the knees tucked:
    the heels clear the box's front edge before they sink below its top), a landing into a
    half squat and standing up on the floor until the end, 3.5 s."""
    t = np.arange(round(3.5 * fps) + 1) / fps
    leave, land = 1.2, 1.2 + DROP_FLIGHT_S
    flight = np.clip(t - leave, 0.0, DROP_FLIGHT_S)
    tuck = _pulse(t, leave - 0.1, 0.2, 0.05)  # knees up in the flight
    absorb = _pulse(t, land - 0.05, 0.2, 0.1)  # the landing's half squat
    poses = _squat_pose(_standing(len(t)), 0.2 * tuck + 0.5 * absorb)
    poses = _flat_feet(reference, _ik_error(poses, t))
    gravity = 9.81
    up = (gravity * DROP_FLIGHT_S**2 / 2 - box) / DROP_FLIGHT_S  # take-off speed, m/s
    height = box + up * flight - gravity * flight**2 / 2  # the feet fly freely to the floor
    forward = DROP_FORWARD * flight / DROP_FLIGHT_S
    where = np.column_stack([np.zeros(len(t)), height, forward])
    trans = standing_root(reference, poses, np.ones((len(t), 2)), where)
    return MotionClip(poses, trans + _wobble(t), np.zeros(10), fps, "male", "box drop")


def sit_to_stand(reference: SkelReference, fps: float = FPS) -> MotionClip:
    """Seated on a chair (hips and knees flexed 90°, trunk upright, feet flat on the floor)
    for 1.5 s, a forward lean of the trunk (0.5 s), rising to standing while the trunk
    straightens (1.2 s) and standing until the end, 4 s. The feet stay still on the floor;
    the chair is where the seated thighs rest."""
    t = np.arange(round(4.0 * fps) + 1) / fps
    lean = _pulse(t, 1.5, 0.5, 0.3)  # forward and back up again while rising
    sitting = 1.0 - smoothstep((t - 1.9) / 1.2)
    poses = _standing(len(t))
    for side in "rl":
        poses[:, DOF[f"hip_flexion_{side}"]] = 1.57 * sitting
        poses[:, DOF[f"knee_angle_{side}"]] = 1.57 * sitting
    poses[:, DOF["lumbar_extension"]] = -0.5 * lean
    poses[:, DOF["thorax_extension"]] = -0.3 * lean
    poses = _flat_feet(reference, _ik_error(poses, t))
    trans = standing_root(reference, poses, np.ones((len(t), 2)), np.zeros((len(t), 3)))
    return MotionClip(poses, trans + _wobble(t), np.zeros(10), fps, "male", "sit to stand")


#: Side and start (s) of each leg lift; each one starts as the previous foot lands.
LIFTS = (("r", 0.5), ("l", 1.75), ("r", 3.0), ("l", 4.25), ("r", 5.5))
#: Knee lift: up in ``LIFT_S[0]``, held ``LIFT_S[1]``, down in ``LIFT_S[2]``, s.
LIFT_S = (0.3, 0.5, 0.4)
#: How long a landed foot slides back into place, s, and from how far ahead (hip flexion
#: at touch-down, rad: 18 cm).
SLIDE_S, AHEAD = 0.3, 0.25


def _lift(t: np.ndarray, start: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One leg lift from ``start``: hip flexion (N,) rad (the knee up to 80°, the foot put
    down 18 cm ahead, then sliding back into place), knee flexion (N,) rad, and how far
    (0-1) the foot is still ahead of its place (N,)."""
    rise, hold, fall = LIFT_S
    down = start + rise + hold + fall
    up = smoothstep((t - start) / rise) - smoothstep((t - start - rise - hold) / fall)
    ahead = smoothstep((t - down + fall) / fall) - smoothstep((t - down) / SLIDE_S)
    return 1.4 * up + AHEAD * ahead, 1.57 * up, ahead * (t >= down)


def leg_lifts(reference: SkelReference, fps: float = FPS) -> MotionClip:
    """A balance task in place: the knees lifted in turn (hip 80°, knee 90°), each foot put
    down 18 cm ahead of where it stood and sliding back into place under the body's weight
    while the other knee comes up, 7.5 s. The pelvis stays where it is. IK puts the body
    ``RAISED`` higher while it stands on one still leg."""
    t = np.arange(round(7.5 * fps) + 1) / fps
    poses = _standing(len(t))
    sliding = np.zeros((len(t), 2))
    for side, start in LIFTS:
        hip, knee, ahead = _lift(t, start)
        poses[:, DOF[f"hip_flexion_{side}"]] += hip
        poses[:, DOF[f"knee_angle_{side}"]] += knee
        sliding[:, "rl".index(side)] += ahead
    poses = _flat_feet(reference, _ik_error(poses, t))
    heights, _ = _lowest(reference, poses)
    support = (heights - heights.min(axis=1, keepdims=True) < 0.002).astype(float)
    lifted = smoothstep((np.abs(heights[:, 0] - heights[:, 1]) - 0.005) / 0.015)
    still = 1.0 - np.einsum("nf,nf->n", support, sliding) / support.sum(axis=1)
    where = np.zeros((len(t), 3))
    where[:, 1] = RAISED * lifted * still
    trans = standing_root(reference, poses, support, where)
    trans[:, [0, 2]] = trans[0, [0, 2]]  # the pelvis stays put over the standing leg
    return MotionClip(poses, trans + _wobble(t), np.zeros(10), fps, "male", "leg lifts")


def treadmill_walk() -> tuple[MotionClip, float]:
    """The bundled walk (120 Hz, 4.4 s, eight contacts) on a treadmill belt that keeps
    pace with it: its travel along +Z (1.35 m/s) taken away. Returns the clip and that
    belt speed, m/s."""
    walk = read_motion(demo_walk_path())
    belt = (walk.trans[-1, 2] - walk.trans[0, 2]) / walk.duration
    return walk.replace(trans=walk.trans - belt * walk.times[:, None] * [0.0, 0.0, 1.0]), belt


def turning_walk(fps: float = 50.0, seconds: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """A walking-like leg motion (1 stride/s, SKEL's pelvis, hips, knees and ankles only)
    along a half circle: the heading turns from 20° to 220° (through 180°, where an IK
    file's pelvis rotation wraps) at 1.1 m/s. Returns SKEL ``poses`` (N, 46) rad and
    ``trans`` (N, 3) m."""
    t = np.arange(round(seconds * fps) + 1) / fps
    phase = 2 * np.pi * t
    heading = np.deg2rad(20.0 + 200.0 * smoothstep(t / seconds))
    poses = np.zeros((len(t), 46))
    poses[:, DOF["pelvis_tilt"]] = 0.05 * np.sin(phase)
    poses[:, DOF["pelvis_list"]] = 0.04 * np.cos(phase)
    poses[:, DOF["pelvis_rotation"]] = heading
    for side, sign in (("r", 1.0), ("l", -1.0)):
        poses[:, DOF[f"hip_flexion_{side}"]] = 0.4 * sign * np.sin(phase)
        poses[:, DOF[f"hip_adduction_{side}"]] = 0.05 + 0.03 * sign * np.sin(phase)
        poses[:, DOF[f"knee_angle_{side}"]] = 0.6 + 0.5 * sign * np.sin(phase + 1.0)
        poses[:, DOF[f"ankle_angle_{side}"]] = 0.2 * sign * np.sin(phase - 0.5)
    step = 1.1 / fps * np.stack([np.sin(heading), np.zeros(len(t)), np.cos(heading)], axis=1)
    trans = np.cumsum(step, axis=0) + 0.02 * np.sin(2 * phase)[:, None] * [0.0, 1.0, 0.0]
    return poses, trans

"""The bundled synthetic walking clip, built from published normative gait data.

Source of the sagittal leg angles: D. A. Winter, *Biomechanics and Motor Control of Human
Movement*, 4th ed., John Wiley & Sons, 2009, Appendix A (walking trial of one young adult
filmed at 69.9 Hz; ~1.43 m/s): Table A.3(c) thigh segment angle and Table A.4 knee and
ankle angles over one stride, frames 28-97 (right heel contact to right heel contact, 69
frames; toe-off at frame 70, i.e. 60.9 % of the stride). Each curve is stored as its
7-harmonic Fourier series over the stride (fitted here to the tabulated values; largest
deviation from the table 0.52° thigh, 0.41° knee, 0.67° ankle), which also makes it exactly
periodic. The thigh is used as an *absolute* angle from vertical (segment angle - 90°):
Winter's hip angle is relative to the "1/2 HAT" line, which itself pitches by ~18° over
the stride, so on a body whose pelvis does not do the same it would misplace the feet.
Hip flexion is the thigh angle minus the pelvis tilt (both rotate about the body's right
axis with the same sign in SKEL). Winter's knee dips to -3° (hyperextension) where SKEL's
knee range starts at 0: it goes through the smooth clamp ``½(x + √(x² + (2°)²))``.

The other DOFs are single sinusoids with nominal amplitudes and timing of the patterns
described in J. Perry & J. M. Burnfield, *Gait Analysis: Normal and Pathological
Function*, 2nd ed., SLACK, 2010 (pelvic obliquity ±4° with the swing side dropping in
loading response, transverse pelvic rotation ±4° bringing the leading hip forward at heel
contact, arm swing opposite to the leg of the same side); they are not fitted to a table.
Hip ab/adduction is the exception: Perry's nominal ±5° peaking at 17 % of the stride, on
the stand-in's splayed legs (feet ~27 cm apart at q = 0), swayed the pelvis *away* from
the stance foot, putting the single-support zero-moment point (ZMP, linear inverted
pendulum estimate from the model's centre of mass) ~22 cm on the far side of the stance
foot. The walk uses ``3.2° + 6.8°·cos(2π(φ - 0.24))`` instead (a standing adduction that
narrows the step to ~14 cm, and a larger, later wave), chosen by minimising that ZMP
offset over these three numbers on the stand-in: the pelvis now sways toward the stance
foot and the median single-support ZMP offset is ~6.5 cm, still medial. The lumbar spine
undoes half the pelvic obliquity and rotation and all of its tilt; the arms hang
(shoulder angles solved on the model so that the upper arm points down with 8° abduction
and elbow flexion moves the hand forward) and swing ±12° with the elbow at 20 ± 8°.

Three corrections make the angles consistent with this body standing on the floor:

- **Flat stance foot** (:func:`flatten_stance`): Winter's ankle on these segment lengths
  pitches the stance foot 3-7° toes-down in mid-stance; the ankle is dorsiflexed by that
  much until heel rise (31 % of the stride, Perry), fading out by 45 %.
- **Toes** (:func:`bend_toes`): the toe (mtp) angle extends by however far the foot
  pitches toes-down (up to ~43°, just inside the DOF's range), so from heel rise to
  toe-off the foot rolls over the ball of the foot with the toes flat on the floor (MTP
  extension at push-off, as in Winter's data) and the raised toes clear the floor in
  early swing.
- **Hand-over** (:func:`hand_over`): the body would otherwise drop ~1 cm onto the
  landing heel and rebound (a kink in the root height, ~5 g); over the 0.1 s before each
  change of supporting foot the trailing leg is shortened so the body comes down smoothly.

The root translation is solved so that the feet neither sink nor slide: per frame, the
lowest point of both feet (skin vertices and the corners of the foot's collision boxes,
:mod:`skel2mjcf.mjcf.collision`, which a simulation stands on) is put on the floor
(y = 0), and the horizontal translation moves opposite to the material under each foot's
contact patch (a soft-min of its lowest points), weighted by how close each foot is to
the floor (a foot on the floor anchors fully, one ``CONTACT_BAND`` up not at all; blended
in between), so the stance foot rolls without slipping. The skin, rounder than the boxes,
then floats up to ~1 cm above the floor at push-off. On the stand-in the heel lands ~6 %
of the stride after Winter's heel contact (its legs and feet are not the recorded
subject's); the contact events come from the geometry, not from the table.
``python -m skel2mjcf.motion.gait --out skel2mjcf/data/motions/synthetic_walk.npz`` regenerates
the bundled clip on the synthetic stand-in (β = 0, male).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.contact import FOOT_JOINTS, contact_report, foot_vertices
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES, NUM_BETAS, NUM_DOFS
from skel2mjcf.skel.source import load_model

DOF = {name: k for k, name in enumerate(DOF_NAMES)}
JOINT = {name: j for j, name in enumerate(JOINT_NAMES)}

#: Height above the floor (m) below which a foot shares in anchoring the body (below the
#: swing foot's lowest clearance, ~4 mm for the toe box in mid-swing).
CONTACT_BAND = 0.003


@dataclass(frozen=True)
class Harmonics:
    """A periodic curve ``mean + Σ_k cos_k·cos(2πkφ) + sin_k·sin(2πkφ)`` in degrees."""

    mean: float
    cos: tuple[float, ...]
    sin: tuple[float, ...]

    def __call__(self, phase: np.ndarray) -> np.ndarray:
        """Value (degrees) at stride phase ``phase`` (0 = heel contact of this leg)."""
        angle = 2 * np.pi * np.outer(np.asarray(phase, dtype=np.float64), np.arange(1, 8))
        return self.mean + np.cos(angle) @ np.array(self.cos) + np.sin(angle) @ np.array(self.sin)


# Winter (2009) Appendix A, fitted over frames 28-96 (see the module docstring). Degrees.
THIGH = Harmonics(
    6.509,
    (18.856, -4.911, -0.314, -0.287, -0.289, 0.118, 0.140),
    (-6.844, -0.965, 1.708, 0.031, -0.121, -0.055, -0.056),
)
KNEE = Harmonics(
    22.496,
    (-8.073, -15.039, 0.285, -1.028, -0.257, 0.366, 0.239),
    (-22.057, 10.808, 4.182, 0.772, 0.472, 0.037, -0.010),
)
ANKLE = Harmonics(
    -2.293,
    (0.531, 0.154, -2.070, 2.216, -0.391, 0.628, 0.153),
    (6.278, -7.562, 0.928, -1.437, -0.997, 0.060, -0.356),
)


def wave(amplitude: float, peak: float, phase: np.ndarray, harmonic: int = 1) -> np.ndarray:
    """``amplitude · cos(2π·harmonic·(phase - peak))``: largest at ``phase = peak``."""
    return amplitude * np.cos(2 * np.pi * harmonic * (np.asarray(phase) - peak))


def smooth_nonnegative(x: np.ndarray, width: float) -> np.ndarray:
    """``½(x + √(x² + width²))``: ≈ x well above 0, ≈ 0 well below, smooth, always > 0."""
    return 0.5 * (x + np.sqrt(x * x + width * width))


@dataclass(frozen=True)
class WalkSettings:
    """What to generate: ``cycles`` strides of ``cycle_seconds`` each at ``fps``."""

    cycles: int = 4
    cycle_seconds: float = 1.1
    fps: float = 120.0
    gender: str = "male"
    floor: float = 0.0  # SKEL world height (Y) of the floor, m
    scapula_elevation: float = -0.1  # rad: the bound of the range [-0.4, -0.1] nearest 0
    arm_abduction_deg: float = 8.0
    arm_swing_deg: float = 12.0
    hip_adduction_mean_deg: float = 3.2
    hip_adduction_deg: float = 6.8
    hip_adduction_peak: float = 0.24
    heel_rise: float = 0.31  # leg phase up to which the stance foot is kept flat
    heel_rise_end: float = 0.45  # ... and by which Winter's ankle is back
    handover_seconds: float = 0.1  # double support before each change of supporting foot
    handover_iterations: int = 3

    def __post_init__(self) -> None:
        if self.cycles < 1 or self.cycle_seconds <= 0 or self.fps <= 0:
            raise ValueError(f"cycles, cycle_seconds and fps must be positive: {self!r}")


@dataclass(frozen=True)
class ArmPose:
    """Shoulder angles (3,) that hang the arm, and the shoulder-angle rates (3,) that swing
    it forward about the body's lateral axis (rad per rad of swing), for one side."""

    hang: np.ndarray
    swing: np.ndarray


def _side_dofs(side: str) -> tuple[list[int], int]:
    return [DOF[f"shoulder_{side}_{a}"] for a in "xyz"], DOF[f"elbow_flexion_{side}"]


def hanging_arm(
    reference: SkelReference, base_pose: np.ndarray, side: str, abduction_deg: float
) -> ArmPose:
    """Solve the shoulder angles that point the upper arm down (``abduction_deg`` out to
    the side) with the elbow hinge across the body, so that flexion moves the hand forward;
    and the shoulder-angle rates that turn the humerus forward about the body's lateral
    axis (-X) at 1 rad/rad, which is the arm swing."""
    shoulder, elbow = _side_dofs(side)
    humerus, ulna, hand = (JOINT[f"{b}_{side}"] for b in ("humerus", "ulna", "hand"))
    outward = -1.0 if side == "r" else 1.0  # the body's left is +X
    tilt = np.deg2rad(abduction_deg)
    down = np.array([outward * np.sin(tilt), -np.cos(tilt), 0.0])
    betas = np.zeros(NUM_BETAS)

    def posed(q: np.ndarray, elbow_angle: float = 0.0):
        pose = np.array(base_pose)
        pose[shoulder], pose[elbow] = q, elbow_angle
        return reference.forward(pose[None], betas, skin=False, skeleton_mesh=False)

    def residual(q: np.ndarray) -> np.ndarray:
        straight, bent = posed(q).joints[0], posed(q, 0.5).joints[0]
        upper = straight[ulna] - straight[humerus]
        hand_motion = bent[hand] - straight[hand]
        hand_motion = hand_motion / np.linalg.norm(hand_motion)
        return np.concatenate(
            [upper / np.linalg.norm(upper) - down, hand_motion[[0]], [min(hand_motion[2], 0.0)]]
        )

    starts = ((1.3, 0, 0), (-1.3, 0, 0), (0, 0, 1.3), (0, 0, -1.3))
    fits = [least_squares(residual, np.array(x0), xtol=1e-12, ftol=1e-12) for x0 in starts]
    hang = min(fits, key=lambda fit: fit.cost).x
    # Angular velocity of the humerus per unit rate of each shoulder angle (columns).
    rates = np.empty((3, 3))
    orientation = posed(hang).joints_ori[0, humerus]
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-6
        change = (
            posed(hang + step).joints_ori[0, humerus] - posed(hang - step).joints_ori[0, humerus]
        )
        spin = change / 2e-6 @ orientation.T
        rates[:, k] = (spin[2, 1], spin[0, 2], spin[1, 0])
    return ArmPose(hang, np.linalg.solve(rates, np.array([-1.0, 0.0, 0.0])))


def base_pose(settings: WalkSettings) -> np.ndarray:
    """The standing pose the walk starts from: all zero but the scapula elevation."""
    pose = np.zeros(NUM_DOFS)
    pose[[DOF["scapula_elevation_r"], DOF["scapula_elevation_l"]]] = settings.scapula_elevation
    return pose


def walk_poses(phase: np.ndarray, arms: dict[str, ArmPose], settings: WalkSettings) -> np.ndarray:
    """SKEL poses (N, 46) rad at right-leg stride phases ``phase`` (0 = right heel contact)."""
    phase = np.asarray(phase, dtype=np.float64)
    deg = np.pi / 180
    poses = np.tile(base_pose(settings), (len(phase), 1))
    tilt = wave(1.0, 0.0, phase, harmonic=2)
    obliquity = wave(-4.0, 0.17, phase)  # + raises the left hip: the left drops at 17 %
    rotation = wave(4.0, 0.0, phase)  # + brings the right hip forward
    poses[:, DOF["pelvis_tilt"]] = tilt * deg
    poses[:, DOF["pelvis_list"]] = obliquity * deg
    poses[:, DOF["pelvis_rotation"]] = rotation * deg
    poses[:, DOF["lumbar_extension"]] = -tilt * deg
    poses[:, DOF["lumbar_bending"]] = -0.5 * obliquity * deg
    poses[:, DOF["lumbar_twist"]] = -0.5 * rotation * deg
    thigh_span = 0.5 * np.ptp(THIGH(np.linspace(0, 1, 101)))
    for side, shift in (("r", 0.0), ("l", 0.5)):
        leg = (phase + shift) % 1.0
        poses[:, DOF[f"hip_flexion_{side}"]] = (THIGH(leg) - tilt) * deg
        poses[:, DOF[f"hip_adduction_{side}"]] = (
            settings.hip_adduction_mean_deg
            + wave(settings.hip_adduction_deg, settings.hip_adduction_peak, leg)
        ) * deg
        poses[:, DOF[f"knee_angle_{side}"]] = smooth_nonnegative(KNEE(leg), 2.0) * deg
        poses[:, DOF[f"ankle_angle_{side}"]] = ANKLE(leg) * deg
        # The arm swings against the leg of its side: forward while that thigh is back.
        swing = -settings.arm_swing_deg * (THIGH(leg) - THIGH.mean) / thigh_span
        shoulder, elbow = _side_dofs(side)
        poses[:, shoulder] = arms[side].hang + np.outer(swing * deg, arms[side].swing)
        poses[:, elbow] = (20.0 + 8.0 * swing / settings.arm_swing_deg) * deg
    return poses


def foot_pitch(reference: SkelReference, poses: np.ndarray, settings: WalkSettings) -> dict:
    """How far (rad) each calcaneus is pitched toes-down from its standing orientation,
    per frame (N,) for ``'r'`` and ``'l'``: > 0 means the heel is up."""
    betas = np.zeros(NUM_BETAS)
    start = reference.forward(base_pose(settings)[None], betas, skin=False, skeleton_mesh=False)
    out = reference.forward(poses, betas, skin=False, skeleton_mesh=False)
    pitch = {}
    for side in ("r", "l"):
        calcn = JOINT[f"calcn_{side}"]
        turn = out.joints_ori[:, calcn] @ start.joints_ori[0, calcn].T
        # where the standing foot's forward axis (+Z) now points; toes down: y < 0
        pitch[side] = np.arcsin(np.clip(-turn[:, 1, 2], -1.0, 1.0))
    return pitch


def leg_phases(phase: np.ndarray) -> dict[str, np.ndarray]:
    """Stride phase of each leg (0 = that leg's heel contact) at right-leg phases ``phase``."""
    return {"r": np.asarray(phase) % 1.0, "l": (np.asarray(phase) + 0.5) % 1.0}


def flatten_stance(
    reference: SkelReference, poses: np.ndarray, phase: np.ndarray, settings: WalkSettings
) -> np.ndarray:
    """``poses`` with the stance ankle dorsiflexed by however far the foot pitches
    toes-down between foot-flat and heel rise, so the foot stands flat there.

    Winter's angles on a body with other segment lengths pitch the stance foot a few
    degrees toes-down in mid-stance: it would stand on the ball of the foot and lift the
    body up onto it when the forefoot comes down (a few mm in one frame). The correction
    is full up to leg phase ``settings.heel_rise`` (Perry & Burnfield: terminal stance
    starts with heel rise at 31 % of the stride) and fades out (half cosine) by
    ``settings.heel_rise_end``, where Winter's own push-off takes over."""
    poses = np.array(poses)
    legs = leg_phases(phase)
    width = np.deg2rad(1.0)
    for _ in range(2):  # the ankle axis is oblique: a second pass removes what is left
        pitch = foot_pitch(reference, poses, settings)
        for side in ("r", "l"):
            span = settings.heel_rise_end - settings.heel_rise
            fade = np.clip((legs[side] - settings.heel_rise) / span, 0.0, 1.0)
            weight = 0.5 * (1.0 + np.cos(np.pi * fade)) * (legs[side] < settings.heel_rise_end)
            poses[:, DOF[f"ankle_angle_{side}"]] += weight * smooth_nonnegative(pitch[side], width)
    return poses


def bend_toes(reference: SkelReference, poses: np.ndarray, settings: WalkSettings) -> np.ndarray:
    """``poses`` (N, 46) with the toe (mtp) extension that keeps the toes level whenever the
    foot pitches toes-down: each frame, the angle by which the calcaneus pitches toes-down
    (:func:`foot_pitch`), kept to the extension side and below the DOF's bound by smooth
    clamps. From heel rise to toe-off the foot then rolls over the ball of the foot with
    the toes flat on the floor (MTP extension at push-off, as in Winter's data); in early
    swing, while the foot still points down, the raised toes keep the toe tip clear of the
    floor; a toes-up foot (heel contact, late swing) or a flat one gets none."""
    poses = np.array(poses)
    pitch = foot_pitch(reference, poses, settings)
    for side in ("r", "l"):
        dof = DOF[f"mtp_angle_{side}"]
        width = np.deg2rad(2.0)
        top = DOF_RANGES[dof, 1] - width
        extension = top - smooth_nonnegative(top - smooth_nonnegative(pitch[side], width), width)
        poses[:, dof] = extension
    return poses


def stance_weights(right_height: np.ndarray, left_height: np.ndarray, band: float) -> np.ndarray:
    """Share (N,) of the right foot in anchoring the body, from the feet's heights above
    the floor: a foot counts fully when on the floor and not at all from ``band`` up
    (smoothstep between), and the shares are normalised (one foot is always down)."""

    def down(height: np.ndarray) -> np.ndarray:
        x = np.clip(1.0 - height / band, 0.0, 1.0)
        return x * x * (3 - 2 * x)

    right, left = down(right_height), down(left_height)
    return right / (right + left)


def _contact_patch_motion(feet: np.ndarray, sigma: float = 0.003) -> np.ndarray:
    """Horizontal (X, Z) motion (N-1, 2) of a foot's contact patch between frames.

    ``feet`` (N, V, 3) are the foot's skin vertices without root translation. The patch is
    a soft-min over vertex height (weights ``exp(-(y - y_min)/sigma)``), averaged over the
    two frames; what moves is the material under it, so a rolling foot has none.
    """
    heights = feet[..., 1]
    weights = np.exp(-(heights - heights.min(axis=1, keepdims=True)) / sigma)
    weights /= weights.sum(axis=1, keepdims=True)
    mid = 0.5 * (weights[1:] + weights[:-1])
    step = feet[1:][..., [0, 2]] - feet[:-1][..., [0, 2]]
    return np.einsum("nv,nvc->nc", mid, step)


def foot_box_corners(reference: SkelReference, out) -> dict[str, np.ndarray]:
    """Posed corners (N, 8·boxes, 3) of each foot's collision boxes (the ``calcn``/``toes``
    boxes of :mod:`skel2mjcf.mjcf.collision`, fitted at β = 0), SKEL world without root
    translation, for the forward output ``out``: what the simulated foot stands on."""
    from scipy.spatial.transform import Rotation

    from skel2mjcf.mjcf.collision import collision_geoms

    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners: dict[str, list[np.ndarray]] = {"r": [], "l": []}
    for geom in collision_geoms(reference.model, np.zeros(NUM_BETAS)):
        side = next((s for s, joints in FOOT_JOINTS.items() if geom.joint in joints), None)
        if side is None or geom.type != "box":
            continue
        turn = Rotation.from_quat(geom.quat, scalar_first=True).as_matrix()
        rest = geom.pos + (signs * geom.size) @ turn.T - out.rest_joints[0, geom.joint]
        g = out.joint_transforms[:, geom.joint]
        corners[side].append(np.einsum("nab,vb->nva", g[:, :3, :3], rest) + g[:, None, :3, 3])
    return {side: np.concatenate(c, axis=1) for side, c in corners.items()}


def foot_points(reference: SkelReference, poses: np.ndarray):
    """Forward output of ``poses`` (β = 0, no root translation, correctives off) and, per
    foot, the points (N, P, 3) it can stand on: its skin vertices and its collision box
    corners (:func:`foot_box_corners`)."""
    out = reference.forward(poses, np.zeros(NUM_BETAS), pose_correctives=False, skeleton_mesh=False)
    ids = foot_vertices(reference.model)
    boxes = foot_box_corners(reference, out)
    return out, {s: np.concatenate([out.skin_verts[:, ids[s]], boxes[s]], axis=1) for s in "rl"}


def _support(reference: SkelReference, poses: np.ndarray, side: str) -> np.ndarray:
    """Per frame (N, 2): the root height at which ``side``'s foot touches the floor at y = 0
    (minus its lowest point's height) and the forward (Z) position of its toe box's sole
    centre, both relative to the root (no root translation)."""
    _, points = foot_points(reference, poses)
    pad = points[side][:, -8:][:, [0, 1, 4, 5], 2].mean(axis=1)  # the toe box's bottom face
    return np.column_stack([-points[side][..., 1].min(axis=1), pad])


def hand_over(reference: SkelReference, poses: np.ndarray, settings: WalkSettings) -> np.ndarray:
    """``poses`` with the trailing leg shortened over the ``settings.handover_seconds``
    before each change of supporting foot, so that the body comes down onto the new foot
    smoothly instead of dropping onto it.

    Joint angles from another body put both feet on the floor at one instant only: the
    root height, the larger of the heights at which each foot touches (``H_old`` of the
    trailing, ``H_new`` of the landing foot), switches from the falling one to the other
    with a kink (an impulse of vertical force; several g at 120 Hz). Over the window before
    the crossing the root follows ``Y = H_new + (H_old - H_new)(1 - s)`` instead (``s`` a
    smoothstep from 0 to 1): C¹ at both ends and never below ``H_new``, so the landing heel
    comes down onto the floor. The trailing foot is kept on the floor where it was by its
    knee and ankle together (Newton steps on its height and on the forward position of
    its toe pad relative to the root, the toes re-bent each time): knee flexion alone
    would swing the body forward over the planted toes. A short double support results,
    as in real gait."""
    poses = np.array(poses)
    start = {side: _support(reference, poses, side) for side in ("r", "l")}
    diff = start["r"][:, 0] - start["l"][:, 0]  # > 0: the right foot carries the body
    goal = {side: np.full(len(poses), np.nan) for side in ("r", "l")}
    span = max(2, round(settings.handover_seconds * settings.fps))
    for cross in np.flatnonzero(np.sign(diff[1:]) != np.sign(diff[:-1])) + 1:
        new, old = ("r", "l") if diff[cross] > 0 else ("l", "r")
        frames = np.arange(max(0, cross - span), cross)
        x = (frames - (cross - span)) / span
        blend = 1.0 - x * x * (3 - 2 * x)
        goal[old][frames] = start[new][frames, 0] + blend * (start[old] - start[new])[frames, 0]
    step = 0.01  # rad, finite-difference step
    for side in ("r", "l"):
        frames = np.flatnonzero(np.isfinite(goal[side]))
        if frames.size == 0:
            continue
        dofs = [DOF[f"knee_angle_{side}"], DOF[f"ankle_angle_{side}"]]
        target = np.column_stack([goal[side][frames], start[side][frames, 1]])
        for _ in range(settings.handover_iterations):
            now = _support(reference, poses[frames], side)
            jac = np.empty((frames.size, 2, 2))
            for k, dof in enumerate(dofs):
                moved = np.array(poses[frames])
                moved[:, dof] += step
                jac[:, :, k] = (_support(reference, bend_toes(reference, moved, settings),
                                         side) - now) / step  # fmt: skip
            change = np.linalg.solve(jac, (target - now)[..., None])[..., 0]
            poses[np.ix_(frames, dofs)] = np.clip(
                poses[np.ix_(frames, dofs)] + change, DOF_RANGES[dofs, 0], DOF_RANGES[dofs, 1]
            )
            poses[frames] = bend_toes(reference, poses[frames], settings)
    return poses


def solve_root(reference: SkelReference, poses: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Root translation (N, 3) that keeps the feet on the floor without sliding (module doc)."""
    out, points = foot_points(reference, poses)
    right_foot, left_foot = points["r"], points["l"]
    right_low, left_low = right_foot[..., 1].min(axis=1), left_foot[..., 1].min(axis=1)
    lowest = np.minimum(right_low, left_low)

    def between_frames(height: np.ndarray) -> np.ndarray:  # above the floor, mid-interval
        above = height - lowest
        return 0.5 * (above[1:] + above[:-1])

    right = stance_weights(between_frames(right_low), between_frames(left_low), CONTACT_BAND)
    patch = right[:, None] * _contact_patch_motion(right_foot)
    patch += (1 - right[:, None]) * _contact_patch_motion(left_foot)
    start = -out.rest_joints[0, 0, [0, 2]]  # the pelvis starts above the origin
    planar = np.vstack([start, start - np.cumsum(patch, axis=0)])
    return np.column_stack([planar[:, 0], floor - lowest, planar[:, 1]])


def generate_walk(
    settings: WalkSettings = WalkSettings(), model: SkelModel | None = None
) -> MotionClip:
    """The synthetic walking clip on ``model`` (default: the stand-in of ``settings.gender``)."""
    model = load_model(None, settings.gender) if model is None else model
    reference = SkelReference(model)
    start = base_pose(settings)
    arms = {
        side: hanging_arm(reference, start, side, settings.arm_abduction_deg) for side in ("r", "l")
    }
    n_frames = round(settings.cycles * settings.cycle_seconds * settings.fps) + 1
    phase = np.arange(n_frames) / (settings.cycle_seconds * settings.fps)
    poses = flatten_stance(reference, walk_poses(phase, arms, settings), phase, settings)
    poses = hand_over(reference, bend_toes(reference, poses, settings), settings)
    trans = solve_root(reference, poses, settings.floor)
    source = (
        f"skel2mjcf.motion.gait: synthetic walk from Winter (2009) Appendix A normative "
        f"gait, {settings.cycles} x {settings.cycle_seconds:g} s strides, "
        f"{settings.gender} synthetic stand-in, betas = 0"
    )
    return MotionClip(poses, trans, np.zeros(NUM_BETAS), settings.fps, settings.gender, source)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m skel2mjcf.motion.gait --out PATH``: write the synthetic walking clip."""
    from skel2mjcf.motion import write_motion

    parser = argparse.ArgumentParser(
        prog="python -m skel2mjcf.motion.gait", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--out", required=True, type=Path, help=".npz, .pkl or .mot file")
    defaults = WalkSettings()
    parser.add_argument("--cycles", type=int, default=defaults.cycles)
    parser.add_argument("--cycle-seconds", type=float, default=defaults.cycle_seconds)
    parser.add_argument("--fps", type=float, default=defaults.fps)
    parser.add_argument("--gender", choices=("male", "female"), default=defaults.gender)
    args = parser.parse_args(argv)
    settings = WalkSettings(args.cycles, args.cycle_seconds, args.fps, args.gender)
    clip = generate_walk(settings)
    write_motion(clip, args.out)
    report = contact_report(clip, load_model(None, settings.gender), floor=settings.floor)
    print(f"wrote {args.out}: {clip.n_frames} frames, {clip.duration:.2f} s; {report.summary()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Supports other than the floor: the boxes a clip's body stands or sits on, and what
carries the body in each frame.

Input: a clip already on its floor (``y = 0``, :mod:`.postprocess`) and its lowest-foot-point
record ``feet`` (:func:`~.postprocess.foot_heights`, on the same floor). Every prop found is
an upright box standing on the floor, turned to the pelvis's mean heading while the body
rested on it (:class:`~skel2mjcf.motion.clip.Prop`, SKEL world, m).

* A **box** (a drop-jump box, a step) is under each stance (:func:`~.contacts.stances`) of
  contacts on props (:func:`~.contacts.on_props`: feet loaded and still more than
  ``PROP_HEIGHT`` above the floor). Its top is the mean height of those contacts' lowest
  points; its footprint is the soles' touching points (skin of both feet within
  ``SOLE_BAND`` of the top over the stance, a foot beside the carrying one too) grown by
  ``BOX_MARGIN`` on every side.
* A **seat** (a chair, a bench) is under each stay of at least ``MIN_SEAT_S`` in which the
  body rests on its thighs: the pelvis still (slower than ``SEAT_STILL``) and low (below
  ``SEAT_PELVIS`` of its standing height above the soles), a foot on the floor, and the
  body's volume centroid (uniform density, the way the model's masses come from its volume)
  more than ``SEAT_BEHIND`` behind the rearmost point of the feet, where the feet alone
  cannot carry it (a squat keeps it over the feet). Its top is the median lowest point of
  the pelvis and thigh skin; its footprint is that skin within ``SEAT_BAND`` of the top,
  grown by ``SEAT_MARGIN`` at the back and the sides, its front no further than that skin
  and ``SEAT_CLEARANCE`` behind the shanks and feet (which hang in front of it).
* Props of one kind whose tops are within ``SAME_TOP`` and whose boxes take in each other's
  touching points are one prop (the same box stepped on twice, the same chair sat on again).

:func:`activity_phases` says, per frame, what carries the body according to the clip and
its props: ``seated`` (the thighs on a seat), ``contact`` (a foot on the floor or on a box)
or ``flight`` (nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skel2mjcf.convert.contacts import STEP_BAND, foot_contacts, on_props, stances
from skel2mjcf.convert.postprocess import facing_directions, foot_heights, lowest_points
from skel2mjcf.motion.clip import MotionClip, Prop
from skel2mjcf.motion.contact import foot_vertices, skin_positions, true_runs
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import FOOT_JOINTS, JOINT_NAMES

#: Foot skin within this of a box's top touches it, m.
SOLE_BAND = 0.015
#: Added to the soles' footprint on every side of a box, m.
BOX_MARGIN = 0.02
#: Largest pelvis speed of a seated body, m/s.
SEAT_STILL = 0.3
#: Highest pelvis of a seated body, as a share of its standing height above the soles.
SEAT_PELVIS = 0.75
#: How far behind the rearmost foot point the volume centroid of a seated body is, m.
SEAT_BEHIND = 0.1
#: Shortest stay on a seat, s.
MIN_SEAT_S = 0.25
#: Pelvis and thigh skin within this of the seat's top rests on it, m.
SEAT_BAND = 0.02
#: Added to the resting skin's footprint at the back and the sides of a seat, m.
SEAT_MARGIN = 0.02
#: Gap kept between a seat's front and the shanks and feet, m.
SEAT_CLEARANCE = 0.02
#: Shallowest seat (front to back) worth a prop, m.
MIN_SEAT_DEPTH = 0.1
#: Largest difference of two tops that can be one prop, m.
SAME_TOP = 0.03
#: Frames of a stay whose skin gives a prop's footprint (evenly spread).
FOOTPRINT_FRAMES = 12
#: Frames whose whole skin is posed at once (volume centroids), for memory.
_CHUNK = 64
_UP = np.array([0.0, 1.0, 0.0])
_SEAT_JOINTS = ("pelvis", "femur_r", "femur_l")
_SHANK_JOINTS = ("tibia_r", "tibia_l", *FOOT_JOINTS["r"], *FOOT_JOINTS["l"])


def _owned(model: SkelModel, joints: tuple) -> np.ndarray:
    """Skin vertex ids whose largest skin weight is on one of ``joints`` (names or ids)."""
    ids = [JOINT_NAMES.index(j) if isinstance(j, str) else j for j in joints]
    return np.flatnonzero(np.isin(np.argmax(model.skin_weights, axis=1), ids))


def seat_vertices(model: SkelModel) -> np.ndarray:
    """Skin vertex ids of the pelvis and thighs: what rests on a seat."""
    return _owned(model, _SEAT_JOINTS)


@dataclass(frozen=True)
class FoundProp:
    """A prop found in a clip and the stays ``[start, stop)`` (frames) on it."""

    prop: Prop
    stays: tuple[tuple[int, int], ...]

    def as_dict(self, fps: float) -> dict:
        """For the reports: :meth:`Prop.as_dict` and ``stays_s``, each ``[start, stop]`` s."""
        stays = [[start / fps, stop / fps] for start, stop in self.stays]
        return {**self.prop.as_dict(), "stays_s": stays}


def _over(points: np.ndarray, prop: Prop, margin: float = 0.0) -> np.ndarray:
    """Whether each point (N, 3) lies over (or under) ``prop``'s footprint grown by
    ``margin`` m, whatever its height."""
    level = np.array(points)
    level[:, 1] = prop.center[1]
    return prop.contains(level, margin)


@dataclass
class _Support:
    """A prop in the making: its kind, the tops (m) of the stays it gathers, the skin points
    touching its top and those it must stay behind (SKEL world, m), the facing it is turned
    to, its stays."""

    kind: str
    tops: list[float]
    points: np.ndarray
    forward: np.ndarray
    stays: list[tuple[int, int]]
    blockers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def top(self) -> float:
        """The mean top of its stays, m."""
        return float(np.mean(self.tops))

    def prop(self) -> Prop | None:
        """The upright box under the points, None when the shanks leave no seat."""
        forward = self.forward / np.linalg.norm(self.forward)
        axes = np.column_stack([np.cross(_UP, forward), _UP, forward])  # box → world
        local = self.points @ axes
        margin = BOX_MARGIN if self.kind == "box" else SEAT_MARGIN
        low, high = local.min(axis=0) - margin, local.max(axis=0) + margin
        if self.kind == "seat":
            high[2] = local[:, 2].max()
            if len(self.blockers):
                high[2] = min(high[2], (self.blockers @ axes)[:, 2].min() - SEAT_CLEARANCE)
            if high[2] - low[2] < MIN_SEAT_DEPTH:
                return None
        centre = axes @ [(low[0] + high[0]) / 2, self.top / 2, (low[2] + high[2]) / 2]
        half = [(high[0] - low[0]) / 2, self.top / 2, (high[2] - low[2]) / 2]
        angle = np.arctan2(forward[0], forward[2])  # about +Y, from +Z
        return Prop(self.kind, centre, half, [np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0])

    def takes_in(self, other: _Support) -> bool:
        """Whether ``other`` is the same prop (see the module doc)."""
        if self.kind != other.kind or abs(self.top - other.top) > SAME_TOP:
            return False
        mine, theirs = self.prop(), other.prop()
        if mine is None or theirs is None:
            return False
        return bool(_over(other.points, mine).any() or _over(self.points, theirs).any())

    def merge(self, other: _Support) -> None:
        """Take ``other`` in: its tops, points, blockers and stays."""
        self.tops += other.tops
        self.points = np.concatenate([self.points, other.points])
        self.blockers = np.concatenate([self.blockers, other.blockers])
        self.stays += other.stays


def _sampled(start: int, stop: int) -> np.ndarray:
    """At most :data:`FOOTPRINT_FRAMES` frames evenly spread over ``[start, stop)``."""
    return np.unique(np.linspace(start, stop - 1, FOOTPRINT_FRAMES).round().astype(int))


def _joints(reference: SkelReference, clip: MotionClip) -> np.ndarray:
    out = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    return out.joints


def _boxes(
    reference: SkelReference, clip: MotionClip, feet: np.ndarray, facing: np.ndarray
) -> list[_Support]:
    """The box under each stance on props (see the module doc)."""
    found = foot_contacts(feet, clip.fps)
    raised = [c for c, up in zip(found, on_props(found, clip.fps), strict=True) if up]
    ids = np.concatenate(list(foot_vertices(reference.model).values()))
    boxes = []
    for stance in stances(raised):
        top = float(np.mean([feet[c.lowest, c.foot, 1] for c in stance]))
        start, stop = min(c.start for c in stance), max(c.stop for c in stance)
        soles = skin_positions(reference, clip, _sampled(start, stop))[:, ids]
        boxes.append(_Support("box", [top], soles[np.abs(soles[..., 1] - top) < SOLE_BAND],
                              facing[start:stop].mean(axis=0), [(start, stop)]))  # fmt: skip
    return boxes


def volume_centroids(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Centroid (n, 3) of the solid each closed skin (n, V, 3) bounds, uniform density:
    the signed volumes of the tetrahedra from the origin to each face weigh their
    centroids."""
    a, b, c = (verts[:, faces[:, k]] for k in range(3))
    volume = np.einsum("nfi,nfi->nf", a, np.cross(b, c))  # six times the signed volume
    return np.einsum("nf,nfi->ni", volume, a + b + c) / (4.0 * volume.sum(axis=1))[:, None]


def _standing_pelvis(reference: SkelReference, betas: np.ndarray) -> float:
    """Height (m) of the pelvis joint above the soles in SKEL's rest pose (standing)."""
    out = reference.forward(np.zeros((1, 46)), betas[None], pose_correctives=False,
                            skeleton_mesh=False)  # fmt: skip
    ids = np.concatenate(list(foot_vertices(reference.model).values()))
    return float(out.joints[0, 0, 1] - out.skin_verts[0, ids, 1].min())


def _behind_feet(
    reference: SkelReference, clip: MotionClip, frames: np.ndarray, facing: np.ndarray
) -> np.ndarray:
    """Per frame of ``frames``, how far (m) the body's volume centroid is behind the
    rearmost point of its feet, along the pelvis's facing."""
    feet = np.concatenate(list(foot_vertices(reference.model).values()))
    faces = reference.model.skin_template_f
    out = np.empty(len(frames))
    for start in range(0, len(frames), _CHUNK):
        rows = frames[start : start + _CHUNK]
        verts = skin_positions(reference, clip, rows)
        forward = facing[rows] / np.linalg.norm(facing[rows], axis=1, keepdims=True)
        rear = np.einsum("nvi,ni->nv", verts[:, feet], forward).min(axis=1)
        centroid = np.einsum("ni,ni->n", volume_centroids(verts, faces), forward)
        out[start : start + _CHUNK] = rear - centroid
    return out


def _seats(
    reference: SkelReference, clip: MotionClip, feet: np.ndarray, joints: np.ndarray,
    facing: np.ndarray,
) -> list[_Support]:  # fmt: skip
    """The seat under each seated stay (see the module doc)."""
    pelvis = joints[:, 0]
    speed = np.linalg.norm(np.gradient(pelvis, axis=0), axis=1) * clip.fps
    standing = _standing_pelvis(reference, clip.subject_betas)
    seated = (speed < SEAT_STILL) & (pelvis[:, 1] < SEAT_PELVIS * standing)
    seated &= feet[..., 1].min(axis=1) < STEP_BAND
    candidates = np.flatnonzero(seated)
    seated[candidates] = _behind_feet(reference, clip, candidates, facing) > SEAT_BEHIND
    shortest = max(2, round(MIN_SEAT_S * clip.fps))
    seat, shanks = seat_vertices(reference.model), _owned(reference.model, _SHANK_JOINTS)
    seats = []
    for start, stop in true_runs(seated):
        if stop - start < shortest:
            continue
        verts = skin_positions(reference, clip, _sampled(start, stop))
        top = float(np.median(verts[:, seat, 1].min(axis=1)))
        resting, legs = verts[:, seat], verts[:, shanks]
        seats.append(_Support(
            "seat", [top], resting[resting[..., 1] < top + SEAT_BAND],
            facing[start:stop].mean(axis=0), [(int(start), int(stop))],
            legs[legs[..., 1] < top],
        ))  # fmt: skip
    return seats


def find_props(clip: MotionClip, model: SkelModel, feet: np.ndarray) -> list[FoundProp]:
    """The boxes and seats under ``clip`` (on its floor) with lowest-foot-point record
    ``feet`` (see the module doc), boxes first, each kind in time order."""
    reference = SkelReference(model)
    joints = _joints(reference, clip)
    facing = facing_directions(joints)
    merged: list[_Support] = []
    for support in _boxes(reference, clip, feet, facing) + _seats(
        reference, clip, feet, joints, facing
    ):
        same = next((m for m in merged if m.takes_in(support)), None)
        if same is None:
            merged.append(support)
        else:
            same.merge(support)
    found = [(s.prop(), s.stays) for s in merged]
    return [FoundProp(prop, tuple(stays)) for prop, stays in found if prop is not None]


#: ``track --props`` choices: the clip's props (else those found in it), or none.
PROP_OPTIONS = ("auto", "none")


def props_for_tracking(clip: MotionClip, option: str, model: SkelModel) -> MotionClip:
    """``clip`` with the props ``track --props`` puts in the scene: ``auto`` the clip's
    own, or, for a clip whose props nobody looked for, those :func:`find_props` finds in it
    as it is (its floor at ``y = 0``); ``none`` none."""
    if option not in PROP_OPTIONS:
        raise ValueError(f"props must be one of {PROP_OPTIONS}, got {option!r}")
    if option == "none":
        return clip.replace(props=())
    if clip.props is not None:
        return clip
    found = find_props(clip, model, foot_heights(clip, model))
    return clip.replace(props=tuple(f.prop for f in found))


#: The phases of :func:`activity_phases`.
PHASES = ("contact", "flight", "seated")


def _resting(points: np.ndarray, prop: Prop) -> np.ndarray:
    """Whether each point (N, 3) rests on ``prop``'s top: within ``STEP_BAND`` of its height
    and over its footprint grown by ``SOLE_BAND``."""
    return (np.abs(points[:, 1] - prop.top) < STEP_BAND) & _over(points, prop, SOLE_BAND)


def activity_phases(clip: MotionClip, model: SkelModel) -> np.ndarray:
    """Per frame (N,) str, what carries the body according to ``clip`` and its props (see
    the module doc): ``seated`` when the lowest pelvis or thigh point rests on a seat, else
    ``contact`` when the lowest point of a foot is within ``STEP_BAND`` of the floor, in a
    contact on the floor (:func:`~.contacts.foot_contacts`: loaded and still, also where IK
    lifts a standing foot off the floor) or rests on a box, else ``flight``."""
    feet = foot_vertices(model)
    low = lowest_points(clip, model, [feet["r"], feet["l"], seat_vertices(model)])
    props = clip.props or ()
    standing = (low[:, :2, 1] < STEP_BAND).any(axis=1)
    found = foot_contacts(low[:, :2], clip.fps)
    for contact, raised in zip(found, on_props(found, clip.fps), strict=True):
        standing[contact.start : contact.stop] |= not raised
    seated = np.zeros(clip.n_frames, dtype=bool)
    for prop in props:
        if prop.kind == "seat":
            seated |= _resting(low[:, 2], prop)
        else:
            standing |= _resting(low[:, 0], prop) | _resting(low[:, 1], prop)
    return np.where(seated, "seated", np.where(standing, "contact", "flight"))

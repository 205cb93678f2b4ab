"""Clean-up of converted motions: low-pass filter, floor height, treadmill belt.

* :func:`lowpass` — zero-lag Butterworth low-pass (``scipy.signal.butter`` 4th order,
  run forwards and backwards by ``filtfilt``). The default cutoff, 6 Hz, is the usual
  choice for gait kinematics (Winter, *Biomechanics and Motor Control of Human Movement*,
  4th ed., 2009, ch. 2). It is applied to the file's coordinates before anything is
  differentiated.
* :func:`fit_floor` / :func:`floor_offset` — the vertical shift, per frame, that puts the
  feet on ``y = 0``, from the contacts of :mod:`skel2mjcf.convert.contacts` (feet loaded
  and still, whatever the activity), less those on props (a box, a step). IK and RRA
  results drift up or down by centimetres over a trial (Hamner's RRA running trial sinks
  about 2 cm a step), so one shift cannot put every step on the floor: where the contacts
  make at least two separate stances, the shift is the straight line through their lowest
  points over time that keeps the worst of them nearest it (a Chebyshev fit: the figure a
  contact-phase floor error is judged by; a line has no kink to turn into a root
  acceleration, and it leaves the left-right differences of a walk alone: a curve through
  every step would have to jump between overlapping stances). Where they make one stance
  (a squat, a balance task on both feet, standing after a landing) nothing says how the
  floor drifts: the shift is the constant halfway between their lowest and highest.
  Contacts cut by the clip's ends are left out when at least three whole ones remain, and
  always when their lowest point lies within ``MIN_STEP_S`` of the cut: a foot landing as
  the clip ends has only touched with its heel, a foot leaving as it starts only with its
  toes, and both sit higher than the foot flat on the floor. Where no foot stays down
  ``MIN_STEP_S`` (a sprint, whose feet touch for about 0.1 s), the same goes for the brief
  touches of ``BRIEF_STEP_S`` and more: a 9 m/s sprint sinks 5 cm over its five touches in
  1.3 s, which the clip's lowest point alone would leave floating above the floor.
* :func:`treadmill_guess` / :func:`add_belt` — a trial whose pelvis hardly travels while
  the feet on the floor move backwards at one steady speed is a treadmill trial; adding the
  belt speed along the walking direction turns it into overground motion. The speed is the
  stance foot's: the lower foot in single support (within ``FOOT_DOWN_HEIGHT`` of the
  clip's lowest point while the other foot is higher), the median over those frames of the
  speed of its lowest skin point, that vertex's own (central differences of one vertex):
  the skin that rests on the belt moves with it, where the talus above it turns about the
  heel and the ball of the foot and moves slower (Hamner's 10 s treadmill run: the talus
  3.25 m/s, the resting skin 4.07 m/s, which leaves 0.9 cm of foot skating instead of 3.8).
  In-place motions (leg
  lifts, squats) can move a foot backwards while the pelvis stays put too, so the verdict
  also needs ``TREADMILL_STANCES`` contacts or more, most of the clip's, in which the foot
  moves back at the belt speed for most of the contact (the median over it) while the
  pelvis stays put, all within ``BELT_SPREAD`` of one speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.signal import butter, filtfilt

from skel2mjcf.convert.contacts import (
    BRIEF_STEP_S,
    MIN_STEP_S,
    Contact,
    foot_contacts,
    on_props,
    stances,
)
from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.contact import foot_vertices, skin_positions
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import JOINT_NAMES

DEFAULT_CUTOFF_HZ = 6.0
FILTER_ORDER = 4
EDGE_PERIODS = 3.0
#: Travel speed below which a clip may be a treadmill trial, m/s (also the pelvis's
#: largest median speed along the walking direction over a contact on a belt).
TREADMILL_TRAVEL = 0.3
#: Backward speed of the stance foot above which it is one, m/s.
TREADMILL_FOOT = 0.4
#: Fewest contacts on a belt that make a treadmill trial.
TREADMILL_STANCES = 3
#: Largest relative difference of a contact's belt speed from their median.
BELT_SPREAD = 0.25
#: Smallest share of a clip's contacts that must be on the belt.
BELT_SHARE = 2.0 / 3.0
#: A foot is on the floor while its lowest point is within this of the floor, m.
FOOT_DOWN_HEIGHT = 0.02
#: Length of the mean facing direction, as a share of the frames' mean one, below which
#: the headings cancel out.
HEADINGS_CANCEL = 0.1
#: SKEL joints of the right and left talus.
TALI = tuple(JOINT_NAMES.index(f"talus_{side}") for side in "rl")
_CHUNK = 256


def lowpass(values: np.ndarray, fps: float, cutoff: float) -> np.ndarray:
    """Zero-lag low-pass of ``values`` (N, ...) sampled at ``fps`` Hz along axis 0."""
    if cutoff <= 0:
        return np.asarray(values, dtype=np.float64)
    if cutoff >= fps / 2:
        raise ValueError(f"--lowpass {cutoff:g} Hz must be below half the frame rate ({fps:g})")
    b, a = butter(FILTER_ORDER, cutoff / (fps / 2))
    if len(values) <= 3 * max(len(a), len(b)):
        return np.asarray(values, dtype=np.float64)
    # Pad by odd reflection over EDGE_PERIODS periods of the cutoff (scipy's default of
    # 15 samples is only 15 ms at 1 kHz, too short for the filter's transient to die out).
    padlen = min(len(values) - 1, max(3 * max(len(a), len(b)), int(EDGE_PERIODS * fps / cutoff)))
    return filtfilt(b, a, values, axis=0, padlen=padlen)


def lowpass_unwrapped(
    values: np.ndarray, fps: float, cutoff: float, angles: np.ndarray
) -> np.ndarray:
    """:func:`lowpass` of ``values`` (N, C) whose columns ``angles`` (C,) bool are angles
    (rad): those are unwrapped along time first and wrapped back by the same whole turns
    after. A heading crossing ±π in a turning walk jumps by 2π from one row to the next;
    filtered as it is, the jump would spin the body a full turn around it."""
    turns = np.zeros_like(values, dtype=np.float64)
    turns[:, angles] = np.unwrap(values[:, angles], axis=0) - values[:, angles]
    return lowpass(values + turns, fps, cutoff) - turns


def lowest_points(clip: MotionClip, model: SkelModel, groups: list[np.ndarray]) -> np.ndarray:
    """Per frame, the lowest skin point of each group of skin vertex ids (N, G, 3), m, SKEL
    world (correctives off)."""
    reference = SkelReference(model)
    lowest = np.empty((clip.n_frames, len(groups), 3))
    for start in range(0, clip.n_frames, _CHUNK):
        rows = slice(start, start + _CHUNK)
        verts = skin_positions(reference, clip, rows)
        for g, ids in enumerate(groups):
            part = verts[:, ids]
            k = np.argmin(part[..., 1], axis=1)
            lowest[rows, g] = part[np.arange(len(k)), k]
    return lowest


def foot_heights(clip: MotionClip, model: SkelModel) -> np.ndarray:
    """Per frame, the lowest skin point of each foot (N, 2, 3), right then left, m."""
    feet = foot_vertices(model)
    return lowest_points(clip, model, [feet["r"], feet["l"]])


def floor_steps(
    found: list[Contact], n_frames: int, fps: float, min_seconds: float = MIN_STEP_S
) -> tuple[list[Contact], list[Contact]]:
    """The contacts ``found`` the floor goes through, in time order, and those on props:
    of the whole ones and of the cut ones whose lowest point is ``min_seconds`` (the
    shortest contact ``found`` holds) or more from the cut, those not on props; then the
    whole ones only when three or more are left (see module doc)."""
    shortest = max(2, round(min_seconds * fps))
    usable = [c for c in found if min(c.cut(n_frames), default=shortest) >= shortest]
    props = on_props(usable, fps)
    floor = [c for c, prop in zip(usable, props, strict=True) if not prop]
    whole = [c for c in floor if not c.cut(n_frames)]
    steps = sorted(whole if len(whole) >= 3 else floor, key=lambda c: (c.lowest, c.height))
    return steps, [c for c, prop in zip(usable, props, strict=True) if prop]


def step_lows(feet: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame and height (m) of the lowest point of each step the floor goes through (see
    :func:`floor_steps`), in time order, from :func:`foot_heights`' output."""
    steps, _ = floor_steps(foot_contacts(feet, fps), len(feet), fps)
    return np.array([c.lowest for c in steps], dtype=int), np.array([c.height for c in steps])


@dataclass(frozen=True)
class FloorFit:
    """The floor found under a clip (see module doc).

    ``offset`` (N,) m to subtract from ``trans[:, 1]``; ``steps`` the contacts it goes
    through, ``props`` those on something else; ``drifts``: a straight line through the
    steps (at least two separate stances), else a constant; ``brief``: the contacts are
    brief touches (no foot stayed down ``MIN_STEP_S``).
    """

    offset: np.ndarray
    steps: tuple[Contact, ...]
    props: tuple[Contact, ...]
    drifts: bool
    brief: bool = False


def fit_floor(feet: np.ndarray, fps: float) -> FloorFit:
    """The floor under the lowest-foot-point record ``feet`` (:func:`foot_heights`): through
    the contacts, or where none lasts ``MIN_STEP_S`` (a sprint), through the brief touches
    of ``BRIEF_STEP_S`` and more; with neither, the clip's lowest point goes on y = 0."""
    n = len(feet)
    steps, props = floor_steps(foot_contacts(feet, fps), n, fps)
    brief = not steps and not props
    if brief:
        found = foot_contacts(feet, fps, BRIEF_STEP_S)
        steps, props = floor_steps(found, n, fps, BRIEF_STEP_S)
    if not steps:
        return FloorFit(np.full(n, feet[..., 1].min()), (), tuple(props), False)
    heights = np.array([c.height for c in steps])
    if len(stances(steps)) < 2:
        return FloorFit(_midrange(heights, n), tuple(steps), tuple(props), False, brief)
    frames = np.array([c.lowest for c in steps])
    return FloorFit(_trend(frames, heights, n), tuple(steps), tuple(props), True, brief)


def floor_offset(clip: MotionClip, model: SkelModel, feet: np.ndarray | None = None) -> np.ndarray:
    """Height (m) to subtract from ``trans[:, 1]`` in each frame (N,) so that the stance
    foot touches y = 0 in every step (see module doc)."""
    feet = foot_heights(clip, model) if feet is None else feet
    return fit_floor(feet, clip.fps).offset


def _midrange(heights: np.ndarray, n: int) -> np.ndarray:
    """(n,) the constant whose largest distance from ``heights`` is least."""
    return np.full(n, (heights.min() + heights.max()) / 2)


def _trend(frames: np.ndarray, heights: np.ndarray, n: int) -> np.ndarray:
    """(n,) the straight line through ``heights`` at ``frames`` whose largest distance
    from them is least (a Chebyshev fit: minimise ``t`` over ``a, b, t`` subject to
    ``±(a + b·x - heights) <= t``, a linear programme, ``x`` the frames centred and
    scaled to a span of 1); all at one frame, or should the programme fail, the constant
    :func:`_midrange`."""
    if np.ptp(frames) == 0:
        return _midrange(heights, n)
    centre, span = frames.mean(), np.ptp(frames)
    x = (frames - centre) / span
    line = np.column_stack([np.ones_like(x), x])
    slack = -np.ones((len(x), 1))
    found = linprog(
        c=[0.0, 0.0, 1.0],
        A_ub=np.block([[line, slack], [-line, slack]]),
        b_ub=np.concatenate([heights, -heights]),
        bounds=[(None, None)] * 3,
    )
    if not found.success:
        return _midrange(heights, n)
    a, b, _ = found.x
    return a + b * (np.arange(n) - centre) / span


def facing_directions(joints: np.ndarray) -> np.ndarray:
    """Per frame, the pelvis's horizontal facing direction (N, 3), SKEL world, not unit: its
    length is the hips' horizontal distance. ``joints`` (N, 24, 3) SKEL joints."""
    lateral = joints[:, 6] - joints[:, 1]  # right hip → left hip (+X at rest)
    facing = np.cross(lateral, [0.0, 1.0, 0.0])  # left × up = forward (+Z at rest)
    facing[:, 1] = 0.0
    return facing


def walking_direction(clip: MotionClip, reference: SkelReference) -> np.ndarray:
    """Mean horizontal facing direction of the pelvis (unit (3,), SKEL world); the first
    frame's where the headings cancel out (a walk around a full circle)."""
    out = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    facing = facing_directions(out.joints)
    forward = facing.mean(axis=0)
    if np.linalg.norm(forward) < HEADINGS_CANCEL * np.linalg.norm(facing, axis=1).mean():
        forward = facing[0]
    return forward / np.linalg.norm(forward)


@dataclass(frozen=True)
class TreadmillGuess:
    """Pelvis travel speed, stance-foot speed along the walking direction (m/s, + forward)
    and whether that looks like a treadmill trial; ``foot_angle_deg`` is the angle between
    the stance foot's motion and its heel-to-toe line reversed (0 = straight backwards);
    ``belt_stances`` the contacts on one belt (:func:`belt_stances`)."""

    travel_speed: float
    stance_foot_speed: float
    foot_angle_deg: float
    likely: bool
    belt_stances: int


def contact_speeds(
    found: list[Contact], tali: np.ndarray, pelvis: np.ndarray, direction: np.ndarray, fps: float
) -> np.ndarray:
    """Per contact (C, 2): the median speed (m/s, + forward along ``direction``) of its
    foot's talus and of the pelvis over the contact's frames. ``tali`` (N, 2, 3) right and
    left talus joints, ``pelvis`` (N, 3), SKEL world."""
    foot = np.gradient(tali, axis=0) @ direction * fps  # (N, 2)
    hips = np.gradient(pelvis, axis=0) @ direction * fps
    return np.array(
        [[np.median(foot[c.start : c.stop, c.foot]), np.median(hips[c.start : c.stop])]
         for c in found]
    ).reshape(-1, 2)  # fmt: skip


def belt_stances(speeds: np.ndarray) -> int:
    """How many contacts ride one belt (0 when they are too few of all): their feet move
    back faster than ``TREADMILL_FOOT`` while the pelvis stays put (slower than
    ``TREADMILL_TRAVEL``), all within ``BELT_SPREAD`` of their median speed, and they are
    ``BELT_SHARE`` of the contacts or more. ``speeds``: :func:`contact_speeds`."""
    on = speeds[(speeds[:, 0] < -TREADMILL_FOOT) & (np.abs(speeds[:, 1]) < TREADMILL_TRAVEL), 0]
    if len(on) == 0:
        return 0
    belt = np.median(on)
    steady = int(np.sum(np.abs(on - belt) <= BELT_SPREAD * abs(belt)))
    return steady if steady >= BELT_SHARE * len(speeds) else 0


def treadmill_guess(
    clip: MotionClip, model: SkelModel, feet: np.ndarray | None = None
) -> TreadmillGuess:
    """Look for a treadmill trial (see module doc). ``feet``: :func:`foot_heights` of the
    clip, or of the same clip before a belt or floor shift (the lowest points stay the same
    vertices)."""
    reference = SkelReference(model)
    direction = walking_direction(clip, reference)
    travel = clip.trans[-1] - clip.trans[0]
    travel_speed = float(abs(travel @ direction) / max(clip.duration, 1e-9))
    feet = foot_heights(clip, model) if feet is None else feet
    side = np.argmin(feet[..., 1], axis=1)  # the foot lowest in each frame, 0 = right
    lowest = feet[np.arange(len(side)), side]
    out = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    tali = out.joints[:, list(TALI)]
    found = foot_contacts(feet, clip.fps)
    speeds = contact_speeds(found, tali, out.joints[:, 0], direction, clip.fps)
    talus = np.where(side[:, None] == 0, tali[:, 0], tali[:, 1])
    toes = np.where(side[:, None] == 0, out.joints[:, 5], out.joints[:, 10])
    floor = lowest[:, 1].min()
    down = lowest[:, 1] - floor < FOOT_DOWN_HEIGHT
    # single support only: in double support the lower foot may be the one pushing off,
    # its toes on the floor and its talus already moving forward
    other_up = feet[np.arange(len(side)), 1 - side, 1] - floor > FOOT_DOWN_HEIGHT
    same = np.r_[side[1:] == side[:-1], False] & np.r_[False, side[1:] == side[:-1]]
    stance = down & other_up & same
    if stance.sum() < 3:
        return TreadmillGuess(travel_speed, 0.0, float("nan"), False, belt_stances(speeds))
    v = resting_skin_velocities(reference, clip, np.flatnonzero(stance), side[stance])
    v[:, 1] = 0.0
    foot_speed = float(np.median(v @ direction))
    heel_toe = toes[stance] - talus[stance]
    heel_toe[:, 1] = 0.0
    mean_v, mean_line = v.mean(axis=0), -heel_toe.mean(axis=0)
    cos = mean_v @ mean_line / (np.linalg.norm(mean_v) * np.linalg.norm(mean_line) + 1e-12)
    angle = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    stances_on_belt = belt_stances(speeds)
    likely = (travel_speed < TREADMILL_TRAVEL and -foot_speed > TREADMILL_FOOT
              and stances_on_belt >= TREADMILL_STANCES)  # fmt: skip
    return TreadmillGuess(travel_speed, foot_speed, angle, likely, stances_on_belt)


def resting_skin_velocities(
    reference: SkelReference, clip: MotionClip, frames: np.ndarray, sides: np.ndarray
) -> np.ndarray:
    """The velocity (n, 3), m/s, SKEL world, of the lowest skin vertex of foot ``sides``
    (n,) (0 = right, 1 = left) in each of ``frames`` (n,) (ascending, not the clip's first
    or last): that vertex's own, by central differences over the frames around.
    Correctives off. Runs of consecutive frames are skinned in one piece with the frame on
    each side, so the skin is computed about once per frame asked."""
    groups = foot_vertices(reference.model)
    ids = [groups["r"], groups["l"]]
    out = np.empty((len(frames), 3))
    breaks = np.flatnonzero(np.diff(frames) != 1) + 1
    for run in np.split(np.arange(len(frames)), breaks):
        for part in np.array_split(run, -(-len(run) // _CHUNK)):
            first = frames[part[0]]
            verts = skin_positions(reference, clip, slice(first - 1, frames[part[-1]] + 2))
            at = frames[part] - first + 1  # rows of the frames asked in ``verts``
            for side in (0, 1):
                mine = np.flatnonzero(sides[part] == side)
                feet = verts[:, ids[side]]
                lowest = np.argmin(feet[at[mine], :, 1], axis=1)
                moved = feet[at[mine] + 1, lowest] - feet[at[mine] - 1, lowest]
                out[part[mine]] = moved * (clip.fps / 2.0)
    return out


def add_belt(clip: MotionClip, speed: float, model: SkelModel) -> MotionClip:
    """``clip`` with the belt's motion added: ``trans += speed · t · forward``."""
    direction = walking_direction(clip, SkelReference(model))
    return clip.replace(trans=clip.trans + speed * clip.times[:, None] * direction[None])

"""Clean-up of converted motions: low-pass filter, floor height, treadmill belt.

* :func:`lowpass` — zero-lag Butterworth low-pass (``scipy.signal.butter`` 4th order,
  run forwards and backwards by ``filtfilt``). The default cutoff, 6 Hz, is the usual
  choice for gait kinematics (Winter, *Biomechanics and Motor Control of Human Movement*,
  4th ed., 2009, ch. 2). It is applied to the file's coordinates before anything is
  differentiated.
* :func:`floor_offset` — the vertical shift, per frame, that puts the feet on ``y = 0``.
  The lowest foot skin point of each frame (pose correctives off, as MuJoCo has none)
  splits the clip into steps: runs of at least ``MIN_STEP_S`` in which a foot is within
  ``STEP_BAND`` of the lowest foot point within ``BAND_WINDOW_S`` and, at some time in the
  run, the lower foot (flight phases of running, and a swinging foot dipping low while the
  other one stands, fall out). Each step's lowest point is where that foot touched the
  floor. IK and RRA results drift up or down by centimetres over a trial (Hamner's RRA
  running trial sinks about 2 cm a step), so one shift cannot put every step on the floor:
  the shift is the least-squares straight line through the steps' lowest points over time
  (constant for one step); a line has no kink to turn into a root acceleration. A line
  leaves the left-right differences of a walk alone (a curve through every step would have
  to jump between overlapping stances). Steps cut by the clip's ends are left out when at
  least three whole ones remain, and always when their lowest point lies within
  ``MIN_STEP_S`` of the cut: a foot landing as the clip ends has only touched with its
  heel, a foot leaving as it starts only with its toes, and both sit higher than the foot
  flat on the floor.
* :func:`treadmill_guess` / :func:`add_belt` — a trial whose pelvis hardly travels while
  the foot on the floor moves backwards is a treadmill trial; adding the belt speed along
  the walking direction turns it into overground motion. The foot on the floor is the
  lower foot in single support (within ``FOOT_DOWN_HEIGHT`` of the clip's lowest point while
  the other foot is higher); its talus gives the speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d
from scipy.signal import butter, filtfilt

from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.contact import foot_vertices, skin_positions
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel

DEFAULT_CUTOFF_HZ = 6.0
FILTER_ORDER = 4
EDGE_PERIODS = 3.0
#: Height band above the lowest foot point within ``BAND_WINDOW_S`` in which a foot
#: counts as down, m.
STEP_BAND = 0.03
#: Window for that lowest point, s: local, so that a clip drifting up or down keeps its
#: steps (at least one foot stands in any half second of walking or running).
BAND_WINDOW_S = 0.5
#: Shortest stay of a foot in the band that counts as a step, s (stance lasts longer
#: even in sprinting).
MIN_STEP_S = 0.1
#: Travel speed below which a clip may be a treadmill trial, m/s.
TREADMILL_TRAVEL = 0.3
#: Backward speed of the stance foot above which it is one, m/s.
TREADMILL_FOOT = 0.4
#: A foot is on the floor while its lowest point is within this of the floor, m.
FOOT_DOWN_HEIGHT = 0.02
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


def foot_heights(clip: MotionClip, model: SkelModel) -> np.ndarray:
    """Per frame, the lowest skin point of each foot (N, 2, 3), right then left, m."""
    reference = SkelReference(model)
    feet = foot_vertices(model)
    lowest = np.empty((clip.n_frames, 2, 3))
    for start in range(0, clip.n_frames, _CHUNK):
        rows = slice(start, start + _CHUNK)
        verts = skin_positions(reference, clip, rows)
        for f, side in enumerate(("r", "l")):
            foot = verts[:, feet[side]]
            k = np.argmin(foot[..., 1], axis=1)
            lowest[rows, f] = foot[np.arange(len(k)), k]
    return lowest


def step_lows(feet: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame and height (m) of each step's lowest point (see module doc), in time order,
    from :func:`foot_heights`' output."""
    window = max(1, round(BAND_WINDOW_S * fps))
    band = minimum_filter1d(feet[..., 1].min(axis=1), window, mode="nearest") + STEP_BAND
    shortest = max(2, round(MIN_STEP_S * fps))
    last = len(feet) - 1
    whole, cut = [], []
    for f in range(2):
        height = feet[:, f, 1]
        down = height < band
        breaks = np.flatnonzero(np.diff(down.astype(int)) != 0) + 1
        for run in np.split(np.arange(len(height)), breaks):
            if not down[run[0]] or len(run) < shortest:
                continue
            if np.all(height[run] > feet[run, 1 - f, 1]):
                continue  # never the lower foot: swinging past while the other one stands
            lowest = run[np.argmin(height[run])]
            # frames from the lowest point to each end of the clip the step is cut by
            to_cut = ([lowest] if run[0] == 0 else []) + (
                [last - lowest] if run[-1] == last else []
            )
            if not to_cut:
                whole.append((lowest, height[lowest]))
            elif min(to_cut) >= shortest:
                cut.append((lowest, height[lowest]))
    steps = sorted(whole if len(whole) >= 3 else whole + cut)
    return np.array([k for k, _ in steps], dtype=int), np.array([h for _, h in steps])


def floor_offset(clip: MotionClip, model: SkelModel, feet: np.ndarray | None = None) -> np.ndarray:
    """Height (m) to subtract from ``trans[:, 1]`` in each frame (N,) so that the stance
    foot touches y = 0 in every step (see module doc)."""
    feet = foot_heights(clip, model) if feet is None else feet
    frames, lows = step_lows(feet, clip.fps)
    if len(lows) == 0:  # no foot stays down long enough: the lowest point goes on y = 0
        return np.full(clip.n_frames, feet[..., 1].min())
    return _trend(frames, lows, clip.n_frames)


def _trend(frames: np.ndarray, heights: np.ndarray, n: int) -> np.ndarray:
    """(n,) least-squares straight line through ``heights`` at ``frames`` (one step, or
    all at one frame: constant)."""
    if np.ptp(frames) == 0:
        return np.full(n, heights.mean())
    slope, intercept = np.polyfit(frames, heights, 1)
    return intercept + slope * np.arange(n)


def walking_direction(clip: MotionClip, reference: SkelReference) -> np.ndarray:
    """Mean horizontal facing direction of the pelvis (unit (3,), SKEL world)."""
    out = reference.forward(clip.poses, clip.frame_betas, clip.trans, skin=False,
                            skeleton_mesh=False)  # fmt: skip
    lateral = out.joints[:, 6] - out.joints[:, 1]  # right hip → left hip (+X at rest)
    forward = np.cross(lateral, [0.0, 1.0, 0.0])  # left × up = forward (+Z at rest)
    forward = forward.mean(axis=0)
    forward[1] = 0.0
    return forward / np.linalg.norm(forward)


@dataclass(frozen=True)
class TreadmillGuess:
    """Pelvis travel speed, stance-foot speed along the walking direction (m/s, + forward)
    and whether that looks like a treadmill trial; ``foot_angle_deg`` is the angle between
    the stance foot's motion and its heel-to-toe line reversed (0 = straight backwards)."""

    travel_speed: float
    stance_foot_speed: float
    foot_angle_deg: float
    likely: bool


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
    talus = np.where(side[:, None] == 0, out.joints[:, 3], out.joints[:, 8])
    toes = np.where(side[:, None] == 0, out.joints[:, 5], out.joints[:, 10])
    floor = lowest[:, 1].min()
    down = lowest[:, 1] - floor < FOOT_DOWN_HEIGHT
    # single support only: in double support the lower foot may be the one pushing off,
    # its toes on the floor and its talus already moving forward
    other_up = feet[np.arange(len(side)), 1 - side, 1] - floor > FOOT_DOWN_HEIGHT
    velocity = np.gradient(talus, axis=0) * clip.fps
    same = np.r_[side[1:] == side[:-1], False] & np.r_[False, side[1:] == side[:-1]]
    stance = down & other_up & same
    if stance.sum() < 3:
        return TreadmillGuess(travel_speed, 0.0, float("nan"), False)
    v = velocity[stance]
    v[:, 1] = 0.0
    foot_speed = float(np.mean(v @ direction))
    heel_toe = toes[stance] - talus[stance]
    heel_toe[:, 1] = 0.0
    mean_v, mean_line = v.mean(axis=0), -heel_toe.mean(axis=0)
    cos = mean_v @ mean_line / (np.linalg.norm(mean_v) * np.linalg.norm(mean_line) + 1e-12)
    angle = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    likely = travel_speed < TREADMILL_TRAVEL and -foot_speed > TREADMILL_FOOT
    return TreadmillGuess(travel_speed, foot_speed, angle, likely)


def add_belt(clip: MotionClip, speed: float, model: SkelModel) -> MotionClip:
    """``clip`` with the belt's motion added: ``trans += speed · t · forward``."""
    direction = walking_direction(clip, SkelReference(model))
    return clip.replace(trans=clip.trans + speed * clip.times[:, None] * direction[None])

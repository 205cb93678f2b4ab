"""The motion clean-up's parts on inputs small enough to work out by hand: the zero-lag
low-pass (its gain at the cutoff, its edges, angles across ±π), the floor line through the
steps, the walking direction, the speeds of the contacts and the belt they ride, and the
stance frames of the treadmill test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import butter, filtfilt
from test_convert_floor_treadmill import FPS, _feet, _staggered

from skel2mjcf.convert.contacts import BRIEF_STEP_S, MIN_STEP_S, Contact
from skel2mjcf.convert.postprocess import (
    BELT_SPREAD,
    TREADMILL_FOOT,
    TREADMILL_STANCES,
    TREADMILL_TRAVEL,
    belt_stances,
    contact_speeds,
    facing_directions,
    fit_floor,
    lowpass,
    lowpass_unwrapped,
    step_lows,
    treadmill_guess,
    walking_direction,
)
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import MotionClip, read_motion
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, NUM_DOFS


@pytest.fixture(scope="module")
def reference(synthetic_male) -> SkelReference:
    return SkelReference(synthetic_male)


def test_lowpass_halves_a_sine_at_the_cutoff_without_lag() -> None:
    """A 4th-order Butterworth is 3 dB down at its cutoff; run forwards and backwards that
    is a gain of exactly 1/2 and no phase: a 6 Hz sine comes out as half of itself (to
    1e-6 away from the edges), a 2 Hz one almost whole, a 20 Hz one almost gone. Every
    column of an (N, C) array is filtered along time."""
    t = np.arange(2000) / FPS
    values = np.stack([np.sin(2 * np.pi * f * t) for f in (6.0, 2.0, 20.0)], axis=1)
    out = lowpass(values, FPS, 6.0)
    middle = slice(300, 1700)
    np.testing.assert_allclose(out[middle, 0], 0.5 * values[middle, 0], atol=1e-6)
    np.testing.assert_allclose(out[middle, 1], values[middle, 1], atol=0.01)
    assert np.abs(out[middle, 2]).max() < 1e-3


@pytest.mark.parametrize(
    ("n", "cutoff", "padding"),
    [(400, 6.0, 50), (100, 40.0, 15), (20, 6.0, 19)],  # 3 periods, scipy's 15, all the clip
)
def test_lowpass_is_butterworth_forwards_and_backwards(n: int, cutoff: float, padding: int) -> None:
    """The filter is scipy's 4th-order Butterworth run by ``filtfilt`` with odd padding over
    three periods of the cutoff (50 frames of a 6 Hz cutoff at 100 Hz), at least scipy's
    default 15 (a 40 Hz cutoff's three periods are 7) and at most the clip less a frame."""
    values = np.random.default_rng(9).normal(size=(n, 2))
    b, a = butter(4, cutoff / (FPS / 2))
    expected = filtfilt(b, a, values, axis=0, padtype="odd", padlen=padding)
    np.testing.assert_allclose(lowpass(values, FPS, cutoff), expected, atol=1e-12)


def test_lowpass_edges_keep_a_ramp_at_a_high_frame_rate() -> None:
    """The padding spans three periods of the cutoff, however high the frame rate: a
    ramp sampled at 1 kHz comes out a ramp to its very ends (within 0.05 mm; scipy's
    default 15-sample padding leaves 4 cm there)."""
    fps = 1000.0
    ramp = 0.1 + 0.7 * np.arange(3000) / fps
    np.testing.assert_allclose(lowpass(ramp, fps, 6.0), ramp, atol=5e-5)


def test_lowpass_off_short_and_out_of_range() -> None:
    """A cutoff of 0 (or below) leaves the values as they are, as floats; so does a clip of
    no more than three filter lengths (15 frames), too short to filter; 16 frames are
    filtered, even with a cutoff below 1 Hz. A cutoff at or above half the frame rate is
    refused; just below it is filtered."""
    counts = np.arange(40) % 3  # integers
    for cutoff in (0.0, -1.0):
        off = lowpass(counts, FPS, cutoff)
        assert off.dtype == np.float64
        np.testing.assert_array_equal(off, counts)
    short = lowpass(counts[:15], FPS, 6.0)
    assert short.dtype == np.float64
    np.testing.assert_array_equal(short, counts[:15])
    assert np.abs(lowpass(counts[:16], FPS, 0.5) - counts[:16]).max() > 0.5
    with pytest.raises(ValueError, match="below half the frame rate"):
        lowpass(counts, FPS, FPS / 2)
    assert np.abs(lowpass(counts, FPS, 0.4 * FPS) - counts).max() > 0.1


def test_lowpass_of_a_clip_shorter_than_its_padding() -> None:
    """A clip shorter than three periods of the cutoff is padded by all of it (odd
    reflection continues a line): 20 frames of a line falling 2 cm a frame come out within
    3 mm of it (measured: 2.7 mm at the ends, where the filter has least to go on)."""
    line = 0.3 - 0.02 * np.arange(20)
    np.testing.assert_allclose(lowpass(line, FPS, 6.0), line, atol=3e-3)


def test_lowpass_unwrapped_turns_through_pi_without_a_spin() -> None:
    """A heading turning at 1 rad/s through +π (where it wraps to -π) comes out as the same
    wrapped ramp (to 1e-4 rad), and in [-π, π); the same numbers in a column that is not
    an angle are filtered as they are, their 2π jump smeared over several frames."""
    n = 300
    turning = np.pi - 1.5 + np.arange(n) / FPS  # crosses π at frame 150
    wrapped = (turning + np.pi) % (2 * np.pi) - np.pi
    values = np.stack([wrapped, wrapped, np.linspace(0.0, 1.0, n)], axis=1)
    out = lowpass_unwrapped(values, FPS, 6.0, np.array([True, False, False]))
    np.testing.assert_allclose(out[:, 0], wrapped, atol=1e-4)
    assert out[:, 0].min() >= -np.pi and out[:, 0].max() < np.pi
    assert np.abs(out[:, 1] - wrapped)[140:160].max() > 1.0
    np.testing.assert_allclose(out[:, 2], values[:, 2], atol=1e-4)


def test_no_contact_puts_the_lowest_point_on_the_floor() -> None:
    """Feet rising 5 cm a frame (a jump's take-off) never stay down: no steps, no props, no
    drift, and the lowest point of the clip (0.3 m) goes on the floor; the (empty) step
    frames still index the record."""
    n = 20
    feet = _feet(n, (0, 0, n, lambda f: 0.3 + 0.05 * f), (1, 0, n, lambda f: 0.31 + 0.05 * f))
    fit = fit_floor(feet, FPS)
    assert fit.steps == () and fit.props == () and fit.drifts is False
    np.testing.assert_allclose(fit.offset, np.full(n, 0.3), atol=1e-12)
    frames, lows = step_lows(feet, FPS)  # no step frames, but frame numbers all the same
    assert feet[frames].shape == (0, 2, 3) and lows.shape == (0,)


def test_brief_touches_carry_the_floor_where_no_foot_stays_down() -> None:
    """A sprint: the feet take turns touching for 5 frames (0.05 s, under ``MIN_STEP_S``)
    and the clip sinks 1 cm a touch. No contact lasts ``MIN_STEP_S``, so the floor is the
    line through the four touches' lowest points (each 1 mm below its touch's other
    frames), not the clip's lowest point; a dip of two frames (under ``BRIEF_STEP_S``) is
    not a touch."""
    n = 130

    def touch(low: float):
        return lambda f: np.where(f == f[2], low, low + 0.001)

    feet = _feet(
        n,
        (0, 10, 15, touch(0.04)), (1, 40, 45, touch(0.03)),
        (0, 70, 75, touch(0.02)), (1, 100, 105, touch(0.01)),
        (0, 120, 122, 0.005),  # two frames down: not a touch
    )  # fmt: skip
    assert BRIEF_STEP_S * FPS <= 5 < MIN_STEP_S * FPS
    fit = fit_floor(feet, FPS)
    assert fit.brief is True and fit.drifts is True
    assert [(c.foot, c.lowest) for c in fit.steps] == [(0, 12), (1, 42), (0, 72), (1, 102)]
    np.testing.assert_allclose(fit.offset, 0.04 - 0.01 / 30 * (np.arange(n) - 12), atol=1e-12)
    steady = _feet(n, (0, 10, 40, 0.0), (1, 50, 80, 0.01), (0, 100, 105, -0.02))
    assert fit_floor(steady, FPS).brief is False  # contacts found: no touches looked for


def test_one_stance_gives_the_middle_of_its_lowest_points() -> None:
    """Both feet standing together (a squat), the right 1 cm up, the left 5 mm up at its
    lowest: one stance, so no drift can be seen; the floor is halfway between, 7.5 mm."""
    n = 100
    feet = _feet(n, (0, 20, 80, 0.01), (1, 20, 80, lambda f: np.where(f == 79, 0.005, 0.02)))
    fit = fit_floor(feet, FPS)
    assert [(c.foot, c.lowest, c.height) for c in fit.steps] == [(0, 20, 0.01), (1, 79, 0.005)]
    assert fit.props == () and fit.drifts is False
    np.testing.assert_allclose(fit.offset, np.full(n, 0.0075), atol=1e-12)


def test_two_separate_steps_give_the_line_through_them() -> None:
    """Two single-support steps, at 0 (frame 10) and 1 cm (frame 50), are two stances: the
    floor drifts along the line through them, 0.25 mm a frame."""
    n = 100
    fit = fit_floor(_feet(n, (0, 10, 40, 0.0), (1, 50, 80, 0.01)), FPS)
    assert [(c.lowest, c.height) for c in fit.steps] == [(10, 0.0), (50, 0.01)]
    assert fit.props == () and fit.drifts is True
    np.testing.assert_allclose(fit.offset, 0.00025 * (np.arange(n) - 10), atol=1e-12)


def test_the_line_keeps_the_worst_step_nearest() -> None:
    """Four separate steps 30 frames apart, the last 12 mm above the others: the least-
    squares line would leave the third 4.8 mm under it; the floor is the line whose worst
    step is least off, by hand: 4 mm at the first, third and fourth steps, with alternating
    signs, and the second on it."""
    n = 130
    feet = _feet(n, (0, 10, 25, 0.0), (1, 40, 55, 0.0), (0, 70, 85, 0.0), (1, 100, 115, 0.012))
    fit = fit_floor(feet, FPS)
    assert [c.lowest for c in fit.steps] == [10, 40, 70, 100] and fit.drifts is True
    np.testing.assert_allclose(fit.offset, -0.004 + 0.004 * (np.arange(n) - 10) / 30, atol=1e-9)
    lows = np.array([0.0, 0.0, 0.0, 0.012]) - fit.offset[[10, 40, 70, 100]]
    np.testing.assert_allclose(lows, [0.004, 0.0, -0.004, 0.004], atol=1e-9)


@pytest.mark.parametrize("left_low", [55, 56])
def test_two_stances_low_at_one_frame_give_their_middle(left_low: int) -> None:
    """Two stances that overlap by a fifth (so they are separate), both lowest at frame 55
    (0 and 2 mm): nothing gives a slope, the floor is halfway between; with the left foot
    lowest one frame later, the line goes through both points."""
    n = 120
    feet = _feet(
        n,
        (0, 10, 60, lambda f: np.where(f == 55, 0.0, 0.01)),
        (1, 50, 100, lambda f: np.where(f == left_low, 0.002, 0.01)),
    )
    fit = fit_floor(feet, FPS)
    assert [c.lowest for c in fit.steps] == [55, left_low] and fit.drifts is True
    expected = np.full(n, 0.001) if left_low == 55 else 0.002 * (np.arange(n) - 55)
    np.testing.assert_allclose(fit.offset, expected, atol=1e-12)


@pytest.mark.parametrize("lowest", [1, 2])
def test_a_cut_step_at_a_low_frame_rate(lowest: int) -> None:
    """At 20 frames/s ``MIN_STEP_S`` is two frames: a step cut by the clip's start counts
    when its lowest point is two frames after the cut, not one."""
    fps, n = 20.0, 40
    feet = _feet(
        n,
        (0, 0, 7, lambda f: 0.004 + 0.0005 * np.abs(f - lowest)),
        (1, 6, 14, 0.0), (0, 13, 21, 0.0),  # two whole steps
        (1, 30, n, lambda f: 0.0003 * (n - 1 - f)),  # a landing still coming down at the end
    )  # fmt: skip
    frames, _ = step_lows(feet, fps)
    assert list(frames) == ([2] if lowest == 2 else []) + [6, 13]


def test_contact_speeds_are_medians_along_the_direction() -> None:
    """Each contact's foot talus and pelvis speeds, m/s along the walking direction: the
    right talus moving back along it at 1.2 m/s through its contact (and jumping once, which
    the median ignores), the left one still, the pelvis 0.2 m/s forward, and motion across
    the direction not counted."""
    n = 100
    direction = np.array([0.6, 0.0, 0.8])
    across = np.array([0.8, 0.0, -0.6])
    k = np.arange(n)[:, None]
    tali = np.zeros((n, 2, 3))
    tali[:, 0] = -0.012 * k * direction + 0.01 * k * across
    tali[25:, 0] += 0.3 * direction  # one jump in the right talus's path
    tali[:, 1] = [0.1, 0.0, 0.2]
    pelvis = 0.002 * k * direction + 0.005 * k * across
    found = [Contact(0, 10, 40, 20, 0.0), Contact(1, 50, 80, 60, 0.0)]
    speeds = contact_speeds(found, tali, pelvis, direction, FPS)
    np.testing.assert_allclose(speeds, [[-1.2, 0.2], [0.0, 0.2]], atol=1e-9)
    assert contact_speeds([], tali, pelvis, direction, FPS).shape == (0, 2)


def test_belt_stances_by_hand() -> None:
    """A contact rides the belt when its foot moves back faster than ``TREADMILL_FOOT`` and
    the pelvis slower than ``TREADMILL_TRAVEL`` (both strictly), within ``BELT_SPREAD`` of
    the belt's median speed (inclusive); the count is kept when they are two thirds of the
    contacts or more, else 0."""
    assert (TREADMILL_FOOT, TREADMILL_TRAVEL, BELT_SPREAD) == (0.4, 0.3, 0.25)
    belt = [[-2.0, 0.0], [-2.0, 0.1], [-2.0, 0.2], [-2.5, -0.2]]  # -2.5: a quarter off -2
    assert belt_stances(np.array(belt)) == 4
    assert belt_stances(np.array(belt[:1])) == 1
    assert belt_stances(np.array([*belt, [-2.6, 0.0]])) == 4  # 0.6 off: 4 of 5
    assert belt_stances(np.array([*belt[:2], [0.5, 0.0]])) == 2  # two thirds
    assert belt_stances(np.array([belt[0], [0.5, 0.0], [0.5, 0.0]])) == 0  # one third
    assert belt_stances(np.array([*belt[:2], [-2.0, TREADMILL_TRAVEL]])) == 2
    assert belt_stances(np.array([*belt[:2], [-2.0, -TREADMILL_TRAVEL]])) == 2
    assert belt_stances(np.array([*belt[:2], [-TREADMILL_FOOT, 0.0]])) == 2
    assert belt_stances(np.array([[-TREADMILL_FOOT, 0.0]])) == 0  # not faster: no belt
    assert belt_stances(np.array([[-2.0, TREADMILL_TRAVEL]])) == 0  # the pelvis travels
    assert belt_stances(np.array([[0.3, 0.0]])) == 0  # a foot moving forward, however slowly
    assert belt_stances(np.array([[-2.0, 0.5], [-2.0, 0.5], [-2.0, 0.0]])) == 0  # pelvis moves
    assert belt_stances(np.array([[0.5, 0.0], [0.45, 0.0]])) == 0  # feet move forward
    assert belt_stances(np.zeros((0, 2))) == 0


def test_facing_direction_by_hand() -> None:
    """The pelvis faces left hip minus right hip crossed with up, flattened: hips 0.2 m
    apart along +X, the left one 5 cm higher, face +Z; turned so that the hip line runs
    along (0.6, 0, -0.8), they face (0.8, 0, 0.6); the length is the hips' horizontal
    distance, 0.2 m."""
    joints = np.zeros((2, 24, 3))
    joints[:, 1] = [0.0, 0.9, 0.0]  # right hip
    joints[0, 6] = [0.2, 0.95, 0.0]  # left hip
    joints[1, 6] = [0.12, 0.95, -0.16]
    np.testing.assert_allclose(facing_directions(joints), [[0.0, 0.0, 0.2], [0.16, 0.0, 0.12]],
                               atol=1e-15)  # fmt: skip


def _clip(poses: np.ndarray, trans: np.ndarray | None = None) -> MotionClip:
    n = len(poses)
    return MotionClip(poses, np.zeros((n, 3)) if trans is None else trans, np.zeros(10), FPS,
                      "male")  # fmt: skip


def test_walking_direction_of_a_turned_and_tilted_pelvis(reference) -> None:
    """A pelvis turned by 0.5 rad about the vertical faces (sin 0.5, 0, cos 0.5), whatever
    its tilt and list (which raise one hip 5 cm above the other) and wherever it is (the
    synthetic model's hips are symmetric to 1e-5, hence the tolerance)."""
    poses = np.zeros((4, NUM_DOFS))
    poses[:, :3] = [0.2, 0.3, 0.5]
    trans = np.array([[0.0, 0.9, 0.0], [1.0, 0.9, 2.0], [2.0, 1.0, 4.0], [3.0, 0.9, 6.0]])
    direction = walking_direction(_clip(poses, trans), reference)
    np.testing.assert_allclose(direction, [math.sin(0.5), 0.0, math.cos(0.5)], atol=1e-4)


def test_walking_direction_of_a_full_circle_is_the_first_frames(reference) -> None:
    """Turning through a whole circle in 40 frames the headings cancel out: the direction
    is the first frame's, +Z (not the second's, 9 deg away)."""
    poses = np.zeros((40, NUM_DOFS))
    poses[:, DOF_NAMES.index("pelvis_rotation")] = 2 * np.pi * np.arange(40) / 40
    direction = walking_direction(_clip(poses), reference)
    np.testing.assert_allclose(direction, [0.0, 0.0, 1.0], atol=1e-4)


@pytest.mark.parametrize("lift", [0.0, 1.0])
def test_stance_speed_averages_both_feet_over_single_support(reference, lift: float) -> None:
    """Standing still on the right foot for 0.5 s, then on the left moving back at 1 m/s:
    the stance frames are those of single support with the same foot lower on both sides
    (1-48 and 51-98: not the ends, not the two frames at the change), 48 at 0 and 48 at
    -1 m/s, so the stance foot's median speed is -0.5 m/s exactly. The feet's heights count
    from the clip's lowest point: the same record 1 m higher gives the same answer."""
    n = 100
    frames = np.arange(n)
    clip = _staggered(n, -0.01 * np.maximum(frames - 50, 0))
    right = np.where(frames < 50, 0.0, 0.05) + lift
    left = np.where(frames < 50, 0.05, 0.0) + lift
    feet = np.zeros((n, 2, 3))
    feet[:, 0, 1], feet[:, 1, 1] = right, left
    guess = treadmill_guess(clip, reference.model, feet)
    assert guess.stance_foot_speed == pytest.approx(-0.5, abs=1e-9)
    assert guess.travel_speed == pytest.approx(0.49 / clip.duration, rel=1e-9)


def test_too_few_stance_frames_still_report_the_travel(reference) -> None:
    """With only two frames of single support the stance foot is not measured, but the
    pelvis travel (0.5 m/s back) and the belt count (0: the pelvis moves with the foot) are
    reported, and the verdict is a plain no."""
    n = 60
    clip = _staggered(n, -0.005 * np.arange(n))
    feet = np.zeros((n, 2, 3))
    feet[30:32, 1, 1] = 0.05
    guess = treadmill_guess(clip, reference.model, feet)
    assert guess.travel_speed == pytest.approx(0.5, rel=1e-9)
    assert guess.stance_foot_speed == 0.0 and math.isnan(guess.foot_angle_deg)
    assert guess.likely is False and guess.belt_stances == 0


@pytest.mark.parametrize(("motion", "turn"), [((0, 0, -1), 0.0), ((1, 0, 0), 90.0),
                                              ((0, 0, 1), 180.0)])  # fmt: skip
def test_foot_angle_is_measured_from_the_heel_to_toe_line(
    reference, motion: tuple[float, float, float], turn: float
) -> None:
    """The stance foot's angle is between its motion and its heel-to-toe (talus to toes)
    line reversed: the synthetic foot toes out by α (about 4 deg), so sliding straight
    back it is α, sideways to the left 90 - α, forwards 180 - α (to 1e-3 deg)."""
    n = 60
    clip = _staggered(n)
    clip = clip.replace(trans=0.005 * np.arange(n)[:, None] * np.array(motion, dtype=float))
    out = reference.forward(clip.poses[:1], np.zeros(10), np.zeros((1, 3)), skin=False,
                            skeleton_mesh=False)  # fmt: skip
    heel_toe = out.joints[0, 5] - out.joints[0, 3]  # right talus to right toes
    toe_out = math.degrees(math.atan2(-heel_toe[0], heel_toe[2]))
    assert 2.0 < toe_out < 6.0
    feet = np.zeros((n, 2, 3))
    feet[:, 1, 1] = 0.05  # on the right foot all along
    guess = treadmill_guess(clip, reference.model, feet)
    assert guess.foot_angle_deg == pytest.approx(abs(turn - toe_out), abs=1e-3)


def test_three_contacts_on_the_belt_make_a_treadmill_trial(reference) -> None:
    """The bundled walk's first 1.25 s with its travel taken away (as on a belt) has four
    contacts, the first cut short at the start: exactly ``TREADMILL_STANCES`` of them ride
    the belt, which is enough (three quarters of the contacts, the pelvis still, the stance
    foot moving back at the walk's speed, 1.2 m/s or more)."""
    clip = read_motion(demo_walk_path()).slice(0, 150)
    direction = walking_direction(clip, reference)
    speed = (clip.trans[-1] - clip.trans[0]) @ direction / clip.duration
    belt = clip.replace(trans=clip.trans - speed * clip.times[:, None] * direction)
    guess = treadmill_guess(belt, reference.model)
    assert guess.travel_speed < 1e-9 and guess.stance_foot_speed < -1.2
    assert guess.belt_stances == TREADMILL_STANCES and guess.likely is True


def test_belt_speed_is_the_speed_of_the_skin_resting_on_it(reference) -> None:
    """The stance foot's speed is that of its lowest skin vertex, not of the talus, which
    turns about the heel and the ball of the foot: on the bundled walk overground the
    planted feet's resting skin moves 0.3 cm/s (the talus 11 cm/s), and with the walk's
    travel taken away (as on a belt) the stance foot moves back at the walk's own speed to
    within 1 cm/s (the talus's mean was 8 % slow)."""
    clip = read_motion(demo_walk_path()).slice(0, 150)
    direction = walking_direction(clip, reference)
    speed = (clip.trans[-1] - clip.trans[0]) @ direction / clip.duration
    belt = clip.replace(trans=clip.trans - speed * clip.times[:, None] * direction)
    assert abs(treadmill_guess(clip, reference.model).stance_foot_speed) < 0.01
    assert treadmill_guess(belt, reference.model).stance_foot_speed == pytest.approx(
        -speed, abs=0.01
    )

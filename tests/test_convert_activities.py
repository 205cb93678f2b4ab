"""Floor, treadmill and heading of motions beyond gait (:mod:`activity_fixtures`): a squat
in place, a drop from a box, leg lifts in place, a treadmill walk and a turning walk,
converted as SKEL clips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from activity_fixtures import box_drop, leg_lifts, squat_in_place, treadmill_walk, turning_walk

from skel2mjcf.cli.main import main
from skel2mjcf.convert.contacts import PROP_HEIGHT
from skel2mjcf.convert.pipeline import ConversionOptions, convert_motion, load_clip_for_tracking
from skel2mjcf.convert.postprocess import (
    TREADMILL_FOOT,
    TREADMILL_STANCES,
    TREADMILL_TRAVEL,
    fit_floor,
    foot_heights,
    treadmill_guess,
)
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.skel.forward import SkelReference

#: No filter: the fixtures are smooth, and the floor is then checked on the clip itself.
AS_IS = ConversionOptions(lowpass_hz=0.0)


@pytest.fixture(scope="module")
def reference(synthetic_male) -> SkelReference:
    return SkelReference(synthetic_male)


def _floored_lows(clip, reference: SkelReference) -> np.ndarray:
    """Lowest point of the lower foot in each frame (N,), m."""
    return foot_heights(clip, reference.model)[..., 1].min(axis=1)


def _convert(tmp_path, clip, options: ConversionOptions = AS_IS):
    path = write_skel_motion(clip, tmp_path / "clip.npz")
    return convert_motion(path, options)


def test_a_squat_in_place_keeps_one_floor(tmp_path, reference) -> None:
    """Both feet stand through the whole squat: one stance, no step to say how the floor
    drifts, so the floor is one height (the two feet's lowest points, 1 mm apart at
    different times, no longer tilt it) and the feet stay on it all along; nothing moves
    back on a belt."""
    clip = squat_in_place(reference)
    fit = fit_floor(foot_heights(clip, reference.model), clip.fps)
    assert not fit.drifts and len(fit.steps) == 2 and not fit.props
    assert fit.steps[0].lowest != fit.steps[1].lowest
    assert fit.steps[0].height != fit.steps[1].height
    assert np.ptp(fit.offset) == 0.0
    floored, report = _convert(tmp_path, clip)
    assert report["floor_drift_m"] == 0.0 and not report["floor_drifts"]
    assert abs(report["floor_contact_offset_m"]) < 0.001
    lows = _floored_lows(floored, reference)
    assert lows.min() > -0.005 and lows.max() < 0.01  # the wobble of the IK error only
    assert not report["treadmill"]["likely"] and report["treadmill"]["belt_speed_m_s"] is None


def test_a_box_does_not_lift_the_floor(tmp_path, reference, capsys) -> None:
    """Standing on a 30 cm box, then dropping off it onto the floor: the box is a prop,
    reported with its height and time; the floor is the landing's, one height, and the
    feet stand on it after the landing."""
    clip = box_drop(reference)
    fit = fit_floor(foot_heights(clip, reference.model), clip.fps)
    assert fit.props and all(c.stop <= 1.3 * clip.fps for c in fit.props)
    assert all(c.start >= 1.4 * clip.fps for c in fit.steps)
    assert np.ptp(fit.offset) == 0.0
    path = write_skel_motion(clip, tmp_path / "box.npz")
    assert main(["convert", str(path), "--lowpass", "0", "--out", str(tmp_path / "b.npz")]) == 0
    printed = capsys.readouterr().out
    report = json.loads((tmp_path / "b.report.json").read_text())
    assert report["floor_drift_m"] == 0.0 and abs(report["floor_contact_offset_m"]) < 0.001
    for prop in report["floor_props"]:
        assert prop["height_m"] == pytest.approx(0.30, abs=0.01) and prop["stop_s"] < 1.3
        assert prop["height_m"] > PROP_HEIGHT
        assert f"stands on something {100 * prop['height_m']:.1f} cm above the floor" in printed
    floored = convert_motion(path, AS_IS)[0]
    lows = _floored_lows(floored, reference)
    landed = floored.times >= 1.6
    assert np.abs(lows[landed]).max() < 0.01
    assert lows[floored.times < 1.1].min() == pytest.approx(0.30, abs=0.01)


def test_leg_lifts_in_place_are_no_treadmill(tmp_path, reference) -> None:
    """Each lifted foot is put down ahead and slides back into place under the body while
    the other knee comes up, and IK puts the body 2.5 cm higher on one still leg: the lower
    foot in single support moves back at more than ``TREADMILL_FOOT`` on average while the
    pelvis stays put, as on a treadmill. But the feet stand still for most of every
    contact: no contact rides a belt, so it is no treadmill trial, and no belt is added."""
    clip = leg_lifts(reference)
    fit = fit_floor(foot_heights(clip, reference.model), clip.fps)
    feet = foot_heights(clip, reference.model)
    feet[..., 1] -= fit.offset[:, None]
    guess = treadmill_guess(clip, reference.model, feet)
    assert guess.travel_speed < TREADMILL_TRAVEL and -guess.stance_foot_speed > TREADMILL_FOOT
    assert guess.belt_stances == 0 and not guess.likely
    converted, report = _convert(tmp_path, clip)
    assert report["treadmill"]["belt_speed_m_s"] is None
    assert np.abs(converted.trans[:, [0, 2]] - clip.trans[:, [0, 2]]).max() < 1e-9


def test_a_treadmill_walk_gets_its_belt_by_default(tmp_path, reference) -> None:
    """``--treadmill-speed auto`` (the default) adds the belt speed it detects: the clip
    then walks forward at the belt's speed, its stance foot still; ``0`` adds none; a
    number adds that one."""
    clip, belt = treadmill_walk()
    walked, report = _convert(tmp_path, clip)
    treadmill = report["treadmill"]
    assert treadmill["likely"] and treadmill["contacts_on_belt"] >= TREADMILL_STANCES
    assert treadmill["speed_option"] == "auto"
    assert treadmill["belt_speed_m_s"] == pytest.approx(-treadmill["stance_foot_speed_m_s"])
    assert treadmill["belt_speed_m_s"] == pytest.approx(belt, abs=0.15)
    assert abs(treadmill["stance_foot_speed_with_belt_m_s"]) < 0.01
    travel = (walked.trans[-1, 2] - walked.trans[0, 2]) / walked.duration
    assert travel == pytest.approx(treadmill["belt_speed_m_s"], abs=0.01)
    off = _convert(tmp_path, clip, ConversionOptions(lowpass_hz=0.0, treadmill_speed=0.0))
    assert off[1]["treadmill"]["belt_speed_m_s"] == 0.0
    assert np.abs(off[0].trans[:, [0, 2]] - clip.trans[:, [0, 2]]).max() < 1e-9
    given = _convert(tmp_path, clip, ConversionOptions(lowpass_hz=0.0, treadmill_speed=belt))
    assert given[1]["treadmill"]["belt_speed_m_s"] == belt
    assert given[0].trans[-1, 2] - given[0].trans[0, 2] == pytest.approx(
        belt * clip.duration, abs=0.02
    )


def test_track_reads_a_converted_clip_as_it_is(tmp_path, reference) -> None:
    """The default ``auto`` asks for no conversion: ``track`` follows a clip as it is (a
    converted clip has its belt already), a given belt speed converts it on the fly."""
    clip, belt = treadmill_walk()
    path = write_skel_motion(clip, tmp_path / "walk.npz")
    as_is, _ = load_clip_for_tracking(path, ConversionOptions())
    assert np.array_equal(as_is.trans, clip.trans)
    moved, _ = load_clip_for_tracking(path, ConversionOptions(treadmill_speed=belt))
    assert moved.trans[-1, 2] - moved.trans[0, 2] > 0.9 * belt * clip.duration


def test_treadmill_speed_is_auto_or_a_number(tmp_path, capsys) -> None:
    argv = ["convert", str(tmp_path / "walk.npz"), "--out", str(tmp_path / "x.npz")]
    with pytest.raises(SystemExit) as stopped:
        main([*argv, "--treadmill-speed", "fast"])
    assert stopped.value.code == 2
    assert "'auto' or a speed in m/s, not 'fast'" in capsys.readouterr().err


def test_a_skel_clip_whose_heading_wraps_is_filtered_unwrapped(tmp_path) -> None:
    """A SKEL clip of a turning walk with its heading wrapped into (-π, π] (as a reader may
    give it) comes out of the default 6 Hz filter with the heading turning on through
    180° (within 0.1°), not spun back through 0."""
    poses, trans = turning_walk()
    wrapped = np.array(poses)
    wrapped[:, 2] = (poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    clip = MotionClip(wrapped, trans, np.zeros(10), 50.0, "male")
    converted, _ = _convert(tmp_path, clip, ConversionOptions())
    assert np.degrees(np.abs(converted.poses[:, 2] - poses[:, 2])).max() < 0.1

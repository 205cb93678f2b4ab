"""Props found in converted clips (:mod:`skel2mjcf.convert.props`): the box of a box drop,
the chair of a sit-to-stand, none under a squat or a walk; the clip file's
``props`` field; the activity phases of each frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from activity_fixtures import DROP_FLIGHT_S, box_drop, sit_to_stand, squat_in_place

from skel2mjcf.cli.convert import prop_lines
from skel2mjcf.cli.main import main
from skel2mjcf.convert.postprocess import foot_heights
from skel2mjcf.convert.props import (
    BOX_MARGIN,
    SEAT_CLEARANCE,
    activity_phases,
    find_props,
    props_for_tracking,
    seat_vertices,
    volume_centroids,
)
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import MotionClip, read_motion, write_skel_motion
from skel2mjcf.motion.clip import MotionFileError, Prop
from skel2mjcf.motion.contact import foot_vertices, skin_positions
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import FOOT_JOINTS, JOINT_NAMES

#: Largest error of a found prop's top height, m (the fixtures' IK wobble is ±4 mm).
TOP_TOLERANCE = 0.01
#: Farthest a found box reaches beyond the soles standing on it, m (its footprint is
#: measured on a few of the frames).
BOX_REACH = BOX_MARGIN + 0.015


@pytest.fixture(scope="module")
def reference(synthetic_male) -> SkelReference:
    return SkelReference(synthetic_male)


def _converted(tmp_path_factory, clip: MotionClip) -> tuple[MotionClip, dict, MotionClip]:
    """``clip`` converted by ``skel2mjcf convert`` (no filter): the clip read back from its
    file, the JSON report and the input clip."""
    folder = tmp_path_factory.mktemp("props")
    path = write_skel_motion(clip, folder / "in.npz")
    assert main(["convert", str(path), "--lowpass", "0", "--out", str(folder / "out.npz")]) == 0
    report = json.loads((folder / "out.report.json").read_text())
    return read_motion(folder / "out.npz"), report, clip


@pytest.fixture(scope="module")
def dropped(tmp_path_factory, reference):
    return _converted(tmp_path_factory, box_drop(reference))


@pytest.fixture(scope="module")
def seated(tmp_path_factory, reference):
    return _converted(tmp_path_factory, sit_to_stand(reference))


def _ids(reference: SkelReference, joints: tuple[str, ...]) -> np.ndarray:
    owner = np.argmax(reference.model.skin_weights, axis=1)
    return np.flatnonzero(np.isin(owner, [JOINT_NAMES.index(j) for j in joints]))


def _level(points: np.ndarray, prop: Prop) -> np.ndarray:
    """``points`` (..., 3) moved down or up to the middle height of ``prop``: inside it
    when they are over its footprint."""
    level = np.array(points)
    level[..., 1] = prop.center[1]
    return level


def test_a_box_drop_keeps_its_box(dropped, reference) -> None:
    """The 30 cm box the drop starts on is in the clip file and the report: its top within
    1 cm of 30 cm, standing on the floor, under both soles for the whole stay and reaching
    no more than ``BOX_REACH`` beyond them; the feet falling and landing in front of it
    never enter it."""
    clip, report, _ = dropped
    assert [p.kind for p in clip.props] == ["box"]
    box = clip.props[0]
    assert box.top == pytest.approx(0.30, abs=TOP_TOLERANCE)
    assert box.center[1] - box.half_sizes[1] == pytest.approx(0.0, abs=1e-9)  # on the floor
    [entry] = report["props"]
    assert entry["kind"] == "box" and entry["top_m"] == pytest.approx(box.top)
    [(start, stop)] = entry["stays_s"]
    assert start == 0.0 and 0.9 < stop < 1.25  # the drop leaves the box at 1.2 s
    ids = np.concatenate(list(foot_vertices(reference.model).values()))
    feet = skin_positions(reference, clip)[:, ids]
    on_box = feet[: round(stop * clip.fps)]
    soles = on_box[np.abs(on_box[..., 1] - box.top) < 0.01]
    assert len(soles) > 100 and box.contains(_level(soles, box)).all()
    local = (soles - box.center) @ box.rotation
    for axis in (0, 2):  # lateral, forward: each side
        assert box.half_sizes[axis] - local[:, axis].max() < BOX_REACH
        assert box.half_sizes[axis] + local[:, axis].min() < BOX_REACH
    assert not box.contains(feet, -0.01).any()  # no foot deeper than 1 cm into it
    assert f"box: top {100 * box.top:.1f} cm" in prop_lines(report)[1]


def test_a_sit_to_stand_gets_its_seat(seated, reference) -> None:
    """The chair of a sit-to-stand is found under the seated thighs: a seat (no box) whose
    top is within 1 cm of the lowest pelvis and thigh skin while seated, under that lowest
    point, its front ``SEAT_CLEARANCE`` behind the shanks; no shank or foot enters it while
    seated or rising, and the stay lasts from the start until the pelvis rises (1.9 s)."""
    clip, report, _ = seated
    assert [p.kind for p in clip.props] == ["seat"]
    seat = clip.props[0]
    skin = skin_positions(reference, clip)
    resting = skin[:150, seat_vertices(reference.model)]
    k = np.argmin(resting[..., 1], axis=1)
    lowest = resting[np.arange(len(k)), k]
    assert seat.top == pytest.approx(np.median(lowest[:, 1]), abs=TOP_TOLERANCE)
    assert 0.35 < seat.top < 0.45
    assert seat.contains(_level(lowest, seat)).all()
    legs = skin[:, _ids(reference, ("tibia_r", "tibia_l", *FOOT_JOINTS["r"], *FOOT_JOINTS["l"]))]
    assert not seat.contains(legs, SEAT_CLEARANCE / 2).any()
    [(start, stop)] = report["props"][0]["stays_s"]
    assert start == 0.0 and 1.5 <= stop <= 2.1


@pytest.mark.parametrize("walk", [False, True], ids=["squat", "walk"])
def test_a_squat_and_a_walk_get_no_props(reference, walk) -> None:
    """Two deep squats (the pelvis low and still at the bottom, but the body over its feet)
    and the bundled walk's first 2 s stand on the floor alone: no prop, and every frame is
    a contact."""
    clip = read_motion(demo_walk_path()).slice(0, 240) if walk else squat_in_place(reference)
    assert find_props(clip, reference.model, foot_heights(clip, reference.model)) == []
    assert set(activity_phases(clip.replace(props=()), reference.model)) == {"contact"}


def test_activity_phases_of_a_drop_and_a_sit_to_stand(dropped, seated, reference) -> None:
    """Per frame: the drop stands on its box (contact), flies (flight) between leaving it
    at 1.2 s and landing ``DROP_FLIGHT_S`` later, then stands on the floor; the
    sit-to-stand is seated until it rises and stands after."""
    clip = dropped[0]
    phases = activity_phases(clip, reference.model)
    t = clip.times
    land = 1.2 + DROP_FLIGHT_S
    assert set(phases[t < 1.1]) == {"contact"} and set(phases[t > land + 0.05]) == {"contact"}
    assert set(phases[(t > 1.3) & (t < land - 0.05)]) == {"flight"}
    assert np.sum(phases == "flight") / clip.fps <= DROP_FLIGHT_S
    without = activity_phases(clip.replace(props=()), reference.model)
    assert set(without[t < 1.1]) == {"flight"}  # nothing under the feet without the box
    clip = seated[0]
    phases = activity_phases(clip, reference.model)
    assert set(phases[clip.times < 1.5]) == {"seated"}
    assert set(phases[clip.times > 2.3]) == {"contact"}


def test_the_clip_file_keeps_its_props_and_old_files_have_none(tmp_path, dropped) -> None:
    """``props`` and ``prop_kinds`` round-trip through ``.npz`` and ``.pkl``; a file without
    them (as written before props existed) reads as a clip whose props nobody looked for
    (None), an empty one as a clip without props; a malformed one names the file."""
    clip = dropped[0]
    for suffix in (".npz", ".pkl"):
        back = read_motion(write_skel_motion(clip, tmp_path / f"c{suffix}"))
        assert [p.kind for p in back.props] == [p.kind for p in clip.props]
        assert np.array_equal(back.props[0].row(), clip.props[0].row())
    old = tmp_path / "old.npz"
    np.savez(old, poses=clip.poses, trans=clip.trans, betas=clip.betas, fps=clip.fps)
    assert read_motion(old).props is None
    none = read_motion(write_skel_motion(clip.replace(props=()), tmp_path / "none.npz"))
    assert none.props == ()
    bad = tmp_path / "bad.npz"
    np.savez(bad, poses=clip.poses, trans=clip.trans, betas=clip.betas, fps=clip.fps,
             props=np.zeros((1, 10)), prop_kinds=np.array(["box"]))  # fmt: skip
    with pytest.raises(MotionFileError, match=r"bad.npz: .*unit length"):
        read_motion(bad)
    np.savez(bad, poses=clip.poses, trans=clip.trans, betas=clip.betas, fps=clip.fps,
             props=clip.props[0].row()[None], prop_kinds=np.array(["box", "seat"]))  # fmt: skip
    with pytest.raises(MotionFileError, match="2 entries for 1 props"):
        read_motion(bad)


def test_track_props_auto_finds_them_in_clips_without_a_record(dropped, reference) -> None:
    """``--props auto`` keeps a clip's own props (none is a record too), finds them in a
    clip without a record of them; ``none`` takes them away."""
    converted, _, raw = dropped
    found = props_for_tracking(raw.replace(trans=converted.trans), "auto", reference.model)
    assert [p.kind for p in found.props] == ["box"]
    assert np.allclose(found.props[0].row(), converted.props[0].row())
    kept = props_for_tracking(converted.replace(props=()), "auto", reference.model)
    assert kept.props == ()
    assert props_for_tracking(converted, "none", reference.model).props == ()
    with pytest.raises(ValueError, match="props must be one of"):
        props_for_tracking(converted, "all", reference.model)


def test_the_volume_centroid_of_a_closed_mesh() -> None:
    """The centroid of a box-shaped closed mesh (uniform density) is its centre, wherever
    the origin lies; two frames at once."""
    box = trimesh.creation.box(extents=(0.4, 1.0, 0.2))
    shifted = np.stack([box.vertices + [1.0, 2.0, -3.0], box.vertices * 0.5 - 4.0])
    centroids = volume_centroids(shifted, np.asarray(box.faces))
    assert np.abs(centroids - [[1.0, 2.0, -3.0], [-4.0, -4.0, -4.0]]).max() < 1e-9


def test_a_prop_checks_its_box() -> None:
    """A prop's kind, half-sizes and quaternion are checked; a turned box contains the
    points of its own frame."""
    with pytest.raises(ValueError, match="kind"):
        Prop("table", [0, 0.2, 0], [0.1, 0.2, 0.1], [1, 0, 0, 0])
    with pytest.raises(ValueError, match="positive"):
        Prop("box", [0, 0.2, 0], [0.1, 0.0, 0.1], [1, 0, 0, 0])
    turned = Prop("box", [1.0, 0.2, 0.0], [0.5, 0.2, 0.1],
                  [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # fmt: skip
    # turned 90° about Y: its own x (lateral, 0.5) runs along the world's -Z
    assert turned.contains(np.array([[1.0, 0.2, -0.45], [1.05, 0.1, 0.45]])).all()
    assert not turned.contains(np.array([[1.2, 0.2, 0.0], [1.0, 0.45, 0.0]])).any()
    assert turned.top == pytest.approx(0.4)

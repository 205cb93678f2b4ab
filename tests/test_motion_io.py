"""Motion clips: validation, SKEL pickle/npz and OpenSim .mot readers/writers, resampling,
and the exact Z-up → Y-up conversion."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

from skel2mjcf.motion import (
    MotionClip,
    MotionFileError,
    MotionFileWarning,
    read_mot,
    read_motion,
    read_skel_motion,
    write_mot,
    write_skel_motion,
)
from skel2mjcf.motion.clip import Prop
from skel2mjcf.motion.opensim_mot import bsm_ground
from skel2mjcf.motion.resample import resample
from skel2mjcf.motion.world import Z_UP_TO_Y_UP, rotate_world
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES
from skel2mjcf.skel.source import load_model


def _clip(
    n: int = 40, fps: float = 60.0, per_frame_betas: bool = False, seed: int = 0
) -> MotionClip:
    rng = np.random.default_rng(seed)
    low, high = DOF_RANGES.T
    poses = rng.uniform(low, high, size=(n, 46)) * 0.5
    trans = rng.normal(scale=0.5, size=(n, 3))
    betas = rng.normal(size=(n, 10) if per_frame_betas else 10)
    return MotionClip(poses, trans, betas, fps, "female", "test")


def test_clip_is_immutable_and_validated() -> None:
    clip = _clip()
    assert clip.n_frames == 40 and clip.duration == pytest.approx(39 / 60)
    with pytest.raises(ValueError):
        clip.poses[0, 0] = 1.0
    poses = np.array(clip.poses)
    poses[7, 3] = np.nan
    with pytest.raises(ValueError, match="frame 7"):
        clip.replace(poses=poses)
    with pytest.raises(ValueError, match="fps"):
        clip.replace(fps=0.0)
    with pytest.raises(ValueError, match="trans"):
        clip.replace(trans=clip.trans[:-1])
    with pytest.raises(ValueError, match="gender"):
        clip.replace(gender="neutral")


@pytest.mark.parametrize("suffix", [".npz", ".pkl"])
@pytest.mark.parametrize("per_frame_betas", [False, True])
def test_skel_motion_round_trip(tmp_path, suffix: str, per_frame_betas: bool) -> None:
    clip = _clip(per_frame_betas=per_frame_betas)
    path = write_skel_motion(clip, tmp_path / f"clip{suffix}")
    back = read_skel_motion(path)
    assert back.allclose(clip, atol=1e-12)
    assert back.source == str(path)


def test_skel_pickle_in_aligner_layout(tmp_path) -> None:
    """An aligner-style pickle: float32 arrays, (1, 10) betas, extra keys, no frame rate."""
    clip = _clip()
    raw = {
        "poses": clip.poses.astype(np.float32),
        "trans": clip.trans.astype(np.float32),
        "betas": clip.betas[None].astype(np.float32),
        "gender": "male",
        "skel_v": np.zeros((3, 5, 3), np.float32),
    }
    path = tmp_path / "aligned.pkl"
    path.write_bytes(pickle.dumps(raw))
    with pytest.warns(MotionFileWarning, match="120 fps"):
        back = read_skel_motion(path)
    assert back.fps == 120.0 and back.gender == "male" and back.betas.shape == (10,)
    assert np.allclose(back.poses, clip.poses, atol=1e-6)
    amass = {**raw, "mocap_framerate": np.array(59.94)}
    path.write_bytes(pickle.dumps(amass))
    assert read_skel_motion(path).fps == pytest.approx(59.94)


class _Hostile:
    def __reduce__(self):
        return (print, ("this must not run",))


def test_skel_motion_bad_files(tmp_path) -> None:
    clip = _clip()
    good = {"poses": clip.poses, "trans": clip.trans, "betas": clip.betas, "fps": 30.0}
    cases = {
        "hostile.pkl": ({"poses": _Hostile()}, "safe pickle"),
        "noposes.pkl": ({"trans": clip.trans}, "no 'poses'"),
        "short.pkl": ({**good, "trans": clip.trans[:-3]}, "37 frames"),
        "wide.pkl": ({**good, "poses": clip.poses[:, :40]}, r"\(N, 46\)"),
        "nan.pkl": (
            {**good, "poses": np.where(np.arange(40)[:, None] == 5, np.nan, clip.poses)},
            "frame 5",
        ),
        "fps.pkl": ({**good, "fps": -1.0}, "fps"),
        "list.pkl": ([1, 2, 3], "dict"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / name
        path.write_bytes(pickle.dumps(content))
        with pytest.raises(MotionFileError, match=message) as info:
            read_skel_motion(path)
        assert str(path) in str(info.value)
    truncated = tmp_path / "truncated.pkl"
    truncated.write_bytes(pickle.dumps(good)[:200])
    with pytest.raises(MotionFileError, match=r"truncated\.pkl"):
        read_skel_motion(truncated)
    with pytest.raises(MotionFileError, match="not found"):
        read_skel_motion(tmp_path / "missing.npz")


@pytest.mark.parametrize("in_degrees", [True, False])
def test_mot_round_trip(tmp_path, in_degrees: bool) -> None:
    clip = _clip(fps=120.0)
    path = write_mot(clip, tmp_path / "clip.mot", in_degrees=in_degrees)
    back = read_mot(path)
    assert back.fps == 120.0 and back.gender == "female"
    assert back.allclose(clip, atol=1e-9)
    assert read_motion(path).allclose(back)


def _write_table(path, columns, rows, header="inDegrees=yes") -> None:
    lines = ["motion", header, "endheader", "\t".join(columns)]
    lines += ["\t".join(f"{v:.8f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def test_mot_columns_units_and_missing(tmp_path) -> None:
    """Degrees→radians for rotations only; missing DOFs zero; unknown columns reported."""
    t = np.arange(5) / 100.0
    path = tmp_path / "partial.mot"
    _write_table(
        path,
        ["time", "knee_angle_r", "pelvis_ty", "hip_flexion_l", "emg_1"],
        np.column_stack([t, np.full(5, 90.0), np.full(5, 0.9), np.full(5, -30.0), np.ones(5)]),
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clip = read_mot(path)
    text = " | ".join(str(w.message) for w in caught)
    assert "emg_1" in text and "pelvis_tilt" in text and "pelvis_tx" in text
    assert "knee_angle_r," not in text.split("missing")[-1]
    assert clip.fps == 100.0
    assert np.allclose(clip.poses[:, DOF_NAMES.index("knee_angle_r")], np.pi / 2)
    assert np.allclose(clip.poses[:, DOF_NAMES.index("hip_flexion_l")], -np.pi / 6)
    # pelvis_t* is the pelvis origin in BSM ground: trans = M_0·pelvis_t - J_0.
    ground, pelvis = bsm_ground(load_model(None, "male"), np.zeros(10))
    assert np.allclose(clip.trans, ground @ [0.0, 0.9, 0.0] - pelvis)
    assert np.count_nonzero(clip.poses) == 10
    with pytest.raises(MotionFileError, match="emg_1"):
        read_mot(path, strict=True)


@pytest.mark.filterwarnings("ignore:.*missing coordinates")
def test_mot_nonuniform_time_is_resampled(tmp_path) -> None:
    t = np.array([0.0, 0.01, 0.02, 0.035, 0.04, 0.05])
    path = tmp_path / "jitter.mot"
    _write_table(path, ["time", "knee_angle_r"], np.column_stack([t, 100 * t]))
    with pytest.warns(MotionFileWarning, match="not uniform"):
        clip = read_mot(path)
    assert clip.fps == 100.0 and clip.n_frames == 6
    assert np.allclose(clip.poses[:, DOF_NAMES.index("knee_angle_r")], np.deg2rad(np.arange(6)))


def test_mot_quirks_of_public_files_are_read_with_a_note(tmp_path) -> None:
    """OpenSim's own example files state a row count they do not have (the column-name
    line counted as a row) and RRA writes its last frame twice: read, with a note each."""
    path = tmp_path / "quirks.mot"
    path.write_text(
        "nRows=5\ninDegrees=no\nendheader\ntime\tknee_angle_r\n"
        "0 0\n0.01 0.1\n0.02 0.2\n0.02 0.2000000001\n"
    )
    with pytest.warns(MotionFileWarning) as caught:
        clip = read_mot(path)
    notes = " ".join(str(w.message) for w in caught)
    assert "nrows=5, file has 4 rows" in notes and "1 repeated row(s) (t=0.02 s)" in notes
    assert clip.n_frames == 3 and clip.fps == pytest.approx(100.0)
    knee = clip.poses[:, DOF_NAMES.index("knee_angle_r")]
    np.testing.assert_allclose(knee, [0.0, 0.1, 0.2])


def test_table_with_uneven_time_steps_is_evenly_resampled(tmp_path) -> None:
    """CMC writes the steps of its variable-step integrator: ``convert`` interpolates the
    coordinates onto as many even steps over the same span, keeping the motion in time."""
    from skel2mjcf.motion.opensim_table import read_table

    times = 0.5 + np.linspace(0.0, 1.0, 41) ** 2  # steps from 0.6 ms to 49 ms
    path = tmp_path / "cmc.sto"
    _write_table(path, ["time", "hip_flexion_r"], np.column_stack([times, 2.0 * times]),
                 header="inDegrees=no")  # fmt: skip
    table = read_table(path).evenly_sampled()
    assert "uneven time steps" in table.notes[-1] and "40 Hz" in table.notes[-1]
    np.testing.assert_allclose(table.times, np.linspace(0.5, 1.5, 41), atol=1e-12)
    np.testing.assert_allclose(table.column("hip_flexion_r"), 2.0 * table.times, atol=1e-7)
    even = tmp_path / "even.sto"
    _write_table(even, ["time", "hip_flexion_r"], np.column_stack([table.times, table.times]))
    assert read_table(even).evenly_sampled().notes == []


@pytest.mark.filterwarnings("ignore:.*missing coordinates")
def test_mot_bad_files(tmp_path) -> None:
    t = np.arange(4) / 50.0
    ok_rows = np.column_stack([t, t])
    cases = {
        "noend.mot": "inDegrees=yes\ntime\tknee_angle_r\n0 0\n",
        "notime.mot": "inDegrees=yes\nendheader\nframe\tknee_angle_r\n0 0\n",
        "columns.mot": "nColumns=3\ninDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n0.1 0\n",
        "truncated.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n0.1\n",
        "nan.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n0.1 nan\n",
        "backwards.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n0.1 0\n0.05 0\n",
        "same_time.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n0.1 0\n0.1 1\n",
        "single.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\n0 0\n",
        "dup.mot": "inDegrees=no\nendheader\ntime\tknee_angle_r\tknee_angle_r\n0 0 0\n",
    }
    messages = {
        "noend.mot": "endheader",
        "notime.mot": "'time'",
        "columns.mot": "ncolumns=3",
        "truncated.mot": "line 5",
        "nan.mot": "NaN",
        "backwards.mot": "not increasing",
        "same_time.mot": "not increasing",
        "single.mot": "two rows",
        "dup.mot": "duplicate",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(MotionFileError, match=messages[name]) as info:
            read_mot(path)
        assert name in str(info.value)
    simm = tmp_path / "simm.mot"  # no inDegrees line: inferred, with a warning
    simm.write_text("endheader\ntime\tknee_angle_r\n0 0\n0.1 90\n")
    with pytest.warns(MotionFileWarning, match="no inDegrees"):
        assert read_mot(simm).poses[1, DOF_NAMES.index("knee_angle_r")] == pytest.approx(np.pi / 2)
    good = tmp_path / "good.mot"
    _write_table(good, ["time", "knee_angle_r"], ok_rows, header="inDegrees=no")
    assert read_mot(good).n_frames == 4
    with pytest.raises(MotionFileError, match="unknown motion file type"):
        read_motion(tmp_path / "clip.bvh")


def test_resample_linear_and_pelvis_wrap() -> None:
    n, fps = 11, 10.0
    t = np.arange(n) / fps
    poses = np.zeros((n, 46))
    heading = np.deg2rad(170.0) + np.deg2rad(4.0) * np.arange(n)  # crosses +180°
    poses[:, 2] = np.angle(np.exp(1j * heading))  # stored wrapped to (-π, π]
    poses[:, 6] = 0.5 * t
    trans = np.column_stack([t, 2 * t, np.zeros(n)])
    clip = MotionClip(poses, trans, np.zeros(10), fps)
    fine = resample(clip, 40.0)
    assert fine.fps == 40.0 and fine.n_frames == 41
    tf = fine.times
    assert np.allclose(fine.trans[:, 1], 2 * tf, atol=1e-12)
    assert np.allclose(fine.poses[:, 6], 0.5 * tf, atol=1e-12)
    wrapped_error = np.angle(
        np.exp(1j * (fine.poses[:, 2] - (np.deg2rad(170.0) + np.deg2rad(40.0) * tf)))
    )
    assert np.max(np.abs(wrapped_error)) < 1e-9  # through 180°, not back through 0
    coarse = resample(fine, 10.0)
    assert coarse.n_frames == n
    assert np.allclose(np.angle(np.exp(1j * (coarse.poses[:, 2] - poses[:, 2]))), 0, atol=1e-9)


def test_z_up_conversion_is_exact(random_model, random_reference: SkelReference, tmp_path) -> None:
    """Reading a Z-up clip with z_up=True poses every joint at R_x(-90°) of the original."""
    clip = _clip(n=6, seed=3).replace(gender="male")
    rotated = rotate_world(clip, Z_UP_TO_Y_UP, random_model)
    before = random_reference.forward(
        clip.poses, clip.betas, clip.trans, skin=False, skeleton_mesh=False
    ).joints
    after = random_reference.forward(
        rotated.poses, rotated.betas, rotated.trans, skin=False, skeleton_mesh=False
    ).joints
    assert np.max(np.abs(after - before @ Z_UP_TO_Y_UP.T)) < 1e-9
    assert np.allclose(rotated.poses[:, 3:], clip.poses[:, 3:])
    path = write_skel_motion(clip, tmp_path / "zup.npz")
    assert read_skel_motion(path, z_up=True, model=random_model).allclose(rotated, atol=1e-12)
    mot = write_mot(clip, tmp_path / "zup.mot", model=random_model)
    assert read_mot(mot, z_up=True, model=random_model).allclose(rotated, atol=1e-9)


def test_rotating_the_world_turns_the_props_with_the_body(random_model) -> None:
    """A prop's corners move exactly as every posed point: ``x → W·x``."""
    box = Prop("box", np.array([0.1, 0.15, 0.4]), np.array([0.2, 0.15, 0.3]),
               np.array([np.cos(0.2), 0.0, np.sin(0.2), 0.0]))  # fmt: skip
    clip = _clip(n=3, seed=4).replace(gender="male", props=(box,))
    rotated = rotate_world(clip, Z_UP_TO_Y_UP, random_model).props[0]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = box.center + (signs * box.half_sizes) @ box.rotation.T
    turned = rotated.center + (signs * rotated.half_sizes) @ rotated.rotation.T
    assert np.max(np.abs(turned - corners @ Z_UP_TO_Y_UP.T)) < 1e-12
    assert rotated.kind == "box"

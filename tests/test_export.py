"""``skel2mjcf export``: SKEL's posed skin (with pose correctives) and bones, through MuJoCo,
against an independent loop-based SKEL implementation and the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import skel_by_hand
import trimesh
from random_model import random_model_dict

from skel2mjcf.cli.export import format_size
from skel2mjcf.cli.main import main
from skel2mjcf.io.motion_meshes import frame_step
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import model_from_dict, write_model_file
from skel2mjcf.skel.skeleton import DOF_RANGES

N_FRAMES = 3


def _obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and (0-based) faces of an OBJ file, exactly as written."""
    lines = path.read_text().splitlines()
    verts = [line.split()[1:4] for line in lines if line.startswith("v ")]
    faces = [
        [f.split("/")[0] for f in line.split()[1:4]] for line in lines if line.startswith("f ")
    ]
    return np.array(verts, dtype=float), np.array(faces, dtype=int) - 1


def _clip(
    path: Path,
    betas: np.ndarray,
    gender: str | None,
    seed: int = 0,
    n_frames: int = N_FRAMES,
    fps: float = 30.0,
) -> Path:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(n_frames, 46))
    trans = rng.uniform(-0.5, 0.5, size=(n_frames, 3))
    return write_skel_motion(MotionClip(poses, trans, betas, fps, gender), path)


def test_export_matches_independent_skel_with_correctives(tmp_path: Path) -> None:
    """A random-layout SKEL-format file with non-zero posedirs, female: each exported skin
    equals an independent SKEL implementation (tests/skel_by_hand.py) with correctives on:
    2.3e-7 m measured (MuJoCo skins are float32), asserted at 1e-6 m (target 1e-5 m)."""
    raw = random_model_dict(seed=7)
    model_dir = tmp_path / "models"
    model_dir.mkdir()
    write_model_file(raw, model_dir / "skel_female.pkl")
    model = model_from_dict(raw, "random", "female")
    assert np.abs(model.posedirs).max() > 0
    betas = np.random.default_rng(1).normal(size=10) * 0.5
    clip = _clip(tmp_path / "clip.npz", betas, None)
    out = tmp_path / "out"
    argv = ["export", str(clip), "--model-dir", str(model_dir), "--gender", "female"]
    assert main([*argv, "--out", str(out)]) == 0
    files = sorted(out.iterdir())
    assert [f.name for f in files] == [f"skin_{i:05d}.obj" for i in range(N_FRAMES)]
    with np.load(clip) as data:
        poses, trans = data["poses"], data["trans"]
    for frame, path in enumerate(files):
        expected = skel_by_hand.forward(raw, poses[frame], betas, trans[frame])["skin_verts"]
        got, faces = _obj(path)
        np.testing.assert_array_equal(faces, model.skin_template_f)
        assert got.shape == expected.shape
        np.testing.assert_allclose(got, expected, atol=1e-6, rtol=0)
        without = SkelReference(model).forward(
            poses[frame], betas, trans[frame], pose_correctives=False, skeleton_mesh=False
        )
        assert np.abs(without.skin_verts[0] - expected).max() > 1e-3  # correctives matter


def test_export_bones_ply_on_the_stand_in(tmp_path: Path, synthetic_male) -> None:
    """``--bones --format ply``: skin and skeleton mesh match the reference (correctives on)."""
    betas = np.linspace(-1.0, 1.0, 10)
    clip = _clip(tmp_path / "clip.npz", betas, "male", seed=2)
    out = tmp_path / "out"
    assert main(["export", str(clip), "--out", str(out), "--format", "ply", "--bones"]) == 0
    with np.load(clip) as data:
        ref = SkelReference(synthetic_male).forward(data["poses"], betas, data["trans"])
    for frame in range(N_FRAMES):
        skin = trimesh.load(out / f"skin_{frame:05d}.ply", process=False)
        bones = trimesh.load(out / f"bones_{frame:05d}.ply", process=False)
        np.testing.assert_allclose(skin.vertices, ref.skin_verts[frame], atol=1e-5, rtol=0)
        np.testing.assert_allclose(bones.vertices, ref.skel_verts[frame], atol=1e-5, rtol=0)
        np.testing.assert_array_equal(bones.faces, synthetic_male.skel_template_f)


@pytest.mark.parametrize(
    "extra",
    [["missing.npz"], ["{clip}", "--betas", "missing.npy"], ["{clip}", "--model-dir", "nowhere"],
     ["{clip}", "--every", "0"], ["{clip}", "--fps", "-5"], ["{clip}", "--fps", "nan"]],
)  # fmt: skip
def test_export_bad_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture, extra: list[str]
) -> None:
    clip = _clip(tmp_path / "clip.npz", np.zeros(10), None)
    out = tmp_path / "out"
    argv = ["export"] + [a.format(clip=clip) for a in extra] + ["--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("skel2mjcf export: error:") and "\n" not in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["clip.npz"]


def _skin_vertices(path: Path) -> np.ndarray:
    return np.asarray(trimesh.load(path, process=False).vertices)


def test_simulation_rate_clip_is_thinned_and_its_size_told_first(
    tmp_path: Path, capsys: pytest.CaptureFixture, synthetic_male
) -> None:
    """A 500 fps clip (a track run's simulated.npz) of 35 frames: by default 1 frame in 17
    (29.4 fps), frames 0, 17 and 34 as they are; the console gives the number of frames and
    the size estimated from the first frame (within 1 % of what is written) before the rest."""
    betas = np.zeros(10)
    clip = _clip(tmp_path / "simulated.npz", betas, "male", seed=3, n_frames=35, fps=500.0)
    out = tmp_path / "out"
    assert main(["export", str(clip), "--out", str(out), "--format", "ply"]) == 0
    printed = capsys.readouterr().out.splitlines()
    files = sorted(out.iterdir())
    assert [f.name for f in files] == [f"skin_{i:05d}.ply" for i in range(3)]
    with np.load(clip) as data:
        ref = SkelReference(synthetic_male).forward(data["poses"][::17], betas,
                                                    data["trans"][::17])  # fmt: skip
    for frame, path in enumerate(files):
        np.testing.assert_allclose(_skin_vertices(path), ref.skin_verts[frame], atol=1e-5)
    assert printed[0].startswith("exporting 3 of 35 frames of")
    assert "1 frame in 17, 29.4 fps of the clip's 500; --every 1 writes them all" in printed[0]
    sizes = [f.stat().st_size for f in files]
    assert printed[1] == (f"about {format_size(3 * sizes[0])} in all "
                          f"({format_size(sizes[0])} per frame)")  # fmt: skip
    assert abs(3 * sizes[0] - sum(sizes)) <= 0.01 * sum(sizes)
    assert printed[-1] == f"wrote 3 files ({format_size(sum(sizes))}) to {out}"


@pytest.mark.parametrize("option", [["--every", "2"], ["--fps", "14"]])
def test_every_and_fps_keep_the_clips_own_frames(
    tmp_path: Path, option: list[str], synthetic_male
) -> None:
    """30 fps, 5 frames: ``--every 2`` and ``--fps 14`` (the nearest step: 2) write frames
    0, 2 and 4; ``--every 1`` writes all five."""
    betas = np.zeros(10)
    clip = _clip(tmp_path / "clip.npz", betas, "male", seed=4, n_frames=5)
    out = tmp_path / "out"
    assert main(["export", str(clip), "--out", str(out), "--format", "ply", *option]) == 0
    files = sorted(out.iterdir())
    assert len(files) == 3
    with np.load(clip) as data:
        ref = SkelReference(synthetic_male).forward(data["poses"][4], betas, data["trans"][4])
    np.testing.assert_allclose(_skin_vertices(files[2]), ref.skin_verts[0], atol=1e-5)
    assert main(["export", str(clip), "--out", str(tmp_path / "all"), "--every", "1"]) == 0
    assert len(list((tmp_path / "all").iterdir())) == 5


def test_every_and_fps_exclude_each_other(tmp_path: Path) -> None:
    clip = _clip(tmp_path / "clip.npz", np.zeros(10), None)
    with pytest.raises(SystemExit) as info:
        main(["export", str(clip), "--out", str(tmp_path / "o"), "--every", "2", "--fps", "10"])
    assert info.value.code == 2 and not (tmp_path / "o").exists()


def test_frame_step_and_sizes() -> None:
    assert [frame_step(500.0, f) for f in (30.0, 60.0, 500.0, 1000.0)] == [17, 8, 1, 1]
    assert frame_step(120.0, 30.0) == 4 and frame_step(100.0, 30.0) == 3
    with pytest.raises(ValueError, match="positive"):
        frame_step(30.0, 0.0)
    assert [format_size(n) for n in (0, 999, 4_700, 828_000_000, 1.2e9)] == [
        "0 bytes", "999 bytes", "4.7 kB", "828 MB", "1.2 GB"]  # fmt: skip

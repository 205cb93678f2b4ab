"""``skel2mjcf export``: SKEL's posed skin (with pose correctives) and bones, through MuJoCo,
against an independent loop-based SKEL implementation and the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import skel_by_hand
import trimesh
from random_model import random_model_dict

from skel2mjcf.cli import main
from skel2mjcf.model import model_from_dict, write_model_file
from skel2mjcf.motion import MotionClip, write_skel_motion
from skel2mjcf.reference import SkelReference
from skel2mjcf.skeleton import DOF_RANGES

N_FRAMES = 3


def _obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and (0-based) faces of an OBJ file, exactly as written."""
    lines = path.read_text().splitlines()
    verts = [line.split()[1:4] for line in lines if line.startswith("v ")]
    faces = [
        [f.split("/")[0] for f in line.split()[1:4]] for line in lines if line.startswith("f ")
    ]
    return np.array(verts, dtype=float), np.array(faces, dtype=int) - 1


def _clip(path: Path, betas: np.ndarray, gender: str | None, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], size=(N_FRAMES, 46))
    trans = rng.uniform(-0.5, 0.5, size=(N_FRAMES, 3))
    return write_skel_motion(MotionClip(poses, trans, betas, 30.0, gender), path)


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
    [["missing.npz"], ["{clip}", "--betas", "missing.npy"], ["{clip}", "--model-dir", "nowhere"]],
)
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

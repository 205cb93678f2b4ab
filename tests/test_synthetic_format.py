"""The synthetic stand-in is a model file in exactly the official SKEL format."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse
import skel_by_hand
import trimesh

from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import REQUIRED_KEYS, SPARSE_KEYS, model_from_dict
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES, PARENTS
from skel2mjcf.skel.source import load_model
from skel2mjcf.synthetic import synthetic_model_dict, write_synthetic_files
from skel2mjcf.synthetic.correctives import CORRECTED_JOINTS, feature_columns
from skel2mjcf.synthetic.model_dict import build_model_dict, load_skin_mesh


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("standin")
    return out, write_synthetic_files(out)


@pytest.mark.parametrize("gender", ["male", "female"])
def test_dict_has_every_official_key_and_type(gender):
    raw = synthetic_model_dict(gender)
    assert set(REQUIRED_KEYS) <= set(raw)
    assert raw["version"] == "1.1.1"
    for key in SPARSE_KEYS:
        assert isinstance(raw[key], scipy.sparse.coo_matrix), key
    assert raw["joints_name"] == list(JOINT_NAMES)
    assert raw["pose_params_name"] == list(DOF_NAMES)
    assert raw["skin_template_v"].shape == (6890, 3)
    assert raw["skin_template_f"].shape == (13776, 3)
    assert raw["shapedirs"].shape == (6890, 3, 10)
    assert raw["posedirs"].shape == (6890, 3, 207)
    corrected = np.concatenate([feature_columns(j) for j in CORRECTED_JOINTS])
    others = np.setdiff1d(np.arange(207), corrected)
    assert np.any(raw["posedirs"][:, :, corrected]), "the stand-in has pose correctives"
    assert not np.any(raw["posedirs"][:, :, others]), "only the corrected joints' features"
    assert raw["J_regressor"].shape == raw["J_regressor_osim"].shape == (24, 6890)
    kintree = raw["osim_kintree_table"]
    assert np.array_equal(kintree[1], np.arange(24))
    assert np.array_equal(kintree[0, 1:], PARENTS[1:])
    model = model_from_dict(raw, "synthetic stand-in", gender)
    assert model.num_skel_verts == raw["skel_template_v"].shape[0]


def test_dict_calls_are_independent_copies():
    first = synthetic_model_dict("male")
    first["skin_template_v"][:] = 0.0
    assert np.any(synthetic_model_dict("male")["skin_template_v"])


def test_build_is_deterministic():
    verts, faces = load_skin_mesh("male")
    a, b = build_model_dict("male", verts, faces), build_model_dict("male", verts, faces)
    for key in a:
        va, vb = a[key], b[key]
        if scipy.sparse.issparse(va):
            va, vb = va.toarray(), vb.toarray()
        if isinstance(va, np.ndarray):
            assert np.array_equal(va, vb), key
        else:
            assert va == vb, key


def test_unknown_gender_is_refused():
    with pytest.raises(ValueError, match="gender"):
        synthetic_model_dict("neutral")


def test_written_files_load_back(written):
    out, paths = written
    names = {p.name for p in paths}
    assert {"skel_male.pkl", "skel_female.pkl", "male_skin.obj", "male_bones.obj"} <= names
    for gender in ("male", "female"):
        model = load_model(out / f"skel_{gender}.pkl", gender)
        raw = synthetic_model_dict(gender)
        assert np.array_equal(model.skin_template_v, raw["skin_template_v"])
        assert np.array_equal(model.J_regressor_osim, raw["J_regressor_osim"].toarray())
        bones = trimesh.load(out / f"{gender}_bones.obj", process=False)
        # the OBJ is the T pose at β = 0, as the second implementation computes it
        aligned = skel_by_hand.forward(raw, np.zeros(46), np.zeros(10), np.zeros(3))
        assert np.abs(bones.vertices - aligned["aligned_skeleton"]).max() < 1e-6


@pytest.mark.parametrize("gender", ["male", "female"])
def test_body_models_reads_the_written_file_and_agrees(written, gender):
    """An independent SKEL implementation reading the file poses it like the reference."""
    skel_numpy = pytest.importorskip(
        "body_models.skel.numpy",
        reason="body-models is not installed (pip install skel2mjcf[compare])",
    )
    out, _ = written
    other = skel_numpy.SKEL(model_path=out / f"skel_{gender}.pkl", gender=gender)
    reference = SkelReference(load_model(out / f"skel_{gender}.pkl", gender))
    rng = np.random.default_rng(3)
    rest = np.clip(0.0, DOF_RANGES[:, 0], DOF_RANGES[:, 1])
    poses = 0.5 * rest + 0.5 * rng.uniform(DOF_RANGES[:, 0], DOF_RANGES[:, 1], (3, 46))
    betas = rng.uniform(-1.0, 1.0, (3, 10))
    expected = reference.forward(poses, betas, skeleton_mesh=False)
    body = np.concatenate([poses[:, :23], poses[:, 26:]], axis=1).astype(np.float32)
    head = poses[:, 23:26].astype(np.float32)
    skin = np.asarray(other.forward_vertices(body, head, shape=betas.astype(np.float32)))
    assert np.abs(skin - expected.skin_verts).max() < 6e-7  # README: 3.2e-7 m (float32)

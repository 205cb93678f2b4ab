"""Model files: the restricted unpickler, validation errors and the official-format writer."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
from random_model import random_model_dict

from skel2mjcf.skel.model import (
    MODEL_DIR_ENV,
    ModelFileError,
    model_from_dict,
    safe_load_pickle,
    write_model_file,
)
from skel2mjcf.skel.source import load_model


@pytest.fixture(scope="module")
def raw() -> dict:
    return random_model_dict(seed=3, num_skel_verts=200)


def test_written_file_round_trips_in_official_format(raw: dict, tmp_path: Path) -> None:
    path = write_model_file(raw, tmp_path / "skel_male.pkl")
    with open(path, "rb") as handle:  # the plain unpickler an official loader would use
        plain = pickle.load(handle)
    assert isinstance(plain["skin_weights"], scipy.sparse.coo_matrix)
    assert plain["version"] == "1.1.1"
    model = load_model(path)
    np.testing.assert_array_equal(model.skin_template_v, raw["skin_template_v"])
    np.testing.assert_array_equal(model.skin_weights, raw["skin_weights"].toarray())
    assert model.shapedirs.shape == (6890, 3, 10)
    assert model.parents.tolist()[:4] == [-1, 0, 1, 2]
    assert not model.skin_template_v.flags.writeable
    assert model.source == str(path)


def test_folder_and_environment_variable(raw: dict, tmp_path: Path, monkeypatch) -> None:
    write_model_file(raw, tmp_path / "skel_female.pkl")
    assert load_model(tmp_path, "female").gender == "female"
    monkeypatch.setenv(MODEL_DIR_ENV, str(tmp_path))
    assert load_model(None, "female").source == str(tmp_path / "skel_female.pkl")
    with pytest.raises(
        ModelFileError, match=f"searched: {tmp_path / 'skel_male.pkl'}.*{MODEL_DIR_ENV}"
    ):
        load_model(None, "male")


class _Exploit:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_hostile_pickle_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"version": "1.1.1", "x": _Exploit()}))
    with pytest.raises(ModelFileError, match=r"evil.pkl: not a safe pickle: refusing .*system"):
        safe_load_pickle(path)


def test_not_a_pickle_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "skel_male.pkl"
    path.write_text("hello, I am text")
    with pytest.raises(ModelFileError, match=r"skel_male\.pkl: not a"):
        load_model(path)
    with pytest.raises(ModelFileError, match=r"not found; searched: .*nowhere/skel_male\.pkl"):
        load_model(tmp_path / "nowhere")


def _corrupt(raw: dict, **changes) -> dict:
    bad = dict(raw)
    for key, value in changes.items():
        if value is None:
            del bad[key]
        else:
            bad[key] = value
    return bad


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"version": "1.0.0"}, "version '1.0.0' is not supported; .* '1.1.1'"),
        ({"posedirs": None, "J_regressor": None}, "missing keys posedirs, J_regressor"),
        (
            {"skin_template_v": np.zeros((6889, 3))},
            r"'skin_template_v' has shape \(6889, 3\), expected \(6890, 3\)",
        ),
        ({"shapedirs": np.zeros((6890, 3, 8))}, "8 shape directions, at least 10"),
        ({"per_joint_rot": np.full((24, 3, 3), np.nan)}, "'per_joint_rot' contains NaN"),
        (
            {"skel_weights": scipy.sparse.coo_matrix(np.zeros((10, 24)))},
            "'skel_weights' has 10 rows",
        ),
        ({"skin_template_f": np.full((13776, 3), 7000)}, "indexes vertices outside"),
        ({"skin_template_f": np.zeros((13776, 3)) + 0.5}, "must hold integers"),
        ({"joints_name": ["a"] * 23}, "'joints_name' has 23 names, expected 24"),
        ({"pose_params_name": 7}, "'pose_params_name' is not a list of names"),
    ],
)
def test_malformed_files_get_clear_errors(raw: dict, changes: dict, message: str) -> None:
    with pytest.raises(ModelFileError, match=message):
        model_from_dict(_corrupt(raw, **changes), "bad.pkl", "male")


def test_other_joint_and_dof_names_load_with_a_warning(raw: dict) -> None:
    """The official code ignores these names, so a file that spells them differently loads."""
    from skel2mjcf.skel.model import ModelNamesWarning

    renamed = _corrupt(raw, joints_name=[f"j{i}" for i in range(24)])
    with pytest.warns(ModelNamesWarning, match="'joints_name' differs from SKEL's at 24"):
        model = model_from_dict(renamed, "renamed.pkl", "male")
    assert model.joints_name[3] == "j3"
    np.testing.assert_array_equal(model.parents, model_from_dict(raw, "x", "male").parents)


def test_unknown_gender(raw: dict) -> None:
    with pytest.raises(
        ModelFileError, match="unknown gender 'neutral'; expected one of male, female"
    ):
        load_model(None, "neutral")
    with pytest.raises(ModelFileError, match="unknown gender"):
        model_from_dict(raw, "x", "other")

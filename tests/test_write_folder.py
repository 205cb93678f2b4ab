"""The model folder: layout, loads in MuJoCo and dm_control, atomic, refuses to clobber."""

import json

import mujoco
import numpy as np
import pytest

import skel2mjcf
from skel2mjcf.io import model_folder as write_mod
from skel2mjcf.io.model_folder import ModelFolderExistsError, check_name, write_model_folder
from skel2mjcf.io.outputs import MARKER, is_complete
from skel2mjcf.mjcf import build_from_model


@pytest.fixture(scope="module")
def built(random_model):
    return build_from_model(np.zeros(10), model=random_model, collision="hulls")


@pytest.fixture(scope="module")
def folder(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    return write_model_folder(built, out, "subject", report={"max_joint_error_m": 1e-9})


def test_layout_and_mesh_files(folder):
    names = {p.name for p in folder.iterdir()}
    assert names == {
        "subject.xml", "scene.xml", "assets", "README.md", "NOTICE", "model.json", MARKER
    }  # fmt: skip
    assert is_complete(folder)
    meshes = sorted(p.name for p in (folder / "assets").iterdir())
    assert meshes and all(m.endswith(".obj") for m in meshes)
    xml = (folder / "subject.xml").read_text()
    assert 'meshdir="assets"' in xml
    assert "<mesh" in xml and " vertex=" not in xml.split("<deformable>")[0]
    for m in meshes:
        assert f'file="{m}"' in xml
    assert list(folder.parent.glob(".subject*")) == []  # no temporary folder left


def test_loads_in_mujoco_and_dm_control(folder, built):
    from dm_control import mjcf

    body = mujoco.MjModel.from_xml_path(str(folder / "subject.xml"))
    scene = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    direct = built.compile()
    assert body.nq == scene.nq == direct.nq and body.nu == direct.nu
    # MuJoCo's XML writer keeps 6 significant digits; the writer restores full precision
    for field in (
        "body_mass",
        "body_pos",
        "body_quat",
        "body_inertia",
        "jnt_axis",
        "jnt_range",
        "eq_data",
        "wrap_prm",
        "skin_vert",
        "skin_bonebindpos",
        "key_qpos",
        "geom_size",
    ):
        np.testing.assert_allclose(
            getattr(body, field), getattr(direct, field), rtol=1e-12, atol=1e-14, err_msg=field
        )
    assert scene.ngeom == body.ngeom + 1  # the floor
    assert "stand" in [scene.key(k).name for k in range(scene.nkey)]
    for path in ("subject.xml", "scene.xml"):
        root = mjcf.from_path(str(folder / path))
        physics = mjcf.Physics.from_mjcf_model(root)
        assert physics.model.nq == direct.nq


def test_model_json_and_readme(folder, built):
    meta = json.loads((folder / "model.json").read_text())
    assert meta["name"] == "subject"
    assert meta["betas"] == [0.0] * 10
    assert meta["gender"] == "male"
    assert meta["source"] == built.skel_model.source
    assert meta["density"] == 1000.0
    assert meta["collision"] == "hulls"
    assert meta["report"] == {"max_joint_error_m": 1e-9}
    summary = meta["summary"]
    model = built.compile()
    assert summary["total_mass_kg"] == pytest.approx(float(model.body_subtreemass[0]), rel=1e-6)
    assert summary["height_m"] > 0
    assert len(summary["segment_mass_table"]) == 8
    readme = (folder / "README.md").read_text()
    assert "de Leva" in readme and "scene.xml" in readme and "synthetic" not in readme.lower()


def test_refuses_existing_folder_unless_forced(built, tmp_path):
    first = write_model_folder(built, tmp_path, "s")
    (first / "marker").write_text("old")
    with pytest.raises(ModelFolderExistsError, match="already exists"):
        write_model_folder(built, tmp_path, "s")
    assert (first / "marker").exists()
    again = write_model_folder(built, tmp_path, "s", force=True)
    assert again == first and not (first / "marker").exists()
    assert (first / "s.xml").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


def test_failure_leaves_nothing_behind(built, tmp_path, monkeypatch):
    existing = write_model_folder(built, tmp_path, "keep")
    (existing / "marker").write_text("old")
    monkeypatch.setattr(write_mod, "scene_xml", lambda body, name: "<mujoco><broken")
    with pytest.raises(ValueError):
        write_model_folder(built, tmp_path, "new")
    with pytest.raises(ValueError):
        write_model_folder(built, tmp_path, "keep", force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]
    assert (existing / "marker").read_text() == "old"


@pytest.mark.parametrize("bad", ["", "../x", "a/b", ".hidden", "sp ace"])
def test_bad_names(bad):
    with pytest.raises(ValueError, match="must start with a letter or digit"):
        check_name(bad)


def test_written_file_matches_the_reference_exactly(synthetic_male, tmp_path):
    """The MJCF file itself (not only the in-memory spec) meets every match-report target."""
    from skel2mjcf.checks.match_report import match_report

    built = build_from_model(np.linspace(-1.0, 1.0, 10), model=synthetic_male)
    folder = write_model_folder(built, tmp_path, "exact")
    from_file = mujoco.MjModel.from_xml_path(str(folder / "exact.xml"))
    report = match_report(built, n_poses=20, model=from_file)
    assert report.passed, report.format_table()
    assert report.joint_position_m < 1e-9
    direct = built.compile()
    for field in ("body_pos", "jnt_axis", "eq_data", "skin_vert", "geom_size", "key_qpos"):
        np.testing.assert_allclose(
            getattr(from_file, field), getattr(direct, field), rtol=1e-12, atol=1e-12
        )


def test_write_stores_the_computed_report(random_model, tmp_path):
    from skel2mjcf.checks.match_report import match_report

    built = build_from_model(np.zeros(10), model=random_model, collision=None)
    report = match_report(built, n_poses=2)
    folder = skel2mjcf.write(built, tmp_path, "checked")
    stored = json.loads((folder / "model.json").read_text())["report"]
    assert stored["joint_position_m"] == pytest.approx(report.joint_position_m, abs=1e-18)
    assert "Match" in (folder / "README.md").read_text()


def test_readme_snippet_runs_from_the_model_folder(folder):
    """The README's Python snippet, run as written from the folder it names."""
    import os
    import subprocess
    import sys

    readme = (folder / "README.md").read_text()
    snippet = readme.split("```python\n", 1)[1].split("```", 1)[0]
    assert "From this folder:" in readme
    done = subprocess.run(
        [sys.executable, "-c", snippet + "print(model.nbody)"], cwd=folder,
        capture_output=True, text=True, timeout=120, env=dict(os.environ),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 24


def test_notice_and_version(folder, synthetic_male, tmp_path):
    """model.json names the skel2mjcf version; NOTICE says what the meshes derive from: the
    user's SKEL files (their licence) or the stand-in (Apache-2.0, not SKEL)."""
    import skel2mjcf

    meta = json.loads((folder / "model.json").read_text())
    assert meta["skel2mjcf_version"] == skel2mjcf.__version__
    licensed = (folder / "NOTICE").read_text()
    assert meta["source"] in licensed and "derived" in licensed and "licence" in licensed
    stand_in = write_model_folder(
        build_from_model(np.zeros(10), model=synthetic_male), tmp_path, "s"
    )
    text = (stand_in / "NOTICE").read_text()
    assert "not SKEL" in text and "Apache License 2.0" in text and "derived from" not in text

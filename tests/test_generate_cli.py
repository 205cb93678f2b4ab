"""The generate command: input checks (exit 2, nothing written), single and batch runs."""

import argparse
import json

import mujoco
import numpy as np
import pytest
from random_model import random_model_dict

from skel2mjcf.cli import generate
from skel2mjcf.cli.status import EXIT_BAD_INPUT
from skel2mjcf.skel.model import MODEL_DIR_ENV, write_model_file


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    write_model_file(random_model_dict(), folder / "skel_male.pkl")
    return folder


def _run(*argv):
    parser = argparse.ArgumentParser()
    generate.add_arguments(parser)
    return generate.run(parser.parse_args([str(a) for a in argv]))


@pytest.fixture()
def betas_file(tmp_path):
    path = tmp_path / "subject.npy"
    np.save(path, np.linspace(-1, 1, 10))
    return path


def test_single_model(tmp_path, model_dir, betas_file, capsys):
    out = tmp_path / "out"
    rc = _run(
        "--betas",
        betas_file,
        "--model-dir",
        model_dir,
        "--out",
        out,
        "--no-report",
        "--collision",
        "hulls",
        "--actuators",
        "position",
        "--mass",
        "70",
    )
    assert rc == 0
    folder = out / "subject"
    meta = json.loads((folder / "model.json").read_text())
    np.testing.assert_allclose(meta["betas"], np.linspace(-1, 1, 10))
    assert meta["collision"] == "hulls" and meta["actuators"] == "position"
    assert meta["summary"]["total_mass_kg"] == pytest.approx(70.0, rel=1e-3)
    printed = capsys.readouterr().out
    assert "wrote" in printed and "de Leva" in printed


def test_batch_in_a_pool(tmp_path, model_dir, capsys):
    betas = tmp_path / "many.txt"
    betas.write_text("0 0 0\n0.5 0 0\n-0.5 0 0\n")
    out = tmp_path / "out"
    rc = _run(
        "--betas",
        betas,
        "--model-dir",
        model_dir,
        "--out",
        out,
        "--no-report",
        "--jobs",
        "2",
        "--name",
        "p",
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["p_000", "p_001", "p_002"]
    meta = json.loads((out / "p_001" / "model.json").read_text())
    assert meta["betas"][:3] == [0.5, 0.0, 0.0]
    captured = capsys.readouterr()
    assert captured.out.count("] p_00") == 3
    assert "zero-padding" in captured.err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--density", "-5"], "--density"),
        (["--mass", "0"], "--mass"),
        (["--jobs", "0"], "--jobs"),
        (["--report-poses", "0"], "--report-poses"),
        (["--name", "../evil"], "--name"),
    ],
)
def test_bad_options_exit_2_and_write_nothing(
    tmp_path, model_dir, betas_file, capsys, extra, message
):
    out = tmp_path / "out"
    rc = _run("--betas", betas_file, "--model-dir", model_dir, "--out", out, *extra)
    assert rc == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_files_exit_2(tmp_path, model_dir, capsys, monkeypatch):
    monkeypatch.delenv(MODEL_DIR_ENV, raising=False)
    out = tmp_path / "out"
    assert _run("--out", out) == 2
    assert "--betas" in capsys.readouterr().err
    bad = tmp_path / "bad.txt"
    bad.write_text(" ".join(["1"] * 11))
    assert _run("--betas", bad, "--model-dir", model_dir, "--out", out) == 2
    assert "bad.txt" in capsys.readouterr().err
    ok = tmp_path / "ok.npy"
    np.save(ok, np.zeros(10))
    assert _run("--betas", ok, "--model-dir", tmp_path / "nowhere", "--out", out) == 2
    assert "not found" in capsys.readouterr().err
    assert not out.exists()


def test_existing_folder_needs_force(tmp_path, model_dir, betas_file, capsys):
    out = tmp_path / "out"
    (out / "subject").mkdir(parents=True)
    (out / "subject" / "mine.txt").write_text("keep")
    rc = _run("--betas", betas_file, "--model-dir", model_dir, "--out", out, "--no-report")
    assert rc == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "subject" / "mine.txt").exists()
    rc = _run(
        "--betas", betas_file, "--model-dir", model_dir, "--out", out, "--no-report", "--force"
    )
    assert rc == 0
    assert not (out / "subject" / "mine.txt").exists()
    assert (out / "subject" / "subject.xml").exists()


def test_resume_makes_again_what_other_options_or_inputs_made(
    tmp_path, model_dir, betas_file, capsys
):
    """``--resume`` keeps a finished model made with the same β and options, and makes a
    folder again when the options or the β file's contents changed since, saying so."""
    out = tmp_path / "out"
    args = ["--betas", betas_file, "--model-dir", model_dir, "--out", out, "--no-report"]
    assert _run(*args) == 0
    capsys.readouterr()
    assert _run(*args, "--resume") == 0
    printed = capsys.readouterr().out
    assert "skipped      1" in printed and "made again" not in printed
    assert _run(*args, "--resume", "--actuators", "position") == 0
    printed = capsys.readouterr().out
    assert "1 finished folder(s) made by other code, inputs or options are made again" in printed
    assert json.loads((out / "subject" / "model.json").read_text())["actuators"] == "position"
    np.save(betas_file, np.linspace(-0.5, 0.5, 10))
    assert _run(*args, "--resume", "--actuators", "position") == 0
    assert "made again" in capsys.readouterr().out
    meta = json.loads((out / "subject" / "model.json").read_text())
    np.testing.assert_allclose(meta["betas"], np.linspace(-0.5, 0.5, 10))


def test_synthetic_stand_in_with_report(tmp_path, betas_file, capsys, monkeypatch):
    monkeypatch.delenv(MODEL_DIR_ENV, raising=False)
    out = tmp_path / "out"
    rc = _run("--betas", betas_file, "--out", out, "--report-poses", "5")
    assert rc == 0
    printed = capsys.readouterr().out
    assert "synthetic stand-in" in printed and "not SKEL" in printed
    assert "all targets met: yes" in printed and "-> ok" in printed
    meta = json.loads((out / "subject" / "model.json").read_text())
    assert meta["synthetic_stand_in"] is True
    assert meta["report"]["match"]["passed"] and meta["report"]["physics"]["passed"]
    assert meta["report"]["physics"]["max_drift_m"] < 1e-3
    assert "physics check" in (out / "subject" / "README.md").read_text()


def test_default_names_come_safely_from_any_file_name(tmp_path, model_dir, capsys):
    betas = tmp_path / "my betas (1).npy"
    np.save(betas, np.zeros(10))
    assert _run("--betas", betas, "--model-dir", model_dir, "--out", tmp_path / "o",
                "--no-report") == 0  # fmt: skip
    assert (tmp_path / "o" / "my_betas_1" / "my_betas_1.xml").is_file()
    assert _run("--betas", betas, "--model-dir", model_dir, "--out", tmp_path / "o",
                "--name", "my betas", "--no-report") == 2  # fmt: skip
    assert "--name: name 'my betas' must start" in capsys.readouterr().err


def test_subjects_csv(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(MODEL_DIR_ENV, raising=False)
    table = tmp_path / "subjects.csv"
    table.write_text("name,gender,b0,b1\ns01,female,-1,2\ns02,male,0.5,0\n")
    assert _run("--betas", table, "--out", tmp_path / "o", "--no-report") == 0
    err = capsys.readouterr().err
    assert "2 β values per subject, zero-padding to 10" in err
    s01 = json.loads((tmp_path / "o" / "s01" / "model.json").read_text())
    s02 = json.loads((tmp_path / "o" / "s02" / "model.json").read_text())
    assert s01["gender"] == "female" and s01["betas"] == [-1.0, 2.0] + [0.0] * 8
    assert s02["gender"] == "male" and s02["betas"][0] == 0.5


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name,gender,b0\ns01,other,1\n", "gender 'other' is not one of male, female"),
        ("name,gender,b0\ns 1,male,1\n", "line 2: name 's 1' must start"),
        ("name,gender,b0\ns1,male,x\n", "line 2: β values are not numeric"),
        ("name,gender,b0\ns1,male,1\ns1,male,2\n", "repeated subject names s1"),
        ("name,b0\ns1,1\n", "needs the columns name and gender"),
    ],
)
def test_bad_subjects_csv_exit_2(tmp_path, capsys, text, message):
    table = tmp_path / "subjects.csv"
    table.write_text(text)
    assert _run("--betas", table, "--out", tmp_path / "o") == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_fast_physics_preset(tmp_path, betas_file, capsys, monkeypatch):
    monkeypatch.delenv(MODEL_DIR_ENV, raising=False)
    out = tmp_path / "out"
    rc = _run("--betas", betas_file, "--out", out, "--report-poses", "3", "--physics", "fast")
    assert rc == 0
    printed = capsys.readouterr().out
    assert "physics=fast" in printed and "pose error against SKEL" in printed
    assert "all targets met: yes" in printed
    meta = json.loads((out / "subject" / "model.json").read_text())
    assert meta["options"]["physics"] == "fast"
    assert meta["report"]["match"]["pose_error"]["max_mm"]["head"] > 1.0
    written = mujoco.MjModel.from_xml_path(str(out / "subject" / "subject.xml"))
    assert written.neq == 0 and not np.any(written.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)

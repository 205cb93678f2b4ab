"""Static optimisation on the tests' own muscle model, and ``skel2mjcf activations``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skel2mjcf.cli.main import main
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.motion.clip import MotionClip
from skel2mjcf.motion.skel_pickle import write_skel_motion
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import write_muscle_osim

from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.static_optimization import muscle_moments, static_optimization

FPS = 10.0  # slow enough for the fibres to work near isometric
FRAMES = 6


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    skel = load_model(None, "male")
    betas = np.zeros(10)
    path = write_muscle_osim(SkelReference(skel), betas, tmp_path_factory.mktemp("muscles"))
    built = build_from_model(betas, skel)
    summary = add_muscles(built, path, "legs")
    return path, built, summary


def _walk_like(n: int = FRAMES) -> np.ndarray:
    """SKEL poses (n, 46): the right hip, knee and ankle moving together."""
    s = np.linspace(0.0, 1.0, n)
    poses = np.zeros((n, len(DOF_NAMES)))
    poses[:, DOF_NAMES.index("hip_flexion_r")] = 0.5 * np.sin(2 * s)
    poses[:, DOF_NAMES.index("knee_angle_r")] = 0.2 + 0.6 * s
    poses[:, DOF_NAMES.index("ankle_angle_r")] = -0.2 + 0.3 * s
    return poses


@pytest.fixture(scope="module")
def moments(case):
    _, built, summary = case
    return muscle_moments(built.compile(), built.mapping, _walk_like(), 1 / FPS, summary.crossed)


def test_muscle_torques_pull_the_joints_their_way(moments):
    """Per unit activation the hip flexor flexes the hip, the hamstring flexes the knee
    (SKEL's knee flexes positively) and the calf muscle plantarflexes the ankle."""

    def arm(muscle, dof):
        return moments.active[:, moments.dofs.index(dof), moments.muscles.index(muscle)]

    assert np.all(arm("hipflex_r", "hip_flexion_r") > 1.0)
    assert np.all(arm("ham_r", "knee_angle_r") > 1.0)
    assert np.all(arm("calf_r", "ankle_angle_r") < -1.0)


def test_static_optimization_reproduces_torques_the_muscles_can_make(moments):
    known = np.random.default_rng(0).uniform(0.1, 0.7, (FRAMES, len(moments.muscles)))
    torques = moments.torques(known)
    solved = static_optimization(moments, torques)
    assert np.all((solved.activations >= 0.0) & (solved.activations <= 1.0))
    made = moments.torques(solved.activations)
    assert np.max(np.abs(made - torques)) < 0.05  # N·m, of torques up to tens of N·m
    assert np.max(np.abs(torques)) > 10.0
    np.testing.assert_allclose(made + solved.reserves, torques, atol=1e-9)
    # the least effort: no more than the activations that made the torques
    assert np.all((solved.activations**2).sum(axis=1) <= (known**2).sum(axis=1) + 1e-9)


def test_reserves_take_what_the_muscles_cannot(moments):
    knee = moments.dofs.index("knee_angle_r")
    torques = moments.torques(np.ones((FRAMES, len(moments.muscles))))
    torques[:, knee] += 5000.0  # N·m, far beyond the fixture's knee muscles
    solved = static_optimization(moments, torques)
    assert np.all(solved.reserves[:, knee] > 4000.0)
    assert np.all(solved.activations <= 1.0)


def _track_run(folder, built, summary, torques: np.ndarray | None):
    """A minimal ``skel2mjcf track`` run folder of the fixture body's motion, with the
    motors of the muscles' DOFs giving ``torques`` (T, D) and one reserve motor (idle)."""
    folder.mkdir()
    poses = _walk_like()
    clip = MotionClip(poses, np.zeros((FRAMES, 3)), np.zeros(10), FPS, "male", "test motion")
    motors = None  # a run written before the motor torques were recorded
    if torques is not None:
        motors = {"motor_names": np.array(["elbow_flexion_r", *summary.crossed]),
                  "motor_torques": np.column_stack([np.zeros(FRAMES), torques])}  # fmt: skip
    write_skel_motion(clip, folder / "simulated.npz", motors)
    (folder / "report.json").write_text(json.dumps({"betas": [0.0] * 10, "gender": "male"}))
    grf = np.column_stack([np.arange(FRAMES) / FPS, np.zeros((FRAMES, 6))])
    np.savetxt(
        folder / "grf.csv",
        grf,
        delimiter=",",
        comments="",
        header="time_s,right_x_bw,right_y_bw,right_z_bw,left_x_bw,left_y_bw,left_z_bw",
    )


def test_activations_command_writes_the_activations(case, moments, tmp_path, capsys):
    path, built, summary = case
    torques = moments.torques(np.full((FRAMES, len(moments.muscles)), 0.3))
    run = tmp_path / "run"
    _track_run(run, built, summary, torques)
    assert main(["activations", str(run), "--muscles", str(path)]) == 0
    out = run / "activations"
    with (out / "activations.csv").open() as handle:
        header = handle.readline().strip().split(",")
    table = np.loadtxt(out / "activations.csv", delimiter=",", skiprows=1)
    assert header == ["time_s", *moments.muscles]
    np.testing.assert_allclose(table[:, 0], np.arange(FRAMES) / FPS, atol=1e-9)
    made = moments.torques(table[:, 1:])
    assert np.max(np.abs(made - torques)) < 0.1  # N·m (the CSV's 6 digits)
    summary_json = json.loads((out / "summary.json").read_text())
    assert summary_json["reserve_rms_nm"] < 0.1
    assert "reserve torque RMS" in capsys.readouterr().out
    # a run written without the motor torques: one line, status 2, nothing written
    run = tmp_path / "older_run"
    _track_run(run, built, summary, None)
    elsewhere = tmp_path / "elsewhere"
    assert main(["activations", str(run), "--muscles", str(path), "--out", str(elsewhere)]) == 2
    assert "no motor torques" in capsys.readouterr().err
    assert not elsewhere.exists()

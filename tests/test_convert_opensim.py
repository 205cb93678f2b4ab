"""Converting OpenSim motions through the OpenSim model's own kinematics (needs opensim)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skel2mjcf.cli.main import main
from skel2mjcf.convert.pipeline import ConversionOptions, convert_motion, load_clip_for_tracking
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from osim_fixture import TRANSLATIONS, opensim_coordinates, write_skel_legs_osim

#: The SKEL DOFs the fixture model has (pelvis, hips, knees, ankles).
FITTED = [0, 1, 2, 3, 4, 5, 6, 7, 10, 11, 12, 13, 14]
FPS = 50.0


def _walk(n: int = 60, fps: float = FPS) -> tuple[np.ndarray, np.ndarray]:
    """A smooth, walking-like SKEL motion inside SKEL's ranges (rad, m), ``n`` frames at
    ``fps`` Hz."""
    t = np.arange(n) / fps
    phase = 2 * np.pi * 1.0 * t
    poses = np.zeros((n, 46))
    poses[:, 0] = 0.05 * np.sin(phase)
    poses[:, 1] = 0.04 * np.cos(phase)
    poses[:, 2] = 0.3 + 0.1 * np.sin(phase)  # heading off the axes
    poses[:, 3], poses[:, 10] = 0.4 * np.sin(phase), -0.4 * np.sin(phase)
    poses[:, 4], poses[:, 11] = 0.05 + 0.03 * np.sin(phase), 0.05 - 0.03 * np.sin(phase)
    poses[:, 5], poses[:, 12] = 0.1 * np.cos(phase), -0.1 * np.cos(phase)
    poses[:, 6] = 0.6 + 0.5 * np.sin(phase + 1.0)
    poses[:, 13] = 0.6 - 0.5 * np.sin(phase + 1.0)
    poses[:, 7], poses[:, 14] = 0.2 * np.sin(phase - 0.5), -0.2 * np.sin(phase - 0.5)
    trans = np.stack([0.2 * t, 0.02 * np.sin(2 * phase), 1.1 * t], axis=1)
    return poses, trans


def _write_mot(path, columns: dict[str, np.ndarray], times: np.ndarray, header: str) -> None:
    rows = np.column_stack([times] + list(columns.values()))
    body = "\n".join("\t".join(f"{v:.10f}" for v in row) for row in rows)
    path.write_text(f"{header}endheader\ntime\t" + "\t".join(columns) + f"\n{body}\n")


@pytest.fixture(scope="module")
def reference() -> SkelReference:
    return SkelReference(load_model(None, "male"))


@pytest.fixture(scope="module")
def legs(tmp_path_factory, reference):
    folder = tmp_path_factory.mktemp("osim")
    return write_skel_legs_osim(reference, np.zeros(10), folder / "legs.osim")


def _degrees(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: (v if k in TRANSLATIONS else np.degrees(v)) for k, v in columns.items()}


def test_round_trip_skel_to_opensim_file_to_skel(tmp_path, reference, legs) -> None:
    """SKEL clip → OpenSim coordinates of an OpenSim-convention model (negative knee
    flexion, other axis orders, ground facing +X, degrees) → convert → the same angles
    within 0.2 deg and the same trans within 1 mm."""
    poses, trans = _walk()
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    assert np.all(columns["knee_angle_r"] <= 0)  # flexion is negative in the file
    columns["marker_x"] = np.zeros(len(poses))  # a non-coordinate column is ignored
    mot = tmp_path / "walk.mot"
    times = 1.5 + np.arange(len(poses)) / FPS
    _write_mot(mot, columns, times, f"walk\nnRows={len(poses)}\ninDegrees=yes\n")
    clip, report = convert_motion(
        mot, ConversionOptions(osim=str(legs), lowpass_hz=0.0, floor="keep")
    )
    assert clip.fps == pytest.approx(FPS)
    assert report["start_time_s"] == pytest.approx(1.5)
    assert report["ignored_columns"] == ["marker_x"]
    error = np.degrees(np.abs(clip.poses[:, FITTED] - poses[:, FITTED]))
    assert error.max() < 0.2, {
        DOF_NAMES[k]: e for k, e in zip(FITTED, error.max(0), strict=True) if e > 0.2
    }
    assert np.abs(clip.trans - trans).max() < 1e-3
    assert report["segment_errors"]["tibia_r"]["orientation_deg_max"] < 0.2
    assert report["scale_to_skel"] == pytest.approx(1.0, abs=1e-9)


def test_clipped_knee_is_smooth_and_inside_its_range(tmp_path, reference, legs) -> None:
    """A file whose knee hyperextends (to -0.5 rad) is clipped at SKEL's limit. The fitted
    clip is filtered once more and put back inside the ranges, so the kink where the knee
    meets its limit is rounded off: 81 rad/s² peak at 200 Hz, 314 unfiltered."""
    fps, n = 200.0, 200
    poses, trans = _walk(n, fps)
    poses[:, 6] = 0.5 * np.sin(2 * np.pi * np.arange(n) / fps)
    mot = tmp_path / "hyper.mot"
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    _write_mot(mot, columns, np.arange(n) / fps, "inDegrees=yes\n")
    clip, report = convert_motion(mot, ConversionOptions(osim=str(legs)))
    assert report["clipped_dofs_frames"]["knee_angle_r"] > 50
    assert np.all(clip.poses[:, 3:] >= DOF_RANGES[3:, 0])
    assert np.all(clip.poses[:, 3:] <= DOF_RANGES[3:, 1])
    assert report["peak_hinge_acceleration_rad_s2"] < 150.0


def test_simm_file_without_indegrees_is_read_as_degrees(tmp_path, reference, legs) -> None:
    poses, trans = _walk(30)
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    columns["ground_force_vy"] = np.ones(len(poses))
    mot = tmp_path / "simm.mot"
    header = f"name simm.mot\ndatacolumns {len(columns) + 1}\ndatarows {len(poses)}\n"
    _write_mot(mot, columns, np.arange(len(poses)) / FPS, header)
    clip, report = convert_motion(mot, ConversionOptions(osim=str(legs), lowpass_hz=0.0))
    assert any("no inDegrees" in note for note in report["notes"])
    knee = DOF_NAMES.index("knee_angle_r")
    assert np.degrees(np.abs(clip.poses[:, knee] - poses[:, knee]).max()) < 0.2
    radians = convert_motion(mot, ConversionOptions(osim=str(legs), in_degrees=False))[1]
    assert any("radians (option)" in note for note in radians["notes"])


def test_convert_command_writes_clip_and_report(tmp_path, reference, legs, capsys) -> None:
    poses, trans = _walk(40)
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    mot = tmp_path / "walk.mot"
    _write_mot(mot, columns, np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    out = tmp_path / "clip.npz"
    status = main(["convert", str(mot), "--osim", str(legs), "--fit-betas", "--out", str(out)])
    assert status == 0
    printed = capsys.readouterr().out
    assert "fit error per bone" in printed
    data = np.load(out)
    assert data["poses"].shape == (40, 46) and data["trans"].shape == (40, 3)
    assert float(data["mass"]) == pytest.approx(35.0)  # 7 bodies of 5 kg
    clip, mass = load_clip_for_tracking(out, ConversionOptions())  # what track builds
    assert mass == pytest.approx(35.0) and np.allclose(clip.betas, data["betas"])
    report = json.loads(out.with_suffix(".report.json").read_text())
    # The fixture is the stand-in's own legs: fitted β reproduce its lengths.
    for length in report["fitted_lengths"].values():
        assert abs(length["error_pct"]) < 1.0
    assert report["floor_penetration_m"] < 0.01


def test_convert_console_says_what_it_applied(tmp_path, reference, legs, capsys) -> None:
    """--fit-betas --stature --treadmill-speed: the console gives the belt speed it added
    (no treadmill verdict, no suggested speed), the fitted β (2 decimals), the stature
    fitted to the measured one and the .osim's mass."""
    poses, trans = _walk(40)
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    mot = tmp_path / "walk.mot"
    _write_mot(mot, columns, np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    out = tmp_path / "clip.npz"
    status = main(["convert", str(mot), "--osim", str(legs), "--fit-betas", "--stature", "1.75",
                   "--treadmill-speed", "0.4", "--out", str(out)])  # fmt: skip
    assert status == 0
    printed = capsys.readouterr().out
    report = json.loads(out.with_suffix(".report.json").read_text())
    assert report["treadmill"]["belt_speed_m_s"] == 0.4 and report["betas_from"] == "fitted"
    assert "treadmill: belt 0.40 m/s added (--treadmill-speed)" in printed
    assert "treadmill: likely" not in printed and "try --treadmill-speed" not in printed
    betas = " ".join(f"{b:+.2f}" for b in report["betas"])
    assert f"β [{betas}], fitted to the .osim's segment lengths (--fit-betas)" in printed
    assert f"stature {report['stature_m']:.3f} m, fitted to --stature 1.750 m" in printed
    assert "mass 35.0 kg (the .osim's)" in printed


def test_bsm_pelvis_translation_is_the_opensim_pelvis_origin(tmp_path, reference, legs) -> None:
    """A BSM file written by skel2mjcf, posed by OpenSim on a BSM-convention model (the
    fixture: SKEL's own axes and joint centres), puts every joint where SKEL does: so
    ``pelvis_t*`` is the pelvis origin in BSM ground and ``trans = M_0·pelvis_t - J_0``."""
    from skel2mjcf.convert.frames import to_skel
    from skel2mjcf.convert.opensim_model import OpenSimModel
    from skel2mjcf.motion import MotionClip, read_mot, write_mot
    from skel2mjcf.motion.opensim_table import read_table
    from skel2mjcf.skel.skeleton import JOINT_NAMES

    poses, trans = _walk(20)
    clip = MotionClip(poses, trans + [0.3, 0.9, -0.2], np.zeros(10), FPS, "male")
    path = write_mot(clip, tmp_path / "bsm.mot", in_degrees=False)
    table = read_table(path)
    values = {name: np.array(table.column(name)) for name in table.columns}
    for knee in ("knee_angle_r", "knee_angle_l"):
        values[knee] = -values[knee]  # the fixture's knees flex negatively
    model = OpenSimModel(legs)
    bodies = ("pelvis", "femur_r", "tibia_r", "talus_r", "femur_l", "tibia_l", "talus_l")
    posed = model.body_poses(bodies, {n: v for n, v in values.items() if n in model.coordinates})
    joints = reference.forward(clip.poses, clip.betas, clip.trans, skin=False,
                               skeleton_mesh=False).joints  # fmt: skip
    expected = joints[:, [JOINT_NAMES.index(b) for b in bodies]]
    assert np.abs(to_skel(posed.centres) - expected).max() < 1e-6
    assert read_mot(path).allclose(clip, atol=1e-8)


@pytest.mark.parametrize("cutoff", [6.0, 0.0])
def test_a_heading_wrapping_through_pi_turns_on(tmp_path, reference, legs, cutoff) -> None:
    """A walk turning from 20° to 220°: the file's pelvis rotation jumps from +180° to
    -180° halfway. Unwrapped before the filter (a 360° jump filtered as it is spins the
    body) and in the fit's warm start (interpolated across the jump, frames would start
    half a turn away), the clip turns on through 180°: the same angles within 0.3° (the
    heading continuous, past 180°), the same trans within 1 mm and the same peak root
    acceleration."""
    from activity_fixtures import turning_walk

    poses, trans = turning_walk(FPS)
    columns = opensim_coordinates(reference, np.zeros(10), poses, trans)
    heading = columns["pelvis_rotation"]
    columns["pelvis_rotation"] = (heading + np.pi) % (2 * np.pi) - np.pi  # as IK writes it
    assert np.abs(np.diff(columns["pelvis_rotation"])).max() > np.pi
    mot = tmp_path / "turn.mot"
    _write_mot(mot, _degrees(columns), np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    options = ConversionOptions(osim=str(legs), lowpass_hz=cutoff, floor="keep")
    clip, report = convert_motion(mot, options)
    error = np.degrees(np.abs(clip.poses[:, FITTED] - poses[:, FITTED]))
    assert error.max() < 0.3, {
        DOF_NAMES[k]: e for k, e in zip(FITTED, error.max(0), strict=True) if e > 0.3
    }
    assert np.abs(clip.trans - trans).max() < 1e-3
    truth = np.gradient(np.gradient(trans, axis=0), axis=0) * FPS**2
    peak = np.linalg.norm(truth, axis=1).max()
    assert report["peak_root_acceleration_m_s2"] == pytest.approx(peak, rel=0.05)


def test_missing_coordinates_are_reported_and_strict_refuses(
    tmp_path, reference, legs, capsys
) -> None:
    """A file without knee_angle_r converts with that knee at the model's default (0, a
    straight knee), and says so: ``missing_coordinates`` in the report, a console line and a
    note. With --strict it is refused with status 2, nothing written."""
    poses, trans = _walk(40)
    columns = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    del columns["knee_angle_r"]
    mot = tmp_path / "walk.mot"
    _write_mot(mot, columns, np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    out = tmp_path / "clip.npz"
    argv = ["convert", str(mot), "--osim", str(legs), "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    report = json.loads(out.with_suffix(".report.json").read_text())
    assert report["missing_coordinates"] == ["knee_angle_r"]
    assert "knee_angle_r" not in report["mapped_coordinates"] + report["unmapped_coordinates"]
    assert "missing coordinates (held at the model's defaults): knee_angle_r" in printed
    assert any("lacks 1 of the model's coordinates" in note for note in report["notes"])
    knee = np.load(out)["poses"][:, DOF_NAMES.index("knee_angle_r")]
    assert np.abs(knee).max() < np.deg2rad(1.0)
    out.unlink()
    assert main([*argv, "--strict"]) == 2
    error = capsys.readouterr().err
    assert "--strict" in error and "knee_angle_r" in error
    assert not out.exists()
    complete = _degrees(opensim_coordinates(reference, np.zeros(10), poses, trans))
    _write_mot(mot, complete, np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    assert main([*argv, "--strict"]) == 0
    assert json.loads(out.with_suffix(".report.json").read_text())["missing_coordinates"] == []


def test_coupled_coordinates_are_computed_not_unmapped(tmp_path, reference, legs) -> None:
    """A model whose patella coordinate ``knee_angle_r_beta`` a CoordinateCouplerConstraint
    ties to the knee (Rajagopal, Lai-Arnold), with a file that leaves it out (as
    AddBiomechanics does): the coordinate is computed from the coupler, exactly where
    OpenSim's own assembly puts it, and reported as coupled, neither missing nor unmapped.
    A file that gives it has it taken as given; a coupler that is not enforced computes
    nothing (the coordinate is then missing)."""
    from coupled_osim import DEPENDENT, INDEPENDENT, add_coupled_patella, assembled

    from skel2mjcf.convert.opensim_model import OpenSimModel

    model_path = add_coupled_patella(legs, tmp_path / "patella.osim")
    poses, trans = _walk(30)
    columns = opensim_coordinates(reference, np.zeros(10), poses, trans)
    model = OpenSimModel(model_path)
    knee = columns[INDEPENDENT]
    posed = model.body_poses(("patella_r",), columns)
    truth = model.body_poses(("patella_r",), {**columns, DEPENDENT: assembled(model_path, knee)})
    assert np.abs(posed.rotations - truth.rotations).max() < 1e-9
    still = model.body_poses(("patella_r",), {**columns, DEPENDENT: np.zeros(len(knee))})
    assert np.abs(still.rotations - truth.rotations).max() > 0.1  # the coupler matters

    mot = tmp_path / "walk.mot"
    _write_mot(mot, _degrees(columns), np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    report = convert_motion(mot, ConversionOptions(osim=str(model_path)))[1]
    assert report["coupled_coordinates"] == {
        DEPENDENT: {"independent": [INDEPENDENT], "computed": True}
    }
    assert report["missing_coordinates"] == []
    assert DEPENDENT not in report["unmapped_coordinates"]
    given = {**columns, DEPENDENT: assembled(model_path, knee)}
    _write_mot(mot, _degrees(given), np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    report = convert_motion(mot, ConversionOptions(osim=str(model_path)))[1]
    assert not report["coupled_coordinates"][DEPENDENT]["computed"]
    assert DEPENDENT not in report["unmapped_coordinates"] + report["missing_coordinates"]
    loose = add_coupled_patella(legs, tmp_path / "loose.osim", enforced=False)
    _write_mot(mot, _degrees(columns), np.arange(len(poses)) / FPS, "inDegrees=yes\n")
    report = convert_motion(mot, ConversionOptions(osim=str(loose)))[1]
    assert report["coupled_coordinates"] == {} and report["missing_coordinates"] == [DEPENDENT]

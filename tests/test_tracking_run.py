"""Tracking runs end to end: standing, a slice of the bundled walk, the command line.

The walk tests track the bundled clip's first second only (the full 4.4 s clip is the
``skel2mjcf track --demo`` run whose numbers the README quotes).
"""

from __future__ import annotations

import functools
import json

import mujoco
import numpy as np
import pytest
from tracking_fixtures import WALK, standing_clip, walk, walk_body

from skel2mjcf.cli.main import main
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.tracking import track, tracking_report

SLICE = 1.0  # s of the walk tracked in tests
TOP_LEVEL = ("mean_joint_error_mm", "fell", "seconds_tracked", "residual_force_mean_pct_bw")


@functools.cache
def _walk_run(residual: bool):
    return track(walk(), walk_body(), residual=residual, duration=SLICE)


@functools.cache
def _walk_report(residual: bool) -> dict:
    return tracking_report(_walk_run(residual))


def test_stands_still_without_residual() -> None:
    report = tracking_report(track(standing_clip(1.0), walk_body(), residual=False))
    assert not report["fell"] and report["seconds_tracked"] == pytest.approx(1.0)
    assert report["mean_joint_error_mm"] < 6.0  # the soft contacts sink ~1-3 mm
    assert report["unmet_root_force_pct_bw"]["max"] < 5.0
    assert max(report["foot_skating_total_mm"].values()) < 5.0
    per_stance = report["foot_skating_per_stance_mm"]  # one stance per foot, the whole run
    assert per_stance["stances"] == 2
    assert per_stance["max"] == pytest.approx(max(report["foot_skating_total_mm"].values()))


def test_walk_with_residual_tracks_closely() -> None:
    report = _walk_report(True)
    assert not report["fell"] and report["seconds_tracked"] == pytest.approx(SLICE)
    assert report["mean_joint_error_mm"] < 15.0
    assert 0.0 < report["residual_force_mean_pct_bw"] < 100.0
    assert report["residual_force_max_pct_bw"] >= report["residual_force_mean_pct_bw"]
    series = report["per_frame"]
    assert len(series["time_s"]) == len(series["joint_error_mm"]) == 121  # 120 fps, 1 s


def test_reported_joint_error_is_the_simulated_bodies_distance_to_the_reference() -> None:
    """The report's mean joint error, recomputed from the recorded ``qpos`` with MuJoCo's own
    kinematics (not the tracker's recorded body positions)."""
    result = _walk_run(True)
    model = walk_body().compile()
    data = mujoco.MjData(model)
    ids = [model.body(name).id for name in JOINT_NAMES]
    errors = []
    for qpos, reference in zip(result.qpos, result.reference.body_pos, strict=False):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        errors.append(np.linalg.norm(data.xpos[ids] - reference, axis=1).mean())
    expected = 1000.0 * np.mean(errors)
    assert _walk_report(True)["mean_joint_error_mm"] == pytest.approx(expected, abs=1e-3)


def test_walk_without_residual_keeps_its_feet() -> None:
    """The walk's first second without any residual: no fall (the whole-body balance of the
    controller; the full clip falls at 2.5 s), joints within a few cm on average (measured:
    30 mm; 59 mm while contacts not yet touching were held still; the contact-free residual
    plan of before fell at 1.04 s)."""
    report = _walk_report(False)
    assert report["residual_force_mean_pct_bw"] == 0.0  # nothing applied
    # what the contacts cannot supply of the reference's root wrench: measured 164 % of body
    # weight on average (the clip's accelerations ask for more than feet on a floor give)
    assert report["unmet_root_force_pct_bw"]["mean"] == pytest.approx(164.1, rel=0.2)
    assert not report["fell"] and report["seconds_tracked"] == pytest.approx(SLICE)
    assert report["mean_joint_error_mm"] < 45.0


def test_command_line_writes_the_report(tmp_path) -> None:
    status = main(["track", str(WALK), "--residual", "--duration", "0.2", "--out", str(tmp_path)])
    assert status == 0
    report = json.loads((tmp_path / "synthetic_walk" / "residual" / "report.json").read_text())
    for key in TOP_LEVEL:
        assert key in report
    assert report["seconds_tracked"] == pytest.approx(0.2)
    assert np.isfinite(report["mean_joint_error_mm"])
    assert report["betas"] == [0.0] * 10 and report["gender"] == "male"


def test_resume_runs_again_what_another_span_made(tmp_path, capsys) -> None:
    """``track --resume`` keeps a finished run of the same clip and options, and runs one
    made with another ``--duration`` again (saying so) instead of reporting the old span."""
    run = ["track", str(WALK), "--residual", "--out", str(tmp_path)]
    assert main([*run, "--duration", "0.1"]) == 0
    capsys.readouterr()
    assert main([*run, "--duration", "0.1", "--resume"]) == 0
    assert "skipped      1" in capsys.readouterr().out
    assert main([*run, "--duration", "0.2", "--resume"]) == 0
    assert "1 finished folder(s) made by other code" in capsys.readouterr().out
    report = json.loads((tmp_path / "synthetic_walk" / "residual" / "report.json").read_text())
    assert report["seconds_tracked"] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["no_such_clip.npz"], "no such motion file"),
        ([str(WALK), "--jobs", "0"], "--jobs"),
        ([str(WALK), "--duration", "-1"], "--duration"),
        ([], "at least one CLIP"),
        ([str(WALK), "--threads", "0"], "threads"),
    ],
)
def test_command_line_rejects_bad_input(argv, message, tmp_path, capsys) -> None:
    assert main(["track", *argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_plot_of_reports(tmp_path) -> None:
    pytest.importorskip(
        "matplotlib", reason="matplotlib is not installed (pip install skel2mjcf[plot])"
    )
    from skel2mjcf.viz.tracking_plot import plot_reports

    path = plot_reports({"residual": _walk_report(True), "no residual": _walk_report(False)},
                        tmp_path / "errors.png")  # fmt: skip
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_video_frames(tmp_path) -> None:
    """Three frames of a run, as mp4 or PNG frames; skips without an OpenGL backend."""
    from skel2mjcf.tracking.tracker import scene_model
    from skel2mjcf.viz.render import RenderUnavailable
    from skel2mjcf.viz.video import write_video

    model, _ = scene_model(walk_body())
    qpos = walk_body().mapping.qpos_from_skel(walk().poses[:3], walk().trans[:3])
    try:
        written = write_video(model, qpos, 30.0, tmp_path / "run.mp4")
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    if written.is_dir():
        frames = sorted(written.glob("frame_*.png"))
        assert len(frames) == 3 and frames[0].read_bytes()[:4] == b"\x89PNG"
    else:
        assert written.suffix == ".mp4" and written.stat().st_size > 1000

"""The tracking video: lit so that the body stands out (needs an OpenGL backend), and drawn
after the run's results are in place, in its own process, so that a failing or crashing
renderer costs the video only: the run is done once, its report says what went wrong."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from tracking_fixtures import WALK, walk, walk_body

from skel2mjcf.cli import track as command
from skel2mjcf.cli.main import main
from skel2mjcf.io.outputs import MARKER, is_complete
from skel2mjcf.motion import read_motion
from skel2mjcf.tracking import tracker
from skel2mjcf.tracking.tracker import scene_model
from skel2mjcf.viz import tracking_plot as plot
from skel2mjcf.viz.render import BACKGROUND_GREY, RenderUnavailable, check_gl_backend
from skel2mjcf.viz.video import HEIGHT, WIDTH, render_frames


def test_frames_are_bright_and_the_body_stands_out() -> None:
    model, _ = scene_model(walk_body())
    qpos = walk_body().mapping.qpos_from_skel(walk().poses[20:21], walk().trans[20:21])
    try:
        frame = render_frames(model, qpos)[0]
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    assert frame.shape == (HEIGHT, WIDTH, 3)
    grey = frame.mean(axis=2)
    sky = grey[: HEIGHT // 5]  # above the body's head
    assert np.median(sky) == pytest.approx(255 * BACKGROUND_GREY, abs=2)
    floor = np.median(grey[-HEIGHT // 10 :])
    body = np.percentile(grey[HEIGHT // 5 :], 99)  # the lit skin, the brightest part
    assert grey.mean() > 100  # 17.6 with the default headlight and dark background
    assert body - floor > 80  # the lit body against the floor


def _crash(*_args) -> None:
    """A scene factory whose process dies as a GL driver's segfault would end it."""
    os.kill(os.getpid(), signal.SIGSEGV)


@pytest.fixture
def counted_tracking(monkeypatch) -> list[int]:
    """Count the tracking runs; the OpenGL check passes (these tests draw no pixels)."""
    calls: list[int] = []
    original = tracker.track

    def track(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(tracker, "track", track)
    monkeypatch.setattr(command, "check_gl_backend", lambda: "egl")
    return calls


def _run_folder(tmp_path: Path) -> Path:
    return tmp_path / "synthetic_walk" / "residual"


def _track(tmp_path: Path, *extra: str) -> tuple[int, Path]:
    """Track 0.2 s of the walk with residual (up to 2 retries): (status, the run's folder)."""
    argv = ["track", str(WALK), "--residual", "--duration", "0.2", "--retries", "2", *extra]
    return main([*argv, "--out", str(tmp_path)]), _run_folder(tmp_path)


def _assert_results_complete(folder: Path) -> dict:
    """The run's folder is complete, with its results; returns its report."""
    assert is_complete(folder)
    assert read_motion(folder / "simulated.npz").poses.shape[1] == 46
    assert (folder / "grf.csv").read_text().count("\n") > 10
    return json.loads((folder / "report.json").read_text())


def test_failing_pictures_keep_the_results(tmp_path, monkeypatch, capsys, counted_tracking):
    results_in_place = []

    def fail(*_args):
        results_in_place.append(is_complete(_run_folder(tmp_path)))
        raise RuntimeError("the renderer\nexploded")

    monkeypatch.setattr(command, "write_video_in_child", fail)
    monkeypatch.setattr(plot, "plot_reports", fail)
    status, folder = _track(tmp_path, "--video", "--plot")
    assert results_in_place == [True, True]  # the results were final before each picture
    assert status == 0 and counted_tracking == [1]  # done, not retried
    report = _assert_results_complete(folder)
    assert report["video_error"] == report["plot_error"] == "RuntimeError: the renderer exploded"
    assert "video" not in report and "plot" not in report
    assert not (folder / "tracking.mp4").exists() and not (folder / "errors.png").exists()
    captured = capsys.readouterr()
    head, error = "skel2mjcf track: synthetic_walk [residual]: no", report["video_error"]
    assert captured.err.splitlines() == [f"{head} {kind}: {error}" for kind in ("plot", "video")]
    assert "no plot (see stderr); no video (see stderr)" in captured.out


def test_a_renderer_that_dies_is_an_error_not_a_lost_run(tmp_path, monkeypatch, capsys,
                                                          counted_tracking):  # fmt: skip
    monkeypatch.setattr(command, "_video_scene", _crash)
    status, folder = _track(tmp_path, "--video")
    assert status == 0 and counted_tracking == [1]
    report = _assert_results_complete(folder)
    assert report["video_error"] == "VideoFailed: the renderer's process died (killed by SIGSEGV)"
    assert {p.name for p in folder.iterdir()} == {MARKER, "grf.csv", "report.json", "simulated.npz"}
    assert capsys.readouterr().err.count("\n") == 1


def test_the_video_of_a_run(tmp_path) -> None:
    """The video is drawn in its own process, after the results (needs OpenGL)."""
    try:
        check_gl_backend()
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    status, folder = _track(tmp_path, "--video")
    assert status == 0
    report = _assert_results_complete(folder)
    assert "video_error" not in report
    video = Path(report["video"])
    assert video.parent == folder and video.exists()

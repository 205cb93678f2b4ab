"""``--executor ray`` on a local Ray instance: the same outputs as ``--executor local``.

One Ray instance (``ray.init(num_cpus=2)``) serves the whole module: starting Ray takes
seconds on two cores. The commands find it running and use it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from skel2mjcf.cli.main import main
from skel2mjcf.io.bundled import demo_walk_path

ray = pytest.importorskip("ray", reason="ray is not installed (pip install skel2mjcf[cluster])")

TIMING_KEYS = ("wall_time_s", "wall_time_per_motion_second")


@pytest.fixture(scope="module", autouse=True)
def ray_instance():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_generation_is_byte_identical_to_local(tmp_path, capsys) -> None:
    np.save(tmp_path / "b3.npy", np.linspace(-1.0, 1.0, 30).reshape(3, 10))
    args = ["--betas", str(tmp_path / "b3.npy"), "--no-report", "--jobs", "2"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    local, remote = _files(tmp_path / "local"), _files(tmp_path / "ray")
    assert sorted(local) == sorted(remote) and len(local) > 3 * 10
    assert local == remote
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray", "--resume"]) == 0
    assert "skipped      3" in capsys.readouterr().out


def _reports(folder: Path) -> dict[str, dict]:
    reports = {}
    for path in sorted(folder.rglob("report.json")):
        report = json.loads(path.read_text())
        for key in TIMING_KEYS:
            report.pop(key)
        reports[str(path.relative_to(folder))] = report
    return reports


def test_tracking_matches_local_and_a_failing_clip_is_retried_then_reported(
    tmp_path, capsys
) -> None:
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in ("walk", "walk_copy"):
        (clips / f"{name}.npz").write_bytes(demo_walk_path().read_bytes())
    args = ["track", str(clips), "--residual", "--duration", "0.1", "--jobs", "2"]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    assert main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    local, remote = _reports(tmp_path / "local"), _reports(tmp_path / "ray")
    assert sorted(local) == ["walk/residual/report.json", "walk_copy/residual/report.json"]
    assert local == remote

    (clips / "broken.npz").write_bytes(b"not a motion")
    capsys.readouterr()
    status = main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray", "--resume"])
    out = capsys.readouterr().out
    assert status == 1
    assert "skipped      2" in out and "retried      1  broken residual" in out
    assert "failed       1\n  broken residual: " in out and "(2 attempts)" in out
    assert not (tmp_path / "ray" / "broken").exists()


def test_without_ray_the_executor_exits_2_naming_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    np.save(tmp_path / "b.npy", np.zeros(10))
    status = main(["--betas", str(tmp_path / "b.npy"), "--out", str(tmp_path / "o"),
                   "--executor", "ray"])  # fmt: skip
    assert status == 2
    err = capsys.readouterr().err
    assert "pip install 'skel2mjcf[cluster]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()

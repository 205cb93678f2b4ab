"""Real processes, real signals: a batch stops cleanly on SIGTERM, Ctrl-C and a closed pipe.

Each test starts ``skel2mjcf`` in a subprocess, waits (bounded) until its workers are busy,
interrupts it and checks that it exits with the conventional status and one line, that no
worker survives, that finished folders are complete and unfinished ones absent, and that
``--resume`` then finishes only what is missing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from skel2mjcf.cli.batch import ray_session_processes
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.io.outputs import MARKER, is_complete

ROOT = Path(__file__).resolve().parents[1]
WAIT_S = 240.0  # bound on every wait for the (shared, busy) machine


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("SKEL2MJCF_MODEL_DIR", None)
    return env


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "skel2mjcf.cli.main", *args], cwd=cwd, env=_env(), text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )  # fmt: skip


def _children(pid: int) -> set[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.2)


def _interrupt(proc: subprocess.Popen, signum: int, group: bool) -> tuple[int, str, str, set]:
    """Send ``signum`` (to the whole process group, as a terminal's Ctrl-C does, when
    ``group``); returns (status, stdout, stderr, the workers that were running)."""
    workers = _children(proc.pid)
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err, workers


def _assert_clean(workers: set[int], out_dir: Path, names: list[str]) -> list[str]:
    """No worker is left within a few seconds; every folder is complete or absent; returns
    the complete ones."""
    deadline = time.monotonic() + 10.0
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "workers outlived the command"
    leftovers = [p.name for p in out_dir.rglob(".*") if p.name != MARKER]
    assert leftovers == [], leftovers
    done = [n for n in names if (out_dir / n).exists()]
    assert all(is_complete(out_dir / n) for n in done)
    return done


def test_sigterm_stops_generation_and_resume_finishes_it(tmp_path) -> None:
    np.save(tmp_path / "b.npy", np.linspace(-0.5, 0.5, 60).reshape(6, 10))
    names = [f"b_{i:03d}" for i in range(6)]
    out = tmp_path / "out"
    proc = _start(["--betas", "b.npy", "--out", "out", "--no-report", "--jobs", "2"], tmp_path)
    _wait_for(lambda: any(is_complete(out / n) for n in names), "a first model")
    status, stdout, stderr, workers = _interrupt(proc, signal.SIGTERM, group=False)
    assert status == 143
    assert stderr.strip().splitlines() == [
        "skel2mjcf: interrupted by SIGTERM; finished folders are complete"
    ]
    assert len(workers) >= 2  # the pool was running
    done = _assert_clean(workers, out, names)
    assert 1 <= len(done) < len(names), stdout
    stamps = {n: (out / n / MARKER).stat().st_mtime_ns for n in done}

    rerun = subprocess.run(
        [sys.executable, "-m", "skel2mjcf.cli.main", "--betas", "b.npy", "--out", "out",
         "--no-report", "--jobs", "2", "--resume"],
        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=WAIT_S,
    )  # fmt: skip
    assert rerun.returncode == 0, rerun.stderr
    assert f"done     {len(names) - len(done):>5}" in rerun.stdout
    assert f"skipped  {len(done):>5}" in rerun.stdout
    assert all(is_complete(out / n) for n in names)
    assert {n: (out / n / MARKER).stat().st_mtime_ns for n in done} == stamps  # untouched


def test_ctrl_c_stops_tracking_workers(tmp_path) -> None:
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in ("a", "b", "c"):
        (clips / f"{name}.npz").write_bytes(demo_walk_path().read_bytes())
    argv = ["track", "clips", "--residual", "--duration", "1.0", "--jobs", "2", "--out", "tr"]
    proc = _start(argv, tmp_path)
    _wait_for(lambda: len(_children(proc.pid)) >= 2, "the tracking workers")
    time.sleep(3.0)  # the workers are tracking
    status, _, stderr, workers = _interrupt(proc, signal.SIGINT, group=True)
    assert status == 130
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == (
        "skel2mjcf: interrupted by SIGINT; finished folders are complete"
    )
    _assert_clean(workers, tmp_path / "tr", [f"{n}/residual" for n in "abc"])


def test_closed_stdout_ends_quietly(tmp_path) -> None:
    np.save(tmp_path / "b.npy", np.zeros((3, 10)))
    proc = _start(["--betas", "b.npy", "--out", "out", "--no-report", "--jobs", "2"], tmp_path)
    assert proc.stdout.readline().startswith("note:")
    proc.stdout.close()  # as `| head -1` does
    proc.wait(timeout=WAIT_S)
    stderr = proc.stderr.read()
    assert proc.returncode == 141 and stderr == "", stderr
    assert not [p for p in (tmp_path / "out").rglob(".*tmp-*")]


def test_sigterm_stops_a_ray_run_and_its_local_ray(tmp_path) -> None:
    pytest.importorskip("ray", reason="ray is not installed (pip install skel2mjcf[cluster])")
    np.save(tmp_path / "b.npy", np.linspace(-0.5, 0.5, 40).reshape(4, 10))
    names = [f"b_{i:03d}" for i in range(4)]
    out = tmp_path / "out"
    proc = _start(
        ["--betas", "b.npy", "--out", "out", "--no-report", "--jobs", "2", "--executor", "ray"],
        tmp_path,
    )
    _wait_for(lambda: len(ray_session_processes(proc.pid)) >= 2, "the local Ray instance")
    time.sleep(2.0)
    status, _, stderr, _ = _interrupt(proc, signal.SIGTERM, group=False)
    assert status == 143
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == (
        "skel2mjcf: interrupted by SIGTERM; finished folders are complete"
    )
    deadline = time.monotonic() + 10.0
    while ray_session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert ray_session_processes(proc.pid) == []
    if out.exists():
        _assert_clean(set(), out, names)

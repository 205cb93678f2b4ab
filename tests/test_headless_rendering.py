"""Headless rendering without MUJOCO_GL: EGL, then OSMesa, else one line and status 3.

The command-line tests run ``skel2mjcf`` in a child process with MUJOCO_GL, DISPLAY and
WAYLAND_DISPLAY removed, as on a fresh headless machine: the backend must be chosen there,
after ``import mujoco`` has already read the (unset) variable.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from skel2mjcf.cli.status import EXIT_NO_GL
from skel2mjcf.viz import render
from skel2mjcf.viz.render import RenderUnavailable, check_gl_backend

#: Makes both offscreen backends fail to import (each requires this variable unset or its own).
NO_BACKEND = {"PYOPENGL_PLATFORM": "none"}
#: EGL fails to import; OSMesa works where its library is installed.
NO_EGL = {"PYOPENGL_PLATFORM": "osmesa"}
RENDER = ["render", "--preset", "rest", "--views", "front", "--size", "32x40"]
TRACK_VIDEO = ["track", "--demo", "--residual", "--duration", "0.3", "--video"]


def _cli(args: list[str], **extra: str) -> subprocess.CompletedProcess:
    """``skel2mjcf ARGS`` in a child process without MUJOCO_GL or a display."""
    dropped = ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    env.update(extra, OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "skel2mjcf.cli.main", *args], env=env,
                          capture_output=True, text=True, timeout=300, check=False)  # fmt: skip


def _assert_no_gl(done: subprocess.CompletedProcess, command: str) -> None:
    """Status 3 and exactly one line on stderr that names both backends, no traceback."""
    assert done.returncode == EXIT_NO_GL, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"skel2mjcf {command}: no OpenGL backend for offscreen rendering")
    assert "egl:" in lines[0] and "osmesa:" in lines[0] and "Traceback" not in done.stderr


@pytest.fixture
def fresh_choice(monkeypatch):
    """A backend choice made afresh with this test's probes; this process's mujoco is left
    as it is (the switch is recorded instead: the yielded list)."""
    switched: list[str] = []
    monkeypatch.setattr(render, "_use_backend", switched.append)
    monkeypatch.setattr(sys, "platform", "linux")
    for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    render._chosen_backend.cache_clear()
    yield switched
    render._chosen_backend.cache_clear()


def _probes(monkeypatch, failing: dict[str, str]) -> list[str]:
    """Replace the probe: backends in ``failing`` fail with their reason; returns the
    list of backends probed."""
    tried: list[str] = []

    def probe(backend: str) -> str | None:
        tried.append(backend)
        return failing.get(backend)

    monkeypatch.setattr(render, "_probe", probe)
    return tried


def test_egl_first_then_osmesa_and_the_choice_is_kept(fresh_choice, monkeypatch) -> None:
    tried = _probes(monkeypatch, {"egl": "no EGL device"})
    assert check_gl_backend() == "osmesa"
    assert check_gl_backend() == "osmesa"
    assert tried == ["egl", "osmesa"] and fresh_choice == ["osmesa"]


def test_egl_when_it_works(fresh_choice, monkeypatch) -> None:
    tried = _probes(monkeypatch, {})
    assert check_gl_backend() == "egl"
    assert tried == ["egl"] and fresh_choice == ["egl"]


def test_no_backend_says_why_for_each(fresh_choice, monkeypatch) -> None:
    _probes(monkeypatch, {"egl": "no EGL device", "osmesa": "killed by SIGSEGV"})
    with pytest.raises(RenderUnavailable) as error:
        check_gl_backend()
    message = str(error.value)
    assert message.startswith("no OpenGL backend") and "\n" not in message
    assert "egl: no EGL device; osmesa: killed by SIGSEGV" in message
    assert fresh_choice == []


def test_a_display_keeps_mujocos_default_first(fresh_choice, monkeypatch) -> None:
    monkeypatch.setenv("DISPLAY", ":0")
    tried = _probes(monkeypatch, {})
    assert check_gl_backend() == ""
    assert tried == [""] and fresh_choice == []


def test_an_explicit_backend_is_only_checked(fresh_choice, monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")
    tried = _probes(monkeypatch, {"egl": "no EGL device"})
    with pytest.raises(RenderUnavailable, match="egl: no EGL device"):
        check_gl_backend()
    assert tried == ["egl"] and fresh_choice == []


def test_probe_reports_a_failing_backend() -> None:
    assert "MUJOCO_GL: nonsense" in render._probe("nonsense")


def test_render_without_mujoco_gl_picks_a_backend(tmp_path: Path) -> None:
    try:
        check_gl_backend()  # conftest's MUJOCO_GL=egl: skips where that library is missing
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    done = _cli([*RENDER, "--out", str(tmp_path)])
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "rest.png").read_bytes()[:4] == b"\x89PNG"


def test_render_falls_back_to_osmesa_without_egl(tmp_path: Path) -> None:
    done = _cli([*RENDER, "--out", str(tmp_path / "out")], **NO_EGL)
    if ctypes.util.find_library("OSMesa") is None:
        assert done.returncode == EXIT_NO_GL and not (tmp_path / "out").exists()
        return
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "rest.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv", [RENDER, TRACK_VIDEO], ids=["render", "track"])
def test_no_backend_is_one_line_and_status_3(argv, tmp_path: Path) -> None:
    done = _cli([*argv, "--out", str(tmp_path / "out")], **NO_BACKEND)
    _assert_no_gl(done, argv[0])
    assert not (tmp_path / "out").exists()  # nothing was tracked or drawn

"""Offscreen pictures of a generated model: skin, bones, or both (skin translucent).

Rendering needs an OpenGL backend. :func:`check_gl_backend` picks one once per process:
``MUJOCO_GL`` when it is set, else (on Linux without a display) EGL, then OSMesa, the first
that renders in a short child process; :class:`RenderUnavailable` says which failed and
how to install one (Debian: ``libegl1 libgl1-mesa-dri`` or ``libosmesa6``).

Cameras: the model is Z up and the SKEL body faces -Y in MuJoCo's world, so the front
view looks along +Y and the side view (the body's right side) along +X.
"""

from __future__ import annotations

import functools
import importlib
import os
import signal
import struct
import subprocess
import sys
import zlib
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from skel2mjcf.mjcf.assemble import BONE_GROUP, SKIN_GROUP
from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin

#: View name -> (azimuth, elevation) of MuJoCo's free camera, degrees.
VIEWS: dict[str, tuple[float, float]] = {"front": (90.0, -8.0), "side": (0.0, -8.0)}
SHOW_MODES = ("skin", "bones", "both")
TRANSLUCENT_SKIN_ALPHA = 0.35
BACKGROUND_GREY = 0.92
HEADLIGHT_AMBIENT, HEADLIGHT_DIFFUSE = 0.45, 0.65
#: Offscreen backends tried, in this order, on Linux when MUJOCO_GL is unset.
OFFSCREEN_BACKENDS = ("egl", "osmesa")
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY")
PROBE_TIMEOUT_S = 60.0
_INSTALL_HINT = (
    "install Mesa's EGL (Debian: libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL"
)
#: Run in a child process with MUJOCO_GL set: an OpenGL context made current and MuJoCo's
#: rendering context on it, what ``mujoco.Renderer`` needs. A crashing driver kills only it.
_PROBE = """\
import mujoco
gl = mujoco.GLContext(1, 1)
gl.make_current()
mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"), 100).free()
gl.free()
"""


class RenderUnavailable(RuntimeError):
    """No OpenGL backend could be created for offscreen rendering."""


def _visual_option(show: str) -> mujoco.MjvOption:
    """Geom and skin groups: skin in group 1, bones (meshes and blended skin) in group 2."""
    if show not in SHOW_MODES:
        raise ValueError(f"show={show!r}: expected one of {', '.join(SHOW_MODES)}")
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.skingroup[:] = 0
    if show in ("skin", "both"):
        option.skingroup[SKIN_GROUP] = 1
    if show in ("bones", "both"):
        option.geomgroup[BONE_GROUP] = 1
        option.skingroup[BONE_GROUP] = 1
    return option


def _frame_camera(
    model: mujoco.MjModel, data: mujoco.MjData, view: str, distance: float | None
) -> mujoco.MjvCamera:
    """A free camera aimed at the centre of the posed bodies from ``view``; ``distance``
    (m) None frames all bodies, a fixed value keeps the scale equal across pictures."""
    if view not in VIEWS:
        raise ValueError(f"view={view!r}: expected one of {', '.join(VIEWS)}")
    points = data.xpos[1:]
    low, high = points.min(axis=0), points.max(axis=0)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (low + high) / 2.0
    auto = 1.6 * float(np.max(high - low)) + 0.6
    camera.distance = auto if distance is None else distance
    camera.azimuth, camera.elevation = VIEWS[view]
    return camera


def exit_description(status: int) -> str:
    """A process's exit status in words: ``killed by SIGSEGV`` for -11, else ``exit status N``."""
    if status >= 0:
        return f"exit status {status}"
    try:
        return f"killed by {signal.Signals(-status).name}"
    except ValueError:
        return f"killed by signal {-status}"


def _probe(backend: str) -> str | None:
    """None when ``backend`` (a MUJOCO_GL value, '' for MuJoCo's default) renders in a fresh
    process, else why not, in one line. The probe runs beside this process's mujoco package,
    so that it imports that one, not a ``mujoco`` folder where the command was started."""
    env = {**os.environ, "MUJOCO_GL": backend}
    beside_mujoco = Path(mujoco.__file__).parents[1]
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, cwd=beside_mujoco,
                              capture_output=True, text=True, timeout=PROBE_TIMEOUT_S,
                              check=False)  # fmt: skip
    except subprocess.TimeoutExpired:
        return f"no answer within {PROBE_TIMEOUT_S:g} s"
    if done.returncode == 0:
        return None
    lines = [line.strip() for line in done.stderr.splitlines() if line.strip()]
    return lines[-1] if lines and done.returncode > 0 else exit_description(done.returncode)


def _candidates() -> tuple[str, ...]:
    """The MUJOCO_GL values to try, best first: MuJoCo's default ('') off Linux and with a
    display, then (on Linux) the offscreen backends."""
    if sys.platform != "linux":
        return ("",)
    has_display = any(os.environ.get(name) for name in DISPLAY_VARIABLES)
    return ("", *OFFSCREEN_BACKENDS) if has_display else OFFSCREEN_BACKENDS


def _use_backend(backend: str) -> None:
    """Set MUJOCO_GL to ``backend`` (child processes inherit it) and switch this process's
    mujoco to it: ``import mujoco``, which importing skel2mjcf already ran, picks its GL
    context class from MUJOCO_GL once, in the module ``mujoco.Renderer`` takes it from, so
    that module is imported again."""
    os.environ["MUJOCO_GL"] = backend
    gl_module = importlib.import_module(mujoco.Renderer.__module__).gl_context
    mujoco.GLContext = importlib.reload(gl_module).GLContext


@functools.cache
def _chosen_backend() -> tuple[str | None, str]:
    """(backend, '') for the first backend that renders, or (None, why none does)."""
    explicit = os.environ.get("MUJOCO_GL", "").strip()
    failures = []
    for backend in (explicit,) if explicit else _candidates():
        problem = _probe(backend)
        if problem is None:
            if backend and not explicit:
                _use_backend(backend)
            return backend, ""
        failures.append(f"{backend or 'default'}: {problem}")
    return None, "; ".join(failures)


def check_gl_backend() -> str:
    """The OpenGL backend this process renders with (MUJOCO_GL's value; '' for MuJoCo's
    default), chosen and checked once per process; raises :class:`RenderUnavailable`, one
    line, when none renders.

    An explicit MUJOCO_GL is only checked. Without it, on Linux with no display, EGL and
    then OSMesa are tried, each in a short child process (a crashing driver kills only
    that), and the first that renders goes into ``os.environ["MUJOCO_GL"]``, for this
    process's mujoco and for the child processes it starts. Call it before rendering, and
    before starting processes that render, so that they inherit the choice."""
    backend, failures = _chosen_backend()
    if backend is None:
        raise RenderUnavailable(
            f"no OpenGL backend for offscreen rendering ({failures}); {_INSTALL_HINT}"
        )
    return backend


def offscreen_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``width`` × ``height`` pixels (the model's offscreen buffer
    is enlarged to fit); raises :class:`RenderUnavailable` when no GL backend loads."""
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    check_gl_backend()
    return mujoco.Renderer(model, height=height, width=width)


def render_qpos(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    *,
    show: str = "both",
    views: Sequence[str] = ("front", "side"),
    width: int = 480,
    height: int = 640,
    distance: float | None = None,
    skin: CorrectiveSkin | None = None,
) -> np.ndarray:
    """Render each configuration of ``qpos`` (P, nq) from each view: (P, V, H, W, 3) uint8.

    ``qpos`` must be complete, coupled slides included (use the pose mapping); only
    kinematics run, no physics. ``distance`` fixes the camera distance (m) for pictures
    whose sizes should compare; by default each picture frames its body. ``skin`` (for
    this ``model``) shows SKEL's skin with its pose correctives instead of plain LBS.
    """
    light_for_pictures(model)
    if show == "both":
        model.skin_rgba[:, 3] = np.where(
            model.skin_group == SKIN_GROUP, TRANSLUCENT_SKIN_ALPHA, model.skin_rgba[:, 3]
        )
    renderer = offscreen_renderer(model, width, height)
    option = _visual_option(show)
    data = mujoco.MjData(model)
    qpos = np.atleast_2d(qpos)
    images = np.zeros((len(qpos), len(views), height, width, 3), dtype=np.uint8)
    with renderer:
        for p, config in enumerate(qpos):
            data.qpos[:] = config
            mujoco.mj_kinematics(model, data)
            if skin is not None:
                skin.update(config)
            for v, view in enumerate(views):
                camera = _frame_camera(model, data, view, distance)
                renderer.update_scene(data, camera=camera, scene_option=option)
                images[p, v] = render_on_light_background(renderer)
    return images


def light_for_pictures(model: mujoco.MjModel) -> None:
    """Brighten the headlight of ``model`` (modified in place) so bodies read clearly."""
    model.vis.headlight.ambient[:] = HEADLIGHT_AMBIENT
    model.vis.headlight.diffuse[:] = HEADLIGHT_DIFFUSE


def render_on_light_background(renderer: mujoco.Renderer) -> np.ndarray:
    """Render the renderer's current scene, with pixels where nothing was drawn painted
    light grey (:data:`BACKGROUND_GREY`): (H, W, 3) uint8."""
    colour = renderer.render()
    renderer.enable_depth_rendering()
    depth = renderer.render()
    renderer.disable_depth_rendering()
    colour[depth >= depth.max()] = int(255 * BACKGROUND_GREY)
    return colour


def tile(images: np.ndarray) -> np.ndarray:
    """Arrange (rows, cols, H, W, 3) images into one (rows·H, cols·W, 3) picture."""
    rows, cols, height, width, channels = images.shape
    return images.transpose(0, 2, 1, 3, 4).reshape(rows * height, cols * width, channels)


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG (no imaging library needed)."""
    path = Path(path)
    image = np.ascontiguousarray(image, dtype=np.uint8)
    height, width = image.shape[:2]
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(height))

    def chunk(kind: bytes, payload: bytes) -> bytes:
        body = kind + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6))
    path.write_bytes(png + chunk(b"IEND", b""))
    return path

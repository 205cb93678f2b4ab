"""A video of a tracking run, rendered offscreen (needs an OpenGL backend, e.g. MUJOCO_GL=egl).

Frames are rendered with ``mujoco.Renderer`` from a camera that follows the pelvis from the
body's right side, at the clip's frame rate (at most :data:`MAX_FPS`), brightly lit on a
light background. They are written as an mp4 when ``imageio`` and ``imageio-ffmpeg`` (the
``video`` extra) are installed, else as numbered PNG files
(:func:`skel2mjcf.viz.render.save_png`) in a folder, and the caller is told which.
:func:`write_video_in_child` renders in a child process, so that a renderer that crashes
(a segfault in the GL driver) is an error here, not the end of this process.
"""

from __future__ import annotations

import multiprocessing
import shutil
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path

import mujoco
import numpy as np

from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
from skel2mjcf.processes import child_start
from skel2mjcf.viz.render import (
    exit_description,
    light_for_pictures,
    offscreen_renderer,
    render_on_light_background,
    save_png,
)

#: Makes, in the child process, the model to render and its skin (or None).
SceneFactory = Callable[[], tuple[mujoco.MjModel, CorrectiveSkin | None]]
CHILD_EXIT_GRACE_S = 10.0  # how long a child that has answered gets to exit by itself

MAX_FPS = 30.0
WIDTH, HEIGHT = 640, 480
CAMERA_DISTANCE = 3.0  # m
CAMERA_ELEVATION = -10.0  # degrees
CAMERA_AZIMUTH = 0.0  # degrees: looking along +X, at the body's right side
FLOOR_RGBA = (0.55, 0.6, 0.65, 1.0)  # a mid grey-blue floor under the light background


def render_frames(
    model: mujoco.MjModel, qpos: np.ndarray, skin: CorrectiveSkin | None = None
) -> np.ndarray:
    """Render each row of ``qpos`` (F, nq) of ``model``: (F, HEIGHT, WIDTH, 3) uint8.

    The headlight is brightened and plane geoms (the floor) get :data:`FLOOR_RGBA` in
    ``model`` (modified in place), and the sky is painted light, so the body stands out.
    ``skin`` (for this ``model``) shows SKEL's skin with its pose correctives."""
    light_for_pictures(model)
    model.geom_rgba[model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE] = FLOOR_RGBA
    renderer = offscreen_renderer(model, WIDTH, HEIGHT)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = (
        CAMERA_DISTANCE, CAMERA_AZIMUTH, CAMERA_ELEVATION,
    )  # fmt: skip
    pelvis = model.body("pelvis").id
    frames = np.zeros((len(qpos), HEIGHT, WIDTH, 3), dtype=np.uint8)
    with renderer:
        for i, row in enumerate(qpos):
            data.qpos[:] = row
            mujoco.mj_kinematics(model, data)
            if skin is not None:
                skin.update(row)
            camera.lookat[:] = [data.xpos[pelvis, 0], data.xpos[pelvis, 1], 0.9]
            renderer.update_scene(data, camera=camera)
            frames[i] = render_on_light_background(renderer)
    return frames


def write_video(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    path: str | Path,
    skin: CorrectiveSkin | None = None,
) -> Path:
    """Render ``qpos`` (steps at ``fps`` Hz) and write ``path`` (.mp4) or, without imageio,
    PNG frames in the folder ``path`` without suffix. Returns what was written. ``skin``
    shows SKEL's corrected skin (see :func:`render_frames`)."""
    stride = max(1, round(fps / MAX_FPS))
    frames = render_frames(model, qpos[::stride], skin)
    path = Path(path)
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the mp4 writer imageio needs)
    except ImportError:
        folder = path.with_suffix("")
        folder.mkdir(parents=True, exist_ok=True)
        for i, frame in enumerate(frames):
            save_png(folder / f"frame_{i:05d}.png", frame)
        return folder
    imageio.mimwrite(path, list(frames), format="FFMPEG", fps=fps / stride)
    return path


class VideoFailed(RuntimeError):
    """The video was not made: its renderer raised, or its process died."""


def write_video_in_child(
    make_scene: SceneFactory, qpos: np.ndarray, fps: float, path: str | Path
) -> Path:
    """:func:`write_video` of ``make_scene()`` in a spawned child process (a fresh
    interpreter: it inherits MUJOCO_GL, see :func:`skel2mjcf.viz.render.check_gl_backend`).
    ``make_scene`` must be picklable (a top-level function or a ``functools.partial`` of
    one). Returns what was written; raises :class:`VideoFailed` when the renderer raised or
    its process died, leaving nothing at ``path``. The child is stopped when this call is
    interrupted."""
    context = multiprocessing.get_context("spawn")
    connection, child_end = context.Pipe()
    child = context.Process(target=_render_in_child, args=(child_end,), daemon=True)
    with child_start():
        child.start()
    child_end.close()
    try:
        # the request goes through the pipe, not as arguments: start() would wait for the
        # child's imports to read large arguments, and a child being started is one that an
        # interrupt cannot stop
        written = _exchange(connection, child, (make_scene, qpos, fps, str(path)))
        child.join(CHILD_EXIT_GRACE_S)
        return written
    except BaseException:
        _remove_video(Path(path))
        raise
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        connection.close()


def _render_in_child(connection: Connection) -> None:
    """The child's side of :func:`write_video_in_child`: takes the request, sends back
    ``(True, written path)`` or ``(False, 'Type: message')``."""
    try:
        make_scene, qpos, fps, path = connection.recv()
        model, skin = make_scene()
        answer = (True, str(write_video(model, qpos, fps, path, skin)))
    except Exception as exc:
        answer = (False, f"{type(exc).__name__}: {exc}")
    connection.send(answer)


def _exchange(
    connection: Connection, child: multiprocessing.process.BaseProcess, request: tuple
) -> Path:
    """Send the child its request; returns the path it wrote, or raises
    :class:`VideoFailed` with its error or how it died."""
    try:
        connection.send(request)
        ok, value = connection.recv()
    except (EOFError, OSError):  # it died before answering
        child.join()
        raise VideoFailed(
            f"the renderer's process died ({exit_description(child.exitcode)})"
        ) from None
    if not ok:
        raise VideoFailed(value)
    return Path(value)


def _remove_video(path: Path) -> None:
    """Remove what a failed :func:`write_video` to ``path`` may have left."""
    path.unlink(missing_ok=True)
    shutil.rmtree(path.with_suffix(""), ignore_errors=True)

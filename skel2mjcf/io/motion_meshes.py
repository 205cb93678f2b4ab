"""Mesh files of a posed motion: SKEL's skin (and bones), frame by frame, through MuJoCo.

Each frame's SKEL pose is mapped to ``qpos`` of a built model, MuJoCo poses it
(``mj_kinematics``) and skins it with the corrective bind vertices of
:class:`~skel2mjcf.mjcf.corrective_skin.CorrectiveSkin`, so the skin is SKEL's own (pose
correctives included). Vertices are written in SKEL's vertex order (``skin_template_v``,
``skel_template_v``) and faces, in the SKEL world frame (Y up, the body faces +Z), metres.

A clip may hold far more frames than a mesh sequence needs (a ``skel2mjcf track`` run's
``simulated.npz`` holds every 2 ms simulation step): :func:`frame_step` picks every n-th
frame for about a wanted rate, so that each written mesh is one of the clip's own frames,
never an interpolated pose.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from trimesh.exchange.obj import export_obj
from trimesh.exchange.ply import export_ply

from skel2mjcf.mjcf.corrective_skin import CorrectiveSkin
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.posed_meshes import PosedMeshes

MESH_FORMATS = ("obj", "ply")
#: Frames whose corrective bind vertices are computed together (one batched reference call).
_BIND_BATCH = 64
#: Decimal digits of OBJ coordinates (metres): 1e-9 m, far below float32 round-off.
_OBJ_DIGITS = 9


def posed_meshes(
    built, poses: np.ndarray, trans: np.ndarray, *, bones: bool = False
) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
    """``(skin (6890, 3), bones (Nk, 3) or None)`` per frame of ``poses`` (N, 46) rad and
    ``trans`` (N, 3) m, as MuJoCo poses the free-root ``built`` model with SKEL's corrected
    skin. SKEL world frame, metres, SKEL vertex order."""
    if built.mapping.root != "free":
        raise ValueError("exporting a motion needs a model with a free root")
    model = built.compile()
    data = mujoco.MjData(model)
    meshes = PosedMeshes(built, model)
    if not meshes.has_skin or (bones and not meshes.has_bones):
        raise ValueError("the model lacks the skin or bones to export")
    skin = CorrectiveSkin(built, model)
    qpos = built.mapping.qpos_from_skel(poses, trans)
    for first in range(0, len(qpos), _BIND_BATCH):
        rows = qpos[first : first + _BIND_BATCH]
        for row, bind in zip(rows, skin.bind_vertices(rows), strict=True):
            data.qpos[:] = row
            mujoco.mj_kinematics(model, data)
            skin.set_bind_vertices(bind)
            skin_world, bone_world = meshes.read(data)
            # MuJoCo world = SKEL_TO_MUJOCO · SKEL world, so SKEL world = row · SKEL_TO_MUJOCO.
            yield skin_world @ SKEL_TO_MUJOCO, (bone_world @ SKEL_TO_MUJOCO if bones else None)


def frame_step(clip_fps: float, fps: float) -> int:
    """The step ``n`` (≥ 1) for which every n-th frame of a clip at ``clip_fps`` Hz comes
    closest to ``fps`` Hz: the frames kept are then at ``clip_fps / n`` Hz."""
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"the frame rate must be a positive number, got {fps}")
    return max(1, round(clip_fps / fps))


def write_mesh(path: Path, vertices: np.ndarray, faces: np.ndarray) -> int:
    """Write one mesh as OBJ (text) or PLY (binary, float64) by ``path``'s suffix, keeping
    the vertex order and every face as given; returns the file's size in bytes."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    if path.suffix == ".obj":
        text = export_obj(mesh, include_normals=False, include_color=False,
                          include_texture=False, digits=_OBJ_DIGITS, header=None)  # fmt: skip
        path.write_text(text)
    elif path.suffix == ".ply":
        path.write_bytes(export_ply(mesh, encoding="binary", vertex_normal=False,
                                    include_attributes=False))  # fmt: skip
    else:
        raise ValueError(f"{path}: mesh format must be one of {', '.join(MESH_FORMATS)}")
    return path.stat().st_size


def frame_names(n_frames: int, fmt: str, bones: bool) -> list[tuple[str, str | None]]:
    """``(skin file, bone file or None)`` per frame: ``skin_00000.obj``, ``bones_00000.obj``
    (zero-padded, so that names sort in frame order)."""
    width = max(5, len(str(n_frames - 1)))
    return [
        (f"skin_{i:0{width}d}.{fmt}", f"bones_{i:0{width}d}.{fmt}" if bones else None)
        for i in range(n_frames)
    ]


def export_motion(
    built,
    poses: np.ndarray,
    trans: np.ndarray,
    out_dir: str | os.PathLike,
    *,
    fmt: str = "obj",
    bones: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
) -> list[Path]:
    """Write one mesh file per frame (see :func:`posed_meshes`) into ``out_dir``.

    Files are written to a scratch folder beside ``out_dir`` and moved in only when every
    frame is done, so a failure leaves nothing half-written. ``progress(done, total,
    written)`` is called after each frame, ``written`` the bytes of the files so far (after
    the first frame, ``written · total`` estimates the whole output). Returns the written
    paths, skin and bone files interleaved.
    """
    if fmt not in MESH_FORMATS:
        raise ValueError(f"format must be one of {', '.join(MESH_FORMATS)}, got {fmt!r}")
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = frame_names(len(poses), fmt, bones)
    skin_faces = built.skel_model.skin_template_f
    bone_faces = built.skel_model.skel_template_f
    scratch = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    written_bytes = 0
    try:
        frames = posed_meshes(built, poses, trans, bones=bones)
        for i, ((skin, bone), (skin_name, bone_name)) in enumerate(zip(frames, names, strict=True)):
            written_bytes += write_mesh(scratch / skin_name, skin, skin_faces)
            if bone_name is not None:
                written_bytes += write_mesh(scratch / bone_name, bone, bone_faces)
            if progress is not None:
                progress(i + 1, len(names), written_bytes)
        out.mkdir(exist_ok=True)
        written = []
        for skin_name, bone_name in names:
            for name in (skin_name, bone_name):
                if name is not None:
                    written.append(Path(shutil.move(scratch / name, out / name)))
        return written
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

"""Where a walker's body comes from: a freshly built model, or a generated model folder.

Either way the walker needs three things, collected in :class:`BodySource`:

- the MJCF, parsed by ``dm_control.mjcf`` (meshes and skins of a built model are inline in
  its XML; a model folder's ``<name>.xml`` references ``assets/`` relative to itself);
- the plain-MuJoCo model of the same body with its own free root (the *kinematic model*):
  its ``qpos`` is what :class:`skel2mjcf.mjcf.mapping.PoseMapping` produces, and kinematics of a
  separate ``MjData`` on it give reference body positions for tracking;
- the pose mapping (SKEL ``poses, trans`` <-> kinematic ``qpos``). A model folder does not
  store it: it is rebuilt from the β, gender and physics preset kept in ``model.json``,
  kinematics only, and checked against the folder's body positions.

A body built from β can carry the muscles of an OpenSim model (``muscles=``,
:func:`skel2mjcf.muscles.add_muscles`); :attr:`BodySource.muscles` names them.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from skel2mjcf.mjcf import BuiltModel, build_from_model
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.skel.source import load_model
from skel2mjcf.validation import InputError

SCENE_FILE = "scene.xml"
#: Largest difference (m) between a folder's body offsets and those rebuilt from its β.
_FOLDER_BODY_POS_TOL = 1e-6


class ModelFolderError(InputError):
    """A model folder is missing a file or does not describe a walker-compatible body."""


@dataclass
class BodySource:
    """One body model for a walker (see the module docstring).

    ``xml`` / ``xml_path``: the MJCF text, or the path of the body file (exactly one is
    set). ``kinematic_model``: the compiled plain-MuJoCo model (free root). ``betas`` (10,),
    ``gender``, ``physics`` (the preset, 'exact' or 'fast'). ``mapping_factory`` builds the
    pose mapping on first use. ``muscles``: the names of its muscle actuators (none for a
    torque-driven body).
    """

    kinematic_model: mujoco.MjModel
    betas: np.ndarray
    gender: str
    physics: str
    mapping_factory: object = field(repr=False)
    xml: str | None = None
    xml_path: Path | None = None
    muscles: tuple[str, ...] = ()

    def mjcf_root(self) -> mjcf.RootElement:
        """A fresh ``dm_control.mjcf`` tree of the body."""
        if self.xml_path is not None:
            return mjcf.from_path(str(self.xml_path))
        return mjcf.from_xml_string(self.xml)

    @functools.cached_property
    def mapping(self) -> PoseMapping:
        """SKEL pose <-> kinematic-model ``qpos`` (built on first use)."""
        return self.mapping_factory()


def _check_free_root(model: mujoco.MjModel, where: str) -> None:
    pelvis = model.body(JOINT_NAMES[0])
    if pelvis.jntnum[0] < 1 or model.jnt_type[pelvis.jntadr[0]] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(
            f"{where}: the pelvis has no free joint; a walker needs a model built with root='free'"
        )


def source_from_built(built: BuiltModel) -> BodySource:
    """The body of a :class:`~skel2mjcf.mjcf.BuiltModel` (must have ``root='free'``)."""
    from skel2mjcf.muscles.static_optimization import muscle_names

    model = built.compile()
    _check_free_root(model, "built model")
    return BodySource(model, np.asarray(built.betas), built.gender,
                      built.options.get("physics", "exact"), lambda: built.mapping,
                      xml=built.xml, muscles=muscle_names(model))  # fmt: skip


def source_from_options(
    betas: np.ndarray | None,
    gender: str,
    model_dir: str | os.PathLike | None,
    build_options: dict,
    muscles: str | os.PathLike | None = None,
    muscle_set: str = "legs",
) -> BodySource:
    """Build the body for ``betas`` (zeros if None) and ``gender`` with ``build_from_model()``.

    ``model_dir``: folder (or file) of the SKEL model files, else ``load_model``'s default
    (``SKEL2MJCF_MODEL_DIR``, then the synthetic stand-in). ``muscles``: an OpenSim model
    whose ``muscle_set`` muscles the body gets (:func:`skel2mjcf.muscles.add_muscles`; the
    hinges they cross lose their motors).
    """
    root = build_options.setdefault("root", "free")
    if root != "free":
        raise ValueError(f"root={root!r}: a walker needs root='free' (dm_control adds the "
                         "free joint when the walker is attached to an arena)")  # fmt: skip
    betas = np.zeros(10) if betas is None else betas
    built = build_from_model(betas, load_model(model_dir, gender), **build_options)
    if muscles is not None:
        from skel2mjcf.muscles import add_muscles

        add_muscles(built, muscles, muscle_set)
    return source_from_built(built)


def _folder_files(folder: Path) -> tuple[Path, dict]:
    """The body file and the ``model.json`` contents of a model folder (or of its body or
    scene file)."""
    body_file = None
    if folder.is_file():
        body_file, folder = folder, folder.parent
        if body_file.name == SCENE_FILE:  # the scene adds a floor: use the body file itself
            body_file = None
    meta_path = folder / "model.json"
    if not meta_path.is_file():
        raise ModelFolderError(f"{folder}: no model.json (not a skel2mjcf model folder)")
    meta = json.loads(meta_path.read_text())
    if body_file is None:
        name = meta.get("name")
        if not name:
            raise ModelFolderError(f"{meta_path}: no 'name' entry")
        body_file = folder / f"{name}.xml"
    if not body_file.is_file():
        raise ModelFolderError(f"{folder}: body file {body_file.name} not found")
    return body_file, meta


def _rebuilt_mapping(
    model: mujoco.MjModel, betas: np.ndarray, physics: str, body_model: SkelModel, where: Path
) -> PoseMapping:
    """The mapping of a kinematics-only rebuild, checked against the folder's bodies."""
    rebuilt = build_from_model(betas, model=body_model, root="free", skin=False, bones=False,
                               collision=None, actuators="none", keyframes=False,
                               physics=physics)  # fmt: skip
    check = rebuilt.compile()
    for name in JOINT_NAMES[1:]:
        gap = np.max(np.abs(check.body(name).pos - model.body(name).pos))
        if gap > _FOLDER_BODY_POS_TOL:
            raise ModelFolderError(
                f"{where}: body {name!r} is {gap:.3g} m away from its position rebuilt from "
                f"the β in model.json with the body model {body_model.source!r}; pass the "
                "body model the folder was generated from (model_dir=...)"
            )
    if check.nq != model.nq:
        raise ModelFolderError(f"{where}: nq={model.nq}, the rebuild has nq={check.nq}")
    return rebuilt.mapping


def source_from_folder(
    folder: str | os.PathLike, model_dir: str | os.PathLike | None = None
) -> BodySource:
    """The body of a model folder written by ``BuiltModel.write`` (or its ``<name>.xml``).

    The pose mapping is rebuilt from ``model.json`` with the SKEL model files in
    ``model_dir`` (default: ``load_model``'s default); a folder written before the physics
    presets existed is ``exact``.
    """
    body_file, meta = _folder_files(Path(folder))
    model = mujoco.MjModel.from_xml_path(str(body_file))
    _check_free_root(model, str(body_file))
    try:
        betas = np.asarray(meta["betas"], dtype=np.float64)
        gender = str(meta["gender"])
    except KeyError as exc:
        raise ModelFolderError(f"{body_file.parent / 'model.json'}: no {exc} entry") from exc
    physics = str(meta.get("options", {}).get("physics", "exact"))

    def mapping() -> PoseMapping:
        body_model = load_model(model_dir, gender)
        return _rebuilt_mapping(model, betas, physics, body_model, body_file)

    return BodySource(model, betas, gender, physics, mapping, xml_path=body_file)

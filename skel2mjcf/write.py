"""Write a built model as a Menagerie-style model folder, atomically.

Layout of ``<out_dir>/<name>/``::

    <name>.xml    the body model (MJCF), meshes referenced from assets/
    scene.xml     floor, light and skybox; includes <name>.xml
    assets/       one .obj file per mesh
    README.md     what the model is, where it came from, its segment masses
    NOTICE        what the meshes and the body derive from, and under which licence
    model.json    skel2mjcf version, β, gender, source model file, build options, density,
                  mass, height, mass table, report
    .skel2mjcf-complete.json   the completeness marker, written last

The folder is written into a temporary sibling directory, loaded back with MuJoCo as a
check, and only then moved into place (:func:`skel2mjcf.outputs.atomic_folder`): a failure
never leaves a half-written folder behind, and an existing folder is replaced only with
``force=True``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import mujoco
import numpy as np
import trimesh

from skel2mjcf import __version__
from skel2mjcf.mjcf.inertia import format_mass_fraction_markdown, mass_fractions_from_masses
from skel2mjcf.mjcf.scene import scene_xml
from skel2mjcf.outputs import FolderExistsError, atomic_folder, check_name
from skel2mjcf.skeleton import JOINT_NAMES

ASSETS_DIR = "assets"
OBJ_DIGITS = 12  # decimals of the mesh vertex coordinates (m): 1e-12 m


#: Raised when the target folder exists and ``force`` was not given.
ModelFolderExistsError = FolderExistsError


def _mesh_filename(mesh_name: str, used: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", mesh_name) or "mesh"
    candidate, n = f"{stem}.obj", 1
    while candidate in used:
        candidate, n = f"{stem}_{n}.obj", n + 1
    used.add(candidate)
    return candidate


def externalize_meshes(spec: mujoco.MjSpec, assets_dir: Path) -> list[str]:
    """Write every inline mesh of ``spec`` to ``assets_dir`` as .obj and point the mesh at
    the file (relative to ``spec.meshdir``). Modifies ``spec``; returns the file names."""
    assets_dir.mkdir(parents=True, exist_ok=True)
    used: set[str] = set()
    files = []
    for mesh in spec.meshes:
        verts = np.asarray(mesh.uservert, dtype=np.float64).reshape(-1, 3)
        if len(verts) == 0:
            continue
        faces = np.asarray(mesh.userface, dtype=np.int64).reshape(-1, 3)
        filename = _mesh_filename(mesh.name, used)
        text = trimesh.exchange.obj.export_obj(
            trimesh.Trimesh(verts, faces, process=False),
            include_normals=False, include_color=False, include_texture=False,
            digits=OBJ_DIGITS, header=None,
        )  # fmt: skip
        (assets_dir / filename).write_text(text)
        mesh.file = filename
        mesh.uservert = []
        mesh.userface = []
        mesh.usernormal = []
        mesh.usertexcoord = []
        mesh.userfacenormal = []
        mesh.userfacetexcoord = []
        files.append(filename)
    spec.meshdir = ASSETS_DIR
    return files


_REL_TOL = 1e-5  # MuJoCo's XML writer keeps 6 significant digits


def _set_precise(elem: ET.Element, attr: str, values: Any) -> None:
    """Rewrite ``elem[attr]`` with the full-precision ``values`` if the written (rounded)
    numbers are those values; anything else (a derived or defaulted value) stays."""
    text = elem.get(attr)
    if text is None:
        return
    new = np.ravel(np.asarray(values, dtype=np.float64))
    try:
        old = np.array(text.split(), dtype=np.float64)
    except ValueError:
        return
    if old.size < new.size:  # e.g. a capsule's size is written as 2 of its 3 numbers
        new = new[: old.size]
    if old.shape != new.shape or not np.all(np.abs(old - new) <= _REL_TOL * np.abs(new) + 1e-12):
        return
    elem.set(attr, " ".join(repr(float(v)) for v in new))


def restore_precision(xml: str, spec: mujoco.MjSpec, model: mujoco.MjModel) -> str:
    """``xml`` (from ``spec.to_xml()``) with the geometry-defining numbers at full precision.

    MuJoCo's XML writer rounds to 6 significant digits (about 1 µm at body scale); this
    restores body frames and inertials, joint axes and ranges, named geoms, coupling
    polynomials, fixed-tendon coefficients, skins and keyframes from ``spec`` (or from its
    compiled ``model`` where the writer writes compiled values), so the file reproduces the
    spec to float64 round-off.
    """
    root = ET.fromstring(xml)
    for elem in root.iter("body"):
        body = spec.body(elem.get("name", ""))
        if body is None:
            continue
        _set_precise(elem, "pos", body.pos)
        _set_precise(elem, "quat", body.quat)
        inertial = elem.find("inertial")
        if inertial is not None:  # written as given, or as compiled principal axes
            compiled = model.body(body.name)
            for attr, given, principal in (
                ("pos", body.ipos, compiled.ipos),
                ("quat", body.iquat, compiled.iquat),
                ("diaginertia", body.inertia, compiled.inertia),
            ):
                _set_precise(inertial, attr, given)
                _set_precise(inertial, attr, principal)
            _set_precise(inertial, "mass", body.mass)
            _set_precise(inertial, "fullinertia", body.fullinertia)
        for joint_elem in elem.findall("joint"):
            joint = spec.joint(joint_elem.get("name", ""))
            if joint is not None:
                for attr in ("pos", "axis", "range"):
                    _set_precise(joint_elem, attr, getattr(joint, attr))
        for geom_elem in elem.findall("geom"):
            geom = spec.geom(geom_elem.get("name", ""))
            if geom is not None:
                for attr in ("pos", "quat", "size", "fromto"):
                    _set_precise(geom_elem, attr, getattr(geom, attr))
    for block in root.iter("equality"):
        for elem in block:
            eq = spec.equality(elem.get("name", ""))
            if eq is not None:
                _set_precise(elem, "polycoef", np.asarray(eq.data)[:5])
    for elem in root.iter("fixed"):
        name = elem.get("name", "")
        if not name:
            continue
        tendon = model.tendon(name)
        adr = int(model.tendon_adr[tendon.id])
        for i, wrap in enumerate(elem.findall("joint")):
            _set_precise(wrap, "coef", model.wrap_prm[adr + i])
    for elem in root.iter("skin"):
        skin = spec.skin(elem.get("name", ""))
        if skin is None:
            continue
        _set_precise(elem, "vertex", skin.vert)
        bindpos = np.asarray(skin.bindpos).reshape(-1, 3)
        bindquat = np.asarray(skin.bindquat).reshape(-1, 4)
        for i, bone in enumerate(elem.findall("bone")):
            if bone.get("body") != skin.bodyname[i]:
                continue
            _set_precise(bone, "bindpos", bindpos[i])
            _set_precise(bone, "bindquat", bindquat[i])
            _set_precise(bone, "vertweight", skin.vertweight[i])
    for elem in root.iter("key"):
        key = spec.key(elem.get("name", ""))
        if key is not None:
            _set_precise(elem, "qpos", key.qpos)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


def model_summary(model: mujoco.MjModel) -> dict:
    """Total mass (kg), standing height (m) and SKEL segment masses of a compiled model.

    Height is the vertical extent of the skin at its bind (rest) pose, or of all geoms'
    bounding boxes when the model has no skin.
    """
    masses = [float(model.body(n).mass[0]) for n in JOINT_NAMES]
    if model.nskin:
        z = model.skin_vert.reshape(-1, 3)[:, 2]
        height = float(z.max() - z.min())
    else:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        z = data.geom_xpos[:, 2]
        height = float(z.max() - z.min())
    return {
        "total_mass_kg": float(model.body_subtreemass[0]),
        "height_m": height,
        "segment_masses_kg": dict(zip(JOINT_NAMES, masses, strict=True)),
        "segment_mass_table": mass_fractions_from_masses(masses),
    }


def _readme(name: str, meta: Mapping[str, Any], report_text: str | None) -> str:
    summary = meta["summary"]
    betas = ", ".join(f"{b:.4g}" for b in meta.get("betas", []))
    lines = [
        f"# {name}",
        "",
        "A MuJoCo model of one body shape generated by skel2mjcf.",
        "",
        f"- Body model: {meta.get('source', 'unknown')}",
        f"- Gender: {meta.get('gender', 'unknown')}",
        f"- Shape β: [{betas}]",
        f"- Total mass: {summary['total_mass_kg']:.2f} kg "
        f"(density {meta.get('density', 'n/a')} kg/m³"
        + (f", scaled to {meta['mass']} kg" if meta.get("mass") else "")
        + ")",
        f"- Height: {summary['height_m']:.3f} m",
        "",
        "## Files",
        "",
        f"- `{name}.xml`: the body (bodies, joints, coupled slides, skin, actuators, keyframes "
        "`rest` and `stand`).",
        "- `scene.xml`: floor, light and skybox around the body; open this one.",
        f"- `{ASSETS_DIR}/`: meshes.",
        "- `model.json`: the parameters and numbers of this README, machine-readable.",
        "- `NOTICE`: what the meshes derive from and under which licence.",
        "",
        "From this folder:",
        "",
        "```python",
        "import mujoco",
        'model = mujoco.MjModel.from_xml_path("scene.xml")',
        "data = mujoco.MjData(model)",
        'mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)',
        "```",
        "",
        "## Segment masses",
        "",
        "Model share of body mass per segment (limbs: one side) next to de Leva (1996), "
        "J. Biomech. 29(9):1223-1230.",
        "",
        format_mass_fraction_markdown({"this model": summary["segment_mass_table"]}),
    ]
    if report_text:
        lines += ["", "## Match against the numpy reference", "", "```", report_text, "```"]
    return "\n".join(lines) + "\n"


def write_model_folder(
    built,
    out_dir: str | os.PathLike,
    name: str,
    *,
    force: bool = False,
    report: Mapping[str, Any] | None = None,
    report_text: str | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``built`` (a BuiltModel: ``.spec`` an MjSpec) to ``<out_dir>/<name>/``.

    The body file is ``<name>.xml``. ``report`` (a JSON-able dict, e.g. the match report)
    goes into model.json and ``report_text`` into the README. ``metadata`` adds or
    overrides model.json entries (β, gender, source, density, mass and the build options
    are read from ``built``). Raises :class:`ModelFolderExistsError` if the folder exists
    and ``force`` is False. Returns the folder path.
    """
    return write_model(
        built, Path(out_dir) / check_name(name), name=name, force=force, report=report,
        report_text=report_text, metadata=metadata,
    )  # fmt: skip


def write_model(
    built,
    directory: str | os.PathLike,
    *,
    name: str | None = None,
    force: bool = False,
    report: Mapping[str, Any] | None = None,
    report_text: str | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``built`` as the model folder ``directory`` (body file ``<name>.xml``, name
    defaulting to the spec's model name); see :func:`write_model_folder`."""
    target = Path(directory)
    name = check_name(name or built.spec.modelname)
    with atomic_folder(target, force=force) as tmp:
        spec = built.spec.copy()
        spec.modelname = name
        externalize_meshes(spec, tmp / ASSETS_DIR)
        spec.modelfiledir = str(tmp)  # to_xml compiles: mesh files resolve from here
        xml = spec.to_xml()
        (tmp / f"{name}.xml").write_text(restore_precision(xml, spec, spec.compile()))
        (tmp / "scene.xml").write_text(scene_xml(f"{name}.xml", name))
        model = mujoco.MjModel.from_xml_path(str(tmp / "scene.xml"))
        meta: dict[str, Any] = {"name": name, "skel2mjcf_version": __version__}
        meta.update(built_metadata(built))
        meta.update(metadata or {})
        meta["summary"] = model_summary(model)
        if report is not None:
            meta["report"] = report
        (tmp / "model.json").write_text(json.dumps(_jsonable(meta), indent=2) + "\n")
        (tmp / "README.md").write_text(_readme(name, meta, report_text))
        (tmp / "NOTICE").write_text(notice(meta))
    return target


def notice(meta: Mapping[str, Any]) -> str:
    """The NOTICE of a model folder: what its meshes, skeleton and masses derive from.

    A model of the bundled stand-in is skel2mjcf's own work (Apache-2.0). A model of the
    user's SKEL files derives from them (bone and skin meshes, joint regressor, shape space),
    so it carries the SKEL files' licence and must not be shared beyond what it allows.
    """
    source = meta.get("source", "unknown")
    head = [
        f"{meta.get('name', 'This model')}: generated by skel2mjcf "
        f"{meta.get('skel2mjcf_version', '')} from the body model: {source}.",
        "",
    ]
    if meta.get("synthetic_stand_in"):
        body = [
            "Its meshes, skeleton, skin weights and shape space come from skel2mjcf's own",
            "synthetic stand-in body model, which is not SKEL. Like skel2mjcf, this folder is",
            "under the Apache License 2.0.",
        ]
    else:
        body = [
            "Its bone and skin meshes, skin weights, joint regressor and shape space are derived",
            "from the SKEL model files named above. The SKEL model is licensed by its authors;",
            "this folder is a derived work of those files and falls under the same licence:",
            "check it before sharing or publishing the folder. skel2mjcf's own code is under",
            "the Apache License 2.0.",
        ]
    return "\n".join(head + body) + "\n"


def built_metadata(built) -> dict[str, Any]:
    """The generation parameters a BuiltModel carries (those it has), for model.json."""
    meta: dict[str, Any] = {}
    for key in ("betas", "gender", "options"):
        if getattr(built, key, None) is not None:
            meta[key] = getattr(built, key)
    model = getattr(built, "model", None)
    if model is not None:
        meta["source"] = getattr(model, "source", None)
        meta.setdefault("gender", getattr(model, "gender", None))
        meta["synthetic_stand_in"] = bool(getattr(model, "is_synthetic", False))
    options = meta.get("options")
    if dataclasses.is_dataclass(options):
        options = dataclasses.asdict(options)
        meta["options"] = options
    if isinstance(options, Mapping):
        for key in ("density", "mass", "root", "collision", "actuators", "self_collision"):
            if key in options:
                meta[key] = options[key]
    return meta

"""MJCF text at full precision: MuJoCo's XML writer rounds numbers to 6 digits.

The builder's numbers (body frames, joint axes, coupling polynomials, skins, keyframes)
must survive the round trip through a file to float64 round-off, or a model loaded from its
folder would no longer pose exactly as SKEL does; :func:`restore_precision` puts them back.
"""

from __future__ import annotations

from typing import Any
from xml.etree import ElementTree as ET

import mujoco
import numpy as np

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

"""A small OpenSim model written by the tests: SKEL's legs as OpenSim CustomJoints.

The model reproduces SKEL's pelvis, hips, knees and ankles exactly (joint centres at the
SKEL body's rest joints, rotation axes SKEL's DOF axes), in OpenSim's conventions: ground
Y up facing +X (:data:`skel2mjcf.convert.frames.OPENSIM_TO_SKEL`), intrinsic CustomJoint
rotations, and a knee whose flexion is **negative** (as in gait2392 and Hamner 2010).
SKEL's ``R(a_3)·R(a_2)·R(a_1)`` (extrinsic, first DOF first) is OpenSim's intrinsic
``rotation1 = a_3, rotation2 = a_2, rotation3 = a_1``, so the hips list their axes in an
order unlike gait2392's. Coordinates of a SKEL pose: :func:`opensim_coordinates`.
The whole-body variant welds the rest of SKEL's skeleton on (feet, trunk, head, arms) and
marks the top of the skin, for the segment lengths and stature of a SKEL body.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skel2mjcf.convert.frames import OPENSIM_TO_SKEL
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, JOINT_NAMES, PARENTS

#: (body, OpenSim coordinates, SKEL DOFs, coordinate sign) of each joint, parent first.
JOINTS = (
    ("pelvis", ("pelvis_tilt", "pelvis_list", "pelvis_rotation"), (0, 1, 2), 1.0),
    ("femur_r", ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r"), (3, 4, 5), 1.0),
    ("tibia_r", ("knee_angle_r",), (6,), -1.0),
    ("talus_r", ("ankle_angle_r",), (7,), 1.0),
    ("femur_l", ("hip_flexion_l", "hip_adduction_l", "hip_rotation_l"), (10, 11, 12), 1.0),
    ("tibia_l", ("knee_angle_l",), (13,), -1.0),
    ("talus_l", ("ankle_angle_l",), (14,), 1.0),
)
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
#: The rest of SKEL's skeleton, welded (no coordinates), parent first: feet, trunk, head
#: and arms, for the whole-body variant of the model.
WELDED = tuple((body, (), (), 1.0) for body in (
    "calcn_r", "toes_r", "calcn_l", "toes_l", "lumbar_body", "thorax", "head",
    "scapula_r", "humerus_r", "ulna_r", "radius_r", "hand_r",
    "scapula_l", "humerus_l", "ulna_l", "radius_l", "hand_l",
))  # fmt: skip


def _vec(v: np.ndarray) -> str:
    return " ".join(f"{x:.12g}" for x in v)


def _complement(axes: list[np.ndarray]) -> list[np.ndarray]:
    """Fill ``axes`` up to three linearly independent unit axes."""
    out = [a / np.linalg.norm(a) for a in axes]
    for candidate in np.eye(3):
        if len(out) == 3:
            break
        rest = candidate - sum((candidate @ a) * a for a in out)
        if np.linalg.norm(rest) > 0.3:
            out.append(rest / np.linalg.norm(rest))
    return out


def _axis_xml(name: str, axis: np.ndarray, coordinate: str | None, scale: float = 1.0) -> str:
    if coordinate is None:
        function = "<Constant><value>0</value></Constant>"
        coordinates = ""
    else:
        function = f"<LinearFunction><coefficients>{scale:g} 0</coefficients></LinearFunction>"
        coordinates = coordinate
    return (f'<TransformAxis name="{name}"><coordinates>{coordinates}</coordinates>'
            f"<axis>{_vec(axis)}</axis>{function}</TransformAxis>")  # fmt: skip


def write_skel_legs_osim(
    reference: SkelReference,
    betas: np.ndarray,
    path: Path,
    whole_body: bool = False,
    head_marker: bool = True,
) -> Path:
    """Write the model (see module doc) for the SKEL body ``betas``; returns ``path``.

    ``whole_body`` adds the :data:`WELDED` bodies and (with ``head_marker``) a ``Top.Head``
    marker at the top of the SKEL body's rest-pose skin, so that the model has SKEL's
    segment lengths and stature.
    """
    to_osim = OPENSIM_TO_SKEL.T
    rest = reference.rest_joints(betas[None])[0]
    axes = reference.dof_axes(betas[None])[0]
    bodies, joints = [], []
    for body, coords, dofs, sign in JOINTS + (WELDED if whole_body else ()):
        bodies.append(f'<Body name="{body}"><mass>5</mass><mass_center>0 0 0</mass_center>'
                      "<inertia>0.05 0.05 0.05 0 0 0</inertia></Body>")  # fmt: skip
        index = JOINT_NAMES.index(body)
        parent = "ground" if index == 0 else JOINT_NAMES[PARENTS[index]]
        offset = np.zeros(3) if index == 0 else to_osim @ (rest[index] - rest[PARENTS[index]])
        used = [sign * (to_osim @ axes[k]) for k in reversed(dofs)]
        names = list(reversed(coords))
        rotation_axes = _complement(used)
        xml_axes = [
            _axis_xml(f"rotation{i + 1}", axis, names[i] if i < len(names) else None)
            for i, axis in enumerate(rotation_axes)
        ]
        for i, axis in enumerate(np.eye(3)):
            coordinate = TRANSLATIONS[i] if index == 0 else None
            xml_axes.append(_axis_xml(f"translation{i + 1}", axis, coordinate))
        coordinates = "".join(
            f'<Coordinate name="{c}"><default_value>0</default_value>'
            f"<range>-3.1 3.1</range></Coordinate>"
            for c in (coords + TRANSLATIONS if index == 0 else coords)
        )
        parent_path = "/ground" if parent == "ground" else f"/bodyset/{parent}"
        kind = "CustomJoint" if coords else "WeldJoint"
        transform = f"<SpatialTransform>{''.join(xml_axes)}</SpatialTransform>" if coords else ""
        joints.append(
            f'<{kind} name="{body}_joint">'
            f"<socket_parent_frame>{parent}_offset</socket_parent_frame>"
            f"<socket_child_frame>{body}_offset</socket_child_frame>"
            f"<coordinates>{coordinates}</coordinates>"
            "<frames>"
            f'<PhysicalOffsetFrame name="{parent}_offset"><socket_parent>{parent_path}'
            f"</socket_parent><translation>{_vec(offset)}</translation>"
            "<orientation>0 0 0</orientation></PhysicalOffsetFrame>"
            f'<PhysicalOffsetFrame name="{body}_offset"><socket_parent>/bodyset/{body}'
            "</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation>"
            "</PhysicalOffsetFrame></frames>"
            f"{transform}</{kind}>"
        )
    markers = ""
    if whole_body and head_marker:
        skin = reference.shaped_vertices(betas[None])[0]
        top = skin[np.argmax(skin[:, 1])] - rest[JOINT_NAMES.index("head")]
        markers = ('<MarkerSet name="markerset"><objects><Marker name="Top.Head">'
                   f"<socket_parent_frame>/bodyset/head</socket_parent_frame>"
                   f"<location>{_vec(to_osim @ top)}</location><fixed>true</fixed>"
                   "</Marker></objects></MarkerSet>")  # fmt: skip
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
        '<Model name="skel_legs"><gravity>0 -9.80665 0</gravity>'
        f'<BodySet name="bodyset"><objects>{"".join(bodies)}</objects></BodySet>'
        f'<JointSet name="jointset"><objects>{"".join(joints)}</objects></JointSet>'
        f"{markers}</Model></OpenSimDocument>\n"
    )
    return path


def opensim_coordinates(
    reference: SkelReference, betas: np.ndarray, poses: np.ndarray, trans: np.ndarray
) -> dict[str, np.ndarray]:
    """The model's coordinates (rad, m) for SKEL ``poses`` (N, 46) and ``trans`` (N, 3)."""
    out = {}
    for _, coords, dofs, sign in JOINTS:
        for name, k in zip(coords, dofs, strict=True):
            out[name] = sign * poses[:, k]
    pelvis = (trans + reference.rest_joints(betas[None])[0, 0]) @ OPENSIM_TO_SKEL
    for i, name in enumerate(TRANSLATIONS):
        out[name] = pelvis[:, i]
    assert set(out) <= set(DOF_NAMES) | set(TRANSLATIONS)
    return out

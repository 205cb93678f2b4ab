"""Bone meshes of the synthetic stand-in: one recognisable group of primitives per bone.

Each of the 24 bones (named after its SKEL joint) is a few shaped primitives (capsules,
scaled icospheres, tori) built in the T pose at β = 0 around the model's own rest joints,
then stored the way SKEL stores bones: in the bone's unposed frame with its joint at the
origin, ``v_template = Rk_iᵀ·(v_world - J_i)`` (the bone scale is 1 at β = 0), so that
the reference's alignment ``Rk_i·(s_i·v_template) + J_i`` puts it back in place.
"""

from __future__ import annotations

import numpy as np
import trimesh

from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.synthetic.recipe import ACROSS, FINGERS, Body

_Y = np.array([0.0, 1.0, 0.0])


def _capsule(a, b, radius: float) -> trimesh.Trimesh:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    mesh = trimesh.creation.capsule(height=max(length, 1e-4), radius=radius, count=[10, 6])
    frame = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], (b - a) / max(length, 1e-9))
    frame[:3, 3] = (a + b) / 2.0
    mesh.apply_transform(frame)
    return mesh


def _ellipsoid(centre, radii, subdivisions: int = 2) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh.vertices = mesh.vertices * np.asarray(radii) + np.asarray(centre)
    return mesh


def _ring(centre, half_width: float, half_depth: float, tube: float) -> trimesh.Trimesh:
    """A horizontal elliptic ring (a rib pair) around ``centre``."""
    mesh = trimesh.creation.torus(
        major_radius=1.0, minor_radius=tube / half_depth, major_sections=28, minor_sections=6
    )
    # torus lies in the XY plane; turn it horizontal (XZ) and stretch it to the ellipse
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    mesh.vertices = mesh.vertices * np.array([half_width, half_depth, half_depth])
    mesh.vertices += np.asarray(centre)
    return mesh


def _bone_parts(body: Body, joints: np.ndarray) -> dict[int, list[trimesh.Trimesh]]:
    """World-frame primitives of every bone, keyed by joint id (T pose, β = 0)."""
    j = joints
    u = float(np.linalg.norm(j[13] - j[0]) / 0.47)  # body length unit (1 for 1.75 m)
    parts: dict[int, list[trimesh.Trimesh]] = {i: [] for i in range(24)}
    hip_y = j[1, 1]
    # pelvis: iliac wings, sacrum, pelvic ring
    for sx in (-1.0, 1.0):
        parts[0].append(
            _ellipsoid(
                (sx * 0.075 * u, hip_y + 0.065 * u, -0.015 * u), (0.050 * u, 0.055 * u, 0.022 * u)
            )
        )
    parts[0].append(
        _ellipsoid(
            (0.0, j[11, 1] - 0.045 * u, j[11, 2] - 0.005 * u), (0.035 * u, 0.050 * u, 0.020 * u)
        )
    )
    parts[0].append(_ring((0.0, hip_y + 0.010 * u, 0.0), 0.075 * u, 0.050 * u, 0.010 * u))
    # spine: lumbar vertebrae, thoracic vertebrae and rib cage
    for t in np.linspace(0.0, 1.0, 5):
        c = j[11] + t * (j[12] - j[11]) + (0.0, 0.01 * u, 0.0)
        parts[11].append(_capsule(c - (0, 0.008 * u, 0), c + (0, 0.008 * u, 0), 0.018 * u))
        parts[11].append(_capsule(c, c + (0, -0.006 * u, -0.030 * u), 0.005 * u))
    for t in np.linspace(0.05, 0.95, 10):
        c = j[12] + t * (j[13] - j[12])
        parts[12].append(_capsule(c - (0, 0.006 * u, 0), c + (0, 0.006 * u, 0), 0.013 * u))
    chest_z = j[12, 2] + 0.055 * u
    for t in np.linspace(0.12, 0.88, 7):
        y = j[12, 1] + t * (j[13, 1] - j[12, 1])
        half_w = (0.105 - 0.045 * (t - 0.3) ** 2 * 3.0) * u
        parts[12].append(_ring((0.0, y, chest_z), half_w, 0.072 * u, 0.006 * u))
    parts[12].append(
        _capsule(
            (0, j[12, 1] + 0.11 * u, chest_z + 0.068 * u),
            (0, j[13, 1] - 0.035 * u, chest_z + 0.068 * u),
            0.010 * u,
        )
    )
    # head: cervical vertebrae, skull, jaw
    head_c, head_r = body.landmarks["head_centre"], body.landmarks["head_radii"]
    neck_base, skull_base = j[13], head_c + (0.0, -0.06 * u, -0.02 * u)
    for t in np.linspace(0.0, 1.0, 6):
        c = neck_base + t * (skull_base - neck_base)
        parts[13].append(_capsule(c - (0, 0.005 * u, 0), c + (0, 0.005 * u, 0), 0.012 * u))
    parts[13].append(_ellipsoid(head_c + (0.0, 0.008 * u, -0.004 * u), 0.86 * head_r, 3))
    parts[13].append(
        _ellipsoid(head_c + (0.0, -0.072 * u, 0.032 * u), (0.045 * u, 0.025 * u, 0.045 * u))
    )
    for side, (femur, tibia, talus, calcn, toes) in (
        (-1.0, (1, 2, 3, 4, 5)),
        (1.0, (6, 7, 8, 9, 10)),
    ):
        out = np.array([side, 0.0, 0.0])
        troch = j[femur] + out * 0.045 * u + (0.0, -0.015 * u, 0.0)
        parts[femur] += [
            _ellipsoid(j[femur], (0.022 * u,) * 3),
            _capsule(j[femur], troch, 0.014 * u),
            _capsule(troch, j[tibia] + (0.0, 0.03 * u, 0.0), 0.014 * u),
            _ellipsoid(j[tibia] + out * 0.020 * u + (0, 0.012 * u, -0.005 * u), (0.019 * u,) * 3),
            _ellipsoid(j[tibia] - out * 0.020 * u + (0, 0.012 * u, -0.005 * u), (0.019 * u,) * 3),
        ]
        parts[tibia] += [
            _ellipsoid(j[tibia] + (0.0, -0.018 * u, 0.0), (0.036 * u, 0.014 * u, 0.030 * u)),
            _capsule(
                j[tibia] + (0.0, -0.02 * u, 0.005 * u), j[talus] + (0.0, 0.02 * u, 0.0), 0.012 * u
            ),
            _capsule(
                j[tibia] + out * 0.028 * u + (0.0, -0.03 * u, -0.012 * u),
                j[talus] + out * 0.024 * u + (0.0, 0.0, -0.008 * u),
                0.006 * u,
            ),
            _ellipsoid(j[talus] - out * 0.018 * u + (0.0, 0.005 * u, 0.0), (0.009 * u,) * 3),
        ]
        parts[talus].append(
            _ellipsoid(j[talus] + (0.0, -0.004 * u, 0.006 * u), (0.017 * u, 0.013 * u, 0.024 * u))
        )
        parts[calcn].append(
            _capsule(
                j[calcn] + (0.0, 0.004 * u, -0.010 * u),
                j[calcn] + (0.0, 0.010 * u, 0.035 * u),
                0.015 * u,
            )
        )
        for dx in np.linspace(-0.024, 0.024, 5):
            start = j[calcn] + (side * dx * 0.5 * u, 0.014 * u, 0.045 * u)
            parts[calcn].append(
                _capsule(start, j[toes] + (side * dx * u, 0.004 * u, -0.004 * u), 0.005 * u)
            )
            parts[toes].append(
                _capsule(
                    j[toes] + (side * dx * u, 0.004 * u, 0.004 * u),
                    j[toes] + (side * dx * 0.6 * u, 0.003 * u, (0.040 - 0.25 * abs(dx)) * u),
                    0.0042 * u,
                )
            )
    hand_len = float(body.landmarks["hand_length"])
    for side, (scap, hum, ulna, radius, hand) in (
        (-1.0, (14, 15, 16, 17, 18)),
        (1.0, (19, 20, 21, 22, 23)),
    ):
        out = np.array([side, 0.0, 0.0])
        parts[scap] += [
            _ellipsoid(
                j[scap] + out * 0.030 * u + (0.0, -0.045 * u, -0.008 * u),
                (0.042 * u, 0.060 * u, 0.007 * u),
            ),
            _capsule(
                (side * 0.020 * u, j[13, 1] - 0.020 * u, chest_z + 0.060 * u),
                j[hum] + out * 0.005 * u + (0.0, 0.025 * u, 0.010 * u),
                0.007 * u,
            ),
        ]
        parts[hum] += [
            _ellipsoid(j[hum], (0.022 * u,) * 3),
            _capsule(j[hum], j[ulna] - out * 0.02 * u, 0.012 * u),
            _ellipsoid(j[ulna] - out * 0.006 * u, (0.012 * u, 0.014 * u, 0.028 * u)),
        ]
        wrist = j[hand]
        parts[ulna] += [
            _ellipsoid(j[ulna] + (0.0, 0.0, -0.012 * u), (0.012 * u,) * 3),
            _capsule(
                j[ulna] + out * 0.01 * u + (0.0, 0.0, -0.010 * u),
                wrist + (0.0, 0.0, -0.012 * u),
                0.007 * u,
            ),
        ]
        parts[radius] += [
            _ellipsoid(j[radius], (0.010 * u,) * 3),
            _capsule(j[radius], wrist + (0.0, 0.0, 0.012 * u), 0.008 * u),
        ]
        parts[hand].append(
            _ellipsoid(
                wrist + out * 0.022 * u + (0.0, -0.004 * u, 0.0), (0.016 * u, 0.009 * u, 0.026 * u)
            )
        )
        knuckle = wrist + out * (0.50 * hand_len) + (0.0, -0.004 * u, 0.0)
        for offset, length in FINGERS.values():
            base = knuckle + ACROSS * offset * u
            tip = (
                knuckle
                + ACROSS * offset * 0.7 * u
                + out * (length * hand_len - 0.016 * u)
                + (0.0, -0.007 * u, 0.0)
            )
            parts[hand].append(
                _capsule(wrist + out * 0.035 * u + ACROSS * offset * 0.7 * u, base, 0.0045 * u)
            )  # metacarpal
            parts[hand].append(_capsule(base, tip, 0.0042 * u))  # phalanges
        thumb_a = wrist + out * 0.030 * u + (0.0, -0.008 * u, 0.020 * u)
        parts[hand].append(
            _capsule(thumb_a, thumb_a + out * 0.045 * u + (0.0, -0.007 * u, 0.024 * u), 0.006 * u)
        )
    return parts


def bone_meshes(body: Body, joints: np.ndarray) -> list[trimesh.Trimesh]:
    """The 24 bone meshes in the T pose at β = 0 (world frame), in joint order."""
    parts = _bone_parts(body, joints)
    return [trimesh.util.concatenate(parts[i]) for i in range(24)]


def skeleton_arrays(
    body: Body, joints: np.ndarray, rk: np.ndarray
) -> dict[str, np.ndarray | list[str]]:
    """``skel_template_v/f``, ``skel_weights(_rigid)`` and ``bone_names`` of the model.

    ``joints`` (24, 3) are the rest joints and ``rk`` (24, 3, 3) the bone orientations at
    β = 0. ``skel_weights`` equals the rigid one except over the lumbar spine and rib cage,
    where it blends lumbar_body and thorax by height around the thoracolumbar joint.
    """
    meshes = bone_meshes(body, joints)
    verts, faces, owner = [], [], []
    offset = 0
    for i, mesh in enumerate(meshes):
        local = (mesh.vertices - joints[i]) @ rk[i]  # Rk_iᵀ·(v - J_i), row form
        verts.append(local)
        faces.append(mesh.faces + offset)
        owner.append(np.full(len(local), i))
        offset += len(local)
    world = np.concatenate([m.vertices for m in meshes])
    owner = np.concatenate(owner)
    rigid = np.zeros((len(owner), 24))
    rigid[np.arange(len(owner)), owner] = 1.0
    blended = rigid.copy()
    spine = np.isin(owner, (11, 12))
    s = np.clip((world[spine, 1] - (joints[12, 1] - 0.05)) / 0.10, 0.0, 1.0)
    blended[spine, 11], blended[spine, 12] = 1.0 - s, s
    return {
        "skel_template_v": np.concatenate(verts),
        "skel_template_f": np.concatenate(faces).astype(np.int64),
        "skel_weights": blended,
        "skel_weights_rigid": rigid,
        "bone_names": list(JOINT_NAMES),
    }

"""Where an OpenSim body's path points and wrap surfaces go on a SKEL body of shape β.

The OpenSim conversion's bone correspondence (:class:`skel2mjcf.convert.opensim_fit.Mapping`)
names the SKEL bone of each OpenSim body, and its calibration
(:func:`skel2mjcf.convert.opensim_fit.calibrate`) finds SKEL's pose ``q_n`` that matches
the OpenSim model's neutral pose, bone by bone. A point on OpenSim body ``b`` is placed on
the SKEL bone ``j`` of ``b`` by its offset from a landmark both skeletons share, the
**anchor** (:data:`ANCHORS`: the hip centre for the femur, the knee centre for the tibia,
the midpoint of the hip centres for the pelvis, ...), scaled by the ratio of a segment
length of the bone (thigh, shank, foot, hip width):

    x_site(q_n) = A_skel(q_n) + s_j · W · (x_osim - A_osim)        (MuJoCo world)

with ``W`` OpenSim ground → MuJoCo world (:data:`OPENSIM_TO_MUJOCO`), then expressed in the
frame of MuJoCo body ``j`` at ``q_n``. On the tibia the map also carries the far joint,
the ankle, onto SKEL's (:data:`FAR_JOINTS`), by a shear along the shank:

    x_site(q_n) += clip(t, 0, 1) · e,   t = (x_osim - A_osim)·d / |d|²,   e = d_skel - s_j · W · d

with ``d`` OpenSim's knee → ankle and ``d_skel`` SKEL's at ``q_n``. The calibration cannot
make SKEL's shank point along OpenSim's and the knee and ankle axes agree at once (on
Rajagopal 2016 the stand-in's shank is 6° off OpenSim's, its ankle 41 mm from where the
knee-anchored map puts OpenSim's), so without the shear the points at the foot of the
tibia, behind and in front of the malleoli, where the muscles crossing the ankle pass,
would sit off the ankle by that much; with it a point near either joint keeps its offset
from that joint.

Since SKEL's bones at ``q_n`` are the OpenSim bones turned by the calibration offsets,
the site keeps its place on the bone at every pose and for every β: on a taller body the
femur's points slide down the longer femur in proportion. ``s_j`` = SKEL segment length /
OpenSim segment length; where the OpenSim model lacks a segment's end bodies, the
leg-length ratio (:func:`leg_scale`). The patella, which OpenSim moves with the knee
through a coupled joint, rides on the tibia (the patellar ligament is inextensible),
anchored at the knee like the tibia.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.convert.frames import OPENSIM_TO_SKEL
from skel2mjcf.convert.opensim_fit import SIDES, Mapping, leg_scale
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.mjcf.kinematic_tree import SKEL_TO_MUJOCO
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import JOINT_NAMES

#: OpenSim ground directions → MuJoCo world directions.
OPENSIM_TO_MUJOCO = SKEL_TO_MUJOCO @ OPENSIM_TO_SKEL


def _sided(table: dict[str, tuple]) -> dict[str, tuple]:
    out = {}
    for key, value in table.items():
        for side in SIDES if "{s}" in key else ("",):
            out[key.format(s=side)] = tuple(tuple(v.format(s=side) for v in item) for item in value)
    return out


#: SKEL bone → (anchor joints, scale segment's two joints). The anchor is the mean of the
#: anchor joints' centres on both skeletons; on the OpenSim side an anchor joint is the
#: corresponding body's joint centre, else that of a body of the same name, else the
#: bone's own (SKEL's lumbar joint: the back joint of a one-piece OpenSim torso).
ANCHORS = _sided({
    "pelvis": (("femur_r", "femur_l"), ("femur_r", "femur_l")),
    "femur_{s}": (("femur_{s}",), ("femur_{s}", "tibia_{s}")),
    "tibia_{s}": (("tibia_{s}",), ("tibia_{s}", "talus_{s}")),
    "talus_{s}": (("talus_{s}",), ("calcn_{s}", "toes_{s}")),
    "calcn_{s}": (("talus_{s}",), ("calcn_{s}", "toes_{s}")),
    "toes_{s}": (("talus_{s}",), ("calcn_{s}", "toes_{s}")),
    "thorax": (("lumbar_body",), ("femur_r", "humerus_r")),
})  # fmt: skip
#: SKEL bone → its far joint, carried onto SKEL's by a shear along the bone (module doc).
#: Not the femur: its knee end is off by less (16 mm on Rajagopal 2016), and shearing it
#: moves the hip muscles' insertions along the shaft, which costs more at the hip than it
#: gains at the knee (``docs/muscles.md``).
FAR_JOINTS = {f"tibia_{s}": f"talus_{s}" for s in SIDES}
#: OpenSim bodies outside the conversion's correspondence → the SKEL bone they ride on.
RIDERS = {f"patella_{s}": f"tibia_{s}" for s in SIDES}
LEG_BONES = tuple(b for b in ANCHORS if b != "thorax")


@dataclass(frozen=True)
class BodyPlacement:
    """How points of one OpenSim body map onto MuJoCo body ``body`` (a SKEL bone).

    ``osim_anchor`` (OpenSim ground at its neutral pose) and ``anchor`` (MuJoCo world at
    SKEL's neutral pose ``q_n``) are the shared landmark, m; ``origin`` and ``rotation``
    the MuJoCo body's frame at ``q_n``; ``scale`` the segment-length ratio ``s_j``;
    ``span`` the OpenSim segment from the anchor to the far joint (ground, m; zero when
    the bone has no far joint) and ``span_error`` how far SKEL's far joint lies from where
    the scaled map puts OpenSim's (MuJoCo world, m), which the shear removes.
    """

    body: str
    osim_anchor: np.ndarray
    anchor: np.ndarray
    origin: np.ndarray
    rotation: np.ndarray
    scale: float
    span: np.ndarray
    span_error: np.ndarray

    def along(self, ground: np.ndarray) -> float:
        """How far an OpenSim ground point ``ground`` (neutral pose) lies along the span,
        from the anchor (0) to the far joint (1), clipped to [0, 1]; 0 without a span."""
        length_sq = float(self.span @ self.span)
        if length_sq == 0:
            return 0.0
        return float(np.clip((ground - self.osim_anchor) @ self.span / length_sq, 0.0, 1.0))

    def position(self, ground: np.ndarray) -> np.ndarray:
        """Body-frame position (3,) of an OpenSim ground point ``ground`` (neutral pose)."""
        offset = ground - self.osim_anchor
        world = (
            self.anchor + self.scale * OPENSIM_TO_MUJOCO @ offset
            + self.along(ground) * self.span_error
        )  # fmt: skip
        return self.rotation.T @ (world - self.origin)

    def orientation(self, frame: np.ndarray) -> np.ndarray:
        """Body-frame axes (3, 3) of an OpenSim ground frame ``frame`` (neutral pose)."""
        return self.rotation.T @ OPENSIM_TO_MUJOCO @ frame


def skel_bone_of(osim_body: str, mapping: Mapping) -> str | None:
    """The SKEL bone carrying the points of OpenSim body ``osim_body``, or None."""
    for bone, body in mapping.bodies.items():
        if body == osim_body and bone in ANCHORS:
            return bone
    return RIDERS.get(osim_body) if RIDERS.get(osim_body) in mapping.bodies else None


def _osim_body(joint: str, own: str, mapping: Mapping, bodies: dict) -> str:
    """The OpenSim body whose joint centre stands for SKEL joint ``joint`` (see ANCHORS)."""
    return mapping.bodies.get(joint) or (joint if joint in bodies else own)


def body_placements(
    osim_bodies: set[str],
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    betas: np.ndarray,
    model: mujoco.MjModel,
    pose_mapping: PoseMapping,
    neutral_pose: np.ndarray,
    carriers: dict[str, tuple[str, str]] | None = None,
) -> dict[str, BodyPlacement]:
    """Placement of each OpenSim body in ``osim_bodies`` that has a SKEL bone (the others
    are left out), for the compiled MuJoCo ``model`` of ``betas`` and SKEL's neutral pose
    ``neutral_pose`` (46,). ``carriers`` gives OpenSim bodies their own MuJoCo body
    (OpenSim body → (SKEL bone whose anchor and scale it uses, MuJoCo body)): a coupled
    patella."""
    carriers = carriers or {}
    anchor_names = {j for joints, _ in ANCHORS.values() for j in joints}
    names = tuple(
        sorted(
            set(mapping.bodies.values()) | ((osim_bodies | anchor_names) & set(kinematics.bodies))
        )
    )
    neutral = kinematics.default_pose(names)
    osim_centre = {name: neutral.centres[0, k] for k, name in enumerate(names)}
    rest = reference.rest_joints(np.asarray(betas)[None])[0]
    fallback_scale = leg_scale(reference, betas, neutral, mapping)
    data = mujoco.MjData(model)
    data.qpos[:] = pose_mapping.qpos_from_skel(neutral_pose[None])[0]
    mujoco.mj_kinematics(model, data)
    out = {}
    for osim_body in sorted(osim_bodies):
        bone, carrier = carriers.get(osim_body, (skel_bone_of(osim_body, mapping), None))
        if bone is None:
            continue
        own = mapping.bodies.get(bone, osim_body)
        anchor_joints, (a, b) = ANCHORS[bone]
        osim_anchor = np.mean(
            [osim_centre[_osim_body(j, own, mapping, osim_centre)] for j in anchor_joints], axis=0
        )
        anchor = np.mean([data.body(j).xpos for j in anchor_joints], axis=0)
        scale = fallback_scale
        if {a, b} <= set(mapping.bodies):
            osim_length = np.linalg.norm(
                osim_centre[mapping.bodies[b]] - osim_centre[mapping.bodies[a]]
            )
            skel_length = np.linalg.norm(rest[JOINT_NAMES.index(b)] - rest[JOINT_NAMES.index(a)])
            scale = float(skel_length / osim_length)
        span, span_error = np.zeros(3), np.zeros(3)
        far = FAR_JOINTS.get(bone)
        if far in mapping.bodies:
            span = osim_centre[mapping.bodies[far]] - osim_anchor
            span_error = data.body(far).xpos - anchor - scale * OPENSIM_TO_MUJOCO @ span
        body = data.body(carrier or bone)
        out[osim_body] = BodyPlacement(
            body.name, osim_anchor, anchor, body.xpos.copy(), body.xmat.reshape(3, 3).copy(),
            scale, span, span_error,
        )  # fmt: skip
    return out

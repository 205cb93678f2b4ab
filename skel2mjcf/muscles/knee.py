"""The tibia's knee end as OpenSim moves it: a body under the SKEL tibia coupled to the knee.

SKEL's knee is a hinge. Rajagopal 2016's and gait2392's tibiae also translate with
flexion (the femoral condyles roll and glide) and turn about their own axis, and their
flexion axis is not SKEL's calibrated one (11° apart on Rajagopal 2016 and the stand-in).
The muscles that cross the knee and attach near it (hamstrings, the quadriceps' patellar
tendon, gracilis, sartorius) take their moment arms about the knee from that motion.

So where OpenSim's tibia moves otherwise than SKEL's, relative to the femur, a coupled body
``<tibia>_knee`` (:mod:`skel2mjcf.muscles.coupled_bodies`) hangs from the SKEL tibia and
carries the tibia's path points and wrap surfaces of those muscles
(:func:`follows_the_knee`). Its frame is OpenSim's tibia frame placed by the femur's map
(:mod:`skel2mjcf.muscles.placement`), so that in the femur's frame these points are where
OpenSim's are, scaled like the femur's own points, at every knee angle: with the SKEL
tibia's frame at knee angle ``s`` in the femur's (``R_t(s)``, ``o_t(s)``) and OpenSim's
tibia frame mapped there (``M(θ)``, ``o(θ)``, ``θ = ±s``), the body sits at
``R_t(s)ᵀ·(o(θ) - o_t(s))`` turned by ``Q(s) = R_t(s)ᵀ·M(θ)·M(0)ᵀ·R_t(0)``: three slides
along the tibia's axes, then three hinges about the body's x, y and z axes (``Q``'s
intrinsic XYZ angles), each a quartic of the knee angle. The tibia's other points and
surfaces (below its middle, or of muscles that cross only the ankle) stay on the SKEL
tibia, so the ankle keeps its own geometry.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.opensim_fit import SIDES, Mapping
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.muscles.coupled_bodies import (
    CoupledBody,
    Motion,
    add_coupled_body,
    coordinate_sign,
    knee_samples,
    remap,
)
from skel2mjcf.muscles.osim_muscles import OsimMuscle
from skel2mjcf.muscles.placement import BodyPlacement
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES

#: SKEL bones at or below the knee: a muscle with a point on any other bone crosses it.
BELOW_KNEE = {f"{bone}_{s}" for bone in ("tibia", "talus", "calcn", "toes") for s in SIDES}
#: A tibia point follows the knee up to this fraction of the way from the knee to the ankle.
PROXIMAL = 0.5
_EULER = "XYZ"  # intrinsic: the order MuJoCo composes a body's hinges in


def knee_body_name(tibia: str) -> str:
    """The MuJoCo body that carries the knee end of SKEL bone ``tibia``."""
    return f"{tibia}_knee"


def _tibia_in_femur(
    built: BuiltModel, femur: str, tibia: str, knee: str, s: np.ndarray, neutral: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The SKEL tibia's origin (K, 3) and axes (K, 3, 3) in the femur body's frame at knee
    angles ``s``, the other DOFs at the neutral pose."""
    model = built.spec.compile()
    data = mujoco.MjData(model)
    poses = np.repeat(neutral[None], len(s), axis=0)
    poses[:, DOF_NAMES.index(knee)] = s
    origins, axes = np.empty((len(s), 3)), np.empty((len(s), 3, 3))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses)):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        frame = data.body(femur).xmat.reshape(3, 3)
        axes[row] = frame.T @ data.body(tibia).xmat.reshape(3, 3)
        origins[row] = frame.T @ (data.body(tibia).xpos - data.body(femur).xpos)
    return origins, axes


def add_coupled_knees(
    built: BuiltModel,
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    placements: dict[str, BodyPlacement],
    neutral: np.ndarray,
) -> list[CoupledBody]:
    """Add a knee body (see module doc) under each SKEL tibia whose OpenSim tibia is in
    ``placements``, moved by one knee coordinate SKEL has, and moves otherwise than SKEL's
    relative to the femur; rebuilds ``built.mapping`` and the keyframes. ``neutral``: SKEL's
    pose (46,) matching the OpenSim model's neutral pose."""
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    planned = []  # every side's motion first: the SKEL tibiae are posed before any body is added
    for side in SIDES:
        tibia, femur = f"tibia_{side}", f"femur_{side}"
        osim_tibia, osim_femur = mapping.bodies.get(tibia), mapping.bodies.get(femur)
        if osim_tibia not in placements or osim_femur not in placements:
            continue
        moving = kinematics.coordinates_moving(osim_tibia)
        if len(moving) != 1 or moving[0] not in DOF_NAMES:
            continue
        knee = moving[0]
        s = knee_samples(knee)
        values = {c: np.zeros(len(s)) for c in kinematics.defaults}
        values[knee] = coordinate_sign(knee, kinematics, axes) * s
        poses = kinematics.body_poses((osim_tibia,), values)
        femur_map = placements[osim_femur]
        origins = np.array([femur_map.position(p) for p in poses.origins[:, 0]])
        frames = np.array([femur_map.orientation(r) for r in poses.rotations[:, 0]])
        skel_origins, skel_axes = _tibia_in_femur(built, femur, tibia, knee, s, neutral)
        at_zero = int(np.flatnonzero(s == 0.0)[0])
        offsets = np.einsum("kji,kj->ki", skel_axes, origins - skel_origins)
        turns = np.swapaxes(skel_axes, 1, 2) @ frames @ frames[at_zero].T @ skel_axes[at_zero]
        angles = Rotation.from_matrix(turns).as_euler(_EULER)
        name = knee_body_name(tibia)
        motions = [Motion(f"{name}_t{i}", np.eye(3)[i], offsets[:, i], True) for i in range(3)]
        motions += [Motion(f"{name}_r{i}", np.eye(3)[i], angles[:, i], False) for i in range(3)]
        planned.append((osim_tibia, name, tibia, offsets[at_zero], knee, s, motions))
    out = [b for b in (add_coupled_body(built, *plan) for plan in planned) if b is not None]
    remap(built, out)
    return out


def knee_carriers(knees: list[CoupledBody]) -> dict[str, tuple[str, str]]:
    """The ``carriers`` of :func:`skel2mjcf.muscles.placement.body_placements` that place
    OpenSim tibia points on the knee bodies by the femur's map."""
    return {k.osim_body: (k.parent.replace("tibia", "femur"), k.body) for k in knees}


def point_placement(
    muscle: OsimMuscle, body: str, ground: np.ndarray, placements: dict[str, BodyPlacement],
    knee_ends: dict[str, BodyPlacement],
) -> BodyPlacement:  # fmt: skip
    """The placement of a path point or wrap surface centre of ``muscle`` on OpenSim body
    ``body`` at ``ground`` (neutral pose, m): its body's, or the knee body's
    (``knee_ends``, by OpenSim tibia) where it :func:`follows_the_knee`."""
    placement, knee_end = placements[body], knee_ends.get(body)
    if knee_end is not None and follows_the_knee(muscle, ground, placements, placement):
        return knee_end
    return placement


def follows_the_knee(
    muscle: OsimMuscle, ground: np.ndarray, placements: dict[str, BodyPlacement],
    tibia: BodyPlacement,
) -> bool:  # fmt: skip
    """Whether a path point or wrap surface centre of ``muscle`` on the OpenSim tibia placed
    by ``tibia``, at ``ground`` (OpenSim ground, neutral pose, m), goes on the knee body:
    the muscle crosses the knee (a point on a bone above it) and ``ground`` lies on the
    tibia's upper part (:data:`PROXIMAL`)."""
    crosses = any(placements[p.body].body not in BELOW_KNEE for p in muscle.points)
    return crosses and tibia.along(ground) < PROXIMAL

"""A patella that follows the knee: a MuJoCo body whose joints are coupled to the knee hinge.

Rajagopal 2016 and its family hang each patella from the femur on a joint of its own whose
coordinate a ``CoordinateCouplerConstraint`` makes a function of the knee angle. MuJoCo
does the same with a coupled body (:mod:`skel2mjcf.muscles.coupled_bodies`): a body
``patella_<side>`` under the SKEL femur, with up to three slides along the femur body's
axes and one hinge (about the patella's own rotation axis, taken from OpenSim), each held
to the knee hinge by a quartic. The functions come from OpenSim's own kinematics: the
patella's origin and orientation in the femur's frame at the knee samples, placed on the
SKEL femur like a femur point (:mod:`skel2mjcf.muscles.placement`) and taken relative to
the knee at 0.

A patella whose joint is not coupled to one knee coordinate that SKEL has stays a rider
on the tibia (:data:`skel2mjcf.muscles.placement.RIDERS`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.opensim_fit import Mapping
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.muscles.coupled_bodies import (
    CoupledBody,
    Motion,
    add_coupled_body,
    mapped_motion,
    remap,
)
from skel2mjcf.muscles.placement import RIDERS, BodyPlacement
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES


def _knee_of(osim_body: str, kinematics: OpenSimModel) -> str | None:
    """The one knee coordinate (a SKEL DOF name) that drives ``osim_body``'s joint, or None."""
    drivers = set()
    for coordinate in kinematics.coordinates_moving(osim_body):
        coupler = kinematics.couplers.get(coordinate)
        if coupler is None:
            return None
        drivers |= set(coupler.independent)
    knee = drivers.pop() if len(drivers) == 1 else None
    return knee if knee in DOF_NAMES else None


def add_coupled_patellae(
    built: BuiltModel,
    kinematics: OpenSimModel,
    mapping: Mapping,
    reference: SkelReference,
    placements: dict[str, BodyPlacement],
) -> list[CoupledBody]:
    """Add a coupled patella body for each OpenSim patella in ``placements`` that the model
    couples to a knee (see module doc); rebuilds ``built.mapping`` and the keyframes."""
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    out = []
    for osim_body, tibia in RIDERS.items():
        femur = tibia.replace("tibia", "femur")
        knee = _knee_of(osim_body, kinematics) if osim_body in placements else None
        if knee is None or femur not in mapping.bodies or tibia not in mapping.bodies:
            continue
        s, origins, frames = mapped_motion(
            osim_body, knee, kinematics, axes, placements[mapping.bodies[femur]]
        )
        at_zero = int(np.flatnonzero(s == 0.0)[0])
        relative = Rotation.from_matrix(frames @ frames[at_zero].T).as_rotvec()
        turn = relative[np.argmax(np.linalg.norm(relative, axis=1))]
        hinge_axis = turn / max(np.linalg.norm(turn), 1e-12)
        name = osim_body
        motions = [Motion(f"{name}_t{i}", np.eye(3)[i], origins[:, i], True) for i in range(3)]
        motions.append(Motion(f"{name}_r", hinge_axis, relative @ hinge_axis, False))
        body = add_coupled_body(built, osim_body, name, femur, origins[at_zero], knee, s, motions)
        if body is not None:
            out.append(body)
    remap(built, out)
    return out

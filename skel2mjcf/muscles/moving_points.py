"""Moving path points: a MuJoCo body per point, sliding on its bone with its coordinate.

gait2392's quadriceps reach the tibia through a ``MovingPathPoint`` whose place on the tibia
is a spline of the knee angle (it stands in for the patella, which the model lacks). A
MuJoCo site does not move on its body, so each such point rides at the origin of a body of
its own, ``<site>_moving`` (:func:`~skel2mjcf.muscles.paths.moving_body_name`), under the
body its site would be on (:meth:`~skel2mjcf.muscles.paths.PathPlacements.of`), with three
slides along that body's axes coupled to the SKEL DOF of the point's coordinate
(:mod:`skel2mjcf.muscles.coupled_bodies`). The slides follow the point's track on its
OpenSim body (:meth:`~skel2mjcf.muscles.osim_muscles.OsimMuscleModel.moving_track`),
placed as the body's fixed points are. A point moved by a coordinate that is not a SKEL DOF
stays where it is at the neutral pose.
"""

from __future__ import annotations

import numpy as np

from skel2mjcf.convert.opensim_fit import Mapping
from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.muscles.coupled_bodies import (
    CoupledBody,
    Motion,
    add_coupled_body,
    coordinate_sign,
    dof_samples,
    remap,
)
from skel2mjcf.muscles.osim_muscles import OsimMuscle, OsimMuscleModel
from skel2mjcf.muscles.paths import PathPlacements, moving_body_name, site_name
from skel2mjcf.muscles.placement import skel_bone_of
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES


def add_moving_points(
    built: BuiltModel,
    source: OsimMuscleModel,
    muscles: list[OsimMuscle],
    mapping: Mapping,
    reference: SkelReference,
    where: PathPlacements,
) -> dict[tuple[str, int], CoupledBody]:
    """Add a body (see module doc) for every moving path point of ``muscles`` whose
    coordinate is a SKEL DOF and whose track moves, by (muscle name, point index); rebuilds
    ``built.mapping`` and the keyframes."""
    axes = reference.dof_axes(np.asarray(built.betas)[None])[0]
    out = {}
    for muscle in muscles:
        for k, point in enumerate(muscle.points):
            coordinate = point.moved_by
            if coordinate not in DOF_NAMES:
                continue
            s = dof_samples(coordinate)
            sign = coordinate_sign(coordinate, source.kinematics, axes)
            track = source.moving_track(muscle.name, k, sign * s)
            placement = where.of(muscle, point.body, point.ground)
            local = np.array([placement.position(g) for g in track])
            at_zero = int(np.flatnonzero(s == 0.0)[0])
            name = moving_body_name(site_name(muscle, k))
            motions = [Motion(f"{name}_t{i}", np.eye(3)[i], local[:, i], True) for i in range(3)]
            body = add_coupled_body(
                built, point.body, name, placement.body, local[at_zero], coordinate, s, motions,
                bone=skel_bone_of(point.body, mapping),
            )  # fmt: skip
            if body is not None:
                out[(muscle.name, k)] = body
    remap(built, list(out.values()))
    return out

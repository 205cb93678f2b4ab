"""``add_muscles()``: a user's OpenSim muscles on a built SKEL body (:class:`BuiltModel`).

Steps: read the muscles at the OpenSim model's neutral pose
(:mod:`~skel2mjcf.muscles.osim_muscles`), keep the chosen set (:data:`MUSCLE_SETS`),
calibrate SKEL's neutral pose on the OpenSim model and place every path point and wrap
surface on its SKEL bone (:mod:`~skel2mjcf.muscles.placement`), add a patella body coupled
to the knee where the OpenSim model couples its patella (:mod:`~skel2mjcf.muscles.patella`)
and bodies carrying the tibia's knee end and the calcaneus's ankle end where OpenSim's bones
move otherwise than SKEL's hinges (:mod:`~skel2mjcf.muscles.joint_ends`), and a body per
moving path point (:mod:`~skel2mjcf.muscles.moving_points`; each rebuilds the pose mapping
and the keyframes), write sites, wrapping geoms and spatial tendons
(:mod:`~skel2mjcf.muscles.paths`), sweep the tendons over the joint ranges
(:mod:`~skel2mjcf.muscles.sampling`), add one ``<muscle>`` actuator per tendon with
the mapped parameters, its force-length shape fitted to OpenSim's static forces
(:mod:`~skel2mjcf.muscles.parameters`), and remove the torque
motors of the hinges a muscle crosses: the motors left are the reserve actuators of the
DOFs no muscle crosses (arms, trunk, ...). The simulation options are set again (muscles
have activation dynamics: the ``implicitfast`` integrator).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from skel2mjcf.convert.opensim_fit import Mapping, calibrate
from skel2mjcf.mjcf.assemble import BuiltModel
from skel2mjcf.mjcf.scene import configure_options
from skel2mjcf.muscles.coupled_bodies import CoupledBody
from skel2mjcf.muscles.joint_ends import EndPlacement, add_joint_ends, end_carriers, joint_end_of
from skel2mjcf.muscles.moving_points import add_moving_points
from skel2mjcf.muscles.osim_muscles import OsimMuscle, OsimMuscleModel
from skel2mjcf.muscles.parameters import (
    FVMAX,
    LMIN,
    MuscleParameters,
    fit_force_length,
    muscle_parameters,
)
from skel2mjcf.muscles.patella import add_coupled_patellae
from skel2mjcf.muscles.paths import PathPlacements, PathStats, add_muscle_path
from skel2mjcf.muscles.placement import LEG_BONES, BodyPlacement, body_placements, skel_bone_of
from skel2mjcf.muscles.sampling import sweep_tendons
from skel2mjcf.skel.forward import SkelReference

#: ``legs``: muscles whose every path point is on a pelvis or leg bone; ``all``: every
#: muscle whose path points are all on bodies with a SKEL bone (adds the trunk's).
MUSCLE_SETS = ("legs", "all")


@dataclass
class MuscleSummary:
    """What :func:`add_muscles` built: the muscles (their parameters), the OpenSim muscles
    left out (name → why), the hinges the muscles cross (no motor), the reserve motors,
    the wrap surfaces dropped, the coupled patellae, the joint-end bodies and the bodies of
    the moving path points."""

    source: str
    muscle_set: str
    parameters: list[MuscleParameters]
    skipped: dict[str, str]
    crossed: tuple[str, ...]
    reserves: tuple[str, ...]
    dropped_wraps: list[str] = field(default_factory=list)
    patellae: list[CoupledBody] = field(default_factory=list)
    joint_ends: list[CoupledBody] = field(default_factory=list)
    moving_points: list[CoupledBody] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-able record for ``model.json``."""
        return {
            "source": self.source,
            "muscle_set": self.muscle_set,
            "muscles": [asdict(p) for p in self.parameters],
            "skipped": self.skipped,
            "crossed_dofs": list(self.crossed),
            "reserve_actuators": list(self.reserves),
            "dropped_wraps": self.dropped_wraps,
            "coupled_patellae": _fit_errors(self.patellae),
            "joint_ends": _fit_errors(self.joint_ends),
            "moving_points": _fit_errors(self.moving_points),
        }

    def format_line(self) -> str:
        return (
            f"muscles: {len(self.parameters)} from {Path(self.source).name} ({self.muscle_set}), "
            f"{len(self.skipped)} left out; {len(self.crossed)} DOFs crossed, "
            f"{len(self.reserves)} reserve motors"
        )


def _fit_errors(bodies: list[CoupledBody]) -> dict[str, dict[str, float]]:
    """Body → joint → its quartic's worst error (m or rad)."""
    return {
        b.body: dict(zip((j.name for j in b.joints), b.fit_errors, strict=True)) for b in bodies
    }


def _selected(
    muscles: list[OsimMuscle], mapping: Mapping, muscle_set: str
) -> tuple[list[OsimMuscle], dict[str, str]]:
    keep, skipped = [], {}
    for muscle in muscles:
        bones = {
            b: skel_bone_of(b, mapping) for b in muscle.bodies | {w.body for w in muscle.wraps}
        }
        missing = sorted(b for b, bone in bones.items() if bone is None)
        if missing:
            skipped[muscle.name] = f"no SKEL bone for {', '.join(missing)}"
        elif len(muscle.points) < 2:
            skipped[muscle.name] = "fewer than two active path points"
        elif muscle_set == "legs" and not set(bones.values()) <= set(LEG_BONES):
            skipped[muscle.name] = "not a leg muscle"
        else:
            keep.append(muscle)
    return keep, skipped


def _load(
    osim_path: str | os.PathLike, muscle_set: str
) -> tuple[OsimMuscleModel, Mapping, list[OsimMuscle], dict[str, str]]:
    """The OpenSim model, its bone correspondence, the muscles of the set and those left
    out (name → why)."""
    if muscle_set not in MUSCLE_SETS:
        raise ValueError(f"muscle_set={muscle_set!r}: expected one of {', '.join(MUSCLE_SETS)}")
    source = OsimMuscleModel(osim_path)
    mapping = Mapping.of(source.kinematics)
    muscles, skipped = _selected(source.muscles(), mapping, muscle_set)
    if not muscles:
        raise ValueError(f"{osim_path}: no {muscle_set} muscle with every point on a SKEL bone")
    return source, mapping, muscles, skipped


def check_muscle_source(osim_path: str | os.PathLike, muscle_set: str) -> int:
    """How many muscles of ``muscle_set`` the OpenSim model ``osim_path`` lends a SKEL
    body (>0); raises as :func:`add_muscles` would, before any body is built."""
    return len(_load(osim_path, muscle_set)[2])


def _place(
    built: BuiltModel, source: OsimMuscleModel, mapping: Mapping, muscles: list[OsimMuscle],
    neutral_pose: np.ndarray, coupled: bool,
) -> tuple[PathPlacements, list[CoupledBody], list[CoupledBody], list[CoupledBody]]:  # fmt: skip
    """Where the paths go, and the bodies coupled to SKEL's hinges that carry some of them
    (patellae, joint ends, moving points: none when not ``coupled``)."""
    reference = SkelReference(built.skel_model)
    bodies = {p.body for m in muscles for p in m.points} | {
        w.body for m in muscles for w in m.wraps
    }

    def placed(of: set[str], carriers: dict[str, tuple[str, str]]) -> dict[str, BodyPlacement]:
        return body_placements(
            of, source.kinematics, mapping, reference, built.betas, built.spec.compile(),
            built.mapping, neutral_pose, carriers,
        )  # fmt: skip

    placements = placed(bodies, {})
    ancestors = {b: source.kinematics.ancestors(b) for b in source.kinematics.bodies}
    if not coupled:
        return PathPlacements(placements, ancestors), [], [], []
    patellae = add_coupled_patellae(built, source.kinematics, mapping, reference, placements)
    ends = add_joint_ends(built, source.kinematics, mapping, reference, placements, neutral_pose)
    if patellae:
        placements = placed(bodies, {p.osim_body: (p.parent, p.body) for p in patellae})
    by_body: dict[str, tuple[EndPlacement, ...]] = {}
    for end in ends:
        place = placed({end.osim_body}, end_carriers(end))[end.osim_body]
        by_body[end.osim_body] = (
            *by_body.get(end.osim_body, ()),
            EndPlacement(joint_end_of(end), place),
        )
    where = PathPlacements(placements, ancestors, by_body)
    moving = add_moving_points(built, source, muscles, mapping, reference, where)
    return replace(where, moving=frozenset(moving)), patellae, ends, list(moving.values())


def add_muscles(
    built: BuiltModel, osim_path: str | os.PathLike, muscle_set: str = "legs"
) -> MuscleSummary:
    """Add the muscles of the OpenSim model ``osim_path`` to ``built`` (in place; see the
    module doc). Raises :class:`skel2mjcf.motion.clip.MotionFileError` for a file OpenSim
    cannot load, ValueError for a model without the bodies the correspondence needs or
    without any muscle of the set."""
    source, mapping, muscles, skipped = _load(osim_path, muscle_set)
    neutral_pose, _ = calibrate(
        SkelReference(built.skel_model), built.betas, source.kinematics, mapping
    )
    spec = built.spec
    coupled = built.options.get("physics", "exact") == "exact"  # "fast" has no equalities
    where, patellae, ends, moving = _place(built, source, mapping, muscles, neutral_pose, coupled)
    stats = PathStats()
    names = tuple(add_muscle_path(spec, m, where, stats) for m in muscles)
    sweep = sweep_tendons(spec.compile(), built.mapping, names, neutral_pose)
    samples = source.force_length_samples([m.name for m in muscles])
    parameters = []
    for k, muscle in enumerate(muscles):
        fit = fit_force_length(muscle, samples.lengths[:, k], samples.active[:, k],
                               samples.passive[:, k])  # fmt: skip
        params = muscle_parameters(
            muscle, sweep.neutral[k], (sweep.minimum[k], sweep.maximum[k]), fit
        )
        _add_muscle_actuator(spec, params)
        parameters.append(params)
    crossed = tuple(sorted({dof for dofs in sweep.crossed for dof in dofs}))
    for dof in crossed:
        motor = spec.actuator(dof)
        if motor is not None:
            spec.delete(motor)
    configure_options(spec)
    reserves = tuple(a.name for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT)
    return MuscleSummary(
        str(osim_path), muscle_set, parameters, skipped, crossed, reserves, stats.dropped_wraps,
        patellae, ends, moving,
    )  # fmt: skip


def _add_muscle_actuator(spec: mujoco.MjSpec, params: MuscleParameters) -> None:
    act = spec.add_actuator(
        name=params.name, target=params.name, trntype=mujoco.mjtTrn.mjTRN_TENDON
    )
    act.set_to_muscle(
        timeconst=list(params.timeconst), tausmooth=0.0, range=list(params.range),
        force=params.force, lmin=LMIN, lmax=params.lmax, vmax=params.vmax,
        fpmax=params.fpmax, fvmax=FVMAX,
    )  # fmt: skip
    act.lengthrange = list(params.lengthrange)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE  # an excitation, as MJCF's <muscle>
    act.ctrlrange = [0.0, 1.0]

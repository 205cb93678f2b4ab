"""``build_from_model()``: one SKEL body shape's MuJoCo model (an ``MjSpec``), its pose mapping.

Stages, each its own module: the kinematic tree (bodies, hinges), the coupled spine and
scapula slides, the skin, the bone meshes, then the physical properties (inertia,
collision geoms, actuators, options and keyframes). Geometry comes from the numpy
reference for the given β in the SKEL world rest frame and is moved here into body frames
(body ``i``: SKEL world axes, origin at the rest joint centre ``J_i``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from skel2mjcf.mjcf.actuators import ACTUATOR_KINDS, add_actuators
from skel2mjcf.mjcf.bone_meshes import BoneSplit, add_bone_meshes, split_bones
from skel2mjcf.mjcf.collision import (
    COLLISION_KINDS,
    add_collision_geoms,
    add_self_collision_excludes,
    collision_geoms,
)
from skel2mjcf.mjcf.couplings import (
    CouplingFit,
    add_couplings,
    add_hinge_anchors,
    coupled_slides,
)
from skel2mjcf.mjcf.inertia import DEFAULT_DENSITY, SegmentInertia, segment_inertias
from skel2mjcf.mjcf.kinematic_tree import ROOTS, KinematicTree, add_kinematic_tree
from skel2mjcf.mjcf.mapping import PoseMapping
from skel2mjcf.mjcf.precision import restore_precision
from skel2mjcf.mjcf.scene import PHYSICS_PRESETS, add_keyframes, configure_options
from skel2mjcf.mjcf.skin import BODY_SKIN_NAME, add_lbs_skin
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, NUM_BETAS
from skel2mjcf.validation import finite_array

if TYPE_CHECKING:
    from skel2mjcf.checks.match_report import MatchReport

#: Mass (kg) and principal inertia (kg·m²) of an intermediate ``<joint>_offset`` body.
OFFSET_BODY_MASS = 1e-3
OFFSET_BODY_INERTIA = 1e-7
#: Armature (kg) of the coupled slides: keeps the mass matrix regular with two slides on one
#: axis in one body.
SLIDE_ARMATURE = 0.01
#: Armature (kg·m²) of every hinge: keeps light distal segments (hands, toes) stable at the
#: 2 ms timestep when the body falls with its actuators off.
HINGE_ARMATURE = 0.01
#: Hinge damping (N·m·s/rad), as dm_control's CMU humanoid's joint default: keeps full-strength
#: random motor commands (up to 450 N·m on the spine) from destabilising the integrator.
HINGE_DAMPING = 1.0
#: Equality solver parameters of the couplings. With impedance 0.999 rising to 0.9999 within
#: 0.1 mm, the slides stay within ~0.15 mm of their exact values in a 5 s passive fall of
#: the synthetic stand-in (impedance 0.995 over 1 mm: ~1 mm).
COUPLING_SOLREF = (0.004, 1.0)
COUPLING_SOLIMP = (0.999, 0.9999, 0.0001, 0.5, 2.0)
SKIN_RGBA = (0.8125, 0.625, 0.53125, 0.5)  # float32-exact: clean in the MJCF text
BONE_RGBA = (0.90625, 0.875, 0.78125, 1.0)
SKIN_GROUP = 1
BONE_GROUP = 2
#: Default class of the SKEL DOF hinges.
HINGE_CLASS = "hinge"


@dataclass(frozen=True)
class BuildOptions:
    """Options of :func:`build_from_model` (see its docstring)."""

    root: str = "free"
    skin: bool = True
    bones: bool = True
    collision: str | None = "capsules"
    self_collision: bool = False
    actuators: str = "motor"
    strength: float | None = None
    density: float = DEFAULT_DENSITY
    mass: float | None = None
    keyframes: bool = True
    name: str | None = None
    physics: str = "exact"

    def __post_init__(self) -> None:
        if self.physics not in PHYSICS_PRESETS:
            raise ValueError(
                f"physics={self.physics!r}: expected one of {', '.join(PHYSICS_PRESETS)}"
            )
        if self.root not in ROOTS:
            raise ValueError(f"root={self.root!r}: expected one of {', '.join(ROOTS)}")
        if self.collision is not None and self.collision not in COLLISION_KINDS:
            raise ValueError(
                f"collision={self.collision!r}: expected one of {', '.join(COLLISION_KINDS)}"
                " or None"
            )
        if self.actuators not in ACTUATOR_KINDS:
            raise ValueError(
                f"actuators={self.actuators!r}: expected one of {', '.join(ACTUATOR_KINDS)}"
            )


@dataclass
class BuiltModel:
    """A generated model: the ``MjSpec``, its pose mapping and what the build measured.

    ``skel_model`` is the SKEL body model it was built from (a :class:`SkelModel`, not a
    MuJoCo model); ``options`` are the :class:`BuildOptions` as a dict; ``couplings``
    holds the quartic fit (and its worst error, m) of every coupled slide;
    ``bone_split`` how the skeleton mesh was divided into rigid meshes and the blended skin;
    ``inertias`` the segment inertial properties (SKEL world rest frame).
    """

    spec: mujoco.MjSpec
    mapping: PoseMapping
    skel_model: SkelModel
    betas: np.ndarray
    options: dict
    couplings: list[CouplingFit]
    bone_split: BoneSplit | None
    inertias: list[SegmentInertia] = field(default_factory=list)
    report: MatchReport | None = None  # set by skel2mjcf.match_report(built)

    @property
    def gender(self) -> str:
        return self.skel_model.gender

    @property
    def name(self) -> str:
        return self.spec.modelname

    @property
    def xml(self) -> str:
        """The MJCF text, full precision (meshes and skins inline; no file references)."""
        return restore_precision(self.spec.to_xml(), self.spec, self.spec.compile())

    def compile(self) -> mujoco.MjModel:
        """Compile the spec into a fresh ``mujoco.MjModel``."""
        return self.spec.compile()


def _add_classes(spec: mujoco.MjSpec) -> dict[str, mujoco.MjsDefault]:
    """Default classes (Menagerie style): hinges, coupled slides, couplings, bone visuals."""
    hinge = spec.add_default(HINGE_CLASS, spec.default)
    hinge.joint.type = mujoco.mjtJoint.mjJNT_HINGE
    hinge.joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    hinge.joint.armature = HINGE_ARMATURE
    hinge.joint.damping[0] = HINGE_DAMPING  # linear term
    slide = spec.add_default("coupled_slide", spec.default)
    slide.joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.joint.armature = SLIDE_ARMATURE
    coupling = spec.add_default("coupling", spec.default)
    coupling.equality.solref = list(COUPLING_SOLREF)
    coupling.equality.solimp = list(COUPLING_SOLIMP)
    bone = spec.add_default("bone", spec.default)
    bone.geom.type = mujoco.mjtGeom.mjGEOM_MESH
    bone.geom.group = BONE_GROUP
    bone.geom.contype = 0
    bone.geom.conaffinity = 0
    bone.geom.density = 0.0
    bone.geom.rgba = list(BONE_RGBA)
    return {"hinge": hinge, "slide": slide, "coupling": coupling, "bone": bone}


def _full_inertia(inertia: np.ndarray) -> list[float]:
    """MuJoCo's ``fullinertia`` order (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a 3×3 matrix."""
    i = np.asarray(inertia, dtype=float)
    return [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]


def _set_inertias(tree: KinematicTree, inertias: list[SegmentInertia], joints: np.ndarray) -> None:
    """Body inertials from the segments (rest frame -> body frame: subtract ``J_i``)."""
    for segment in inertias:
        body = tree.bodies[segment.joint]
        body.mass = segment.mass
        body.ipos = np.asarray(segment.com) - joints[segment.joint]
        body.fullinertia = _full_inertia(segment.inertia)
    for body in tree.offset_bodies.values():
        body.mass = OFFSET_BODY_MASS
        body.ipos = [0.0, 0.0, 0.0]
        body.inertia = [OFFSET_BODY_INERTIA] * 3


def stand_poses() -> np.ndarray:
    """A SKEL pose (46,) inside every joint range: the rest pose clipped to the ranges."""
    return np.clip(np.zeros(len(DOF_NAMES)), DOF_RANGES[:, 0], DOF_RANGES[:, 1])


def build_from_model(betas: np.ndarray, model: SkelModel, **options: object) -> BuiltModel:
    """Build the MuJoCo model of the SKEL body ``model`` with shape ``betas`` (10,).

    ``model`` is a loaded :class:`SkelModel` (the builder reads no files; see
    :func:`skel2mjcf.build` for the convenience that picks one). Options (:class:`BuildOptions`):
    ``root`` 'free' | 'fixed'; ``skin``, ``bones`` (bool); ``collision`` 'capsules' | 'hulls'
    | 'bones' | None; ``self_collision``; ``actuators`` 'motor' | 'position' | 'none';
    ``strength`` (scale of the torque table); ``density`` (kg/m³), ``mass`` (total, kg);
    ``keyframes``; ``name`` (model name, default ``skel_<gender>``); ``physics`` 'exact' |
    'fast' (:data:`skel2mjcf.mjcf.scene.PHYSICS_PRESETS`: coupled slides, or hinge anchors
    and frictionless contacts except under the feet and hands).
    """
    try:
        opts = BuildOptions(**options)  # type: ignore[arg-type]
    except TypeError as exc:
        raise TypeError(f"build(): {exc}") from exc
    betas = finite_array("betas", betas, (NUM_BETAS,))
    ref = SkelReference(model)
    joints = ref.rest_joints(betas)[0]
    dof_axes = ref.dof_axes(betas)[0]

    spec = mujoco.MjSpec()
    spec.modelname = opts.name or f"skel_{model.gender}"
    spec.compiler.degree = False
    classes = _add_classes(spec)
    tree = add_kinematic_tree(spec, joints, dof_axes, root=opts.root, hinge_class=classes["hinge"])
    slides = coupled_slides(ref.spine_arc_lengths(betas)[0], ref.scapula_dims(betas)[0])
    exact = opts.physics == "exact"
    if exact:
        fits = add_couplings(
            spec, tree, slides, slide_class=classes["slide"], equality_class=classes["coupling"]
        )
    else:
        add_hinge_anchors(spec, tree, slides)
        fits, slides = [], []  # no slides for the mapping to fill
    if opts.skin:
        add_lbs_skin(
            spec, BODY_SKIN_NAME, ref.shaped_vertices(betas)[0], model.skin_template_f,
            model.skin_weights, joints, group=SKIN_GROUP, rgba=SKIN_RGBA,
        )  # fmt: skip
    split = None
    if opts.bones:
        split = split_bones(model.skel_template_f, model.skel_weights, model.skel_weights_rigid)
        add_bone_meshes(
            spec, tree.bodies, ref.aligned_skeleton(betas)[0], split, model.skel_weights,
            joints, bone_class=classes["bone"], skin_group=BONE_GROUP, skin_rgba=BONE_RGBA,
        )  # fmt: skip
    inertias = segment_inertias(model, betas, density=opts.density, total_mass=opts.mass)
    _set_inertias(tree, inertias, joints)
    if opts.collision is not None:
        add_collision_geoms(
            spec, collision_geoms(model, betas, opts.collision), joints, opts.self_collision,
            frictionless_floor=not exact,
        )  # fmt: skip
        if opts.self_collision:
            add_self_collision_excludes(spec)
    hinge_names = [DOF_NAMES[k] for k in tree.hinge_dofs]
    add_actuators(spec, hinge_names, opts.actuators, opts.strength)
    configure_options(spec)

    mapping = PoseMapping.from_model(spec.compile(), opts.root, dof_axes, joints[0], slides)
    if opts.keyframes and opts.collision is not None:
        add_keyframes(spec, mapping.qpos_from_skel(stand_poses())[0])
        mapping = PoseMapping.from_model(spec.compile(), opts.root, dof_axes, joints[0], slides)
    return BuiltModel(spec, mapping, model, betas, asdict(opts), fits, split, inertias)

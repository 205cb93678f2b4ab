"""``SkelWalker``: a dm_control locomotion walker of a generated SKEL body.

It follows the interface of ``dm_control.locomotion.walkers.cmu_humanoid`` (a
``legacy_base.Walker``), so dm_control's own locomotion tasks accept it.

How the generated MJCF becomes a walker (:meth:`SkelWalker._build`):

- The generated model's free joint ``root`` is removed and the pelvis placed at the origin
  of its parent with identity orientation: dm_control adds the free joint itself, on the
  attachment frame (``create_root_joints``), so the attachment frame's free-joint ``qpos``
  is exactly the generated model's free-joint ``qpos`` (pelvis position and orientation).
- Keyframes are removed (an arena has its own ``qpos`` layout); the ``stand`` pose is kept
  as :attr:`SkelWalker.upright_pose`.
- Added: a sensor site on the pelvis with velocimeter, gyro and accelerometer (site axes:
  x forward, y left, z up of the pelvis), a touch sensor per foot segment (``calcn``,
  ``toes``; a box site around that segment's collision geoms) and an egocentric camera in
  the head looking forward.

Frames: every body frame of a generated model is aligned with the SKEL rest frame (x left,
y up, z forward), so egocentric vectors (in the pelvis frame, dm_control's convention) use
those axes. :attr:`SkelWalker.upright_pose` turns the body to face world +x, the forward
direction of dm_control's locomotion arenas.

Joints: :attr:`observable_joints` are the hinges of the SKEL DOFs in SKEL DOF order (43
with the free root); :attr:`mocap_joints` all joints of the walker (the hinges and, in
the ``exact`` physics preset, the coupled spine/scapula slides, in model order), which is
what a kinematic pose sets.

Physics presets (``physics=``, :data:`skel2mjcf.mjcf.scene.PHYSICS_PRESETS`): ``exact``
(default) poses the body exactly as SKEL does, with 20 coupled slides held by equality
constraints; ``fast`` (for learning) has no slides and no equality constraints (hinge
anchors approximate the spine and scapula translations, to a few centimetres:
:func:`skel2mjcf.checks.match_report.pose_error`) and frictionless contacts except under
the feet and hands; it takes about twice the physics steps per second, and 1.5x the
environment steps of dm_control tasks (``benchmarks/sim_speed.py``).

Muscles (``muscles="MODEL.osim"``, ``muscle_set="legs"|"all"``): the body built from β
gets the OpenSim model's muscles (:func:`skel2mjcf.muscles.add_muscles`: spatial tendons
with MuJoCo ``<muscle>`` actuators; the hinges they cross lose their motors). The action
is then one value per actuator, in the model's actuator order: first the reserve motors
of the DOFs no muscle crosses (arms, trunk, head; torque motors as ``actuators=`` builds
them, in their ctrl ranges), then one *excitation* in [0, 1] per muscle
(:attr:`SkelWalker.muscle_actuators`), which drives the muscle's activation through its
activation and deactivation time constants; the muscle pulls with
``force · FL · FV · activation`` plus its passive force.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable
from dm_control.locomotion.walkers import base, legacy_base
from dm_control.mujoco import wrapper as mj_wrapper
from scipy.spatial.transform import Rotation

from skel2mjcf.dm_control.source import (
    BodySource,
    source_from_built,
    source_from_folder,
    source_from_options,
)
from skel2mjcf.mjcf.assemble import BONE_GROUP, HINGE_CLASS, SKIN_GROUP, stand_poses
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.mjcf.scene import lowest_collision_z
from skel2mjcf.skel.skeleton import DOF_NAMES, FOOT_JOINTS, JOINT_DOFS, JOINT_NAMES

ROOT_BODY = "pelvis"
HEAD_BODY = "head"
TORSO_BODY = "thorax"
END_EFFECTORS = ("hand_r", "hand_l", "calcn_r", "calcn_l")
FOOT_BODIES = FOOT_JOINTS["r"] + FOOT_JOINTS["l"]
TOUCH_BODIES = ("calcn_r", "toes_r", "calcn_l", "toes_l")
ROOT_SENSOR_SITE = "root_sensor"
EGOCENTRIC_CAMERA = "egocentric"
#: Margin (m) added around a foot segment's collision geoms to make its touch site.
TOUCH_MARGIN = 0.01
#: Rotation about world z by +90°: turns a body facing -y (the SKEL front after the
#: Y-up to Z-up rotation) to face +x.
FACE_PLUS_X = Rotation.from_euler("z", 90.0, degrees=True)
_SENSOR_SITE_GROUP = 4


def _site_box(model: mujoco.MjModel, body: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre (3,) and half-size (3,) of a box, in the frame of ``body``, around the body's
    colliding geoms (their bounding boxes), or None when it has none."""
    corners = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for g in np.flatnonzero(model.geom_bodyid == body):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        center, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        rot = Rotation.from_quat(model.geom_quat[g], scalar_first=True)
        corners.append(model.geom_pos[g] + rot.apply(center + signs * half))
    if not corners:
        return None
    points = np.concatenate(corners)
    low, high = points.min(axis=0), points.max(axis=0)
    return (low + high) / 2, (high - low) / 2 + TOUCH_MARGIN


def _head_camera_pos(model: mujoco.MjModel) -> np.ndarray:
    """Egocentric camera position in the head frame: the front of the head's collision
    geoms at their centre height (or 0.1 m up and forward when the head has none)."""
    box = _site_box(model, model.body(HEAD_BODY).id)
    if box is None:
        return np.array([0.0, 0.1, 0.1])
    center, half = box
    return center + np.array([0.0, 0.0, half[2] - TOUCH_MARGIN])


class SkelWalker(legacy_base.Walker):
    """A dm_control walker of a SKEL body (see the module docstring).

    Build it from ``betas`` (10,) (default zeros) and ``gender`` with ``skel2mjcf.build``
    (``build_options``: e.g. ``actuators='position'``, ``collision='hulls'``; ``root`` must
    be 'free'), optionally from the SKEL model files in ``model_dir``; or from a generated
    ``model_folder``; or from an existing ``built`` model. ``physics`` is the preset of a
    body built from ``betas`` ('exact' by default, or 'fast': see the module docstring); a
    folder or built model has its own, which ``physics`` (if given) must name. ``name`` is
    the MJCF model name (the namespace of every element after attaching). ``initializer``:
    dm_control walker initializer(s), default the upright pose. ``hinge_armature``
    (kg·m²) and ``hinge_damping`` (N·m·s/rad) override those of the SKEL DOF hinges
    (default: the generated model's own). ``muscles`` (an ``.osim`` path) and
    ``muscle_set``: a muscle-driven body built from ``betas`` (see the module docstring).
    """

    def _build(
        self,
        betas: np.ndarray | None = None,
        gender: str = "male",
        model_dir: str | os.PathLike | None = None,
        model_folder: str | os.PathLike | None = None,
        name: str = "walker",
        initializer=None,
        built=None,
        hinge_armature: float | None = None,
        hinge_damping: float | None = None,
        physics: str | None = None,
        muscles: str | os.PathLike | None = None,
        muscle_set: str = "legs",
        **build_options: object,
    ) -> None:
        given = [x is not None for x in (betas, model_folder, built)]
        if sum(given) > 1:
            raise ValueError("give at most one of betas, model_folder and built")
        if muscles is not None and (built is not None or model_folder is not None):
            raise ValueError("muscles= builds the body from betas; a built model or a model "
                             "folder has its own actuators")  # fmt: skip
        if built is not None:
            source = source_from_built(built)
        elif model_folder is not None:
            if build_options:
                raise ValueError(f"build options {sorted(build_options)} need betas, "
                                 "not a model_folder")  # fmt: skip
            source = source_from_folder(model_folder, model_dir)
        else:
            options = {**build_options, "physics": physics or "exact"}
            source = source_from_options(betas, gender, model_dir, options, muscles, muscle_set)
        if physics is not None and physics != source.physics:
            raise ValueError(f"physics={physics!r}, but the given body is {source.physics!r}")
        self._source: BodySource = source
        self._mjcf_root = source.mjcf_root()
        if name:
            self._mjcf_root.model = name
        self._strip_root_and_keyframes()
        self._set_hinge_dynamics(hinge_armature, hinge_damping)
        self._add_sensors_and_camera()
        self._prev_action = np.zeros(len(self.actuators))
        super()._build(initializer=initializer)

    # ------------------------------------------------------------------ MJCF edits
    def _strip_root_and_keyframes(self) -> None:
        """Remove the free joint (dm_control adds its own) and the keyframes; put the pelvis
        at its parent's origin with identity orientation."""
        pelvis = self._mjcf_root.find("body", ROOT_BODY)
        free = self._mjcf_root.find("joint", FREE_JOINT_NAME)
        if free is not None:
            free.remove()
        if getattr(pelvis, "freejoint", None) is not None:
            pelvis.freejoint.remove()
        pelvis.pos = None
        pelvis.quat = None
        for key in list(self._mjcf_root.keyframe.key):
            key.remove()
        self._mjcf_root.size.nkey = None

    def _set_hinge_dynamics(self, armature: float | None, damping: float | None) -> None:
        """Override the armature and damping of the hinge class (None: keep the model's)."""
        hinge = self._mjcf_root.find("default", HINGE_CLASS)
        if hinge is None:
            raise ValueError(f"the model has no default class {HINGE_CLASS!r} for its hinges")
        if armature is not None:
            hinge.joint.armature = armature
        if damping is not None:
            hinge.joint.damping = damping

    def _add_sensors_and_camera(self) -> None:
        """Root IMU site and sensors, foot touch sites and sensors, the egocentric camera."""
        model = self._source.kinematic_model
        root = self._mjcf_root
        pelvis = root.find("body", ROOT_BODY)
        site = pelvis.add("site", name=ROOT_SENSOR_SITE, size=[0.01], xyaxes=[0, 0, 1, 1, 0, 0],
                          group=_SENSOR_SITE_GROUP, rgba=[1, 0, 0, 0.5])  # fmt: skip
        root.sensor.add("velocimeter", name="root_velocimeter", site=site)
        root.sensor.add("gyro", name="root_gyro", site=site)
        root.sensor.add("accelerometer", name="root_accelerometer", site=site)
        for body_name in TOUCH_BODIES:
            box = _site_box(model, model.body(body_name).id)
            if box is None:
                continue
            touch = root.find("body", body_name).add(
                "site", name=f"{body_name}_touch", type="box", pos=box[0], size=box[1],
                group=_SENSOR_SITE_GROUP, rgba=[1, 0, 0, 0.2],
            )  # fmt: skip
            root.sensor.add("touch", name=f"{body_name}_touch", site=touch)
        root.find("body", HEAD_BODY).add(
            "camera", name=EGOCENTRIC_CAMERA, pos=_head_camera_pos(model),
            xyaxes=[-1, 0, 0, 0, 1, 0], fovy=80,
        )  # fmt: skip

    # ------------------------------------------------------------- body model access
    @property
    def source(self) -> BodySource:
        """The body model: kinematic MuJoCo model, pose mapping, β and gender."""
        return self._source

    @property
    def betas(self) -> np.ndarray:
        return self._source.betas

    @property
    def physics_preset(self) -> str:
        """The body's physics preset, 'exact' or 'fast' (see the module docstring)."""
        return self._source.physics

    @property
    def gender(self) -> str:
        return self._source.gender

    @property
    def mapping(self):
        """SKEL ``(poses, trans)`` <-> kinematic-model ``qpos``
        (:class:`skel2mjcf.mjcf.mapping.PoseMapping`)."""
        return self._source.mapping

    @property
    def kinematic_model(self) -> mujoco.MjModel:
        """The plain-MuJoCo model of this body with its own free root (see ``source``)."""
        return self._source.kinematic_model

    @composer.cached_property
    def mocap_qpos_index(self) -> np.ndarray:
        """Index into a kinematic-model ``qpos`` of each of :attr:`mocap_joints`."""
        model = self.kinematic_model
        return np.array([model.joint(j.name).qposadr[0] for j in self.mocap_joints])

    @composer.cached_property
    def mocap_qvel_index(self) -> np.ndarray:
        """Index into a kinematic-model ``qvel`` of each of :attr:`mocap_joints`."""
        model = self.kinematic_model
        return np.array([model.joint(j.name).dofadr[0] for j in self.mocap_joints])

    @composer.cached_property
    def _free_adr(self) -> tuple[int, int]:
        joint = self.kinematic_model.joint(FREE_JOINT_NAME)
        return int(joint.qposadr[0]), int(joint.dofadr[0])

    def set_qpos(
        self, physics: mjcf.Physics, qpos: np.ndarray, qvel: np.ndarray | None = None
    ) -> None:
        """Put the walker at a kinematic-model ``qpos`` (nq,) (and ``qvel`` (nv,), else
        zero velocity): the root free joint and every joint, coupled slides included."""
        qpos = np.asarray(qpos, dtype=np.float64)
        qvel = np.zeros(self.kinematic_model.nv) if qvel is None else np.asarray(qvel)
        p, v = self._free_adr
        freejoint = mjcf.get_frame_freejoint(self.mjcf_model)
        physics.bind(freejoint).qpos = qpos[p : p + 7]
        physics.bind(freejoint).qvel = qvel[v : v + 6]
        joints = physics.bind(self.mocap_joints)
        joints.qpos = qpos[self.mocap_qpos_index]
        joints.qvel = qvel[self.mocap_qvel_index]

    def standing_qpos(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Kinematic ``qpos`` (nq,) of a standing SKEL pose (default: the rest pose within
        the joint ranges) with the lowest collision geom on z = 0, facing world +x."""
        poses = stand_poses() if poses is None else np.asarray(poses, dtype=np.float64)
        qpos = self.mapping.qpos_from_skel(poses)[0]
        p, _ = self._free_adr
        qpos[p : p + 3] = FACE_PLUS_X.apply(qpos[p : p + 3])
        quat = Rotation.from_quat(qpos[p + 3 : p + 7], scalar_first=True)
        qpos[p + 3 : p + 7] = (FACE_PLUS_X * quat).as_quat(scalar_first=True)
        qpos[p + 2] -= lowest_collision_z(self.kinematic_model, qpos)
        return qpos

    @composer.cached_property
    def _upright_qpos(self) -> np.ndarray:
        return self.standing_qpos()

    @property
    def upright_pose(self) -> base.WalkerPose:
        """The standing pose: joints, root height (x, y at 0) and heading (+x)."""
        qpos = self._upright_qpos
        p, _ = self._free_adr
        return base.WalkerPose(
            qpos=qpos[self.mocap_qpos_index],
            xpos=(0.0, 0.0, qpos[p + 2]),
            xquat=qpos[p + 3 : p + 7],
        )

    # ------------------------------------------------------- dm_control walker API
    def _build_observables(self) -> SkelWalkerObservables:
        return SkelWalkerObservables(self)

    def initialize_episode(self, physics: mjcf.Physics, random_state) -> None:
        self._prev_action = np.zeros(len(self.actuators))

    def apply_action(self, physics: mjcf.Physics, action, random_state) -> None:
        action = np.asarray(action, dtype=np.float64)
        physics.bind(self.actuators).ctrl = action
        self._prev_action[:] = action

    @property
    def prev_action(self) -> np.ndarray:
        """The action applied in the previous control step (zeros after a reset)."""
        return self._prev_action

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @composer.cached_property
    def actuators(self) -> tuple:
        return tuple(self._mjcf_root.find_all("actuator"))

    @composer.cached_property
    def muscle_actuators(self) -> tuple:
        """The muscle actuators (excitation 0..1 each), in actuator order; () without
        muscles."""
        return tuple(a for a in self.actuators if a.name in self._source.muscles)

    @composer.cached_property
    def root_body(self):
        return self._mjcf_root.find("body", ROOT_BODY)

    @composer.cached_property
    def head(self):
        return self._mjcf_root.find("body", HEAD_BODY)

    @composer.cached_property
    def torso(self):
        return self._mjcf_root.find("body", TORSO_BODY)

    @composer.cached_property
    def bodies(self) -> tuple:
        """Every body of the walker, the ``*_offset`` bodies of the couplings included."""
        return tuple(self._mjcf_root.find_all("body"))

    @composer.cached_property
    def skel_bodies(self) -> tuple:
        """The 24 SKEL bodies, in SKEL joint order."""
        return tuple(self._mjcf_root.find("body", n) for n in JOINT_NAMES)

    @composer.cached_property
    def mocap_tracking_bodies(self) -> tuple:
        """The SKEL bodies except the root (dm_control's convention)."""
        return self.skel_bodies[1:]

    @composer.cached_property
    def end_effectors(self) -> tuple:
        return tuple(self._mjcf_root.find("body", n) for n in END_EFFECTORS)

    @composer.cached_property
    def ground_contact_geoms(self) -> tuple:
        geoms = []
        for name in FOOT_BODIES:
            geoms.extend(self._mjcf_root.find("body", name).find_all("geom"))
        return tuple(geoms)

    @composer.cached_property
    def observable_joints(self) -> tuple:
        """The SKEL DOF hinges, in SKEL DOF order (pelvis DOFs excluded: free root)."""
        names = [DOF_NAMES[k] for k in range(len(DOF_NAMES)) if k not in JOINT_DOFS[0]]
        return tuple(self._mjcf_root.find("joint", n) for n in names)

    @property
    def observable_dof_names(self) -> tuple[str, ...]:
        """SKEL DOF name of each of :attr:`observable_joints`."""
        return tuple(j.name for j in self.observable_joints)

    @composer.cached_property
    def egocentric_camera(self):
        return self._mjcf_root.find("camera", EGOCENTRIC_CAMERA)


class SkelWalkerObservables(legacy_base.WalkerObservables):
    """dm_control's legacy walker observables plus head height and appendage positions."""

    @composer.observable
    def head_height(self):
        """World z (m) of the head body's origin."""
        return observable.MJCFFeature("xpos", self._entity.head)[2]

    @composer.observable
    def appendages_pos(self):
        """End effectors and head relative to the pelvis, in the pelvis frame (12 + 3,)."""

        def relative_pos_in_egocentric_frame(physics):
            bodies = self._entity.end_effectors + (self._entity.head,)
            xpos = physics.bind(bodies).xpos
            root = physics.bind(self._entity.root_body)
            return np.reshape((xpos - root.xpos) @ np.reshape(root.xmat, (3, 3)), -1)

        return observable.Generic(relative_pos_in_egocentric_frame)

    @composer.observable
    def egocentric_camera(self):
        """64×64 RGB from the head, with the skin and bone meshes hidden."""
        options = mj_wrapper.MjvOption()
        options.skingroup[SKIN_GROUP] = 0
        options.skingroup[BONE_GROUP] = 0
        options.geomgroup[BONE_GROUP] = 0
        return observable.MJCFCamera(
            self._entity.egocentric_camera, width=64, height=64, scene_option=options
        )

    @property
    def proprioception(self) -> list:
        return [
            self.joints_pos,
            self.joints_vel,
            self.body_height,
            self.end_effectors_pos,
            self.appendages_pos,
            self.world_zaxis,
        ] + self._collect_from_attachments("proprioception")

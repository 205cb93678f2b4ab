"""Forward kinematics of an OpenSim model (``.osim``) with the ``opensim`` package.

The ``opensim`` package (PyPI, ``pip install skel2mjcf[opensim]``) is imported only here,
and only when a model is loaded, so that the rest of skel2mjcf works without it.

Everything returned is in **OpenSim ground**: Y up, the subject faces +X, its right is +Z
(the convention of gait2392, Hamner 2010, Rajagopal 2016 and most lab models); metres,
radians. :mod:`skel2mjcf.convert.frames` maps ground into SKEL's world.

A body's *joint centre* is the origin of the child frame of the joint whose child is that
body (hip centre for the femur, knee centre for the tibia, ...). Coordinates a motion file
does not give keep the model's default value, except those the model couples to others:
a coordinate that is the dependent of an enforced ``CoordinateCouplerConstraint`` (the
patella's ``knee_angle_r_beta`` of Rajagopal 2016 and Lai-Arnold, which AddBiomechanics
leaves out of its files) is ``scale_factor · f(independent coordinates)`` with the
constraint's own function, as OpenSim's assembly would make it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.fit import vee_skew
from skel2mjcf.motion.clip import MotionFileError

#: Step of the finite difference that measures a coordinate's rotation axis, rad.
_AXIS_STEP = 1e-4


def _quaternion_matrices(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4), scalar first (SimTK's
    order)."""
    flat = Rotation.from_quat(quat.reshape(-1, 4), scalar_first=True).as_matrix()
    return flat.reshape(quat.shape[:-1] + (3, 3))


@dataclass(frozen=True)
class Coupler:
    """An enforced ``CoordinateCouplerConstraint``: ``dependent = scale · f(independent)``
    (rad or m, as the coordinates are). ``function`` is the model's own OpenSim
    ``Function``; it lives as long as the model that holds it."""

    dependent: str
    independent: tuple[str, ...]
    function: object
    scale: float

    def value(self, values: dict[str, float], vector_type: type) -> float:
        """The dependent coordinate for the ``values`` of the independent ones (0 where
        missing); ``vector_type`` is ``opensim.Vector``."""
        x = vector_type(len(self.independent), 0.0)
        for k, name in enumerate(self.independent):
            x.set(k, values.get(name, 0.0))
        return self.scale * self.function.calcValue(x)


def _couplers(osim, model, state) -> dict[str, Coupler]:
    """The model's enforced coordinate couplers, by dependent coordinate name."""
    constraints = model.getConstraintSet()
    out = {}
    for i in range(constraints.getSize()):
        coupler = osim.CoordinateCouplerConstraint.safeDownCast(constraints.get(i))
        if coupler is None or not coupler.isEnforced(state):
            continue
        names = coupler.getIndependentCoordinateNames()
        scale = osim.PropertyHelper.getValueDouble(coupler.getPropertyByName("scale_factor"))
        dependent = coupler.getDependentCoordinateName()
        independent = tuple(names.get(k) for k in range(names.getSize()))
        out[dependent] = Coupler(dependent, independent, coupler.getFunction(), scale)
    return out


class OpenSimUnavailable(RuntimeError):
    """The optional ``opensim`` package is not installed."""


def import_opensim():
    """The ``opensim`` module, with its console logging reduced to errors."""
    try:
        import opensim
    except ImportError as exc:
        raise OpenSimUnavailable(
            "converting OpenSim coordinates needs the 'opensim' package: "
            "pip install 'skel2mjcf[opensim]'"
        ) from exc
    opensim.Logger.setLevelString("error")
    return opensim


@dataclass(frozen=True)
class BodyPoses:
    """Per-frame body placement in OpenSim ground for the bodies :attr:`names`.

    ``rotations`` (N, B, 3, 3) body frame → ground; ``origins`` (N, B, 3) body origins;
    ``centres`` (N, B, 3) the body's joint centre (see module doc), metres.
    """

    names: tuple[str, ...]
    rotations: np.ndarray
    origins: np.ndarray
    centres: np.ndarray

    def index(self, name: str) -> int:
        return self.names.index(name)


class OpenSimModel:
    """One ``.osim`` model: its coordinates, bodies, mass and forward kinematics."""

    def __init__(self, path: str | os.PathLike) -> None:
        osim = import_opensim()
        self.path = Path(path)
        if not self.path.is_file():
            raise MotionFileError(self.path, "no such OpenSim model file")
        try:
            self._model = osim.Model(str(self.path))
            self._state = self._model.initSystem()
        except Exception as exc:  # opensim raises its own exception types
            raise MotionFileError(self.path, f"OpenSim cannot load this model ({exc})") from exc
        coords = self._model.getCoordinateSet()
        self._coords = [coords.get(i) for i in range(coords.getSize())]
        self.coordinates = tuple(c.getName() for c in self._coords)
        rotational = osim.Coordinate.Rotational
        self.rotational = tuple(
            c.getName() for c in self._coords if c.getMotionType() == rotational
        )
        bodies = self._model.getBodySet()
        self._bodies = {bodies.get(i).getName(): bodies.get(i) for i in range(bodies.getSize())}
        self.bodies = tuple(self._bodies)
        joints = self._model.getJointSet()
        self._joint_of: dict[str, object] = {}
        for i in range(joints.getSize()):
            joint = joints.get(i)
            self._joint_of[joint.getChildFrame().findBaseFrame().getName()] = joint
        self.mass = float(self._model.getTotalMass(self._state))
        self._vector = osim.Vector
        self.couplers = _couplers(osim, self._model, self._state)
        #: The coordinates that are not coupled to others, with their default values.
        self.defaults = {
            c.getName(): float(c.getDefaultValue())
            for c in self._coords
            if c.getName() not in self.couplers
        }

    def ancestors(self, body: str) -> tuple[str, ...]:
        """The bodies between ``body`` and ground, nearest first (ground itself left out)."""
        out = []
        joint = self._joint_of.get(body)
        while joint is not None:
            parent = joint.getParentFrame().findBaseFrame().getName()
            if parent not in self._bodies:
                break
            out.append(parent)
            joint = self._joint_of.get(parent)
        return tuple(out)

    def coordinates_moving(self, body: str) -> tuple[str, ...]:
        """Names of the coordinates of the joint whose child is ``body``."""
        joint = self._joint_of.get(body)
        if joint is None:
            return ()
        return tuple(joint.get_coordinates(i).getName() for i in range(joint.numCoordinates()))

    def _set(self, values: dict[str, float]) -> None:
        """Pose the model: ``values`` by name, coupled coordinates not in them from their
        couplers, every other coordinate 0."""
        coupled = {
            name: coupler.value(values, self._vector)
            for name, coupler in self.couplers.items()
            if name not in values
        }
        values = {**values, **coupled}
        for coord in self._coords:
            coord.setValue(self._state, values.get(coord.getName(), 0.0), False)
        self._model.realizePosition(self._state)

    def _read(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Orientations as unit quaternions (B, 4), scalar first, and origins (B, 3) of the
        bodies ``names`` in ground, at the posed state: the fewest calls into OpenSim."""
        quat = np.empty((len(names), 4))
        origin = np.empty((len(names), 3))
        for k, name in enumerate(names):
            transform = self._bodies[name].getTransformInGround(self._state)
            rotation = transform.R().convertRotationToQuaternion()
            quat[k] = [rotation.get(i) for i in range(4)]
            origin[k] = transform.p().to_numpy()
        return quat, origin

    def _centre_offset(self, body: str) -> np.ndarray:
        """Where the joint centre of ``body`` sits in its frame (3,) m (0: no joint)."""
        joint = self._joint_of.get(body)
        if joint is None:
            return np.zeros(3)
        return joint.getChildFrame().findTransformInBaseFrame().p().to_numpy()

    def body_poses(self, names: tuple[str, ...], values: dict[str, np.ndarray]) -> BodyPoses:
        """Poses of bodies ``names`` for coordinate ``values`` (name → (N,) rad or m); the
        others at their defaults, coupled ones from their couplers (see module doc)."""
        n = len(next(iter(values.values())))
        quat = np.empty((n, len(names), 4))
        origin = np.empty((n, len(names), 3))
        base = dict(self.defaults)
        for frame in range(n):
            base.update({name: float(column[frame]) for name, column in values.items()})
            self._set(base)
            quat[frame], origin[frame] = self._read(names)
        rot = _quaternion_matrices(quat)
        # a joint's child frame is fixed on its body: its centre is found in numpy
        offsets = np.stack([self._centre_offset(name) for name in names])
        centre = origin + (rot @ offsets[:, :, None])[..., 0]
        return BodyPoses(tuple(names), rot, origin, centre)

    def default_pose(self, names: tuple[str, ...]) -> BodyPoses:
        """Body poses with every coordinate at 0 (the model's anatomical neutral pose), the
        coupled ones where their couplers put them."""
        return self.body_poses(names, {c: np.zeros(1) for c in self.defaults})

    def head_top(self) -> float | None:
        """Height (m, ground Y) of the highest marker named like the top of the head
        ("head" in its name) at the neutral pose, or None when the model has none."""
        markers = self._model.getMarkerSet()
        heads = [markers.get(i) for i in range(markers.getSize())]
        heads = [m for m in heads if "head" in m.getName().lower()]
        if not heads:
            return None
        self._set({c: 0.0 for c in self.defaults})
        return max(float(m.getLocationInGround(self._state).to_numpy()[1]) for m in heads)

    def rotation_axis(self, body: str) -> np.ndarray | None:
        """Ground-frame axis of the first rotational coordinate moving ``body`` at the
        neutral pose (unit (3,), sign as the coordinate's positive direction), or None."""
        moving = [c for c in self.coordinates_moving(body) if c in self.rotational]
        if not moving:
            return None
        zero = {c: 0.0 for c in self.defaults}
        self._set(zero)
        before = _quaternion_matrices(self._read((body,))[0])[0]
        self._set({**zero, moving[0]: _AXIS_STEP})
        after = _quaternion_matrices(self._read((body,))[0])[0]
        delta = after @ before.T
        axis = 2.0 * vee_skew(delta)
        norm = np.linalg.norm(axis)
        return axis / norm if norm > 0.5 * _AXIS_STEP else None

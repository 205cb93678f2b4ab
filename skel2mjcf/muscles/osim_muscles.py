"""The muscles of an OpenSim model (``.osim``): parameters, path points and wrap surfaces.

Read with the ``opensim`` package (imported lazily, as in
:mod:`skel2mjcf.convert.opensim_model`). Geometry is taken at the model's **neutral pose**
(every coordinate 0, coupled coordinates from their couplers, the pose the OpenSim
conversion calibrates SKEL's bones on), in OpenSim ground (Y up, facing +X; metres):

- a fixed path point is its location at that pose;
- a ``ConditionalPathPoint`` is kept when it is active at the neutral pose and dropped
  otherwise (MuJoCo sites cannot switch on and off);
- a ``MovingPathPoint`` is read where it is at the neutral pose, with the coordinate that
  moves it on its body (where one coordinate moves it along every axis it moves along;
  else it is frozen there), and :meth:`OsimMuscleModel.moving_track` samples its motion;
- wrap cylinders and spheres keep their shape; ellipsoids become spheres of the mean of
  their three radii (MuJoCo wraps only spheres and cylinders); other wrap shapes (tori)
  are dropped. The wrap's quadrant (``+x``, ``-y`` ...) is kept as a side direction in
  the wrap's own frame.

Any OpenSim ``Muscle`` is read (Millard2012Equilibrium, Thelen2003, DeGrooteFregly2016,
...) through the ``Muscle`` interface: maximum isometric force, optimal fibre length,
tendon slack length, pennation at optimal length and maximum contraction velocity, and
the activation and deactivation time constants where the muscle has them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skel2mjcf.convert.opensim_model import OpenSimModel, import_opensim
from skel2mjcf.motion.clip import MotionFileError

#: MuJoCo's (and OpenSim's default) activation and deactivation time constants, s.
DEFAULT_TIME_CONSTANTS = (0.01, 0.04)
#: Values per coordinate of :meth:`OsimMuscleModel.force_length_samples`.
FORCE_POSES = 9
_QUADRANT_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class PathSite:
    """One path point: the OpenSim body it is on, its neutral-pose position (ground, m) and,
    for a ``MovingPathPoint``, the coordinate that moves it on the body (else None)."""

    body: str
    ground: np.ndarray
    moved_by: str | None = None


@dataclass(frozen=True)
class WrapSurface:
    """A wrap surface at the neutral pose: ``shape`` 'cylinder' or 'sphere', ``radius``
    and ``half_length`` (m; 0 for a sphere), its centre and its frame (columns: its axes;
    a cylinder's axis is its z) in ground, ``side`` a unit direction in its own frame that
    the path must stay on (None: either side), and ``segments`` the path-point range it
    applies to (1-based first and last point, or (-1, -1) for the whole path)."""

    name: str
    body: str
    shape: str
    radius: float
    half_length: float
    centre: np.ndarray
    frame: np.ndarray
    side: np.ndarray | None
    segments: tuple[int, int]


@dataclass(frozen=True)
class OsimMuscle:
    """One muscle-tendon unit: parameters (N, m, rad, optimal lengths per second, s), its
    active path points and wrap surfaces, and its MTU length at the neutral pose (m)."""

    name: str
    kind: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_at_optimal: float
    max_contraction_velocity: float
    time_constants: tuple[float, float]
    points: tuple[PathSite, ...]
    wraps: tuple[WrapSurface, ...]
    neutral_length: float

    @property
    def bodies(self) -> set[str]:
        """The OpenSim bodies its path points are on."""
        return {p.body for p in self.points}


@dataclass(frozen=True)
class ForceLengthSamples:
    """Per pose (rows) and muscle (columns, in ``names`` order): the MTU length (m) and the
    tendon force (N) at full activation (``active``) and at rest (``passive``), in the
    OpenSim model's own lengths (:meth:`OsimMuscleModel.force_length_samples`)."""

    names: tuple[str, ...]
    lengths: np.ndarray
    active: np.ndarray
    passive: np.ndarray


def _matrix(rotation) -> np.ndarray:
    """A SimTK rotation as a (3, 3) numpy array."""
    mat = rotation.asMat33()
    return np.array([[mat.get(i, j) for j in range(3)] for i in range(3)])


def _side(quadrant: str) -> np.ndarray | None:
    """OpenSim's quadrant ('+x', '-y', 'x', 'all' ...) as a unit direction, or None."""
    quadrant = quadrant.strip().lower()
    if not quadrant or quadrant == "all" or quadrant[-1] not in _QUADRANT_AXES:
        return None
    side = np.zeros(3)
    side[_QUADRANT_AXES[quadrant[-1]]] = -1.0 if quadrant.startswith("-") else 1.0
    return side


def _moving_coordinate(point) -> str | None:
    """The one coordinate that moves a ``MovingPathPoint`` along each axis it moves along,
    or None (none, or several)."""
    names = set()
    for has, get in (("hasXCoordinate", "getXCoordinate"), ("hasYCoordinate", "getYCoordinate"),
                     ("hasZCoordinate", "getZCoordinate")):  # fmt: skip
        if getattr(point, has)():
            names.add(getattr(point, get)().getName())
    return names.pop() if len(names) == 1 else None


class OsimMuscleModel:
    """An OpenSim model's muscles and their lengths at any pose.

    ``kinematics`` is the same file loaded as an :class:`OpenSimModel` (the conversion's
    forward kinematics, whose coordinate couplers pose this model too).
    """

    def __init__(self, path: str | os.PathLike, kinematics: OpenSimModel | None = None) -> None:
        self._osim = import_opensim()
        self.path = Path(path)
        self.kinematics = kinematics or OpenSimModel(self.path)
        try:
            self._model = self._osim.Model(str(self.path))
            self._state = self._model.initSystem()
        except Exception as exc:  # opensim raises its own exception types
            raise MotionFileError(self.path, f"OpenSim cannot load this model ({exc})") from exc
        muscles = self._model.getMuscles()
        self._muscles = {muscles.get(i).getName(): muscles.get(i) for i in range(muscles.getSize())}
        coords = self._model.getCoordinateSet()
        self._coords = {coords.get(i).getName(): coords.get(i) for i in range(coords.getSize())}
        #: (muscle, active point index) → the OpenSim ``MovingPathPoint`` (filled by muscles()).
        self._moving: dict[tuple[str, int], object] = {}

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return tuple(self._muscles)

    def pose(self, values: dict[str, float]) -> None:
        """Set coordinate ``values`` (name → rad or m; the others 0, coupled ones from their
        couplers) and realise the positions."""
        couplers = self.kinematics.couplers
        full = dict(values)
        for name, coupler in couplers.items():
            if name not in values:
                full[name] = coupler.value(values, self._osim.Vector)
        for name, coord in self._coords.items():
            coord.setValue(self._state, full.get(name, 0.0), False)
        self._model.realizePosition(self._state)

    def coordinate_range(self, name: str) -> tuple[float, float]:
        """The model's range of coordinate ``name`` (rad or m)."""
        coord = self._coords[name]
        return float(coord.getRangeMin()), float(coord.getRangeMax())

    def locked(self, name: str) -> bool:
        """Whether coordinate ``name`` is locked in the model (it never moves)."""
        return bool(self._coords[name].get_locked())

    def length(self, name: str) -> float:
        """MTU length (m) of muscle ``name`` at the last :meth:`pose`."""
        return float(self._muscles[name].getLength(self._state))

    def moment_arm(self, name: str, coordinate: str) -> float:
        """OpenSim's moment arm (m or unitless) of muscle ``name`` about ``coordinate`` at
        the last :meth:`pose`."""
        return float(self._muscles[name].computeMomentArm(self._state, self._coords[coordinate]))

    def isometric_forces(self, names: list[str], activation: float = 1.0) -> np.ndarray:
        """Tendon forces (N) of muscles ``names`` at ``activation`` (full by default; 0 gives
        the muscle's least), at rest (fibre and tendon in equilibrium) at the last
        :meth:`pose`."""
        for name in names:
            self._muscles[name].setActivation(self._state, activation)
        self._model.equilibrateMuscles(self._state)
        self._model.realizeDynamics(self._state)
        return np.array([self._muscles[name].getTendonForce(self._state) for name in names])

    def force_length_samples(self, names: list[str]) -> ForceLengthSamples:
        """OpenSim's static force-length behaviour of muscles ``names``: at poses that move
        one coordinate at a time (every unlocked rotational coordinate of a joint not on
        ground) to :data:`FORCE_POSES` values over 90 % of its range, the others at 0, the
        MTU lengths and the tendon forces at full activation and at rest (the muscle's
        least activation), fibre and tendon in equilibrium."""
        osim = self._osim
        moving = [
            name for name, coord in self._coords.items()
            if not coord.get_locked() and name not in self.kinematics.couplers
            and coord.getMotionType() == osim.Coordinate.Rotational
            and coord.getJoint().getParentFrame().findBaseFrame().getName() != "ground"
        ]  # fmt: skip
        poses = [{}]
        for name in moving:
            lo, hi = self.coordinate_range(name)
            middle, half = 0.5 * (lo + hi), 0.45 * (hi - lo)
            poses += [{name: v} for v in np.linspace(middle - half, middle + half, FORCE_POSES)]
        lengths = np.empty((len(poses), len(names)))
        active, passive = np.empty_like(lengths), np.empty_like(lengths)
        for row, values in enumerate(poses):
            self.pose(values)
            lengths[row] = [self.length(name) for name in names]
            active[row] = self.isometric_forces(names, 1.0)
            passive[row] = self.isometric_forces(names, 0.0)
        return ForceLengthSamples(tuple(names), lengths, active, passive)

    def moving_track(self, muscle: str, index: int, values: np.ndarray) -> np.ndarray:
        """Where moving path point ``index`` of ``muscle`` (an index into its
        :attr:`OsimMuscle.points`) is when its coordinate takes ``values`` (K,), in ground
        (K, 3) m as if its body stayed at the neutral pose: the point's motion on its body."""
        point = self._moving[(muscle, index)]
        coordinate = _moving_coordinate(point)
        self.pose({})
        frame = point.getParentFrame().getTransformInGround(self._state)
        origin, rotation = frame.p().to_numpy(), _matrix(frame.R())
        out = np.empty((len(values), 3))
        for row, value in enumerate(values):
            self.pose({coordinate: float(value)})
            out[row] = origin + rotation @ point.getLocation(self._state).to_numpy()
        self.pose({})
        return out

    def muscles(self) -> list[OsimMuscle]:
        """Every muscle of the model at the neutral pose (see module doc)."""
        self.pose({})
        return [self._read(muscle) for muscle in self._muscles.values()]

    def _read(self, muscle) -> OsimMuscle:
        path = muscle.getGeometryPath()
        points = path.getPathPointSet()
        sites = []
        for i in range(points.getSize()):
            point = points.get(i)
            if not point.isActive(self._state):
                continue
            body = point.getParentFrame().findBaseFrame().getName()
            moving = self._osim.MovingPathPoint.safeDownCast(point)
            moved_by = None if moving is None else _moving_coordinate(moving)
            if moved_by is not None:
                self._moving[(muscle.getName(), len(sites))] = moving
            sites.append(
                PathSite(body, point.getLocationInGround(self._state).to_numpy(), moved_by)
            )
        wraps = []
        wrap_set = path.getWrapSet()
        for i in range(wrap_set.getSize()):
            surface = self._wrap(wrap_set.get(i))
            if surface is not None:
                wraps.append(surface)
        return OsimMuscle(
            name=muscle.getName(),
            kind=muscle.getConcreteClassName(),
            max_isometric_force=float(muscle.getMaxIsometricForce()),
            optimal_fiber_length=float(muscle.getOptimalFiberLength()),
            tendon_slack_length=float(muscle.getTendonSlackLength()),
            pennation_at_optimal=float(muscle.getPennationAngleAtOptimalFiberLength()),
            max_contraction_velocity=float(muscle.getMaxContractionVelocity()),
            time_constants=self._time_constants(muscle),
            points=tuple(sites),
            wraps=tuple(wraps),
            neutral_length=float(muscle.getLength(self._state)),
        )

    def _time_constants(self, muscle) -> tuple[float, float]:
        out = []
        for prop, default in zip(
            ("activation_time_constant", "deactivation_time_constant"),
            DEFAULT_TIME_CONSTANTS,
            strict=True,
        ):
            if muscle.hasProperty(prop):
                value = self._osim.PropertyHelper.getValueDouble(muscle.getPropertyByName(prop))
                out.append(float(value))
            else:
                out.append(default)
        return out[0], out[1]

    def _wrap(self, path_wrap) -> WrapSurface | None:
        osim = self._osim
        obj = path_wrap.getWrapObject()
        if obj is None or not obj.get_active():
            return None
        shape, radius, half = None, 0.0, 0.0
        if (cylinder := osim.WrapCylinder.safeDownCast(obj)) is not None:
            shape, radius, half = "cylinder", cylinder.get_radius(), 0.5 * cylinder.get_length()
        elif (sphere := osim.WrapSphere.safeDownCast(obj)) is not None:
            shape, radius = "sphere", sphere.get_radius()
        elif (ellipsoid := osim.WrapEllipsoid.safeDownCast(obj)) is not None:
            shape, radius = "sphere", float(np.mean(ellipsoid.get_dimensions().to_numpy()))
        if shape is None:
            return None
        body_frame = obj.getFrame().getTransformInGround(self._state)
        local = obj.getTransform()
        body_rotation = _matrix(body_frame.R())
        return WrapSurface(
            name=obj.getName(),
            body=obj.getFrame().findBaseFrame().getName(),
            shape=shape,
            radius=float(radius),
            half_length=float(half),
            centre=body_frame.p().to_numpy() + body_rotation @ local.p().to_numpy(),
            frame=body_rotation @ _matrix(local.R()),
            side=_side(obj.get_quadrant()),
            segments=(int(path_wrap.getStartPoint()), int(path_wrap.getEndPoint())),
        )

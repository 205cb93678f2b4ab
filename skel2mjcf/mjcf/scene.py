"""Simulation options, keyframes and the Menagerie-style ``scene.xml`` around a body model.

- :data:`PHYSICS_PRESETS`: ``exact`` (the default: the spine and scapula translate through
  coupled slides held by equality constraints, poses match SKEL exactly) or ``fast`` (for
  learning: no slides and no equality constraints, the translations approximated by hinge
  anchors, :func:`skel2mjcf.mjcf.couplings.add_hinge_anchors`, and frictionless contacts
  except under the feet and hands, :func:`skel2mjcf.mjcf.collision.add_collision_geoms`).
- :func:`configure_options`: timestep 0.002 s, Newton solver with a dense constraint
  Jacobian, and the ``implicitfast`` integrator when actuators or tendons have
  velocity-dependent forces (the position actuators' kv, tendon damping), which it
  integrates stably, else semi-implicit Euler (~10% cheaper per step; joint damping is
  integrated explicitly, ``eulerdamp`` off); set on the body model itself so that loading
  ``<name>.xml`` alone simulates the same way (and, in a dm_control arena, the options the
  arena leaves unset).
- :func:`add_keyframes`: ``rest`` (``qpos0``, the SKEL rest pose q = 0) and ``stand`` (a
  pose inside every joint range, raised so that the lowest collision geom touches z = 0).
- :func:`scene_xml`: floor plane with a checker texture, light, gradient skybox, including
  the body file (MuJoCo is Z-up; the floor is the plane z = 0).
"""

from __future__ import annotations

import mujoco
import numpy as np

TIMESTEP = 0.002  # s
FLOOR_NAME = "floor"
PHYSICS_PRESETS = ("exact", "fast")


def has_velocity_forces(spec: mujoco.MjSpec) -> bool:
    """True if an actuator has velocity feedback or activation dynamics, or a tendon has
    damping: forces that only the implicit integrators treat stably (joint damping is
    implicit in Euler too)."""
    actuated = any(
        a.biasprm[2] != 0 or a.gainprm[2] != 0 or a.dyntype != mujoco.mjtDyn.mjDYN_NONE
        for a in spec.actuators
    )
    return actuated or any(np.any(np.asarray(t.damping) != 0) for t in spec.tendons)


def configure_options(spec: mujoco.MjSpec) -> None:
    """Set the simulation options every generated model uses (call after the actuators)."""
    spec.option.timestep = TIMESTEP
    spec.option.integrator = (
        mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        if has_velocity_forces(spec)
        else mujoco.mjtIntegrator.mjINT_EULER
    )
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = 50
    spec.option.ls_iterations = 20
    # MuJoCo picks a sparse Jacobian from nv = 60 on (this body: nv 69 with the coupled
    # slides). Dense is faster for this body: ~1.6x the steps per second in the physics
    # check's fall, ~1.9x in dm_control's Floor arena, whose noslip needs the projected
    # matrix J·M⁻¹·Jᵀ of the ~70 constraint rows (the 20 couplings, limits, contacts), 3x
    # cheaper dense (benchmarks/sim_speed.py). Same solution up to round-off.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    # The hinge damping (1 N·m·s/rad) is small enough for explicit integration even on the
    # lightest segment (h·d/I ≈ 0.002·1/0.011 ≈ 0.2, stable below 2), so Euler skips the
    # extra factorisation of implicit damping: about 7 % more steps per second.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP


def colliding_geoms(
    model: mujoco.MjModel, bodies: int | list[int] | np.ndarray | None = None
) -> np.ndarray:
    """Ids (ascending) of the geoms that collide (a non-zero ``contype`` or
    ``conaffinity``) of ``bodies`` (body ids), or of every body but the world."""
    owners = model.geom_bodyid
    geoms = np.flatnonzero(owners != 0 if bodies is None else np.isin(owners, bodies))
    return geoms[(model.geom_contype[geoms] != 0) | (model.geom_conaffinity[geoms] != 0)]


def geom_lowest_z(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """Lowest world z of geom ``g`` at the pose in ``data`` (after kinematics)."""
    pos = data.geom_xpos[g]
    mat = data.geom_xmat[g].reshape(3, 3)
    size = model.geom_size[g]
    gtype = model.geom_type[g]
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(pos[2] - size[0])
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return float(pos[2] - abs(mat[2, 2]) * size[1] - size[0])
    if gtype == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[g]
        adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        verts = model.mesh_vert[adr : adr + num]
        return float((pos + verts @ mat.T)[:, 2].min())
    # box, cylinder, ellipsoid: the bounding box's corners (exact for boxes)
    half = size.copy()
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        half = np.array([size[0], size[0], size[1]])
    return float(pos[2] - np.abs(mat[2]) @ half)


def lowest_collision_z(model: mujoco.MjModel, qpos: np.ndarray) -> float:
    """Lowest world z over all colliding body geoms at ``qpos`` (kinematics only)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    colliding = colliding_geoms(model)
    if not colliding.size:
        raise ValueError("the model has no colliding body geoms to stand on")
    return min(geom_lowest_z(model, data, g) for g in colliding)


def _free_root_qposadr(model: mujoco.MjModel) -> int | None:
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_qposadr[j])
    return None


def add_keyframes(spec: mujoco.MjSpec, stand_qpos: np.ndarray | None = None) -> None:
    """Add the ``rest`` and ``stand`` keyframes to ``spec`` (recompiles it).

    ``stand_qpos`` is the standing pose (joint angles inside their ranges, coupled slides
    at their exact values); ``qpos0`` when None. With a free root the stand keyframe lifts
    the root so the lowest collision geom touches z = 0 (within round-off); with a fixed
    root the root body itself is moved to that height and both keyframes keep it.
    """
    model = spec.compile()
    stand = np.array(model.qpos0 if stand_qpos is None else stand_qpos, dtype=np.float64)
    lift = -lowest_collision_z(model, stand)
    adr = _free_root_qposadr(model)
    if adr is None:
        root = spec.worldbody.first_body()
        root.pos = np.asarray(root.pos) + np.array([0.0, 0.0, lift])
        model = spec.compile()
        rest = model.qpos0.copy()
    else:
        rest = model.qpos0.copy()
        stand[adr + 2] += lift
    spec.add_key(name="rest", qpos=rest.tolist())
    spec.add_key(name="stand", qpos=stand.tolist())


def scene_xml(body_file: str, name: str) -> str:
    """Text of a ``scene.xml`` that includes ``body_file`` (a path relative to the scene)."""
    return f"""<mujoco model="{name} scene">
  <include file="{body_file}"/>

  <statistic center="0 0 0.9" extent="2"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-20"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
      height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 3.5" dir="0 0 -1" directional="true"/>
    <geom name="{FLOOR_NAME}" size="0 0 0.05" type="plane" material="groundplane"/>
  </worldbody>
</mujoco>
"""

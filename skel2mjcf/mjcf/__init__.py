"""MJCF generation: :func:`build_from_model` turns a SKEL shape β into a MuJoCo model (``MjSpec``).

One module per stage (kinematic tree, couplings, skin, inertia, collision, actuators,
scene), assembled by :mod:`.assemble`; :mod:`.mapping` converts SKEL poses to ``qpos``.
"""

from skel2mjcf.mjcf.assemble import BuildOptions, BuiltModel, build_from_model

__all__ = ["BuildOptions", "BuiltModel", "build_from_model"]

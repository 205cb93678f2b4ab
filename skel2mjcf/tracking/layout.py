"""Where the tracker finds things in a generated model: root, hinges, slides, actuators.

The generated model has a free root (6 DOF: world-frame force / local-frame torque), one
hinge per SKEL DOF (43 with a free root), 20 coupled slides (spine, scapulae) that are
held by equality constraints and not actuated, and one motor per hinge (``gear`` = the
stronger direction's peak torque in N·m, ``ctrl`` within ``ctrlrange`` ⊆ [-1, 1], whose
ends are the fractions of it each direction reaches).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.skel.skeleton import JOINT_NAMES


@dataclass(frozen=True)
class ModelLayout:
    """DOF addresses of a generated model with a free root (see the module docstring)."""

    nv: int
    root_dofs: np.ndarray  # (6,)
    slide_dofs: np.ndarray  # (n_slides,) coupled slides, not actuated
    actuator_dofs: np.ndarray  # (nu,) DOF address of each actuator's hinge
    gear: np.ndarray  # (nu,) N·m per unit ctrl
    ctrl_range: np.ndarray  # (nu, 2)
    body_ids: np.ndarray  # (24,) SKEL bodies
    mass: float  # total mass, kg

    @property
    def torque_limits(self) -> np.ndarray:
        """(nu, 2) N·m: each motor's most negative and most positive torque."""
        return self.ctrl_range * self.gear[:, None]

    @classmethod
    def from_model(cls, model: mujoco.MjModel, mapping) -> ModelLayout:
        """Read the layout of a compiled generated model; ``mapping`` is its PoseMapping."""
        if mapping.root != "free":
            raise ValueError("tracking needs a model with a free root (build(root='free'))")
        if model.nu == 0:
            raise ValueError("the model has no actuators; build it with actuators='motor'")
        if np.any(model.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT) or np.any(
            model.actuator_biastype != mujoco.mjtBias.mjBIAS_NONE
        ):
            raise ValueError("tracking drives motor actuators; build with actuators='motor'")
        root = int(model.joint(FREE_JOINT_NAME).dofadr[0])
        slides = np.array([model.joint(s.name).dofadr[0] for s in mapping.slides], dtype=int)
        pelvis = model.body(JOINT_NAMES[0]).id
        return cls(
            int(model.nv), np.arange(root, root + 6), slides,
            model.jnt_dofadr[model.actuator_trnid[:, 0]], model.actuator_gear[:, 0].copy(),
            model.actuator_ctrlrange.copy(), np.array([model.body(n).id for n in JOINT_NAMES]),
            float(model.body_subtreemass[pelvis]),
        )  # fmt: skip

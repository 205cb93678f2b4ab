"""``Stand``: keep a SKEL walker standing upright on a floor.

Each episode starts in the walker's standing pose (the rest pose within the joint ranges,
feet on the floor, facing +x) with every non-root SKEL DOF perturbed uniformly by up to
``pose_noise`` rad (kept inside its range; the coupled slides follow exactly).

Reward, in [0, 1], the product of

- ``height``: 1 while the head is at least 90 % of its standing height ``h0``, falling
  linearly to 0 at 50 % of ``h0``;
- ``upright``: 1 while the torso's up axis (the thorax's SKEL +y) has a world z component
  of at least 0.9 (tilt below ~26°), falling linearly to 0 when it points straight down;
- ``small_control``: ``(4 + mean_i tolerance(a_i))/5`` in [0.8, 1], the quadratic
  tolerance of each action component as a fraction of its torque in that direction (the
  action spec's bound; as in dm_control's humanoid tasks, whose ranges are symmetric).

With ``terminate_on_fall`` an episode ends (discount 0) once the head is below 50 % of
``h0``.
"""

from __future__ import annotations

import numpy as np
from dm_control import composer
from dm_control.locomotion.arenas import floors
from dm_control.utils import rewards

from skel2mjcf.dm_control.tasks.common import enable_walker_observables, head_height_at
from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.mjcf.assemble import stand_poses
from skel2mjcf.skel.skeleton import DOF_RANGES, JOINT_DOFS

#: Head height (fraction of standing) above which ``height`` is 1, and where it reaches 0.
HEIGHT_FULL = 0.9
HEIGHT_ZERO = 0.5
#: World z of the torso's up axis above which ``upright`` is 1 (it is 0 at -1).
UPRIGHT_FULL = 0.9


class Stand(composer.Task):
    """Stand upright (see the module docstring for the reward).

    ``walker``: a :class:`SkelWalker`; ``arena``: default a ``floors.Floor``. Timesteps in
    seconds (the physics one is the generated model's own 0.002 s).
    """

    def __init__(
        self,
        walker: SkelWalker,
        arena: composer.Arena | None = None,
        *,
        pose_noise: float = 0.03,
        terminate_on_fall: bool = True,
        physics_timestep: float = 0.002,
        control_timestep: float = 0.03,
    ) -> None:
        self._walker = walker
        self._arena = arena if arena is not None else floors.Floor()
        self._walker.create_root_joints(self._arena.attach(self._walker))
        self._pose_noise = float(pose_noise)
        self._terminate_on_fall = terminate_on_fall
        self._stand_poses = stand_poses()
        self._standing_head_height = head_height_at(walker, walker.standing_qpos())
        self._fallen = False
        enable_walker_observables(walker)
        self.set_timesteps(physics_timestep=physics_timestep, control_timestep=control_timestep)

    @property
    def root_entity(self) -> composer.Entity:
        return self._arena

    @property
    def standing_head_height(self) -> float:
        """Head height ``h0`` (m) of the standing pose."""
        return self._standing_head_height

    def initialize_episode(self, physics, random_state: np.random.RandomState) -> None:
        poses = self._stand_poses.copy()
        movable = np.setdiff1d(np.arange(len(poses)), JOINT_DOFS[0])
        noise = random_state.uniform(-self._pose_noise, self._pose_noise, size=len(movable))
        poses[movable] = np.clip(poses[movable] + noise, *DOF_RANGES[movable].T)
        self._walker.set_qpos(physics, self._walker.standing_qpos(poses))
        self._fallen = False

    def before_step(self, physics, action, random_state) -> None:
        self._walker.apply_action(physics, action, random_state)

    def after_step(self, physics, random_state) -> None:
        head_z = physics.bind(self._walker.head).xpos[2]
        self._fallen = head_z < HEIGHT_ZERO * self._standing_head_height

    def reward_terms(self, physics) -> dict[str, float]:
        """The three reward factors (see the module docstring)."""
        h0 = self._standing_head_height
        head_z = physics.bind(self._walker.head).xpos[2]
        height = rewards.tolerance(head_z, bounds=(HEIGHT_FULL * h0, np.inf),
                                   margin=(HEIGHT_FULL - HEIGHT_ZERO) * h0,
                                   sigmoid="linear", value_at_margin=0.0)  # fmt: skip
        up_z = np.reshape(physics.bind(self._walker.torso).xmat, (3, 3))[2, 1]
        upright = rewards.tolerance(up_z, bounds=(UPRIGHT_FULL, np.inf),
                                    margin=UPRIGHT_FULL + 1.0, sigmoid="linear",
                                    value_at_margin=0.0)  # fmt: skip
        spec = self._walker.action_spec
        action = self._walker.prev_action
        # zero torque is 0; each direction's full torque is ±1 (a motor may be stronger
        # one way: its action range is then not centred on zero)
        normalised = action / np.where(action >= 0.0, spec.maximum, -np.asarray(spec.minimum))
        control = rewards.tolerance(normalised, margin=1.0, value_at_margin=0.0,
                                    sigmoid="quadratic")  # fmt: skip
        small_control = (4.0 + float(np.mean(control))) / 5.0
        return {"height": float(height), "upright": float(upright),
                "small_control": small_control}  # fmt: skip

    def get_reward(self, physics) -> float:
        terms = self.reward_terms(physics)
        return terms["height"] * terms["upright"] * terms["small_control"]

    def should_terminate_episode(self, physics) -> bool:
        return self._terminate_on_fall and self._fallen

    def get_discount(self, physics) -> float:
        return 0.0 if self.should_terminate_episode(physics) else 1.0

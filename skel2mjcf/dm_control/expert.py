"""``ExpertPolicy``: the physics tracker as a policy of a ``Track`` environment.

The expert plans a clip once and then acts like any dm_control agent, in the environment's
action space (the motors' ``ctrl``) once per control step, with state feedback from the
environment's own physics:

1. **Plan.** :func:`skel2mjcf.tracking.track` with the planner (default
   :class:`~skel2mjcf.tracking.LqrPlanner`) tracks the clip with no external force in the
   tracker's scene, every 2 ms physics step, on a model built from the walker's β, gender
   and physics preset (``exact`` or ``fast``: the expert plans on the walker's own body).
2. **Control rate.** The tracked run becomes held controls and LQR gains for the
   environment's control timestep, linearized on the environment's physics model
   (:mod:`.control_rate`), with the cost weights of the regulator the planner kept.
3. **Refine** (:data:`REFINEMENTS` iLQR steps). The current regulator's own run at the
   control rate, from the clip's first frame as an episode starts there
   (:func:`~.control_rate.closed_loop`; after the first step with its feed-forward
   halved, :data:`LINE_STEP`), is linearized again with the tracker's run as the target
   and its regulator kept, unless that run strays from the reference (then the
   refinement stops).
4. **Act.** At control step ``k`` of the episode (the task's reference frame) the action is
   ``clip(u_k + k_k + K_k·(x ⊖ x_k), action spec)``, ``x`` the environment's state.

The walker's physics is the tracker's: :class:`~skel2mjcf.dm_control.tasks.Track`'s
default floor has the tracker scene's contacts (:func:`~.tasks.common.tracking_floor`), and
the plan is made on the walker's own preset. Other differences (another arena, a body built
otherwise) remain in the defects of step 2, which the feed-forward term cancels to first
order; a body whose masses or motors differ from the plan's is refused, and so is a clip
with props (the tracker's scene has them, ``Track``'s arena does not).

The expert holds the body at control steps of up to about 0.01 s
(:data:`EXPERT_CONTROL_TIMESTEP`): a torque held for dm_control's usual 0.03 s cannot
react to a heel strike in time (docs/dm_control.md gives the measured numbers).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np
from dm_control import composer, mjcf

from skel2mjcf.api import build
from skel2mjcf.dm_control.control_rate import (
    HeldNominal,
    HeldStepLinearizer,
    closed_loop,
    held_gains,
    held_nominal,
)
from skel2mjcf.dm_control.tasks import Track
from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.motion import MotionClip
from skel2mjcf.tracking import LqrPlanner, Planner, TrackingResult, track
from skel2mjcf.tracking.lqr import state_difference

#: Control timestep (s) of the expert's environments: of 0.01, 0.02 and 0.03 s, the one at
#: which it holds the bundled walk (docs/dm_control.md).
EXPERT_CONTROL_TIMESTEP = 0.01
#: iLQR steps of the refinement, and the feed-forward step of the runs after the first.
REFINEMENTS = 2
LINE_STEP = 0.5
#: Largest relative difference between the masses or motor strengths of the walker and
#: of the body the expert plans on.
_BODY_TOL = 1e-9


def _environment_for(clip: MotionClip, built, control_timestep: float) -> composer.Environment:
    """A single-clip ``Track`` environment of ``clip`` with a walker made of ``built``."""
    from skel2mjcf.dm_control.environments import make_environment

    return make_environment("track", SkelWalker(built=built), clip,
                            control_timestep=control_timestep)  # fmt: skip


def _body_of(clip: MotionClip, walker: SkelWalker | None):
    """The model to plan on: the walker's β, gender and preset (else the clip's β and
    gender, ``exact``), motors, no skin or bones."""
    if walker is None:
        return build(clip.subject_betas, clip.gender or "male", skin=False, bones=False)
    return build(walker.betas, walker.gender, physics=walker.physics_preset, skin=False,
                 bones=False)  # fmt: skip


def _check_same_body(walker: SkelWalker, planned: mujoco.MjModel) -> None:
    """The walker's masses and motors must be those of the body the expert plans on."""
    own = walker.kinematic_model
    pairs = {"body masses": (own.body_mass, planned.body_mass),
             "motor strengths": (own.actuator_gear[:, 0], planned.actuator_gear[:, 0])}  # fmt: skip
    for what, (a, b) in pairs.items():
        if a.shape != b.shape or np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)) > _BODY_TOL:
            raise ValueError(f"the walker's {what} differ from those of the body built from its "
                             "β, gender and preset; pass built= the model the walker was made "
                             "of")  # fmt: skip


def _state_index(physics: mjcf.Physics, walker: SkelWalker) -> tuple[np.ndarray, np.ndarray]:
    """For each ``qpos`` (nq,) and ``qvel`` (nv,) entry of the walker's kinematic model, its
    index in the environment's physics."""
    model = walker.kinematic_model
    free = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model))
    qpos, qvel = np.zeros(model.nq, dtype=int), np.zeros(model.nv, dtype=int)
    kin_free = model.joint(FREE_JOINT_NAME)
    qpos[kin_free.qposadr[0] : kin_free.qposadr[0] + 7] = np.arange(7) + free.qposadr
    qvel[kin_free.dofadr[0] : kin_free.dofadr[0] + 6] = np.arange(6) + free.dofadr
    joints = physics.bind(walker.mocap_joints)
    qpos[walker.mocap_qpos_index] = joints.qposadr
    qvel[walker.mocap_qvel_index] = joints.dofadr
    return qpos, qvel


def _state_weights(physics: mjcf.Physics, walker: SkelWalker, weights: dict) -> np.ndarray:
    """The diagonal of the state cost (2·nv,) in the environment's tangent space: the root
    translation and rotation, the actuated hinges, every velocity (the coupled slides'
    positions cost nothing, as in the tracker's regulator)."""
    nv = physics.model.nv
    out = np.zeros(2 * nv)
    root = int(physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model)).dofadr)
    out[root : root + 3] = weights["root_position"]
    out[root + 3 : root + 6] = weights["root_rotation"]
    hinges = physics.bind(walker.actuators).trnid[:, 0]
    out[physics.model.jnt_dofadr[hinges]] = weights["hinge"]
    out[nv:] = weights["velocity"]
    return out


def _holds(
    model: mujoco.MjModel, run: HeldNominal, bodies: np.ndarray, reference: np.ndarray,
    distance: float,
) -> bool:  # fmt: skip
    """Whether the mean distance of the SKEL ``bodies`` (ids) from ``reference`` (K, 24, 3)
    stays within ``distance`` (m) at every control step of ``run``."""
    data = mujoco.MjData(model)
    for k in range(min(run.n_steps, len(reference))):
        data.qpos[:] = run.qpos[k]
        mujoco.mj_kinematics(model, data)
        if np.mean(np.linalg.norm(data.xpos[bodies] - reference[k], axis=-1)) > distance:
            return False
    return True


def _kept_weights(result: TrackingResult) -> dict:
    """The cost weights of the regulator the planner kept (its ``choice``)."""
    choice = result.choice or {}
    try:
        return choice["tried"][choice["kept"] - 1]
    except (KeyError, IndexError, TypeError) as exc:
        raise ValueError("the planner reports no regulator weights; ExpertPolicy needs an "
                         "LQR planner (LqrPlanner)") from exc  # fmt: skip


class ExpertPolicy:
    """The physics tracker's plan of ``clip`` as a policy of ``environment`` (see the module
    docstring).

    ``environment``: a ``Track`` environment holding ``clip`` (the same object) whose walker
    is in the arena now (a single-clip environment, or clips of one body); default a new
    one of the clip (:attr:`environment`) at ``control_timestep``, its walker made of
    ``built``. ``built``: the :class:`~skel2mjcf.mjcf.BuiltModel` to plan on (default: built
    from the walker's β, gender and preset, no skin or bones). ``planner``: default
    :class:`~skel2mjcf.tracking.LqrPlanner`; ``refinements``: iLQR steps of step 3 of the
    module docstring (:attr:`refinements`: how many were kept); ``threads``: C threads of the
    linearization; ``progress``: one line per stage (and per simulated second while
    planning).

    ``policy(time_step)`` returns the action for the environment's current state.
    """

    def __init__(
        self,
        clip: MotionClip,
        environment: composer.Environment | None = None,
        *,
        built=None,
        planner: Planner | None = None,
        control_timestep: float = EXPERT_CONTROL_TIMESTEP,
        refinements: int = REFINEMENTS,
        threads: int = 2,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        if clip.props:
            raise ValueError(f"{clip.source}: the clip has props (boxes, seats): the tracker's "
                             "plan leans on them and Track has none in its arena")  # fmt: skip
        self.clip = clip
        if environment is None:
            built = built if built is not None else _body_of(clip, None)
            environment = _environment_for(clip, built, control_timestep)
        self.environment = environment
        task = self.environment.task
        if not isinstance(task, Track):
            raise ValueError("ExpertPolicy acts in a Track environment")
        self._clip_index = next((i for i, c in enumerate(task.clips) if c is clip), None)
        if self._clip_index is None:
            raise ValueError("the environment does not track this clip")
        if task.walker_of(self._clip_index) is not task.walker:
            raise ValueError("the clip's walker is not in the arena now; make an environment "
                             "of this clip (or of clips of one body) for its expert")  # fmt: skip
        walker, say = task.walker, progress or (lambda line: None)
        built = built if built is not None else _body_of(clip, walker)
        planned = built.compile()
        _check_same_body(walker, planned)
        if abs(planned.opt.timestep - task.physics_timestep) > 1e-12:
            raise ValueError(f"the environment's physics timestep {task.physics_timestep} s "
                             f"is not the model's {planned.opt.timestep} s")  # fmt: skip
        self.result = track(clip, built, residual=False, planner=planner or LqrPlanner(),
                            progress=progress)  # fmt: skip
        if self.result.diverged:
            raise ValueError(f"{clip.source}: the tracker's simulation diverged")
        physics = self.environment.physics
        self._model = copy.copy(physics.model.ptr)
        self._index = _state_index(physics, walker)
        self.nominal = self._held_run(physics, walker, task.physics_steps_per_control_step)
        weights = _kept_weights(self.result)
        state_weights = _state_weights(physics, walker, weights)
        linearizer = HeldStepLinearizer(self._model, task.physics_steps_per_control_step,
                                        threads)  # fmt: skip

        def regulator(
            nominal: HeldNominal, what: str, target: HeldNominal | None = None
        ) -> tuple[np.ndarray, np.ndarray]:
            def done(steps: int, total: int) -> None:
                if steps == total or steps % 100 == 0:
                    say(f"{clip.source}: {what} gains {steps}/{total} control steps")

            return held_gains(linearizer, nominal, state_weights, weights["control"], done,
                              target)  # fmt: skip

        self.gains, self.feedforward = regulator(self.nominal, "control-rate")
        tracked, self.refinements = self.nominal, 0
        for step in range(refinements):
            run = self._first_frame_run(physics, walker, task, 1.0 if step == 0 else LINE_STEP)
            if run is None:
                say(f"{clip.source}: the regulator's run strays; refinement stops")
                break
            self.nominal, self.refinements = run, step + 1
            self.gains, self.feedforward = regulator(run, f"refinement {step + 1}", tracked)
        spec = self.environment.action_spec()
        self._low, self._high, self._dtype = spec.minimum, spec.maximum, spec.dtype

    def _held_run(self, physics: mjcf.Physics, walker: SkelWalker, n_substeps: int) -> HeldNominal:
        """The tracked run in the environment's state layout, as held controls."""
        qpos_index, qvel_index = self._index
        n, model = self.result.n_steps, self._model
        qpos, qvel = np.zeros((n, model.nq)), np.zeros((n, model.nv))
        ctrl = np.zeros((n, model.nu))
        qpos[:, qpos_index], qvel[:, qvel_index] = self.result.qpos, self.result.qvel
        ctrl[:, physics.bind(walker.actuators).element_id] = self.result.ctrl
        return held_nominal(qpos, qvel, ctrl, n_substeps)

    def _first_frame_run(
        self, physics: mjcf.Physics, walker: SkelWalker, task: Track, step: float
    ) -> HeldNominal | None:
        """The current regulator's run (its feed-forward × ``step``) from the reference's
        first frame (where an episode starts), or None when it strays from the reference."""
        reference = task.reference_of(self._clip_index)
        qpos_index, qvel_index = self._index
        start = np.zeros(self._model.nq), np.zeros(self._model.nv)
        start[0][qpos_index], start[1][qvel_index] = reference.qpos[0], reference.qvel[0]
        run = closed_loop(self._model, self.nominal, self.gains, self.feedforward, start,
                          task.physics_steps_per_control_step, step)  # fmt: skip
        bodies = physics.bind(walker.skel_bodies).element_id
        holds = _holds(self._model, run, bodies, reference.body_pos, task.termination_distance)
        return run if holds else None

    @property
    def planned_steps(self) -> int:
        """Control steps the plan covers (fewer than the clip's when the tracker fell)."""
        return self.nominal.n_steps - 1

    def mean_action(self, physics: mjcf.Physics, frame: int) -> np.ndarray:
        """The expert's action (nu,) for control step ``frame`` at the state of ``physics``
        (past the plan's end, the last planned step's regulator)."""
        k = min(max(frame, 0), self.planned_steps - 1)
        error = state_difference(self._model, physics.data.qpos, physics.data.qvel,
                                 self.nominal.qpos[k], self.nominal.qvel[k])  # fmt: skip
        action = self.nominal.ctrl[k] + self.feedforward[k] + self.gains[k] @ error
        return np.clip(action, self._low, self._high).astype(self._dtype)

    def __call__(self, time_step=None) -> np.ndarray:
        """The action for the environment's current state (``time_step`` is not needed: the
        state comes from the environment's physics)."""
        task = self.environment.task
        if task.clip_index != self._clip_index:
            raise RuntimeError("the environment's episode tracks another clip")
        return self.mean_action(self.environment.physics, task.frame)

"""``Track``: follow SKEL motion clips with a SKEL walker (motion imitation).

Each clip becomes a :class:`~skel2mjcf.dm_control.tasks.trajectory.ReferenceTrajectory` at
the control rate (on first use). An episode draws a clip (at random, or the clips in
turn), puts that clip's walker in the arena (one walker per body: clips of one β and gender
share it; with several bodies the environment recompiles the MJCF each episode), and starts
on a reference frame (random, or the first) in the reference pose and velocity; control
step ``k`` is compared with frame ``start + k``.

Reward, in [0, 1]: the weighted sum of four terms in the style of DeepMimic (Peng et al.
2018) and the CMU humanoid tracking tasks of Hasenclever et al. 2020 (dm_control's
``locomotion/tasks/reference_pose``), with the DeepMimic weights:

- ``pose`` (0.65): ``exp(-2 Σ_b θ_b²)``, θ_b the angle (rad) between the walker's and the
  reference's world orientation of each of the 24 SKEL bodies;
- ``velocity`` (0.1): ``exp(-0.1 Σ_j (q̇_j - q̂̇_j)²)`` over the observable hinges (rad/s);
- ``end_effector`` (0.15): ``exp(-40 Σ_e |p_e - p̂_e|²)``, hands, feet and head relative to
  the pelvis in the pelvis frame (m);
- ``center_of_mass`` (0.1): ``exp(-10 |c - ĉ|²)``, the world centre of mass (m).

Early termination (discount 0) when the mean distance between the walker's and the
reference's 24 SKEL body origins exceeds ``termination_distance`` (default 0.3 m, the
threshold of dm_control's tracking task, which applies it to a mixed body/joint error);
the episode also ends (discount 1) at the clip's last frame.

The default arena is a floor with the physics tracker's contact model
(:func:`~skel2mjcf.dm_control.tasks.common.tracking_floor`), so that the tracker's plans
(:class:`~skel2mjcf.dm_control.expert.ExpertPolicy`) hold in the environment.

Task observables: ``reference_rel_joints`` (the reference hinge angles ``ref_steps``
frames ahead minus the current ones, (K·J,)) and ``reference_rel_bodies_pos_local`` (the
reference body origins minus the walker's, in the pelvis frame, (K·24·3,)).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from skel2mjcf.dm_control.tasks.common import enable_walker_observables, tracking_floor
from skel2mjcf.dm_control.tasks.trajectory import ReferenceTrajectory, reference_trajectory
from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.motion import MotionClip

REWARD_WEIGHTS = {"pose": 0.65, "velocity": 0.1, "end_effector": 0.15, "center_of_mass": 0.1}
REWARD_SCALES = {"pose": 2.0, "velocity": 0.1, "end_effector": 40.0, "center_of_mass": 10.0}
#: How an episode picks its clip: uniformly at random, or the clips in turn.
CLIP_ORDERS = ("random", "in_order")
_BETAS_TOL = 1e-6


def quaternion_angles(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, π]) between unit quaternions ``q1`` and ``q2`` (..., 4)."""
    dot = np.abs(np.sum(q1 * q2, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _check_clip_body(clip: MotionClip, walker: SkelWalker, allow_mismatch: bool) -> None:
    """The clip must be of the walker's shape and gender, unless mismatches are allowed."""
    if allow_mismatch:
        return
    gap = float(np.max(np.abs(clip.subject_betas - walker.betas)))
    if gap > _BETAS_TOL:
        raise ValueError(
            f"the clip's betas differ from the walker's by up to {gap:.3g}; build the walker "
            "with SkelWalker(betas=clip.subject_betas) or pass allow_shape_mismatch=True to "
            "retarget the joint angles as they are"
        )
    if clip.gender is not None and clip.gender != walker.gender:
        raise ValueError(
            f"the clip is for a {clip.gender} body, the walker is {walker.gender}; pass "
            "allow_shape_mismatch=True to retarget the joint angles as they are"
        )


class Track(composer.Task):
    """Track ``clip``, or one of several clips per episode (see the module docstring for
    reward and termination).

    ``walker``: a :class:`SkelWalker` for every clip, or a function giving each clip's
    walker (e.g. a :class:`~skel2mjcf.dm_control.environments.WalkerCache`; it should return
    the same walker for clips of one body). A clip's β and gender should be its walker's
    (a mismatch is an error unless ``allow_shape_mismatch``). ``clip``: a
    :class:`MotionClip` or a sequence of them; ``clip_order``: one of :data:`CLIP_ORDERS`.
    ``arena``: default :func:`tracking_floor`; ``ref_steps``: frames ahead in the reference
    observations; ``random_start``: start each episode on a random frame among those at
    least ``min_steps`` before the end; ``height_offset``: see :func:`reference_trajectory`.
    """

    def __init__(
        self,
        walker: SkelWalker | Callable[[MotionClip], SkelWalker],
        clip: MotionClip | Sequence[MotionClip],
        arena: composer.Arena | None = None,
        *,
        ref_steps: Sequence[int] = (1, 2),
        termination_distance: float = 0.3,
        random_start: bool = True,
        min_steps: int = 10,
        height_offset: float | str = "auto",
        allow_shape_mismatch: bool = False,
        clip_order: str = "random",
        physics_timestep: float = 0.002,
        control_timestep: float = 0.03,
    ) -> None:
        self._clips = (clip,) if isinstance(clip, MotionClip) else tuple(clip)
        if not self._clips:
            raise ValueError("Track needs at least one motion clip")
        if clip_order not in CLIP_ORDERS:
            raise ValueError(f"clip_order={clip_order!r}: expected one of {CLIP_ORDERS}")
        walker_of = (lambda _: walker) if isinstance(walker, SkelWalker) else walker
        self._walkers = [walker_of(c) for c in self._clips]
        for c, w in zip(self._clips, self._walkers, strict=True):
            _check_clip_body(c, w, allow_shape_mismatch)
        for w in {id(w): w for w in self._walkers}.values():
            enable_walker_observables(w)
        self._arena = arena if arena is not None else tracking_floor()
        self.set_timesteps(physics_timestep=physics_timestep, control_timestep=control_timestep)
        self._height_offset = height_offset
        self._references: dict[int, ReferenceTrajectory] = {}
        self._ref_steps = np.asarray(ref_steps, dtype=int)
        self._termination_distance = float(termination_distance)
        self._random_start = random_start
        self._min_steps = int(min_steps)
        self._clip_order = clip_order
        self._clip_index, self._drawn_episodes, self._drawn = 0, 0, False
        self._walker = self._walkers[0]
        self._walker.create_root_joints(self._arena.attach(self._walker))
        self.reference_of(0)  # a clip shorter than a control step fails here
        self._frame = 0
        self._strayed = False
        self._task_observables = {
            "reference_rel_joints": observable.Generic(self._reference_rel_joints),
            "reference_rel_bodies_pos_local": observable.Generic(self._reference_rel_bodies),
        }
        for obs in self._task_observables.values():
            obs.enabled = True

    @property
    def root_entity(self) -> composer.Entity:
        return self._arena

    @property
    def task_observables(self) -> dict:
        return self._task_observables

    @property
    def clips(self) -> tuple[MotionClip, ...]:
        return self._clips

    @property
    def swaps_walkers(self) -> bool:
        """Whether the clips need more than one walker (then the environment must
        recompile the MJCF every episode)."""
        return len({id(w) for w in self._walkers}) > 1

    @property
    def clip_index(self) -> int:
        """Index in :attr:`clips` of the current episode's clip."""
        return self._clip_index

    @property
    def clip(self) -> MotionClip:
        """The current episode's clip."""
        return self._clips[self._clip_index]

    @property
    def walker(self) -> SkelWalker:
        """The walker in the arena now (the current clip's)."""
        return self._walker

    def walker_of(self, index: int) -> SkelWalker:
        """The walker of clip ``index``."""
        return self._walkers[index]

    @property
    def reference(self) -> ReferenceTrajectory:
        """The current clip's reference at the control rate."""
        return self.reference_of(self._clip_index)

    def reference_of(self, index: int) -> ReferenceTrajectory:
        """The reference of clip ``index`` for its walker (computed on first use)."""
        if index not in self._references:
            clip = self._clips[index]
            reference = reference_trajectory(self._walkers[index], clip, self.control_timestep,
                                             self._height_offset)  # fmt: skip
            if reference.n_frames < 2:
                raise ValueError(f"{clip.source or 'the clip'}: shorter than one control step")
            self._references[index] = reference
        return self._references[index]

    @property
    def termination_distance(self) -> float:
        """Mean body distance (m) from the reference beyond which an episode ends early."""
        return self._termination_distance

    @property
    def frame(self) -> int:
        """The reference frame the walker should be at now."""
        return self._frame

    # --------------------------------------------------------------------- episode
    def _draw_clip(self, random_state: np.random.RandomState) -> None:
        """Pick this episode's clip (see :data:`CLIP_ORDERS`)."""
        if self._clip_order == "random":
            self._clip_index = int(random_state.randint(len(self._clips)))
        else:
            self._clip_index = self._drawn_episodes % len(self._clips)
        self._drawn_episodes += 1
        self._drawn = True

    def initialize_episode_mjcf(self, random_state: np.random.RandomState) -> None:
        self._draw_clip(random_state)
        walker = self._walkers[self._clip_index]
        if walker is not self._walker:
            self._walker.detach()
            self._walker = walker
            self._walker.create_root_joints(self._arena.attach(self._walker))

    def initialize_episode(self, physics, random_state: np.random.RandomState) -> None:
        if not self._drawn:  # the MJCF was not recompiled for this episode
            self._draw_clip(random_state)
            if self._walkers[self._clip_index] is not self._walker:
                raise RuntimeError("these clips need several walkers: create the environment "
                                   "with recompile_mjcf_every_episode=True")  # fmt: skip
        self._drawn = False
        ref = self.reference
        last_start = max(ref.n_frames - 1 - self._min_steps, 0)
        self._frame = int(random_state.randint(0, last_start + 1)) if self._random_start else 0
        self._walker.set_qpos(physics, ref.qpos[self._frame], ref.qvel[self._frame])
        self._strayed = False

    def before_step(self, physics, action, random_state) -> None:
        self._walker.apply_action(physics, action, random_state)

    def after_step(self, physics, random_state) -> None:
        self._frame = min(self._frame + 1, self.reference.n_frames - 1)
        self._strayed = self.body_distance(physics) > self._termination_distance

    def should_terminate_episode(self, physics) -> bool:
        return self._strayed or self._frame >= self.reference.n_frames - 1

    def get_discount(self, physics) -> float:
        return 0.0 if self._strayed else 1.0

    # ---------------------------------------------------------------------- reward
    def body_distance(self, physics) -> float:
        """Mean distance (m) of the 24 SKEL body origins from the current reference."""
        xpos = physics.bind(self._walker.skel_bodies).xpos
        return float(np.mean(np.linalg.norm(xpos - self.reference.body_pos[self._frame], axis=-1)))

    def reward_terms(self, physics) -> dict[str, float]:
        """The four unweighted terms in [0, 1] (see the module docstring)."""
        ref, t, walker = self.reference, self._frame, self._walker
        angles = quaternion_angles(physics.bind(walker.skel_bodies).xquat, ref.body_quat[t])
        joints_vel = physics.bind(walker.observable_joints).qvel
        appendages = walker.observables.appendages_pos(physics).reshape(-1, 3)
        com = physics.bind(walker.root_body).subtree_com
        errors = {
            "pose": np.sum(angles**2),
            "velocity": np.sum((joints_vel - ref.joints_vel[t]) ** 2),
            "end_effector": np.sum((appendages - ref.appendages[t]) ** 2),
            "center_of_mass": np.sum((com - ref.com[t]) ** 2),
        }
        return {k: float(np.exp(-REWARD_SCALES[k] * e)) for k, e in errors.items()}

    def get_reward(self, physics) -> float:
        terms = self.reward_terms(physics)
        return sum(REWARD_WEIGHTS[k] * v for k, v in terms.items())

    # ---------------------------------------------------------------- observations
    def _ahead(self) -> np.ndarray:
        return np.minimum(self._frame + self._ref_steps, self.reference.n_frames - 1)

    def _reference_rel_joints(self, physics) -> np.ndarray:
        current = physics.bind(self._walker.observable_joints).qpos
        return (self.reference.joints[self._ahead()] - current).ravel()

    def _reference_rel_bodies(self, physics) -> np.ndarray:
        delta = self.reference.body_pos[self._ahead()] - physics.bind(self._walker.skel_bodies).xpos
        return self._walker.transform_vec_to_egocentric_frame(physics, delta).ravel()

"""Expert rollouts in ``Track`` environments and the HDF5 file that stores them.

Like MoCapAct's expert datasets (Wagener et al. 2022) for dm_control's CMU humanoid: for
each clip, rollouts of its expert (:class:`~skel2mjcf.dm_control.expert.ExpertPolicy`) with
Gaussian action noise, storing what the agent saw and did and what the expert meant.

File layout (``h5py``; ``T`` control steps of a rollout, ``nu`` actions):

- ``/`` attributes: ``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`),
  ``control_timestep`` and ``physics_timestep`` (s), ``action_noise`` (σ, in action
  units), ``observation_names`` (dm_control's names, in the environment's order),
  ``action_names``;
- ``/action_spec/minimum``, ``/action_spec/maximum`` (nu,);
- ``/clips/<k>`` (``k`` = ``0000``, ``0001``, … in the order given), attributes ``source``,
  ``fps``, ``gender``, ``frames`` (reference frames at the control rate) and
  ``planned_steps`` (control steps the expert's plan covers); dataset ``betas`` (10,);
- ``/clips/<k>/rollouts/<r>`` (``r`` = ``000``, …), attributes ``start_frame``, ``steps``
  (T), ``terminated_early`` (the body strayed: discount 0), ``return`` and
  ``normalized_return`` (the return over its maximum, T_max = frames − 1 − start_frame: the
  reward is at most 1 per step); datasets ``observations/<name>`` (T+1, …) under each
  observation's dm_control name (``walker/joints_pos`` is ``observations/walker/joints_pos``),
  ``actions`` (T, nu) executed (the expert's action plus noise, within the action spec),
  ``mean_actions`` (T, nu) the expert's noiseless action at the same state, ``rewards`` and
  ``discounts`` (T,).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skel2mjcf.dm_control.expert import ExpertPolicy

FORMAT = "skel2mjcf expert rollouts"
VERSION = 1


@dataclass(frozen=True)
class Rollout:
    """One episode of an expert: ``observations`` name -> (T+1, …), ``actions`` and
    ``mean_actions`` (T, nu), ``rewards`` and ``discounts`` (T,), from ``start_frame``."""

    start_frame: int
    observations: dict[str, np.ndarray]
    actions: np.ndarray
    mean_actions: np.ndarray
    rewards: np.ndarray
    discounts: np.ndarray
    max_steps: int

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def terminated_early(self) -> bool:
        return bool(self.steps and self.discounts[-1] == 0.0)

    @property
    def normalized_return(self) -> float:
        """The return over its maximum, one per step from the start frame to the clip's end."""
        return float(self.rewards.sum()) / max(self.max_steps, 1)


def expert_rollout(expert: ExpertPolicy, noise: float, rng: np.random.Generator) -> Rollout:
    """One episode of ``expert`` in its environment, the action ``mean + noise·N(0, 1)``
    clipped to the action spec (``noise`` 0: the expert itself)."""
    env = expert.environment
    spec = env.action_spec()
    time_step = env.reset()
    start = env.task.frame
    observations = [time_step.observation]
    actions, means, rewards, discounts = [], [], [], []
    while not time_step.last():
        mean = expert(time_step)
        action = np.clip(mean + noise * rng.standard_normal(mean.shape), spec.minimum,
                         spec.maximum).astype(spec.dtype)  # fmt: skip
        time_step = env.step(action)
        observations.append(time_step.observation)
        actions.append(action)
        means.append(mean)
        rewards.append(time_step.reward)
        discounts.append(time_step.discount)
    stacked = {name: np.stack([o[name] for o in observations]) for name in observations[0]}
    return Rollout(start, stacked, np.array(actions), np.array(means), np.array(rewards),
                   np.array(discounts), env.task.reference.n_frames - 1 - start)  # fmt: skip


@dataclass(frozen=True)
class ClipRollouts:
    """A clip's expert and its rollouts."""

    expert: ExpertPolicy
    rollouts: Sequence[Rollout]


def _write_clip(group, item: ClipRollouts) -> None:
    clip, task = item.expert.clip, item.expert.environment.task
    group.attrs.update(source=clip.source, fps=clip.fps, gender=clip.gender or "",
                       frames=task.reference.n_frames,
                       planned_steps=item.expert.planned_steps)  # fmt: skip
    group["betas"] = np.asarray(clip.subject_betas, dtype=np.float64)
    for r, rollout in enumerate(item.rollouts):
        out = group.create_group(f"rollouts/{r:03d}")
        out.attrs.update(start_frame=rollout.start_frame, steps=rollout.steps,
                         terminated_early=rollout.terminated_early,
                         normalized_return=rollout.normalized_return,
                         **{"return": float(rollout.rewards.sum())})  # fmt: skip
        for name, values in rollout.observations.items():
            out[f"observations/{name}"] = values
        for name in ("actions", "mean_actions", "rewards", "discounts"):
            out[name] = getattr(rollout, name)


def write_rollouts(
    path: str | os.PathLike,
    clips: Callable[[], Iterable[ClipRollouts]],
    noise: float,
) -> Path:
    """Write the file of the module docstring at ``path``: ``clips()`` yields one
    :class:`ClipRollouts` per clip (made while the file is written, so that a long run
    holds one clip's rollouts in memory). The file appears only once complete (a
    ``.partial`` file is written, then renamed; removed on failure)."""
    import h5py

    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    try:
        with h5py.File(partial, "w") as f:
            f.attrs.update(format=FORMAT, version=VERSION, action_noise=float(noise))
            for k, item in enumerate(clips()):
                if k == 0:
                    _write_header(f, item.expert)
                _write_clip(f.create_group(f"clips/{k:04d}"), item)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def _write_header(f, expert: ExpertPolicy) -> None:
    """The environment-wide attributes and the action spec (from the first clip's)."""
    env = expert.environment
    spec = env.action_spec()
    f.attrs.update(control_timestep=env.control_timestep(),
                   physics_timestep=env.task.physics_timestep,
                   observation_names=list(env.observation_spec()),
                   action_names=spec.name.split("\t"))  # fmt: skip
    f["action_spec/minimum"] = spec.minimum
    f["action_spec/maximum"] = spec.maximum

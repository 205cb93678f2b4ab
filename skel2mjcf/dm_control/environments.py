"""Ready-made ``composer.Environment``s of the SKEL walker, by task name.

- ``stand``: :class:`~skel2mjcf.dm_control.tasks.Stand` on a flat floor, 10 s episodes.
- ``track``: :class:`~skel2mjcf.dm_control.tasks.Track` of a motion clip, or of one of
  several clips per episode (the episode ends with the clip or when the body strays).
- ``corridor``: dm_control's own ``RunThroughCorridor`` in an ``EmptyCorridor`` (reward:
  forward speed close to ``target_velocity``), at this model's 0.002 s physics step.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from dm_control import composer
from dm_control.locomotion.arenas import corridors as corridor_arenas
from dm_control.locomotion.tasks import corridors as corridor_tasks

from skel2mjcf.dm_control.clips import WalkerCache, load_clips
from skel2mjcf.dm_control.tasks import Stand, Track
from skel2mjcf.dm_control.walker import SkelWalker
from skel2mjcf.motion import MotionClip

TASK_NAMES = ("stand", "track", "corridor")
_DEFAULT_TIME_LIMIT = {"stand": 10.0, "track": float("inf"), "corridor": 10.0}


def _corridor_task(walker: SkelWalker, egocentric_camera: bool = False, **options: object):
    """dm_control's corridor task; its egocentric camera observation (it needs OpenGL)
    only with ``egocentric_camera``."""
    options = {"walker_spawn_position": (0.5, 0.0, 0.0), "target_velocity": 1.4,
               "physics_timestep": 0.002, "control_timestep": 0.03, **options}  # fmt: skip
    task = corridor_tasks.RunThroughCorridor(
        walker=walker, arena=corridor_arenas.EmptyCorridor(), **options
    )
    walker.observables.egocentric_camera.enabled = egocentric_camera
    return task


def make_environment(
    task: str = "stand",
    walker: SkelWalker | None = None,
    clip: MotionClip | None = None,
    *,
    clips: MotionClip | str | os.PathLike | Iterable | None = None,
    walker_options: dict | None = None,
    time_limit: float | None = None,
    random_state: int | None = None,
    **task_options: object,
) -> composer.Environment:
    """A ``composer.Environment`` for ``task`` (one of :data:`TASK_NAMES`).

    ``walker`` defaults to a :class:`SkelWalker` of β = 0; for ``track``, to one walker per
    body of the clips (:class:`WalkerCache`, built with ``walker_options``, e.g.
    ``{"physics": "fast"}``). ``track`` needs ``clip`` or ``clips`` (clips, motion files,
    folders, patterns or list files: :func:`load_clips`); with several, each episode draws
    one (``clip_order``). ``time_limit`` in seconds (default: 10 s, or unlimited for
    ``track``); ``random_state`` seeds the episodes; ``task_options`` go to the task's
    constructor (e.g. ``control_timestep``: 0.03 s by default, 0.01 s for
    :class:`~skel2mjcf.dm_control.expert.ExpertPolicy`).
    """
    if task not in TASK_NAMES:
        raise ValueError(f"task={task!r}: expected one of {', '.join(TASK_NAMES)}")
    recompile = False
    if task == "track":
        if (clip is None) == (clips is None):
            raise ValueError("task='track' needs a motion clip (clip=...) or clips (clips=...)")
        motions = [clip] if clip is not None else load_clips(clips)
        walkers = walker if walker is not None else WalkerCache(**(walker_options or {}))
        built_task: composer.Task = Track(walkers, motions, **task_options)
        recompile = built_task.swaps_walkers
    else:
        walker = walker if walker is not None else SkelWalker()
        if task == "stand":
            built_task = Stand(walker, **task_options)
        else:
            built_task = _corridor_task(walker, **task_options)
    limit = _DEFAULT_TIME_LIMIT[task] if time_limit is None else time_limit
    # Unless the episodes swap walkers, the MJCF never changes between episodes: compile it
    # once (a recompile costs ~0.7 s, mostly dm_control writing the skin arrays as text).
    return composer.Environment(
        built_task, time_limit=limit, random_state=random_state,
        strip_singleton_obs_buffer_dim=True, recompile_mjcf_every_episode=recompile,
    )  # fmt: skip

"""dm_control integration: a locomotion walker of a generated SKEL body, and tasks.

- :class:`SkelWalker` (:mod:`.walker`): a ``dm_control.locomotion`` walker built from β and
  gender (or a generated model folder); works in dm_control's own locomotion tasks.
- :class:`Stand`, :class:`Track` (:mod:`.tasks`): stand upright; follow a SKEL motion clip.
- :func:`make_environment` (:mod:`.environments`): a ``composer.Environment`` by task name;
  ``track`` of one clip or of several (:mod:`.clips`: clip lists, one walker per body).
- :class:`ExpertPolicy` (:mod:`.expert`): the physics tracker as a policy of ``Track``.
"""

from skel2mjcf.dm_control.clips import WalkerCache, load_clips
from skel2mjcf.dm_control.environments import TASK_NAMES, make_environment
from skel2mjcf.dm_control.expert import EXPERT_CONTROL_TIMESTEP, ExpertPolicy
from skel2mjcf.dm_control.tasks import ReferenceTrajectory, Stand, Track, reference_trajectory
from skel2mjcf.dm_control.walker import SkelWalker, SkelWalkerObservables

__all__ = [
    "EXPERT_CONTROL_TIMESTEP",
    "TASK_NAMES",
    "ExpertPolicy",
    "ReferenceTrajectory",
    "SkelWalker",
    "SkelWalkerObservables",
    "Stand",
    "Track",
    "WalkerCache",
    "load_clips",
    "make_environment",
    "reference_trajectory",
]

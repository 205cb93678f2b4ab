"""dm_control composer tasks for the SKEL walker: :class:`Stand` and :class:`Track`."""

from skel2mjcf.dm_control.tasks.stand import Stand
from skel2mjcf.dm_control.tasks.track import Track
from skel2mjcf.dm_control.tasks.trajectory import ReferenceTrajectory, reference_trajectory

__all__ = ["ReferenceTrajectory", "Stand", "Track", "reference_trajectory"]

"""Physics-based tracking of SKEL motions with a generated MuJoCo model.

:func:`track` (:mod:`.tracker`) drives the model's motors to follow a
:class:`~skel2mjcf.motion.MotionClip` on a floor, helped by a residual root wrench or, with
no external force, by a planner's policy (:mod:`.planner`);
:func:`tracking_report` (:mod:`.metrics`) turns the run into the ``report.json`` numbers;
``skel2mjcf track`` (:mod:`.command`) does both from the command line.
"""

from skel2mjcf.tracking.controller import Gains
from skel2mjcf.tracking.lqr_planner import LqrPlanner
from skel2mjcf.tracking.metrics import tracking_report
from skel2mjcf.tracking.planner import Planner, Policy, TrackingProblem
from skel2mjcf.tracking.tracker import TrackingResult, track

__all__ = [
    "Gains", "LqrPlanner", "Planner", "Policy", "TrackingProblem", "TrackingResult", "track",
    "tracking_report",
]  # fmt: skip

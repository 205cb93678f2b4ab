"""The planner interface: how a tracker drives the motors with no external force.

Tracking without an assist is two stages, like a dm_control agent acting in its task:

1. ``planner.plan(problem)`` sees the whole clip once (the model, its layout and the
   greedy controller's residual-assisted run of the clip, :class:`TrackingProblem`) and
   returns a :class:`Policy`;
2. the tracker's closed loop calls ``policy(data, step)`` before every physics step: the
   policy sets ``data.ctrl`` from the simulated state and returns the torques it asked of
   the motors (N·m, before their strength limits), which the run records.

A planner may also watch the assisted run while it is recorded (like a dm_control task's
``before_step`` hook): if it has a ``watch(model)`` method, the tracker calls what that
returns (unless None) as ``hook(step, data)`` at every step of the run, after the step's
controls and residual are set, and passes the hook on to ``plan`` as
``problem.watched``. The LQR planner linearizes the run there, on the core the run
leaves idle.

A planner also says what it is for ``report.json`` (``report()``). The shipped planner is
the time-varying LQR (:class:`~skel2mjcf.tracking.lqr_planner.LqrPlanner`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import mujoco
import numpy as np

from skel2mjcf.tracking.layout import ModelLayout

if TYPE_CHECKING:
    from skel2mjcf.tracking.tracker import TrackingResult


@dataclass(frozen=True)
class TrackingProblem:
    """What a planner plans from: the scene ``model`` (no residual acts in it), its
    ``layout``, and ``assisted``, the residual-assisted run of the clip on the consistent
    reference (its states, controls and residual wrench per step). ``progress(what, done,
    total)`` reports a stage's steps done; ``say(line)`` reports one line. ``watched``: the
    planner's own ``watch`` hook that saw the assisted run (None: it has none)."""

    model: mujoco.MjModel
    layout: ModelLayout
    assisted: TrackingResult
    progress: Callable[[str, int, int], None] | None = None
    say: Callable[[str], None] | None = None
    watched: Any = None


class Policy(Protocol):
    """The closed-loop controls a planner computed for one clip."""

    @property
    def n_steps(self) -> int:
        """Steps it has controls for; the run ends there (the assisted run fell there)."""
        ...

    @property
    def choice(self) -> dict | None:
        """What the planner chose while planning, for ``report.json`` (None: nothing)."""
        ...

    def __call__(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """Sets ``data.ctrl`` for step ``step`` at the state of ``data``; returns the
        torques asked (nu,) N·m."""
        ...


class Planner(Protocol):
    """Plans a clip once, then acts through the policy it returns."""

    def plan(self, problem: TrackingProblem) -> Policy: ...

    def report(self) -> dict:
        """Its settings as ``report.json`` shows them."""
        ...

"""Muscle-tendon units from a user's OpenSim model on a SKEL body of any shape β.

:func:`add_muscles` adds them to a built model (:mod:`.build`); the stages are
:mod:`.osim_muscles` (read), :mod:`.placement` (path points onto SKEL bones),
:mod:`.paths` (sites, wrapping geoms, tendons), :mod:`.sampling` (length ranges and
crossed DOFs) and :mod:`.parameters` (OpenSim parameters → MuJoCo's muscle).
:mod:`.static_optimization` finds the activations that make a motion's joint torques
(``skel2mjcf activations``; plotted by :mod:`.activation_plot`).
"""

from skel2mjcf.muscles.build import MUSCLE_SETS, MuscleSummary, add_muscles

__all__ = ["MUSCLE_SETS", "MuscleSummary", "add_muscles"]

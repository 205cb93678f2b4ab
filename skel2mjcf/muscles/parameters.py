"""OpenSim muscle parameters → MuJoCo's ``<muscle>`` actuator, for one body.

MuJoCo's muscle has a rigid tendon of length ``LT`` and no pennation: fibre length
``L = (l_MTU - LT) / L0`` in optimal lengths ``L0``, active force-length and
force-velocity curves, a passive force above ``L = 1``, and the force along the tendon
``force · FL(L) · FV(V) · act + passive``. MuJoCo does not take ``L0`` and ``LT``
directly: it derives them from the actuator's ``lengthrange`` ``[Lmin, Lmax]`` (the MTU
lengths the body can reach) and its ``range`` ``[r0, r1]`` (the fibre lengths, in ``L0``,
at those MTU lengths): ``L0 = (Lmax - Lmin) / (r1 - r0)``, ``LT = Lmin - r0·L0``.

The mapping (OpenSim: ``F_max``, optimal fibre length ``l_o``, tendon slack length ``l_s``,
pennation at optimal length ``α_0``, ``v_max`` in ``l_o``/s; ``l_MTU`` its MTU length at
the neutral pose; MuJoCo: the tendon's length ``l_MJ`` at SKEL's neutral pose):

    k   = l_MJ / l_MTU                  (the body's size against the OpenSim model's, per MTU)
    L0  = k · l_o · cos α_0             (optimal fibre length projected on the MTU)
    LT  = k · l_s                       (rigid tendon at its slack length)
    force = F_max · cos α_0             (the optimal fibre's pull along the MTU)
    r0, r1 = (Lmin - LT) / L0, (Lmax - LT) / L0
    vmax = v_max; timeconst = OpenSim's activation and deactivation time constants

``[Lmin, Lmax]`` is the tendon's range over the body's joint ranges
(:mod:`skel2mjcf.muscles.sampling`); ``r`` is then moved where needed so that
``0 < r0 < 1 < r1`` (MuJoCo's requirement), by :data:`RANGE_MARGIN` (an MTU that can be
shorter than its tendon is slack there: MuJoCo's muscle gives no force below ``lmin``
anyway) — the lengthrange written is ``LT + r·L0`` so that MuJoCo recovers exactly these
``L0`` and ``LT``. MuJoCo's curve shapes stay at
its defaults (``lmin`` 0.5, ``lmax`` 1.6, ``fpmax`` 1.3, ``fvmax`` 1.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skel2mjcf.muscles.osim_muscles import OsimMuscle

#: Smallest distance of the fibre operating range's ends from 1 (optimal length).
RANGE_MARGIN = 0.01


@dataclass(frozen=True)
class MuscleParameters:
    """One MuJoCo muscle: ``force`` N, ``optimal_length`` L0 and ``tendon_length`` LT m,
    ``range`` (r0, r1) in L0, ``lengthrange`` m, ``vmax`` L0/s, ``timeconst`` s, and the
    length scale ``k`` it was built with."""

    name: str
    force: float
    optimal_length: float
    tendon_length: float
    range: tuple[float, float]
    lengthrange: tuple[float, float]
    vmax: float
    timeconst: tuple[float, float]
    length_scale: float


def muscle_parameters(
    muscle: OsimMuscle, neutral_length: float, reached: tuple[float, float]
) -> MuscleParameters:
    """MuJoCo parameters of ``muscle`` on a body where its tendon is ``neutral_length`` m
    long at the neutral pose and spans ``reached`` (min, max) m (see module doc)."""
    k = neutral_length / muscle.neutral_length
    cos_alpha = float(np.cos(muscle.pennation_at_optimal))
    optimal = k * muscle.optimal_fiber_length * cos_alpha
    tendon = k * muscle.tendon_slack_length
    r0 = float(np.clip((reached[0] - tendon) / optimal, RANGE_MARGIN, 1.0 - RANGE_MARGIN))
    r1 = max((reached[1] - tendon) / optimal, 1.0 + RANGE_MARGIN)
    return MuscleParameters(
        name=muscle.name,
        force=muscle.max_isometric_force * cos_alpha,
        optimal_length=optimal,
        tendon_length=tendon,
        range=(r0, r1),
        lengthrange=(tendon + r0 * optimal, tendon + r1 * optimal),
        vmax=muscle.max_contraction_velocity,
        timeconst=muscle.time_constants,
        length_scale=k,
    )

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
``L0`` and ``LT``.

That mapping takes OpenSim's compliant tendon as rigid at its slack length, so wherever
the MTU is stretched the fibres take all of the stretch that OpenSim shares with the
tendon (a soleus's tendon is six optimal fibre lengths long: 3 % of tendon strain is 20 %
of fibre length), and MuJoCo's default passive curve (1.95 ``F_max`` at 1.6 optimal
lengths) rises faster than OpenSim's (one ``F_max`` at 1.6-1.7). :func:`fit_force_length`
therefore fits, per muscle, ``L0``, ``LT``, ``lmax`` and ``fpmax`` (``lmin`` 0.5,
``fvmax`` 1.2 and ``force`` as above) to OpenSim's own static force-length behaviour:
the tendon force at full activation and at rest, fibre and tendon in equilibrium, over
poses of the OpenSim model (:meth:`~.osim_muscles.OsimMuscleModel.force_length_samples`),
in least squares relative to ``F_max``, weakly held to the mapping above
(:data:`PRIOR_WEIGHT`). The fitted ``L0`` and ``LT`` are OpenSim lengths, scaled by ``k``
like the mapped ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from skel2mjcf.muscles.osim_muscles import OsimMuscle

#: Smallest distance of the fibre operating range's ends from 1 (optimal length).
RANGE_MARGIN = 0.01
#: MuJoCo's default muscle curve shapes: the shortest and longest fibre (in ``L0``) with
#: active force, the passive force scale (:func:`passive_curve`; 1.5·``fpmax`` at
#: ``lmax``) and the lengthening force-velocity limit.
LMIN, LMAX, FPMAX, FVMAX = 0.5, 1.6, 1.3, 1.2
#: Weight of the fit's pull towards the mapped ``L0``, ``LT`` (per ``L0``), ``lmax`` and
#: ``fpmax`` against one ``F_max`` of force error at one sample.
PRIOR_WEIGHT = 0.1


@dataclass(frozen=True)
class ForceLengthFit:
    """A muscle's fitted MuJoCo force-length shape (see module doc): ``optimal_length``
    and ``tendon_length`` (m, OpenSim lengths), ``lmax``, ``fpmax``, and the RMS force
    error against OpenSim's samples before and after the fit (fractions of ``F_max``)."""

    optimal_length: float
    tendon_length: float
    lmax: float
    fpmax: float
    rms_before: float
    rms_after: float


def active_curve(length: np.ndarray, lmax: float, lmin: float = LMIN) -> np.ndarray:
    """MuJoCo's active force-length curve ``FL`` at normalised fibre ``length`` (1 at
    optimal length; four half-quadratics through ``lmin``, 1 and ``lmax``)."""
    length = np.asarray(length, dtype=float)
    a, b = 0.5 * (lmin + 1.0), 0.5 * (1.0 + lmax)
    out = np.zeros_like(length)
    rising = (length >= lmin) & (length <= a)
    out[rising] = 0.5 * ((length[rising] - lmin) / (a - lmin)) ** 2
    top = (length > a) & (length <= 1.0)
    out[top] = 1.0 - 0.5 * ((1.0 - length[top]) / (1.0 - a)) ** 2
    falling = (length > 1.0) & (length <= b)
    out[falling] = 1.0 - 0.5 * ((length[falling] - 1.0) / (b - 1.0)) ** 2
    tail = (length > b) & (length <= lmax)
    out[tail] = 0.5 * ((lmax - length[tail]) / (lmax - b)) ** 2
    return out


def passive_curve(length: np.ndarray, lmax: float, fpmax: float) -> np.ndarray:
    """MuJoCo's passive force ``FP`` (per unit ``force``) at normalised fibre ``length``:
    0 up to 1, a half-quadratic to ``fpmax/2`` at ``(1 + lmax)/2``, then linear."""
    length = np.asarray(length, dtype=float)
    b = 0.5 * (1.0 + lmax)
    x = (length - 1.0) / (b - 1.0)
    return fpmax * np.where(length <= 1.0, 0.0, np.where(length <= b, 0.5 * x**2, x - 0.5))


def _static_forces(lengths: np.ndarray, force: float, shape: np.ndarray) -> tuple[np.ndarray, ...]:
    """MuJoCo's tendon force (N) at full activation and at rest, at rest speed, for MTU
    ``lengths`` (m) and ``shape`` (L0, LT, lmax, fpmax)."""
    optimal, tendon, lmax, fpmax = shape
    fibre = (lengths - tendon) / optimal
    rest = force * passive_curve(fibre, lmax, fpmax)
    return force * active_curve(fibre, lmax) + rest, rest


def _mapped_shape(muscle: OsimMuscle) -> np.ndarray:
    """The mapping's shape of ``muscle`` in OpenSim lengths (module doc): ``L0 = l_o·cos α_0``,
    ``LT = l_s`` (m), MuJoCo's default ``lmax`` and ``fpmax``."""
    optimal = muscle.optimal_fiber_length * np.cos(muscle.pennation_at_optimal)
    return np.array([optimal, muscle.tendon_slack_length, LMAX, FPMAX])


def fit_force_length(
    muscle: OsimMuscle, lengths: np.ndarray, active: np.ndarray, passive: np.ndarray
) -> ForceLengthFit:
    """Fit MuJoCo's ``L0``, ``LT``, ``lmax``, ``fpmax`` of ``muscle`` to OpenSim's tendon
    forces ``active`` and ``passive`` (N) at MTU ``lengths`` (m), OpenSim's samples (see
    module doc); samples OpenSim left non-finite are dropped."""
    cos_alpha = float(np.cos(muscle.pennation_at_optimal))
    force, f_max = muscle.max_isometric_force * cos_alpha, muscle.max_isometric_force
    mapped = _mapped_shape(muscle)
    ok = np.isfinite(lengths) & np.isfinite(active) & np.isfinite(passive)
    lengths, wanted = lengths[ok], np.concatenate([active[ok], passive[ok]]) / f_max
    scale = np.array([mapped[0], mapped[0], 1.0, FPMAX])

    def residuals(shape: np.ndarray) -> np.ndarray:
        error = np.concatenate(_static_forces(lengths, force, shape)) / f_max - wanted
        return np.concatenate([error, PRIOR_WEIGHT * (shape - mapped) / scale])

    def rms(shape: np.ndarray) -> float:
        return float(np.sqrt(np.mean(residuals(shape)[: len(wanted)] ** 2))) if len(wanted) else 0.0

    low = [0.5 * mapped[0], max(0.0, mapped[1] - mapped[0]), 1.1, 0.05]
    high = [2.0 * mapped[0], mapped[1] + mapped[0], 2.5, 5.0]
    shape = mapped
    if len(wanted):
        shape = least_squares(residuals, mapped, bounds=(low, high), x_scale=scale).x
    return ForceLengthFit(*map(float, shape), rms(mapped), rms(shape))


@dataclass(frozen=True)
class MuscleParameters:
    """One MuJoCo muscle: ``force`` N, ``optimal_length`` L0 and ``tendon_length`` LT m,
    ``range`` (r0, r1) in L0, ``lengthrange`` m, ``vmax`` L0/s, ``timeconst`` s, the
    length scale ``k`` it was built with, its curve shape ``lmax`` and ``fpmax``, and the
    force-length ``fit`` they came from (None: the mapping alone)."""

    name: str
    force: float
    optimal_length: float
    tendon_length: float
    range: tuple[float, float]
    lengthrange: tuple[float, float]
    vmax: float
    timeconst: tuple[float, float]
    length_scale: float
    lmax: float = LMAX
    fpmax: float = FPMAX
    fit: ForceLengthFit | None = None


def muscle_parameters(
    muscle: OsimMuscle,
    neutral_length: float,
    reached: tuple[float, float],
    fit: ForceLengthFit | None = None,
) -> MuscleParameters:
    """MuJoCo parameters of ``muscle`` on a body where its tendon is ``neutral_length`` m
    long at the neutral pose and spans ``reached`` (min, max) m, with the force-length
    ``fit`` when given, else the mapping alone (see module doc)."""
    k = neutral_length / muscle.neutral_length
    cos_alpha = float(np.cos(muscle.pennation_at_optimal))
    shape = _mapped_shape(muscle) if fit is None else (
        fit.optimal_length, fit.tendon_length, fit.lmax, fit.fpmax)  # fmt: skip
    optimal, tendon = float(k * shape[0]), float(k * shape[1])
    lmax, fpmax = float(shape[2]), float(shape[3])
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
        lmax=lmax,
        fpmax=fpmax,
        fit=fit,
    )

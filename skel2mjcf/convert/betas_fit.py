"""SKEL shape β for a scaled OpenSim model: least squares on its segment lengths.

The lengths (metres, between joint centres at the model's neutral pose) are thigh
(hip-knee), shank (knee-ankle), foot (calcaneus-toes), pelvis width (hip-hip), upper arm
(shoulder-elbow), forearm (elbow-wrist), shoulder width (shoulder-shoulder) and trunk
(hip-shoulder, each side) where the model has them; SKEL's come from its rest joints
``J(β)`` (:meth:`SkelReference.rest_joints`). All 10 β are free within ±5. A weak pull to
β = 0 (0.005 per unit of β) keeps the shape plausible where lengths do not constrain it.

Stature (the rest-pose skin's height, m) is a target too: the subject's measured
standing height when it is given (``stature_m``, what a gait lab records), or else, when
the model has a head-top marker (gait2392's ``Top.Head``), the model's own. OpenSim models
carry no skin, so the model's stature is taken as the marker's height above the ankle
centres at the neutral pose plus SKEL's own ankle height above its sole (the marker's
radius, about 1 cm, is not removed). Models without such a marker (Hamner's, Rajagopal's)
leave the head's size to the shape space's proportions: given the stature, the fit trades
it against the trunk lengths. Residuals are relative errors.
"""

from __future__ import annotations

import numpy as np

from skel2mjcf.convert.opensim_fit import LONG_BONES, Mapping
from skel2mjcf.convert.opensim_model import OpenSimModel
from skel2mjcf.convert.solver import least_squares
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import JOINT_NAMES, NUM_BETAS

_PRIOR = 0.005
#: Weight of a measured stature against each segment length's (relative errors): it is
#: the one measurement of the head and neck, which no segment length sees.
MEASURED_STATURE_WEIGHT = 10.0
_BETA_LIMIT = 5.0


#: Lengths across the trunk: (name, SKEL joint a, SKEL joint b).
TRUNK_PAIRS = (
    ("pelvis_width", "femur_r", "femur_l"),
    ("shoulder_width", "humerus_r", "humerus_l"),
    ("trunk_r", "femur_r", "humerus_r"),
    ("trunk_l", "femur_l", "humerus_l"),
)


def segment_pairs(mapping: Mapping) -> list[tuple[str, str, str]]:
    """(name, SKEL joint a, SKEL joint b) of the lengths the model defines."""
    return [p for p in TRUNK_PAIRS + LONG_BONES if {p[1], p[2]} <= set(mapping.bodies)]


def osim_lengths(model: OpenSimModel, mapping: Mapping) -> dict[str, float]:
    """Segment lengths of the OpenSim model at its neutral pose, metres."""
    names = tuple(mapping.bodies.values())
    neutral = model.default_pose(names)
    centre = {j: neutral.centres[0, neutral.index(b)] for j, b in mapping.bodies.items()}
    return {n: float(np.linalg.norm(centre[b] - centre[a])) for n, a, b in segment_pairs(mapping)}


def skel_lengths(reference: SkelReference, betas: np.ndarray, mapping: Mapping) -> np.ndarray:
    """The same lengths on SKEL bodies ``betas`` (B, 10) → (B, L), metres."""
    rest = reference.rest_joints(betas)
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    return np.stack(
        [np.linalg.norm(rest[:, index[b]] - rest[:, index[a]], axis=-1)
         for _, a, b in segment_pairs(mapping)], axis=-1,
    )  # fmt: skip


def stature(reference: SkelReference, betas: np.ndarray) -> float:
    """Height of the rest-pose skin (top - bottom), metres."""
    return float(_heights(reference, np.asarray(betas)[None])[0][0])


def _heights(reference: SkelReference, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest-pose SKEL bodies ``betas`` (B, 10): stature and mean ankle (talus) centre
    height above the sole, each (B,), m."""
    verts = reference.shaped_vertices(betas)[:, :, 1]
    joints = reference.rest_joints(betas)[:, :, 1]
    ankle = joints[:, [JOINT_NAMES.index("talus_r"), JOINT_NAMES.index("talus_l")]].mean(1)
    sole = verts.min(axis=1)
    return verts.max(axis=1) - sole, ankle - sole


def head_above_ankles(model: OpenSimModel, mapping: Mapping) -> float | None:
    """Head-top marker height above the mean ankle centre at the neutral pose, m."""
    top = model.head_top()
    if top is None or not {"talus_r", "talus_l"} <= set(mapping.bodies):
        return None
    neutral = model.default_pose((mapping.bodies["talus_r"], mapping.bodies["talus_l"]))
    return float(top - neutral.centres[0, :, 1].mean())


def model_stature(reference: SkelReference, model: OpenSimModel, betas: np.ndarray) -> float | None:
    """The OpenSim model's stature as seen with the SKEL body ``betas`` (see module doc)."""
    above = head_above_ankles(model, Mapping.of(model))
    if above is None:
        return None
    return above + float(_heights(reference, np.asarray(betas)[None])[1][0])


def fit_betas(
    reference: SkelReference, model: OpenSimModel, stature_m: float | None = None
) -> np.ndarray:
    """β (10,) whose segment lengths best match ``model``'s, and whose stature matches
    ``stature_m`` (m) if given, else the model's head-top marker if it has one (see module
    doc)."""
    mapping = Mapping.of(model)
    target = np.array(list(osim_lengths(model, mapping).values()))
    above = head_above_ankles(model, mapping)

    def residual(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        parts = [(skel_lengths(reference, x, mapping) - target) / target, _PRIOR * x]
        heights, ankles = _heights(reference, x)
        if stature_m is not None:
            parts.append((MEASURED_STATURE_WEIGHT * (heights - stature_m) / stature_m)[:, None])
        elif above is not None:
            parts.append(((heights - above - ankles) / (above + ankles))[:, None])
        return np.concatenate(parts, axis=1)

    bound = np.full(NUM_BETAS, _BETA_LIMIT)
    return least_squares(residual, np.zeros((1, NUM_BETAS)), -bound, bound, iterations=50).x[0]


def betas_with_stature(reference: SkelReference, betas: np.ndarray, stature_m: float) -> np.ndarray:
    """β (10,) closest to ``betas`` whose rest-pose stature is ``stature_m`` (m): the
    smallest shape change that makes the body that tall (to 0.1 mm), for a clip without an
    OpenSim model to fit again."""
    betas = np.asarray(betas, dtype=np.float64)

    def residual(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        heights = _heights(reference, x)[0]
        return np.concatenate(
            [(MEASURED_STATURE_WEIGHT * (heights - stature_m) / stature_m)[:, None],
             _PRIOR * (x - betas)], axis=1,
        )  # fmt: skip

    bound = np.full(NUM_BETAS, _BETA_LIMIT)
    return least_squares(residual, betas[None], -bound, bound, iterations=50).x[0]

"""Simulated ground reaction forces against force plates of the same trial.

OpenSim's force-plate files (``*_grf.mot``) hold, per plate, the force ``<p>ground_force_v{x,y,z}``
(N, ground frame, Y up) and the centre of pressure ``<p>ground_force_p{x,y,z}`` (m), with
``<p>`` empty for the first plate and ``1_``, ``2_``, … for the others. Which plate a foot
stands on is said by the trial's ExternalLoads file (``applied_to_body`` ``calcn_r`` /
``calcn_l`` with its ``force_identifier``, :func:`plates_from_loads`); without it, the
plate whose centre of pressure lies further right (OpenSim +Z) while loaded is the right
foot's (:func:`plates_by_side`, a split-belt treadmill's layout).

:func:`compare_vertical` puts the simulated vertical force per foot (body weights, the
run's ``grf.csv``) and the plates' (divided by the same body weight) on the simulated
frame times inside both records, and gives per foot the correlation, the ratio of the
peaks, the RMS difference, and the time shift that would correlate best (a diagnostic of
timing, not used for the other numbers).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass

import numpy as np

from skel2mjcf.motion.opensim_table import read_table

#: Vertical force (N) above which a plate counts as loaded (for the side assignment).
LOADED_FORCE = 20.0
#: Time shifts (s) searched for the best-correlating lag, both ways.
MAX_LAG = 0.2
SIDES = ("right", "left")


@dataclass(frozen=True)
class ForcePlates:
    """A force-plate record: ``times`` (T,) s, and per plate prefix (``""``, ``"1_"``, …)
    its force ``force[p]`` (T, 3) N and centre of pressure ``point[p]`` (T, 3) m, OpenSim
    ground frame (Y up, +Z right)."""

    times: np.ndarray
    force: dict[str, np.ndarray]
    point: dict[str, np.ndarray]


def read_force_plates(path: str | os.PathLike) -> ForcePlates:
    """The plates of an OpenSim ``.mot``/``.sto`` file
    (:func:`~skel2mjcf.motion.opensim_table.read_table`). Raises ``ValueError`` with a
    one-line message when the file has no ``ground_force_vy`` columns."""
    table = read_table(path)
    names = table.columns
    prefixes = sorted({m.group(1) for n in names if (m := re.fullmatch(r"(.*)ground_force_vy", n))})
    if not prefixes:
        raise ValueError(f"{path}: no ground_force_vy columns; not a force-plate file")
    force = {p: np.stack([table.column(f"{p}ground_force_v{a}") for a in "xyz"], axis=1)
             for p in prefixes}  # fmt: skip
    point = {p: np.stack([table.column(f"{p}ground_force_p{a}") for a in "xyz"], axis=1)
             for p in prefixes}  # fmt: skip
    return ForcePlates(np.asarray(table.times, dtype=float), force, point)


def plates_from_loads(path: str | os.PathLike) -> dict[str, str]:
    """Plate prefix of each foot, ``{"right": p, "left": q}``, from an OpenSim
    ExternalLoads ``.xml`` (the ``force_identifier`` of the force applied to ``calcn_r`` /
    ``calcn_l``, without its trailing ``ground_force_v``)."""
    out = {}
    for force in ElementTree.parse(path).getroot().iter("ExternalForce"):
        body = (force.findtext("applied_to_body") or "").strip()
        identifier = (force.findtext("force_identifier") or "").strip()
        side = {"_r": "right", "_l": "left"}.get(body[-2:])
        if side and identifier.endswith("ground_force_v"):
            out[side] = identifier[: -len("ground_force_v")]
    if set(out) != set(SIDES):
        raise ValueError(f"{path}: no ExternalForce on both calcn_r and calcn_l")
    return out


def plates_by_side(plates: ForcePlates) -> dict[str, str]:
    """Plate prefix of each foot by where the plates are loaded: the right foot's plate is
    the one whose mean centre of pressure (over the samples above :data:`LOADED_FORCE`)
    lies further toward OpenSim +Z. Needs exactly two plates."""
    if len(plates.force) != 2:
        raise ValueError(f"{len(plates.force)} plates; name each foot's plate (--loads)")
    side = {}
    for prefix, force in plates.force.items():
        loaded = force[:, 1] > LOADED_FORCE
        side[prefix] = float(plates.point[prefix][loaded, 2].mean()) if loaded.any() else 0.0
    right, left = sorted(side, key=side.get, reverse=True)
    return {"right": right, "left": left}


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two equally long series (NaN when either is constant)."""
    a, b = a - a.mean(), b - b.mean()
    norm = float(np.sqrt((a @ a) * (b @ b)))
    return float(a @ b / norm) if norm > 0 else float("nan")


def best_lag(
    times: np.ndarray, simulated: np.ndarray, plate_times: np.ndarray, plate: np.ndarray
) -> tuple[float, float]:
    """The shift ``s`` (s, within ±:data:`MAX_LAG`, on the simulated frame spacing) for
    which ``simulated(t)`` correlates best with ``plate(t + s)``, and that correlation.
    Positive: the simulation is early."""
    step = float(np.median(np.diff(times)))
    best = (0.0, -np.inf)
    for shift in np.arange(-round(MAX_LAG / step), round(MAX_LAG / step) + 1) * step:
        inside = (times + shift >= plate_times[0]) & (times + shift <= plate_times[-1])
        if inside.sum() < 3:
            continue
        value = correlation(simulated[inside], np.interp(times[inside] + shift, plate_times,
                                                         plate))  # fmt: skip
        if value > best[1]:
            best = (float(shift), value)
    return best


def compare_vertical(
    times: np.ndarray,
    simulated: np.ndarray,
    plate_times: np.ndarray,
    plate: np.ndarray,
) -> dict[str, dict[str, float]]:
    """Per foot (``SIDES``): ``correlation`` of the vertical GRF, ``peak_ratio`` (simulated
    peak over the plate's), ``rms_bw`` and the diagnostic ``best_lag_s`` /
    ``best_lag_correlation`` (:func:`best_lag`). ``simulated`` (T, 2) BW at ``times`` (T,)
    s; ``plate`` (T', 2) BW at ``plate_times`` (T',) s, on the same clock; compared at the
    simulated times inside the plate record."""
    inside = (times >= plate_times[0]) & (times <= plate_times[-1])
    if inside.sum() < 3:
        raise ValueError("the simulated and force-plate times overlap by fewer than 3 frames")
    out = {}
    for k, side in enumerate(SIDES):
        sim = simulated[inside, k]
        ref = np.interp(times[inside], plate_times, plate[:, k])
        lag, lagged = best_lag(times, simulated[:, k], plate_times, plate[:, k])
        out[side] = {
            "correlation": round(correlation(sim, ref), 3),
            "peak_ratio": round(float(sim.max() / ref.max()), 3),
            "rms_bw": round(float(np.sqrt(np.mean((sim - ref) ** 2))), 3),
            "best_lag_s": round(lag, 3),
            "best_lag_correlation": round(lagged, 3),
        }
    return out

"""Tracking metrics and the ``report.json`` contents.

- **Joint-position error**: distance (mm) between each simulated SKEL body origin (= the
  SKEL joint centre) and the same body in the kinematic reference (the exact pose mapping
  of the clip, which equals the SKEL reference's joints); mean over the 24 joints per
  step, then over the tracked steps.
- **Root error**: the same for the pelvis alone.
- **Residual wrench**: the root force the floor contacts could not supply, as % of body
  weight ``|F| / (m·g)`` (mean and max over the tracked steps), the standard measure of a
  motion's dynamic consistency (OpenSim RRA: residual forces a few % BW are considered
  good). Without residual assistance nothing is applied: the report's
  ``residual_force_*`` are then 0 and ``unmet_root_force_*`` say what was asked of the
  contacts and not delivered. ``reference_residual_force_pct_bw`` is the same measure at the
  reference states themselves: the clip's own dynamic inconsistency on this body.
- **Foot skating** (:func:`foot_skating`): horizontal distance (mm) the floor contact points
  of a foot slid (their mean speed integrated over the steps in contact).
  ``foot_skating_total_mm`` is that distance over the whole run, per foot: it grows with
  the run's length. ``foot_skating_per_stance_mm`` is the distance slid in each stance (a
  foot's stay on the floor, :func:`stances`), mean and max over both feet, and the number
  of stances: the figure to compare with a clip's skating per step.
- **Followed reference**: how far the state the controller followed was moved from the
  clip to make it contact-consistent (the largest lift out of the floor and sideways
  balance shift, mm; see :mod:`skel2mjcf.tracking.reference`).
- **Body groups**: the mean joint-position error of the trunk, legs, feet and arms
  (:data:`BODY_GROUPS`).
- **Ground reaction force**: the floor's force on each foot (talus, calcaneus, toes), in
  body weights; per frame (the mean over the frame's steps) in ``grf.csv``
  (:func:`write_grf_csv`).
- **Planner runs** (``--planner lqr``) add ``assisted_run``: the error, fall and residual
  of the residual-assisted run they plan from (:data:`ASSISTED_KEYS`), and
  ``planner_choice``: what the planner chose (the LQR: which regulator was kept and how
  long each tried held).
- **Supports** (:func:`supports_report`): ``props``, the boxes and seats of the scene besides
  the floor (kind, centre, half-sizes, quaternion w x y z and top height, m, SKEL world:
  :class:`~skel2mjcf.motion.clip.Prop`), and ``activity_phases``: per clip frame of the
  followed reference, what carries the body there (``contact``: a foot on the floor or a
  box, ``flight``: nothing, ``seated``: the thighs on a seat; from the clip and its props,
  :func:`skel2mjcf.convert.props.activity_phases`) and the seconds of each phase. They
  describe the reference, so a diverged run keeps them.
- **Diverged runs** (non-finite or runaway state) report ``diverged: true``,
  ``metrics_valid: false`` and null for every measured value.
- **Saturation**: share of motor-steps whose torque exceeded the motor (%), per saturated
  motor its share, peak torque and strength (its torque range, N·m); the most loaded
  motors (95th percentile of the asked torque over the strength in the asked direction).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from skel2mjcf.motion.clip import Prop
from skel2mjcf.motion.contact import true_runs
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.tracking.falls import PELVIS
from skel2mjcf.tracking.tracker import TrackingResult

#: The SKEL bodies of each body group of the per-group errors.
BODY_GROUPS = {
    "trunk": ("pelvis", "lumbar_body", "thorax", "head"),
    "legs": ("femur_r", "tibia_r", "femur_l", "tibia_l"),
    "feet": ("talus_r", "calcn_r", "toes_r", "talus_l", "calcn_l", "toes_l"),
    "arms": ("scapula_r", "humerus_r", "ulna_r", "radius_r", "hand_r",
             "scapula_l", "humerus_l", "ulna_l", "radius_l", "hand_l"),
}  # fmt: skip
#: Contact gaps up to this long (s) inside a stance are flicker, not a new step.
STANCE_GAP_S = 0.05
#: Contact runs shorter than this (s) are touches (a scuff in swing), not stances.
MIN_STANCE_S = 0.1
#: The keys of ``report.json`` that a diverged run reports as null: its numbers mean nothing.
MEASURED_KEYS = (
    "mean_joint_error_mm", "max_joint_error_mm", "root_position_error_mm",
    "group_mean_error_mm", "residual_force_mean_pct_bw", "residual_force_max_pct_bw",
    "residual_torque_Nm", "unmet_root_force_pct_bw", "foot_skating_total_mm",
    "foot_skating_per_stance_mm", "ground_force_bw", "saturation_pct", "saturated_motors",
    "most_loaded_motors", "per_joint_mean_error_mm", "per_frame",
)  # fmt: skip


#: What ``report.json`` says of the residual-assisted run that the LQR stabilized.
ASSISTED_KEYS = ("mean_joint_error_mm", "fell", "diverged", "seconds_tracked",
                 "residual_force_mean_pct_bw", "reference_residual_force_pct_bw")  # fmt: skip


def _stats(values: np.ndarray, digits: int = 3) -> dict[str, float]:
    if values.size == 0:
        return {"mean": 0.0, "max": 0.0}
    return {
        "mean": round(float(np.mean(values)), digits),
        "max": round(float(np.max(values)), digits),
    }


def joint_errors_mm(result: TrackingResult) -> np.ndarray:
    """Per step and joint position error (T, 24), mm."""
    reference = result.reference.body_pos[: result.n_steps]
    return 1000.0 * np.linalg.norm(result.body_pos - reference, axis=-1)


def residual_force_pct_bw(result: TrackingResult) -> np.ndarray:
    """Per step ``|F_residual| / (m·g)`` in % (T,)."""
    return 100.0 * np.linalg.norm(result.residual[:, :3], axis=1) / (result.mass * result.gravity)


def _pct_bw(result: TrackingResult, wrench: np.ndarray | None) -> np.ndarray:
    """``|F| / (m·g)`` in % (T',) of root wrenches (T', 6); empty for None."""
    if wrench is None:
        return np.zeros(0)
    return 100.0 * np.linalg.norm(wrench[:, :3], axis=1) / (result.mass * result.gravity)


def frame_steps(result: TrackingResult) -> np.ndarray:
    """Indices of the simulated steps at the clip's frame times (for per-frame series)."""
    stride = 1.0 / (result.clip_fps * result.dt)
    count = int(np.floor((result.n_steps - 1) / stride + 1e-9)) + 1
    return np.minimum(np.round(np.arange(count) * stride).astype(int), result.n_steps - 1)


def group_errors_mm(errors: np.ndarray) -> np.ndarray:
    """Per step mean error (T, groups) of each :data:`BODY_GROUPS` group, from the per
    joint errors (T, 24), mm."""
    return np.stack([errors[:, [JOINT_NAMES.index(b) for b in bodies]].mean(axis=1)
                     for bodies in BODY_GROUPS.values()], axis=1)  # fmt: skip


def ground_force_bw(result: TrackingResult) -> np.ndarray:
    """Per step vertical ground reaction force on the right and left foot (T, 2), in body
    weights (zeros for a run without recorded forces)."""
    if result.ground_force is None:
        return np.zeros((result.n_steps, 2))
    return result.ground_force[..., 2] / (result.mass * result.gravity)


def frame_means(result: TrackingResult, values: np.ndarray) -> np.ndarray:
    """A per-step series (T, ...) averaged over each clip frame's interval (the frame's
    steps, centred on it), one row per clip frame: a force-plate-like record at the clip's
    rate, in which a contact impulse of a few steps keeps its mean force over the frame
    instead of being sampled at one step or missed between two."""
    width = max(1, round(1.0 / (result.clip_fps * result.dt)))
    return uniform_filter1d(values, width, axis=0, mode="nearest")[frame_steps(result)]


def write_grf_csv(result: TrackingResult, path) -> None:
    """``grf.csv``: per clip frame, time (s) and the ground reaction force on each foot in
    body weights (world x, y, z; MuJoCo z up), averaged over the frame (:func:`frame_means`)."""
    frames = frame_steps(result)
    force = (np.zeros((result.n_steps, 2, 3)) if result.ground_force is None
             else result.ground_force) / (result.mass * result.gravity)  # fmt: skip
    header = "time_s," + ",".join(f"{side}_{axis}_bw" for side in ("right", "left")
                                  for axis in "xyz")  # fmt: skip
    force = frame_means(result, force)
    table = np.column_stack([frames * result.dt, force.reshape(len(frames), 6)])
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.5f")


def stances(in_contact: np.ndarray, dt: float) -> list[tuple[int, int]]:
    """``[start, stop)`` steps of each stance of one foot, from whether it touches the floor
    at each step (T,) of ``dt`` s: runs of contact, gaps up to :data:`STANCE_GAP_S` bridged
    (contact flickers as the foot rolls), runs shorter than :data:`MIN_STANCE_S` dropped (a
    scuff in swing is no stance)."""
    bridged: list[tuple[int, int]] = []
    for start, stop in true_runs(in_contact):
        if bridged and (start - bridged[-1][1]) * dt <= STANCE_GAP_S:
            bridged[-1] = (bridged[-1][0], stop)
        else:
            bridged.append((start, stop))
    return [(start, stop) for start, stop in bridged if (stop - start) * dt >= MIN_STANCE_S]


def foot_skating(slip: np.ndarray, dt: float) -> dict[str, dict]:
    """Foot skating of a run (see the module docstring) from the mean horizontal speed of
    each foot's floor contacts ``slip`` (T, 2) m/s, right and left, NaN without contact,
    at steps of ``dt`` s. ``total_mm``: per foot, the distance slid over the whole run, every
    contact counted; ``per_stance_mm``: the distance slid in each stance (:func:`stances`),
    ``mean`` and ``max`` over both feet (0 without a stance), and ``stances``, their number."""
    slid = 1000.0 * np.nan_to_num(slip, nan=0.0) * dt  # mm per step
    per_stance = np.array([
        slid[start:stop, k].sum()
        for k in range(slid.shape[1])
        for start, stop in stances(~np.isnan(slip[:, k]), dt)
    ])  # fmt: skip
    total = slid.sum(axis=0)
    return {
        "total_mm": {"right": round(float(total[0]), 2), "left": round(float(total[1]), 2)},
        "per_stance_mm": {"stances": len(per_stance), **_stats(per_stance, 2)},
    }


def torque_load(result: TrackingResult) -> np.ndarray:
    """(T, nu) the torque asked of each motor over the motor's limit in that direction
    (above 1: saturated)."""
    low, high = result.torque_limits.T
    return np.where(result.torque >= 0.0, result.torque / high, result.torque / low)


def _limits_Nm(result: TrackingResult, a: int, digits: int) -> list[float]:
    return [round(float(v), digits) for v in result.torque_limits[a]]


def most_loaded_motors(result: TrackingResult, count: int = 10) -> dict[str, dict]:
    """The ``count`` motors with the highest 95th-percentile torque relative to their
    strength in the asked direction: asked torque (N·m, 95th percentile and peak of its
    magnitude) and strength (N·m, [most negative, most positive] torque)."""
    asked = np.abs(result.torque)
    if asked.shape[0] == 0:
        return {}
    p95 = np.percentile(asked, 95, axis=0)
    order = np.argsort(-np.percentile(torque_load(result), 95, axis=0))[:count]
    return {
        result.actuator_names[a]: {
            "p95_torque_Nm": round(float(p95[a]), 1),
            "peak_torque_Nm": round(float(asked[:, a].max()), 1),
            "strength_Nm": _limits_Nm(result, a, 1),
        }
        for a in order
    }


def supports_report(result: TrackingResult, props: tuple[Prop, ...] | None,
                    phases: np.ndarray) -> dict:  # fmt: skip
    """The ``props`` and ``activity_phases`` of ``report.json`` (see the module docstring)
    for the scene's ``props`` and the clip's per-frame ``phases`` (N,) str, cut to the frames
    of the followed reference (a run of ``--duration`` follows the clip's beginning)."""
    frames = round((result.reference.n_steps - 1) * result.dt * result.clip_fps) + 1
    phases = np.asarray(phases)[:frames]
    names, counts = np.unique(phases, return_counts=True)
    seconds = {str(n): round(c / result.clip_fps, 4) for n, c in zip(names, counts, strict=True)}
    return {
        "props": [prop.as_dict() for prop in props or ()],
        "activity_phases": {
            "fps": result.clip_fps,
            "phase": phases.tolist(),
            "seconds": seconds,
        },
    }


def tracking_report(result: TrackingResult) -> dict:
    """The ``report.json`` dictionary of one run (see the module docstring for units). A
    diverged run's measured values (:data:`MEASURED_KEYS`) are null."""
    report = _measured_report(result)
    report["metrics_valid"] = not result.diverged
    if result.assisted is not None:
        assisted = tracking_report(result.assisted)
        report["assisted_run"] = {key: assisted[key] for key in ASSISTED_KEYS}
    if result.choice is not None:
        report["planner_choice"] = result.choice
    if result.diverged:
        report.update(dict.fromkeys(MEASURED_KEYS))
    return report


def _measured_report(result: TrackingResult) -> dict:
    errors = joint_errors_mm(result)
    per_step = errors.mean(axis=1)
    pct = residual_force_pct_bw(result)
    applied = pct if result.residual_mode else np.zeros_like(pct)
    frames = frame_steps(result)
    groups = group_errors_mm(errors)
    grf = ground_force_bw(result)
    offset = result.reference.root_offset if result.reference.root_offset is not None else 0.0
    seconds = (result.n_steps - 1) * result.dt
    skating = foot_skating(result.foot_slip, result.dt)
    duration = (result.reference.n_steps - 1) * result.dt
    g = result.gains
    return {
        "source": result.source,
        "residual_assistance": result.residual_mode,
        "mean_joint_error_mm": round(float(per_step.mean()), 3),
        "max_joint_error_mm": round(float(errors.max()), 3),
        "root_position_error_mm": _stats(errors[:, PELVIS]),
        "fell": result.fall_step is not None,
        "diverged": result.diverged,
        "fall_time_s": None if result.fall_step is None else round(result.fall_step * result.dt, 4),
        "seconds_tracked": round(seconds, 4),
        "clip_duration_s": round(duration, 4),
        "residual_force_mean_pct_bw": round(float(applied.mean()), 3),
        "residual_force_max_pct_bw": round(float(applied.max()), 3),
        "residual_torque_Nm": _stats(
            np.linalg.norm(result.residual[:, 3:], axis=1) if result.residual_mode else np.zeros(0)
        ),
        "unmet_root_force_pct_bw": _stats(pct),
        "reference_residual_force_pct_bw": _stats(_pct_bw(result, result.reference_residual)),
        "raw_reference_residual_force_pct_bw": _stats(
            _pct_bw(result, result.raw_reference_residual)
        ),
        "max_root_offset_mm": round(1000.0 * float(np.abs(offset).max(initial=0.0)), 2),
        "foot_skating_total_mm": skating["total_mm"],
        "foot_skating_per_stance_mm": skating["per_stance_mm"],
        "followed_reference": {
            "max_lift_mm": round(1000.0 * float(result.reference.lift.max()), 2),
            "max_balance_shift_mm": round(1000.0 * float(np.abs(result.reference.shift).max()), 2),
        },
        "saturation_pct": round(100.0 * float(result.saturated.mean()), 3),
        "saturated_motors": {
            name: {
                "saturated_pct": round(100.0 * float(result.saturated[:, a].mean()), 2),
                "peak_torque_Nm": round(float(np.abs(result.torque[:, a]).max()), 2),
                "strength_Nm": _limits_Nm(result, a, 2),
            }
            for a, name in enumerate(result.actuator_names)
            if result.saturated[:, a].any()
        },
        "most_loaded_motors": most_loaded_motors(result),
        "per_joint_mean_error_mm": {
            name: round(float(errors[:, j].mean()), 3) for j, name in enumerate(JOINT_NAMES)
        },
        "group_mean_error_mm": {
            name: round(float(value), 3)
            for name, value in zip(BODY_GROUPS, groups.mean(axis=0), strict=True)
        },
        "ground_force_bw": {
            "mean_total": round(float(grf.sum(axis=1).mean()), 4),
            "peak_right": round(float(grf[:, 0].max(initial=0.0)), 4),
            "peak_left": round(float(grf[:, 1].max(initial=0.0)), 4),
        },
        "controller": "greedy inverse dynamics"
        if result.planner is None
        else result.planner.report(),
        "wall_time_s": round(result.wall_time, 3),
        "wall_time_per_motion_second": round(result.wall_time / max(seconds, result.dt), 3),
        "body_mass_kg": round(result.mass, 3),
        "timestep_s": result.dt,
        "gains": {
            "omega_rad_s": g.omega,
            "damping_ratio": g.damping,
            "root_omega_rad_s": g.omega if g.root_omega is None else g.root_omega,
            "friction_margin": g.friction_margin,
        },
        "per_frame": {
            "fps": result.clip_fps,
            "time_s": [round(float(i * result.dt), 5) for i in frames],
            "joint_error_mm": [round(float(per_step[i]), 3) for i in frames],
            "root_error_mm": [round(float(errors[i, PELVIS]), 3) for i in frames],
            "residual_force_pct_bw": [round(float(applied[i]), 3) for i in frames],
            "group_error_mm": {
                name: [round(float(groups[i, k]), 3) for i in frames]
                for k, name in enumerate(BODY_GROUPS)
            },
            "ground_force_bw": {
                side: [round(float(value), 4) for value in frame_means(result, grf[:, k])]
                for k, side in enumerate(("right", "left"))
            },
        },
    }

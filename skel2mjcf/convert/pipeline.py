"""``MOTION (+ .osim) → SKEL clip + conversion report``: the whole conversion.

Inputs: an OpenSim coordinate file (``.mot``/``.sto``, SIMM headers too) with the
``.osim`` it was solved with (fitted, :mod:`.opensim_fit`); a BSM file (SKEL's own 46
coordinate names + ``pelvis_tx/ty/tz``) needs no model and is read directly (its
``pelvis_t*`` are SKEL's ``trans``, see :mod:`skel2mjcf.motion.opensim_mot`); SKEL
``.pkl``/``.npz`` clips are read as they are. Then, in this order: low-pass filter of the
file's coordinates (before any differentiation), fit, treadmill belt, floor.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skel2mjcf.convert.postprocess import (
    DEFAULT_CUTOFF_HZ,
    add_belt,
    floor_offset,
    foot_heights,
    lowpass,
    treadmill_guess,
)
from skel2mjcf.motion import read_motion
from skel2mjcf.motion.clip import MotionClip, MotionFileError, MotionFileWarning, clip_from_file
from skel2mjcf.motion.contact import contact_report
from skel2mjcf.motion.opensim_mot import COORDINATES
from skel2mjcf.motion.opensim_table import read_table, rotations_in_degrees
from skel2mjcf.motion.resample import unwrap_pelvis
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_RANGES, NUM_BETAS
from skel2mjcf.skel.source import load_model

#: Fewest SKEL coordinate names that make a file a BSM file.
BSM_MIN_COLUMNS = 30


@dataclass(frozen=True)
class ConversionOptions:
    """What ``skel2mjcf convert`` (and ``track``) takes; see ``--help``."""

    osim: str | None = None
    betas: tuple[float, ...] | None = None
    gender: str | None = None
    fit_betas: bool = False
    stature_m: float | None = None
    treadmill_speed: float | None = None
    lowpass_hz: float = DEFAULT_CUTOFF_HZ
    floor: str = "auto"
    in_degrees: bool | None = None
    model_dir: str | None = None


def _peak_accelerations(clip: MotionClip) -> tuple[float, float]:
    """Peak root (trans) acceleration, m/s², and peak hinge acceleration, rad/s²."""
    if clip.n_frames < 3:
        return 0.0, 0.0
    root = np.gradient(np.gradient(clip.trans, axis=0), axis=0) * clip.fps**2
    hinge = np.gradient(np.gradient(clip.poses[:, 3:], axis=0), axis=0) * clip.fps**2
    return float(np.linalg.norm(root, axis=1).max()), float(np.abs(hinge).max())


def _is_bsm(columns: tuple[str, ...]) -> bool:
    return sum(c in COORDINATES for c in columns) >= BSM_MIN_COLUMNS


def _opensim_clip(path: Path, options: ConversionOptions, model: SkelModel, report: dict):
    from skel2mjcf.convert.betas_fit import (
        fit_betas,
        model_stature,
        osim_lengths,
        skel_lengths,
        stature,
    )
    from skel2mjcf.convert.opensim_fit import Mapping, fit_opensim_motion, segment_errors
    from skel2mjcf.convert.opensim_model import OpenSimModel

    osim = OpenSimModel(options.osim)
    table = read_table(path, osim.coordinates).evenly_sampled()
    degrees = rotations_in_degrees(table, list(osim.rotational), options.in_degrees)
    mapped = [c for c in table.columns if c in osim.coordinates]
    if not mapped:
        raise MotionFileError(path, f"no column is a coordinate of {osim.path.name}")
    raw = np.stack([table.column(c) for c in mapped], axis=1)
    rotational = np.array([c in osim.rotational for c in mapped])
    if degrees:
        raw[:, rotational] = np.deg2rad(raw[:, rotational])
    raw = lowpass(raw, table.fps, options.lowpass_hz)
    reference = SkelReference(model)
    mapping = Mapping.of(osim)
    betas = np.zeros(NUM_BETAS) if options.betas is None else np.asarray(options.betas)
    if options.fit_betas:
        betas = fit_betas(reference, osim, options.stature_m)
        wanted = osim_lengths(osim, mapping)
        got = skel_lengths(reference, betas[None], mapping)[0]
        report["fitted_lengths"] = {
            name: {"opensim_m": wanted[name], "skel_m": float(g),
                   "error_pct": 100 * float(g / wanted[name] - 1)}
            for name, g in zip(wanted, got, strict=True)
        }  # fmt: skip
        report["stature_m"] = stature(reference, betas)
        report["opensim_stature_m"] = model_stature(reference, osim, betas)
        report["measured_stature_m"] = options.stature_m
    start = time.perf_counter()
    fit = fit_opensim_motion(reference, betas, osim, dict(zip(mapped, raw.T, strict=True)))
    report["fit_seconds"] = time.perf_counter() - start
    report["fit_iterations"] = fit.solution.iterations
    report["scale_to_skel"] = fit.scale
    moved = {c for body in mapping.bodies.values() for c in osim.coordinates_moving(body)}
    report["mapped_coordinates"] = [c for c in mapped if c in moved]
    report["unmapped_coordinates"] = [c for c in mapped if c not in moved]
    report["ignored_columns"] = [c for c in table.columns if c not in osim.coordinates]
    report["mapped_bodies"] = dict(mapping.bodies)
    report["unmapped_bodies"] = [b for b in osim.bodies if b not in mapping.bodies.values()]
    report["segment_errors"] = segment_errors(reference, betas, fit)
    from skel2mjcf.convert.fit import clipped_dofs

    report["clipped_dofs_frames"] = clipped_dofs(fit.solution.poses, fit.targets.free)
    report["opensim_mass_kg"] = osim.mass
    if options.fit_betas:
        report["mass_kg"] = osim.mass  # the subject's body: fitted β and the model's mass
    report["notes"] += table.notes
    gender = options.gender
    clip = clip_from_file(
        path, poses=unwrap_pelvis(fit.solution.poses), trans=fit.solution.trans,
        fps=round(table.fps, 6), betas=betas, gender=gender, source=str(path),
    )  # fmt: skip
    # The same filter once more on the fitted clip: each frame is solved on its own, and
    # what the solver leaves (0.1 mm, 0.1° from frame to frame) is 50 m/s² at 1 kHz.
    smooth = _filtered(clip, options.lowpass_hz)
    inside = np.clip(smooth.poses[:, 3:], DOF_RANGES[3:, 0], DOF_RANGES[3:, 1])
    return smooth.replace(poses=np.concatenate([smooth.poses[:, :3], inside], 1)), float(
        table.times[0]
    )


def _filtered(clip: MotionClip, cutoff: float) -> MotionClip:
    return clip.replace(
        poses=lowpass(clip.poses, clip.fps, cutoff), trans=lowpass(clip.trans, clip.fps, cutoff)
    )


def _betas_origin(options: ConversionOptions, source: str) -> str:
    """Where the clip's β come from: ``fitted`` (``fit_betas``), ``given`` (``betas``),
    ``clip`` (a SKEL clip's own) or ``mean`` (β = 0: a BSM file holds no shape)."""
    if options.fit_betas:
        return "fitted"
    if options.betas is not None:
        return "given"
    return "clip" if source == "skel" else "mean"


def convert_motion(
    path: str | os.PathLike, options: ConversionOptions | None = None
) -> tuple[MotionClip, dict]:
    """Convert one motion file; returns the SKEL clip and the conversion report."""
    options = options or ConversionOptions()
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(path, "no such motion file")
    gender = options.gender or "male"
    model = load_model(options.model_dir, gender)
    report: dict = {"motion": str(path), "osim": options.osim, "notes": []}
    start_time = 0.0
    is_table = path.suffix.lower() in (".mot", ".sto")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MotionFileWarning)
        if is_table and options.osim is None:
            table = read_table(path)
            if not _is_bsm(table.columns):
                raise MotionFileError(
                    path, "not SKEL/BSM coordinates: give the .osim it was solved with (--osim)"
                )
            clip = read_motion(path, in_degrees=options.in_degrees, betas=options.betas,
                               gender=options.gender)  # fmt: skip
            clip = _filtered(clip, options.lowpass_hz)
            report["input"] = "bsm"
        elif is_table:
            clip, start_time = _opensim_clip(path, options, model, report)
            report["input"] = "opensim"
        else:
            clip = read_motion(path)
            if options.betas is not None:
                clip = clip.replace(betas=np.asarray(options.betas))
            clip = _filtered(clip, options.lowpass_hz)
            report["input"] = "skel"
    report["notes"] += [str(w.message) for w in caught]
    if options.gender is not None and clip.gender != options.gender:
        clip = clip.replace(gender=options.gender)
    report["start_time_s"] = start_time
    report["lowpass_hz"] = options.lowpass_hz
    feet = foot_heights(clip, model)  # the lowest vertices do not change below
    offset = floor_offset(clip, model, feet) if options.floor == "auto" else np.zeros(len(feet))
    feet[..., 1] -= offset[:, None]  # heights on the floor, for the treadmill guess too
    guess = treadmill_guess(clip, model, feet)
    report["treadmill"] = {
        "likely": guess.likely, "pelvis_travel_speed_m_s": guess.travel_speed,
        "stance_foot_speed_m_s": guess.stance_foot_speed,
        "stance_foot_vs_heel_toe_deg": guess.foot_angle_deg,
        "belt_speed_m_s": options.treadmill_speed,
    }  # fmt: skip
    if guess.likely and options.treadmill_speed is None:
        report["notes"].append(
            f"looks like a treadmill trial (pelvis travels {guess.travel_speed:.2f} m/s, stance "
            f"foot moves back at {-guess.stance_foot_speed:.2f} m/s): try --treadmill-speed "
            f"{-guess.stance_foot_speed:.2f}"
        )
    if options.treadmill_speed:
        clip = add_belt(clip, options.treadmill_speed, model)
        after = treadmill_guess(clip, model, feet)
        report["treadmill"]["stance_foot_speed_with_belt_m_s"] = after.stance_foot_speed
    clip = clip.replace(trans=clip.trans - offset[:, None] * [0.0, 1.0, 0.0])
    report["floor_offset_m"] = float(np.median(offset))
    report["floor_drift_m"] = float(np.ptp(offset))
    contact = contact_report(clip, model)
    report["foot_skating_max_m"] = contact.max_skating
    report["floor_penetration_m"] = contact.penetration
    report["steps"] = len(contact.steps)
    root, hinge = _peak_accelerations(clip)
    report["peak_root_acceleration_m_s2"] = root
    report["peak_hinge_acceleration_rad_s2"] = hinge
    report["frames"], report["fps"] = clip.n_frames, clip.fps
    report["betas"] = [float(b) for b in clip.subject_betas]
    report["betas_from"] = _betas_origin(options, report["input"])
    report["gender"] = clip.gender
    report.setdefault("mass_kg", None)
    return clip, report


def clip_mass(path: str | os.PathLike) -> float | None:
    """The subject's ``mass`` (kg) stored in a SKEL ``.npz`` clip by ``convert``, or None."""
    path = Path(path)
    if path.suffix.lower() != ".npz":
        return None
    with np.load(path, allow_pickle=False) as data:
        return float(data["mass"]) if "mass" in data.files else None


def load_clip_for_tracking(
    path: str | os.PathLike, options: ConversionOptions
) -> tuple[MotionClip, float | None]:
    """The clip ``track`` follows and the subject's mass (kg, or None: the body's own).

    Converted on the fly when ``options`` ask for it (an ``--osim`` model, fitted β, a
    treadmill speed); else read as it is, with the mass a converted ``.npz`` carries.
    """
    if options.osim is None and not options.fit_betas and not options.treadmill_speed:
        return read_motion(path), clip_mass(path)
    clip, report = convert_motion(path, options)
    return clip, report["mass_kg"] if options.fit_betas else None

"""``MOTION (+ .osim) → SKEL clip + conversion report``: the whole conversion.

Inputs: an OpenSim coordinate file (``.mot``/``.sto``, SIMM headers too) with the
``.osim`` it was solved with (fitted, :mod:`.opensim_fit`); a BSM file (SKEL's own 46
coordinate names + ``pelvis_tx/ty/tz``) needs no model and is read directly (its
``pelvis_t*`` are SKEL's ``trans``, see :mod:`skel2mjcf.motion.opensim_mot`); SKEL
``.pkl``/``.npz`` clips are read as they are. Then, in this order: low-pass filter of the
file's coordinates (before any differentiation; angles unwrapped along time first, so that
a heading crossing ±π is not filtered into a spin), fit, treadmill belt, floor, props (the
boxes and seats the body rests on besides the floor, :mod:`.props`, written into the clip).

Coordinates of the model that the file does not give are reported (``missing_coordinates``)
and stay at the model's defaults, unless the model couples them to others (then they are
computed, :mod:`.opensim_model`); ``strict`` refuses such files instead.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skel2mjcf.convert.postprocess import (
    DEFAULT_CUTOFF_HZ,
    FloorFit,
    TreadmillGuess,
    add_belt,
    fit_floor,
    foot_heights,
    lowpass,
    lowpass_unwrapped,
    treadmill_guess,
)
from skel2mjcf.convert.props import find_props
from skel2mjcf.motion import read_motion
from skel2mjcf.motion.clip import MotionClip, MotionFileError, MotionFileWarning, clip_from_file
from skel2mjcf.motion.contact import contact_report
from skel2mjcf.motion.opensim_mot import COORDINATES
from skel2mjcf.motion.opensim_table import CoordinateTable, read_table, rotations_in_degrees
from skel2mjcf.motion.resample import unwrap_pelvis
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.model import SkelModel
from skel2mjcf.skel.skeleton import DOF_RANGES, NUM_BETAS
from skel2mjcf.skel.source import load_model

if TYPE_CHECKING:
    from skel2mjcf.convert.opensim_model import OpenSimModel

#: Fewest SKEL coordinate names that make a file a BSM file.
BSM_MIN_COLUMNS = 30
#: ``treadmill_speed`` that adds the belt speed detected in the clip, if it is a
#: treadmill trial.
AUTO = "auto"


@dataclass(frozen=True)
class ConversionOptions:
    """What ``skel2mjcf convert`` (and ``track``) takes; see ``--help``.

    ``treadmill_speed``: :data:`AUTO` (the detected belt speed, when the clip is a
    treadmill trial) or a belt speed in m/s (0: no belt). ``strict``: refuse a file that
    lacks any of the model's coordinates.
    """

    osim: str | None = None
    betas: tuple[float, ...] | None = None
    gender: str | None = None
    fit_betas: bool = False
    stature_m: float | None = None
    treadmill_speed: float | str = AUTO
    lowpass_hz: float = DEFAULT_CUTOFF_HZ
    floor: str = "auto"
    in_degrees: bool | None = None
    model_dir: str | None = None
    strict: bool = False


def _peak_accelerations(clip: MotionClip) -> tuple[float, float]:
    """Peak root (trans) acceleration, m/s², and peak hinge acceleration, rad/s²."""
    if clip.n_frames < 3:
        return 0.0, 0.0
    root = np.gradient(np.gradient(clip.trans, axis=0), axis=0) * clip.fps**2
    hinge = np.gradient(np.gradient(clip.poses[:, 3:], axis=0), axis=0) * clip.fps**2
    return float(np.linalg.norm(root, axis=1).max()), float(np.abs(hinge).max())


def _is_bsm(columns: tuple[str, ...]) -> bool:
    return sum(c in COORDINATES for c in columns) >= BSM_MIN_COLUMNS


def _file_coordinates(
    path: Path, table: CoordinateTable, osim: OpenSimModel, options: ConversionOptions
) -> dict[str, np.ndarray]:
    """The model's coordinates the file gives (name → (N,) rad or m), low-passed with the
    angles unwrapped (:func:`lowpass_unwrapped`)."""
    degrees = rotations_in_degrees(table, list(osim.rotational), options.in_degrees)
    given = [c for c in table.columns if c in osim.coordinates]
    if not given:
        raise MotionFileError(path, f"no column is a coordinate of {osim.path.name}")
    raw = np.stack([table.column(c) for c in given], axis=1)
    rotational = np.array([c in osim.rotational for c in given])
    if degrees:
        raw[:, rotational] = np.deg2rad(raw[:, rotational])
    smooth = lowpass_unwrapped(raw, table.fps, options.lowpass_hz, rotational)
    return dict(zip(given, smooth.T, strict=True))


def missing_coordinates(table: CoordinateTable, osim: OpenSimModel) -> list[str]:
    """The model's coordinates that ``table`` lacks and no coupler computes."""
    return [c for c in osim.defaults if c not in table.columns]


def _coordinate_report(table: CoordinateTable, osim: OpenSimModel, bodies: dict) -> dict:
    """Which of the file's columns move a fitted body, which the model computes from its
    couplers, which it lacks (held at the model's defaults) and which are not coordinates."""
    moved = {c for body in bodies.values() for c in osim.coordinates_moving(body)}
    given = [c for c in table.columns if c in osim.coordinates]
    return {
        "mapped_coordinates": [c for c in given if c in moved],
        "unmapped_coordinates": [c for c in given if c not in moved and c not in osim.couplers],
        "coupled_coordinates": {
            name: {"independent": list(coupler.independent), "computed": name not in given}
            for name, coupler in osim.couplers.items()
        },
        "missing_coordinates": missing_coordinates(table, osim),
        "ignored_columns": [c for c in table.columns if c not in osim.coordinates],
    }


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
    missing = missing_coordinates(table, osim)
    if missing and options.strict:
        raise MotionFileError(
            path, f"lacks {len(missing)} of {osim.path.name}'s coordinates (--strict): "
            + ", ".join(missing)
        )  # fmt: skip
    values = _file_coordinates(path, table, osim, options)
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
    fit = fit_opensim_motion(reference, betas, osim, values)
    report["fit_seconds"] = time.perf_counter() - start
    report["fit_iterations"] = fit.solution.iterations
    report["scale_to_skel"] = fit.scale
    report.update(_coordinate_report(table, osim, mapping.bodies))
    if missing:
        report["notes"].append(
            f"the file lacks {len(missing)} of the model's coordinates: they stay at the "
            "model's defaults (missing_coordinates; --strict refuses such files)"
        )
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
    """``clip`` low-passed, its pelvis angles unwrapped first (they stay unwrapped)."""
    poses = lowpass(unwrap_pelvis(clip.poses), clip.fps, cutoff)
    return clip.replace(poses=poses, trans=lowpass(clip.trans, clip.fps, cutoff))


def belt_speed(option: float | str, guess: TreadmillGuess) -> float | None:
    """The belt speed to add (m/s) for ``treadmill_speed`` ``option``: the detected one
    (the stance foot's speed backwards) with :data:`AUTO` when the clip is a treadmill
    trial, else None; a number as given (0: none)."""
    if option == AUTO:
        return -guess.stance_foot_speed if guess.likely else None
    return float(option)


def _treadmill_report(guess: TreadmillGuess, option: float | str, belt: float | None) -> dict:
    """The report's ``treadmill`` entry: the guess, the option and the belt speed added."""
    return {
        "likely": guess.likely, "pelvis_travel_speed_m_s": guess.travel_speed,
        "stance_foot_speed_m_s": guess.stance_foot_speed,
        "stance_foot_vs_heel_toe_deg": guess.foot_angle_deg,
        "contacts_on_belt": guess.belt_stances, "speed_option": option, "belt_speed_m_s": belt,
    }  # fmt: skip


def _floor_report(floor: FloorFit, offset: np.ndarray, fps: float) -> dict:
    """The floor entries of the report for the ``offset`` applied (m, per frame): its
    median and range, the contacts the fit went through and the worst of their lowest
    points above the floor (m, signed), and the contacts on props (a box, a step)."""
    lows = [c.height - offset[c.lowest] for c in floor.steps]
    props = [
        {"foot": ("right", "left")[c.foot], "start_s": c.start / fps, "stop_s": c.stop / fps,
         "height_m": c.height - offset[c.lowest]}
        for c in floor.props
    ]  # fmt: skip
    return {
        "floor_offset_m": float(np.median(offset)),
        "floor_drift_m": float(np.ptp(offset)),
        "floor_drifts": floor.drifts and bool(np.ptp(offset)),
        "floor_contacts": len(floor.steps),
        "floor_brief_contacts": floor.brief,
        "floor_contact_offset_m": float(max(lows, key=abs, default=0.0)),
        "floor_props": props,
    }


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
    floor = fit_floor(feet, clip.fps)
    offset = floor.offset if options.floor == "auto" else np.zeros(len(feet))
    feet[..., 1] -= offset[:, None]  # heights on the floor, for the treadmill guess too
    guess = treadmill_guess(clip, model, feet)
    belt = belt_speed(options.treadmill_speed, guess)
    report["treadmill"] = _treadmill_report(guess, options.treadmill_speed, belt)
    if guess.likely and belt == 0.0:
        report["notes"].append(
            f"looks like a treadmill trial (pelvis travels {guess.travel_speed:.2f} m/s, stance "
            f"foot moves back at {-guess.stance_foot_speed:.2f} m/s): no belt added "
            "(--treadmill-speed 0; auto would add it)"
        )
    if belt:
        clip = add_belt(clip, belt, model)
        after = treadmill_guess(clip, model, feet)
        report["treadmill"]["stance_foot_speed_with_belt_m_s"] = after.stance_foot_speed
    clip = clip.replace(trans=clip.trans - offset[:, None] * [0.0, 1.0, 0.0])
    report.update(_floor_report(floor, offset, clip.fps))
    props = find_props(clip, model, feet)
    clip = clip.replace(props=tuple(p.prop for p in props))
    report["props"] = [p.as_dict(clip.fps) for p in props]
    report["floor"] = options.floor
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
    treadmill speed other than auto and 0); else read as it is, with the mass a converted
    ``.npz`` carries.
    """
    belt = options.treadmill_speed != AUTO and options.treadmill_speed
    if options.osim is None and not options.fit_betas and not belt:
        return read_motion(path), clip_mass(path)
    clip, report = convert_motion(path, options)
    return clip, report["mass_kg"] if options.fit_betas else None

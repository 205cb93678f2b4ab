"""``skel2mjcf convert``: an OpenSim (or BSM, or SKEL) motion → a SKEL clip ``.npz``.

Writes the clip (``poses`` (N, 46) rad, ``trans`` (N, 3) m in SKEL's Y-up world, ``betas``,
``gender``, ``fps``, ``mass`` kg when the ``.osim`` gives it, ``props``/``prop_kinds``: the
boxes and seats found under the body, see :mod:`skel2mjcf.motion.skel_pickle`), prints the
conversion report and writes it next to the clip as ``CLIP.report.json``. The conversion
options are shared with ``skel2mjcf track`` (:func:`add_conversion_arguments`), which
converts on the fly.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from skel2mjcf.cli.args import add_model_dir_argument
from skel2mjcf.cli.status import EXIT_BAD_INPUT
from skel2mjcf.convert.contacts import MIN_STEP_S
from skel2mjcf.convert.pipeline import AUTO, ConversionOptions, convert_motion
from skel2mjcf.convert.postprocess import DEFAULT_CUTOFF_HZ
from skel2mjcf.io.betas import BetasError, load_betas
from skel2mjcf.motion.clip import MotionFileError
from skel2mjcf.motion.skel_pickle import write_skel_motion
from skel2mjcf.skel.model import GENDERS, ModelFileError
from skel2mjcf.validation import InputError


def treadmill_speed(text: str) -> float | str:
    """The value of ``--treadmill-speed``: ``auto`` or a belt speed in m/s."""
    if text == AUTO:
        return AUTO
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'auto' or a speed in m/s, not {text!r}") from None


def add_conversion_arguments(parser: argparse.ArgumentParser, *, body: bool = True) -> None:
    """The options that say how a motion is converted (``body``: add --betas/--gender)."""
    group = parser.add_argument_group("conversion of OpenSim motions")
    group.add_argument("--osim", metavar="MODEL.osim",
                       help="the OpenSim model the .mot/.sto was solved with (needs the "
                       "'opensim' package: pip install 'skel2mjcf[opensim]')")  # fmt: skip
    if body:
        group.add_argument("--betas", metavar="FILE", help="β of the SKEL body (default: mean)")
        group.add_argument("--gender", choices=GENDERS, help="SKEL body (default: male)")
    group.add_argument("--fit-betas", action="store_true",
                       help="fit β to the .osim's segment lengths; take its mass")  # fmt: skip
    group.add_argument("--stature", type=float, metavar="M",
                       help="with --fit-betas: the subject's measured standing height, m "
                       "(default: the model's head-top marker, if it has one)")  # fmt: skip
    group.add_argument("--treadmill-speed", type=treadmill_speed, default=AUTO, metavar="M/S",
                       help="add a treadmill belt's motion along the walking direction: auto "
                       "(default) the belt speed detected in a treadmill trial, or a speed "
                       "in m/s (0: none)")  # fmt: skip
    group.add_argument("--lowpass", type=float, default=DEFAULT_CUTOFF_HZ, metavar="HZ",
                       help=f"zero-lag Butterworth cutoff ({DEFAULT_CUTOFF_HZ:g} Hz, as in gait "
                       "analysis; 0: off)")  # fmt: skip
    group.add_argument(
        "--floor",
        choices=("auto", "keep"),
        default="auto",
        help="auto: put the stance foot's lowest skin point on y=0 (default)",
    )
    group.add_argument("--strict", action="store_true",
                       help="refuse (exit status 2) a file that lacks any of the model's "
                       "coordinates, instead of holding them at the model's defaults")  # fmt: skip
    units = group.add_mutually_exclusive_group()
    units.add_argument(
        "--in-degrees",
        dest="in_degrees",
        action="store_const",
        const=True,
        help="rotations in the file are degrees (overrides the header)",
    )
    units.add_argument(
        "--in-radians",
        dest="in_degrees",
        action="store_const",
        const=False,
        help="rotations in the file are radians (overrides the header)",
    )


def options_from_args(args: argparse.Namespace, *, body: bool = True) -> ConversionOptions:
    """The :class:`ConversionOptions` of parsed arguments; ValueError on bad values.

    ``body=False`` leaves ``--betas`` to the caller (``track`` reads one row per clip).
    """
    if args.osim is not None and not Path(args.osim).is_file():
        raise InputError(f"--osim {args.osim}: no such file")
    if args.lowpass < 0:
        raise InputError(f"--lowpass must be >= 0, got {args.lowpass}")
    if args.fit_betas and args.osim is None:
        raise InputError("--fit-betas needs --osim")
    if args.stature is not None and not args.fit_betas:
        raise InputError("--stature needs --fit-betas")
    if args.stature is not None and not 0.5 <= args.stature <= 2.5:
        raise InputError(f"--stature is metres, between 0.5 and 2.5: got {args.stature}")
    betas = None
    if body and getattr(args, "betas", None):
        rows = load_betas(args.betas)
        if len(rows) != 1:
            raise InputError(f"{args.betas}: give one row of β, found {len(rows)}")
        betas = tuple(float(b) for b in rows[0])
    return ConversionOptions(
        osim=args.osim, betas=betas, gender=getattr(args, "gender", None),
        fit_betas=args.fit_betas, stature_m=args.stature, treadmill_speed=args.treadmill_speed,
        lowpass_hz=args.lowpass, floor=args.floor, in_degrees=args.in_degrees,
        model_dir=args.model_dir, strict=args.strict,
    )  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``convert`` options to ``parser``."""
    parser.add_argument("motion", metavar="MOTION", help=".mot/.sto (with --osim, or BSM), "
                        ".pkl or .npz")  # fmt: skip
    parser.add_argument("--out", metavar="CLIP.npz", required=True, help="the SKEL clip to write")
    add_model_dir_argument(parser)
    add_conversion_arguments(parser)


#: Names a console line lists before it only counts the rest (the JSON report has them all).
LISTED_NAMES = 8


def _short_list(names: list[str]) -> str:
    """``names`` joined, the first :data:`LISTED_NAMES` only, then how many more."""
    if not names:
        return "-"
    shown = ", ".join(names[:LISTED_NAMES])
    more = len(names) - LISTED_NAMES
    return f"{shown} and {more} more (all in the JSON report)" if more > 0 else shown


#: What each ``betas_from`` of a report means, for the console.
BETAS_ORIGINS = {
    "fitted": "fitted to the .osim's segment lengths (--fit-betas)",
    "given": "from --betas",
    "clip": "the clip's own",
    "mean": "the mean body, β = 0 (no --betas)",
}


def treadmill_line(treadmill: dict) -> str:
    """The report's ``treadmill`` entry as a console line: with ``--treadmill-speed auto``
    whether the trial is one and, if so, the belt speed added; with a speed, the belt speed
    added (then no verdict)."""
    belt, after = treadmill["belt_speed_m_s"], treadmill.get("stance_foot_speed_with_belt_m_s")
    on_belt = f"stance foot {treadmill['stance_foot_speed_m_s']:+.2f} m/s"
    if treadmill["speed_option"] == AUTO:
        seen = (f"pelvis travel {treadmill['pelvis_travel_speed_m_s']:.2f} m/s, {on_belt}, "
                f"{treadmill['contacts_on_belt']} contacts on a belt")  # fmt: skip
        if belt is None:
            return f"treadmill: no ({seen})"
        return (f"treadmill: detected ({seen}): belt {belt:.2f} m/s added (--treadmill-speed "
                f"auto), stance foot {after:+.2f} m/s with the belt")  # fmt: skip
    if after is None:
        return f"treadmill: --treadmill-speed {belt:g}, no belt motion added ({on_belt})"
    return (f"treadmill: belt {belt:.2f} m/s added (--treadmill-speed): {on_belt} before, "
            f"{after:+.2f} m/s with the belt")  # fmt: skip


def floor_lines(report: dict) -> list[str]:
    """The floor the clip was put on: its offset and drift, the contacts it went through
    with the worst of their lowest points, and the contacts on props (a box, a step)."""
    kind = "a line through them" if report["floor_drifts"] else "constant"
    brief = (f" (brief touches: none lasted {MIN_STEP_S:g} s)"
             if report["floor_brief_contacts"] else "")  # fmt: skip
    if report["floor"] == "keep":
        kind = "--floor keep"
    lines = [
        f"floor offset {100 * report['floor_offset_m']:.1f} cm ({kind}, varies by "
        f"{100 * report['floor_drift_m']:.1f} cm) from {report['floor_contacts']} contacts of "
        f"feet loaded and still{brief}; worst contact "
        f"{100 * report['floor_contact_offset_m']:+.1f} cm from the floor"
    ]
    for prop in report["floor_props"]:
        lines.append(
            f"  {prop['foot']} foot stands on something "
            f"{100 * prop['height_m']:.1f} cm above the floor (a box, a step?) from "
            f"{prop['start_s']:.2f} to {prop['stop_s']:.2f} s: not used for the floor"
        )
    return lines


#: What each kind of prop carries, for the console.
PROP_CARRIES = {"box": "the feet", "seat": "the thighs"}


def prop_lines(report: dict) -> list[str]:
    """The props found under the body (written into the clip, put in ``track``'s scene):
    kind, top height, size and where, and when the body rested on them."""
    lines = [f"props: {len(report['props']) or 'none'} (boxes and seats besides the floor)"]
    for prop in report["props"]:
        x, _, z = prop["center_m"]
        width, _, depth = (200 * h for h in prop["half_sizes_m"])
        stays = ", ".join(f"{start:.2f}-{stop:.2f} s" for start, stop in prop["stays_s"])
        lines.append(
            f"  {prop['kind']}: top {100 * prop['top_m']:.1f} cm, {width:.0f} × {depth:.0f} cm "
            f"at x {x:+.2f} z {z:+.2f} m, under {PROP_CARRIES[prop['kind']]} {stays}"
        )
    return lines


def _stature_line(report: dict) -> str:
    """How the fitted body's stature (m) came about: ``--stature``, the model's head-top
    marker, or the segment lengths alone."""
    fitted = f"stature {report['stature_m']:.3f} m"
    measured, marker = report["measured_stature_m"], report["opensim_stature_m"]
    if measured is not None:
        return f"{fitted}, fitted to --stature {measured:.3f} m"
    if marker is not None:
        return f"{fitted}, fitted to the model's head-top marker ({marker:.3f} m)"
    return f"{fitted}, from the segment lengths (the model has no head-top marker; see --stature)"


def subject_lines(report: dict) -> list[str]:
    """The body the clip is for: gender, β (2 decimals) and where they come from, with
    --fit-betas the fitted stature (m), and the mass (kg) the clip carries, if any."""
    betas = " ".join(f"{b:+.2f}" for b in report["betas"])
    lines = [f"subject: {report['gender']}, β [{betas}], {BETAS_ORIGINS[report['betas_from']]}"]
    if report["betas_from"] == "fitted":
        lines.append(f"  {_stature_line(report)}")
    if report["mass_kg"] is not None:
        lines.append(f"  mass {report['mass_kg']:.1f} kg (the .osim's)")
    else:
        lines.append("  mass not set (track uses the SKEL body's own, from its volume)")
    return lines


def coordinate_lines(report: dict) -> list[str]:
    """The model's coordinates the file lacks (held at the model's defaults) and those the
    model computes from its couplers."""
    computed = [f"{name} = f({', '.join(c['independent'])})"
                for name, c in report["coupled_coordinates"].items() if c["computed"]]  # fmt: skip
    missing = report["missing_coordinates"]
    return [
        f"missing coordinates (held at the model's defaults): {_short_list(missing)}",
        f"coupled coordinates computed from the model's couplers: {_short_list(computed)}",
    ]


def summary(report: dict) -> str:
    """The report as a few readable lines."""
    lines = [f"{report['motion']}: {report['frames']} frames at {report['fps']:g} fps "
             f"({report['input']}), start time {report['start_time_s']:g} s"]  # fmt: skip
    if "segment_errors" in report:
        lines.append("fit error per bone (joint-centre distance mm / orientation deg, mean max):")
        for bone, e in report["segment_errors"].items():
            lines.append(
                f"  {bone:<10} {e['position_mm_mean']:6.1f} {e['position_mm_max']:6.1f} mm  "
                f"{e['orientation_deg_mean']:5.1f} {e['orientation_deg_max']:5.1f} deg"
            )
        for key in ("unmapped_coordinates", "unmapped_bodies", "ignored_columns"):
            lines.append(f"{key.replace('_', ' ')}: {_short_list(report[key])}")
        lines += coordinate_lines(report)
        clipped = report["clipped_dofs_frames"]
        lines.append("DOFs at a range limit (frames): "
                     + (", ".join(f"{k} {v}" for k, v in clipped.items()) or "none"))  # fmt: skip
    lines += floor_lines(report)
    lines += prop_lines(report)
    lines.append(
        f"foot skating {100 * report['foot_skating_max_m']:.1f} cm, penetration "
        f"{1000 * report['floor_penetration_m']:.1f} mm, peak root acceleration "
        f"{report['peak_root_acceleration_m_s2']:.1f} m/s², peak hinge "
        f"{report['peak_hinge_acceleration_rad_s2']:.0f} rad/s²"
    )
    lines.append(treadmill_line(report["treadmill"]))
    lines += subject_lines(report)
    lines += [f"note: {n}" for n in report["notes"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``convert``; returns the exit status."""
    out = Path(args.out)
    if out.suffix != ".npz":
        print(f"skel2mjcf convert: error: --out must end in .npz, got {out}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        options = options_from_args(args)
        print(f"converting {args.motion} ...", flush=True)
        clip, report = convert_motion(args.motion, options)
    except (MotionFileError, ModelFileError, BetasError, ValueError, RuntimeError) as exc:
        print(f"skel2mjcf convert: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    extra = {} if report.get("mass_kg") is None else {"mass": float(report["mass_kg"])}
    write_skel_motion(clip, out, extra)
    report_path = out.with_suffix(".report.json")
    tmp = report_path.with_name(report_path.name + ".tmp")
    tmp.write_text(json.dumps(report, indent=1) + "\n")
    os.replace(tmp, report_path)
    print(summary(report))
    print(f"wrote {out} and {report_path}")
    return 0

"""Convert and track a corpus of public OpenSim trials of many activities, as a user would.

Run:  OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/corpus.py CORPUS_DIR \\
          [--duration S] [--only NAME,...] [--runs DIR] [--threads T]

``CORPUS_DIR`` is a folder you assemble yourself (nothing of it is part of this
repository: the trials' licences vary) holding ``manifest.json``::

    {"clips": [{"name": "dj1", "activity": "drop jump", "motion": "subject4/DJ1_ik.mot",
                "osim": "subject4/model.osim", "belt_speed_m_s": null}, ...]}

with paths relative to ``CORPUS_DIR`` and each trial's own solved model;
``belt_speed_m_s`` is the treadmill's speed, or null for a trial on the ground. For each
clip, through the command line, as a new user would:

1. ``skel2mjcf convert MOTION --osim MODEL --fit-betas --out RUNS/clips/NAME.npz`` (the
   treadmill left at ``auto``, so that its verdict is checked against the manifest);
2. ``skel2mjcf track RUNS/clips/NAME.npz --no-residual [--duration S] --out RUNS/track``:
   the default mode, the motors alone.

A stage whose outputs were made by the same skel2mjcf code from the same inputs with the
same options is skipped (an interrupted run resumes); any other is made again (the
conversion's stamp is kept in ``NAME.timing.json``, the run's by ``track --resume``).
Then one table: the activity; the conversion's checks (the worst contact-phase floor
offset, which should be within ±2 cm; the treadmill verdict against
the manifest; the model coordinates the file lacks); seconds tracked of the span asked
for; fell; MPJPE (mean joint-centre error, mm); the followed reference's own residual
force (mean, % body weight: what the motion needs that the contacts cannot give); wall
time per motion second of conversion and of tracking; and a summary in the manner of PHC:
success (no fall, the whole span tracked, MPJPE ≤ 60 mm) rate and mean MPJPE over the
successes. The load average is printed with each row: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from skel2mjcf.io.outputs import file_digest, stamp

#: Most MPJPE (mm) of a successful run, and the worst floor offset (m) of a good conversion.
SUCCESS_MPJPE_MM = 60.0
FLOOR_TOLERANCE_M = 0.02
CLI = str(Path(sys.executable).with_name("skel2mjcf"))


@dataclass(frozen=True)
class Clip:
    """One manifest entry, paths resolved."""

    name: str
    activity: str
    motion: Path
    osim: Path
    belt_speed: float | None


def read_manifest(corpus: Path) -> list[Clip]:
    """The clips of ``corpus/manifest.json`` (see the module doc)."""
    path = corpus / "manifest.json"
    if not path.is_file():
        raise SystemExit(f"{path}: no such file (see the usage in {__file__})")
    entries = json.loads(path.read_text())["clips"]
    return [
        Clip(e["name"], e["activity"], corpus / e["motion"], corpus / e["osim"],
             e.get("belt_speed_m_s"))
        for e in entries
    ]  # fmt: skip


def load() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def _run(command: list[str]) -> tuple[int, float, str]:
    """Exit status, wall time (s) and the last line of stderr of ``command``."""
    print("$", " ".join(command), flush=True)
    start = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines = done.stderr.strip().splitlines()
    return done.returncode, time.perf_counter() - start, lines[-1] if lines else ""


def convert(clip: Clip, runs: Path) -> dict:
    """Convert ``clip`` (or read the earlier run): the conversion report with the wall time
    (``wall_s``) and load average (``load``) of the run, or ``{"error": ...}``."""
    out = runs / "clips" / f"{clip.name}.npz"
    timing = out.with_suffix(".timing.json")
    command = [CLI, "convert", str(clip.motion), "--osim", str(clip.osim), "--fit-betas",
               "--out", str(out)]  # fmt: skip
    made_by = stamp(command=command[1:], motion=file_digest(clip.motion),
                    osim=file_digest(clip.osim))  # fmt: skip
    earlier = json.loads(timing.read_text()) if timing.is_file() else {}
    if earlier.get("stamp") != made_by or not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        status, wall, last = _run(command)
        if status != 0:
            return {"error": f"convert exit {status}: {last}"}
        timing.write_text(json.dumps({"wall_s": wall, "load": load(), "stamp": made_by}))
    report = json.loads(out.with_suffix(".report.json").read_text())
    return {**report, **json.loads(timing.read_text())}


def track(clip: Clip, runs: Path, duration: float | None, threads: int) -> dict:
    """Track the converted clip without residual (``track --resume`` keeps an earlier run
    of the same clip and options): its report with the load average after the run, or
    ``{"error": ...}``."""
    report = runs / "track" / clip.name / "no_residual" / "report.json"
    loaded = runs / "track" / f"{clip.name}.load.json"
    before = report.stat().st_mtime_ns if report.is_file() else None
    command = [CLI, "track", str(runs / "clips" / f"{clip.name}.npz"), "--no-residual",
               "--out", str(runs / "track"), "--threads", str(threads), "--resume"]  # fmt: skip
    if duration is not None:
        command += ["--duration", str(duration)]
    status, _, last = _run(command)
    if status != 0 or not report.is_file():
        return {"error": f"track exit {status}: {last}"}
    if report.stat().st_mtime_ns != before:  # run now, not kept by --resume
        loaded.write_text(json.dumps({"load": load()}))
    extra = json.loads(loaded.read_text()) if loaded.is_file() else {}
    return {**json.loads(report.read_text()), **extra}


def conversion_checks(clip: Clip, report: dict) -> dict:
    """The conversion's checks: worst contact-phase floor offset (cm) and whether it is
    within :data:`FLOOR_TOLERANCE_M`; the treadmill verdict and whether it agrees with the
    manifest; the coordinates the file lacks."""
    offset = report["floor_contact_offset_m"]
    likely = report["treadmill"]["likely"]
    return {
        "floor_cm": 100.0 * offset,
        "floor_ok": abs(offset) <= FLOOR_TOLERANCE_M,
        "treadmill": "treadmill" if likely else "ground",
        "treadmill_ok": likely == (clip.belt_speed is not None),
        "missing": len(report.get("missing_coordinates", [])),
    }


def success(report: dict) -> bool:
    """No fall or divergence, the whole span tracked, MPJPE within the PHC threshold."""
    whole = report["seconds_tracked"] >= report["clip_duration_s"] - 2 * report["timestep_s"]
    return (not report["fell"] and not report["diverged"] and whole
            and report["mean_joint_error_mm"] <= SUCCESS_MPJPE_MM)  # fmt: skip


HEADER = ("| clip | activity | floor (cm) | treadmill | missing | tracked (s) | fell | "
          "MPJPE (mm) | ref. residual (% BW) | convert s / motion s | track s / motion s | "
          "load |\n|---|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip


def row(clip: Clip, conv: dict, tracked: dict) -> str:
    """One markdown row of the table."""
    if "error" in conv:
        return f"| {clip.name} | {clip.activity} | {conv['error']} |" + " – |" * 9
    checks = conversion_checks(clip, conv)
    seconds = conv["frames"] / conv["fps"]
    floor = f"{checks['floor_cm']:+.1f}" + ("" if checks["floor_ok"] else " ✗")
    verdict = checks["treadmill"] + ("" if checks["treadmill_ok"] else " ✗")
    missing = str(checks["missing"]) if checks["missing"] == 0 else f"{checks['missing']} ✗"
    convert_rate = f"{conv['wall_s'] / seconds:.1f}"
    head = f"| {clip.name} | {clip.activity} | {floor} | {verdict} | {missing} |"
    if "error" in tracked:
        return f"{head} {tracked['error']} | – | – | – | {convert_rate} | – | {conv['load']:.1f} |"
    fell = "no" if not tracked["fell"] else f"at {tracked['fall_time_s']:.2f} s"
    if tracked["diverged"]:
        fell = "diverged"
    return (
        f"{head} {tracked['seconds_tracked']:.2f} / {tracked['clip_duration_s']:.2f} | {fell} "
        f"| {tracked['mean_joint_error_mm']:.1f} "
        f"| {tracked['reference_residual_force_pct_bw']['mean']:.1f} | {convert_rate} "
        f"| {tracked['wall_time_per_motion_second']:.1f} "
        f"| {tracked.get('load', conv['load']):.1f} |"
    )


def summary(results: list[tuple[Clip, dict, dict]]) -> str:
    """Success rate, mean MPJPE over the successes, and the conversion checks passed."""
    tracked = [t for _, c, t in results if "error" not in c and "error" not in t]
    good = [t for t in tracked if success(t)]
    checks = [conversion_checks(clip, c) for clip, c, _ in results if "error" not in c]
    mpjpe = (f"{sum(t['mean_joint_error_mm'] for t in good) / len(good):.1f} mm" if good
             else "–")  # fmt: skip
    return (
        f"success (no fall, whole span, MPJPE ≤ {SUCCESS_MPJPE_MM:.0f} mm): {len(good)} of "
        f"{len(results)} clips ({100.0 * len(good) / max(len(results), 1):.0f} %); mean MPJPE "
        f"of the successes {mpjpe}. Conversion: floor within ±{100 * FLOOR_TOLERANCE_M:.0f} cm "
        f"{sum(c['floor_ok'] for c in checks)} of {len(checks)}, treadmill verdict right "
        f"{sum(c['treadmill_ok'] for c in checks)} of {len(checks)}, no missing coordinate "
        f"{sum(c['missing'] == 0 for c in checks)} of {len(checks)}."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("corpus", type=Path, help="folder with manifest.json")
    parser.add_argument("--duration", type=float, help="track only the first S s of each clip")
    parser.add_argument("--only", help="comma-separated clip names")
    parser.add_argument("--runs", type=Path, help="outputs (default: CORPUS_DIR/runs)")
    parser.add_argument("--threads", type=int, default=2, help="threads of the planner")
    args = parser.parse_args()
    clips = read_manifest(args.corpus)
    if args.only:
        wanted = set(args.only.split(","))
        clips = [c for c in clips if c.name in wanted]
    runs = args.runs or args.corpus / "runs"
    print(f"load average at the start: {os.getloadavg()}", flush=True)
    results = []
    for clip in clips:
        conv = convert(clip, runs)
        tracked = track(clip, runs, args.duration, args.threads) if "error" not in conv else {}
        results.append((clip, conv, tracked))
        print(row(clip, conv, tracked), flush=True)
    print(f"\nload average at the end: {os.getloadavg()}")
    span = f"the first {args.duration:g} s of each clip" if args.duration else "whole clips"
    print(f"tracked: {span}, `track --no-residual` (the default mode)\n")
    print(HEADER)
    for clip, conv, tracked in results:
        print(row(clip, conv, tracked))
    print("\n" + summary(results))


if __name__ == "__main__":
    main()

"""Track the OpenSim example trials end to end: convert, track without residual, compare
with the trials' force plates. Reproduces the README's real-clip tracking and GRF tables.

Run:  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/opensim_tracking.py \\
          OPENSIM_MODELS --out OUT [--clips NAME,...] [--jobs N] [--threads T]

``OPENSIM_MODELS`` is your own checkout of the public ``opensim-org/opensim-models``
repository (nothing of it is part of this one). For each clip of :data:`CLIPS` (default:
all), in three stages through the command line:

1. ``skel2mjcf convert MOTION --osim MODEL --fit-betas --treadmill-speed V [--stature M]
   --out OUT/clips/NAME.npz`` (needs the ``opensim`` extra), with the trial's model, belt
   speed and, for Hamner's run, the static trial's measured height;
2. ``skel2mjcf track OUT/clips --out OUT/track --jobs N --threads T``: the default mode
   (no residual, the time-varying LQR), ending with the summary table;
3. ``python benchmarks/grf_compare.py`` on each clip with plates, raw and with both forces
   low-passed at 6 Hz (the plates' records are low-passed already).

A stage whose outputs exist is skipped, so an interrupted run resumes. Expect minutes per
clip: about 15 s of wall time per second of motion on 2 cores.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Trial:
    """One OpenSim example clip: paths relative to the opensim-models checkout, belt speed
    (m/s), the subject's measured height (m, or None: the model's)."""

    motion: str
    osim: str
    belt: float
    plates: str | None = None
    loads: str | None = None
    stature: float | None = None


_G2392 = "Pipelines/Gait2392_Simbody"
_G2354 = "Pipelines/Gait2354_Simbody"
_G10 = "Pipelines/Gait10dof18musc"
_HAMNER = "Pipelines/Hamner"
#: The trials of the README's tables.
CLIPS: dict[str, Trial] = {
    "g2392_ik": Trial(f"{_G2392}/OutputReference/subject01_walk1_ik.mot",
                      f"{_G2392}/OutputReference/subject01_simbody.osim", 1.05,
                      f"{_G2392}/subject01_walk1_grf.mot", f"{_G2392}/subject01_walk1_grf.xml"),
    "g2392_rra": Trial(f"{_G2392}/OutputReference/ResultsRRA/subject01_walk1_RRA_Kinematics_q.sto",
                       f"{_G2392}/OutputReference/subject01_simbody.osim", 1.07,
                       f"{_G2392}/subject01_walk1_grf.mot", f"{_G2392}/subject01_walk1_grf.xml"),
    "g2354_ik": Trial(f"{_G2354}/OutputReference/subject01_walk1_ik.mot",
                      f"{_G2354}/OutputReference/subject01_simbody.osim", 1.01),
    "g10_ik": Trial(f"{_G10}/OutputReference/IK/subject01_walk_IK.mot",
                    "Models/Gait10dof18musc/subject01.osim", 1.09),
    "g10_rra": Trial(f"{_G10}/OutputReference/RRA/Results/subject_adjusted_Kinematics_q.sto",
                     "Models/Gait10dof18musc/subject01.osim", 1.08),
    "run": Trial(f"{_HAMNER}/outputReference/ResultsIK/subject02_running_ik.mot",
                 f"{_HAMNER}/outputReference/subject02_scaled.osim", 3.40,
                 f"{_HAMNER}/subject02_running_grf.mot", f"{_HAMNER}/External_Loads.xml",
                 stature=1.807),
}  # fmt: skip


def _run(command: list[str]) -> None:
    print("$", " ".join(command), flush=True)
    subprocess.run(command, check=True)


def _skel2mjcf(*args: str) -> list[str]:
    return [sys.executable, "-m", "skel2mjcf.cli.main", *args]


def convert(root: Path, name: str, trial: Trial, clips: Path) -> None:
    """Stage 1 for one clip: OUT/clips/NAME.npz (and its conversion report)."""
    out = clips / f"{name}.npz"
    if out.exists():
        return
    args = [str(root / trial.motion), "--osim", str(root / trial.osim), "--fit-betas",
            "--treadmill-speed", str(trial.belt), "--out", str(out)]  # fmt: skip
    if trial.stature is not None:
        args += ["--stature", str(trial.stature)]
    _run(_skel2mjcf("convert", *args))


def compare(root: Path, name: str, trial: Trial, tracked: Path) -> None:
    """Stage 3 for one clip with plates: raw, then both low-passed at 6 Hz."""
    run_dir = tracked / name / "no_residual"
    plates = ["--plates", str(root / trial.plates), "--loads", str(root / trial.loads)]
    for extra in ([], ["--lowpass", "6"]):
        _run([sys.executable, str(HERE / "grf_compare.py"), str(run_dir), *plates, *extra])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("opensim_models", type=Path, help="your opensim-models checkout")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--clips", default=",".join(CLIPS), help="names, comma-separated")
    parser.add_argument("--jobs", type=int, default=1, help="clips tracked at once (1)")
    parser.add_argument("--threads", type=int, default=2, help="LQR threads per clip (2)")
    args = parser.parse_args(argv)
    names = [n for n in args.clips.split(",") if n]
    unknown = [n for n in names if n not in CLIPS]
    if unknown or not names:
        parser.error(f"unknown clips {unknown}; choose from {', '.join(CLIPS)}")
    missing = [p for n in names for p in (CLIPS[n].motion, CLIPS[n].osim)
               if not (args.opensim_models / p).is_file()]  # fmt: skip
    if missing:
        parser.error(f"not in {args.opensim_models}: {', '.join(sorted(set(missing)))}")
    clips, tracked = args.out / "clips", args.out / "track"
    clips.mkdir(parents=True, exist_ok=True)
    try:
        for name in names:
            convert(args.opensim_models, name, CLIPS[name], clips)
        _run(_skel2mjcf("track", *(str(clips / f"{n}.npz") for n in names), "--out",
                        str(tracked), "--resume", "--jobs", str(args.jobs),
                        "--threads", str(args.threads)))  # fmt: skip
        for name in names:
            if CLIPS[name].plates is not None:
                compare(args.opensim_models, name, CLIPS[name], tracked)
    except subprocess.CalledProcessError as exc:
        print(f"opensim_tracking: {' '.join(exc.cmd[:4])} ... failed with status "
              f"{exc.returncode}", file=sys.stderr)  # fmt: skip
        return 1
    except KeyboardInterrupt:
        print("opensim_tracking: interrupted; rerun to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

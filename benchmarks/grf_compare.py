"""Simulated vertical ground reaction forces against the trial's force plates.

Run:  python benchmarks/grf_compare.py RUN_DIR... --plates TRIAL_grf.mot [--loads LOADS.xml]
          [--start S] [--lowpass HZ] [--plot OUT.png]

``RUN_DIR`` is a ``skel2mjcf track`` output folder (``OUT/<clip>/<mode>``, with ``grf.csv``
and ``report.json``), or a folder above several. The plates are assigned to the feet by
the trial's ExternalLoads file (``--loads``) or else by the side of their centre of
pressure (:mod:`skel2mjcf.tracking.force_plates`). Clip time 0 is the motion file's first
time on the plates' clock, ``--start`` seconds (default: ``start_time_s`` of the clip's
conversion report ``CLIP.report.json`` next to the tracked clip, else 0). Both forces are
in body weights of the tracked body (``report.json``'s ``body_mass_kg``). ``--lowpass HZ``
filters both alike first (the zero-lag Butterworth of ``skel2mjcf convert --lowpass``):
public plate records are often low-passed already (gait2392 walk1's has 0.02 % of its
power above 10 Hz, no heel-strike transient), the simulated force is not.

Prints per run and foot: correlation of the vertical GRF, simulated peak over the
plate's, RMS difference (BW), and the time shift that would correlate best (positive:
the simulation is early). Needs nothing but numpy (``--plot``: matplotlib).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from skel2mjcf.convert.postprocess import lowpass
from skel2mjcf.tracking.force_plates import (
    SIDES,
    compare_vertical,
    plates_by_side,
    plates_from_loads,
    read_force_plates,
)

GRAVITY = 9.81


def clip_start(report: dict) -> float:
    """``start_time_s`` of the conversion report next to the run's source clip, else 0."""
    source = Path(str(report.get("source", "")))
    conversion = source.with_suffix(".report.json")
    if conversion.is_file():
        return float(json.loads(conversion.read_text()).get("start_time_s", 0.0))
    return 0.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--plates", required=True, type=Path, help="the trial's *_grf.mot")
    parser.add_argument("--loads", type=Path, help="the trial's ExternalLoads .xml")
    parser.add_argument("--start", type=float, help="clip time 0 on the plates' clock (s)")
    parser.add_argument("--lowpass", type=float, default=0.0, metavar="HZ",
                        help="low-pass both forces at HZ first (0: off)")  # fmt: skip
    parser.add_argument("--plot", type=Path, help="write a PNG of both forces per run")
    args = parser.parse_args()
    try:
        plates = read_force_plates(args.plates)
        feet = plates_from_loads(args.loads) if args.loads else plates_by_side(plates)
    except (OSError, ValueError) as exc:
        print(f"grf_compare: {exc}", file=sys.stderr)
        return 2
    folders = sorted({p.parent for run in args.runs for p in run.rglob("grf.csv")})
    if not folders:
        print(f"grf_compare: no grf.csv under {', '.join(map(str, args.runs))}", file=sys.stderr)
        return 2
    series = []
    for folder in folders:
        report = json.loads((folder / "report.json").read_text())
        weight = report["body_mass_kg"] * GRAVITY
        table = np.loadtxt(folder / "grf.csv", delimiter=",", skiprows=1, ndmin=2)
        start = clip_start(report) if args.start is None else args.start
        times = table[:, 0] + start
        simulated = table[:, [3, 6]]  # right_z_bw, left_z_bw
        plate = np.stack([plates.force[feet[s]][:, 1] for s in SIDES], axis=1) / weight
        if args.lowpass:
            simulated = lowpass(simulated, 1.0 / np.median(np.diff(times)), args.lowpass)
            plate = lowpass(plate, 1.0 / np.median(np.diff(plates.times)), args.lowpass)
        stats = compare_vertical(times, simulated, plates.times, plate)
        own = plate.sum(axis=1).mean()
        filtered = f"; both low-passed at {args.lowpass:g} Hz" if args.lowpass else ""
        print(f"{folder} (clip start {start:g} s on the plates' clock; plates' mean total "
              f"{own:.3f} BW of {report['body_mass_kg']:.1f} kg{filtered})")  # fmt: skip
        for side in SIDES:
            s = stats[side]
            print(f"  {side:5s}: correlation {s['correlation']:.3f}, peak ratio "
                  f"{s['peak_ratio']:.3f}, RMS {s['rms_bw']:.3f} BW, best lag "
                  f"{s['best_lag_s']:+.3f} s (correlation "
                  f"{s['best_lag_correlation']:.3f})")  # fmt: skip
        series.append((folder, times, simulated, plate))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(series), 2, figsize=(12, 2.6 * len(series)), squeeze=False)
        for row, (folder, times, simulated, plate) in enumerate(series):
            for k, side in enumerate(SIDES):
                ax = axes[row, k]
                ax.plot(plates.times, plate[:, k], label="force plate")
                ax.plot(times, simulated[:, k], label="simulated")
                ax.set_xlim(max(times[0], plates.times[0]), min(times[-1], plates.times[-1]))
                ax.set_title(f"{folder.parent.name}/{folder.name}: {side}", fontsize=9)
                ax.set_ylabel("vertical GRF (BW)")
        axes[0, 0].legend(fontsize=8)
        axes[-1, 0].set_xlabel("time on the plates' clock (s)")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=80)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Track the bundled synthetic walk with physics, with and without residual root assistance.

    python examples/track_walk.py [--duration S] [--out DIR]

Builds the walk's body (the synthetic stand-in, β = 0, motors), tracks the clip on a floor
in both modes (the greedy controller with the residual assist; the LQR planner with no
external force) and prints the headline numbers; with matplotlib installed it also writes a
plot of the errors over time. The same as ``skel2mjcf track --demo``, from Python.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from skel2mjcf import build
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_motion
from skel2mjcf.tracking import LqrPlanner, track, tracking_report

CLIP = demo_walk_path()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, help="track only the first S seconds")
    parser.add_argument("--out", type=Path, default=Path("out/track_walk"))
    args = parser.parse_args()

    clip = read_motion(CLIP)
    body = build(clip.subject_betas, clip.gender or "male", skin=False, bones=False)
    args.out.mkdir(parents=True, exist_ok=True)
    reports = {}
    for residual in (True, False):
        label = "residual" if residual else "no residual"
        planner = None if residual else LqrPlanner()
        result = track(clip, body, residual=residual, duration=args.duration, planner=planner)
        report = tracking_report(result)
        reports[label] = report
        (args.out / f"report_{label.replace(' ', '_')}.json").write_text(json.dumps(report))
        fall = f"fell at {report['fall_time_s']} s" if report["fell"] else "did not fall"
        print(
            f"{label:>12}: {report['seconds_tracked']:.2f} s tracked ({fall}), mean joint "
            f"error {report['mean_joint_error_mm']:.1f} mm, residual force "
            f"{report['residual_force_mean_pct_bw']:.1f}% BW mean / "
            f"{report['residual_force_max_pct_bw']:.0f}% max"
        )
    try:
        from skel2mjcf.viz.tracking_plot import plot_reports

        print(f"wrote {plot_reports(reports, args.out / 'errors.png')}")
    except ImportError as exc:
        print(f"no plot: {exc}")


if __name__ == "__main__":
    main()

"""Mutation testing of the core math modules with mutmut: how many small code changes the
tests notice.

For each module, a copy of the checkout is made under ``--workdir`` and mutmut mutates only
that module, running only the fast tests that exercise it (mutmut further narrows them to
the tests that reach the mutated function). Prints one table row per module: mutants,
killed (a test failed or timed out), survived, and the kill rate; ``--survivors`` also
lists the surviving mutants (``mutmut show NAME`` in the module's folder shows the diff).

Each mutant runs in a process forked from the one that ran the clean test run; the tests'
``conftest.py`` clears every cached model at the start of each session, so no mutant hides
behind a model the unmutated code built.

    nice -n 10 python benchmarks/mutation.py                 # every module
    nice -n 10 python benchmarks/mutation.py --only mapping  # one module
    python benchmarks/mutation.py --report                   # table of the last runs

Needs the ``dev`` extra (``pip install -e ".[dev]"``). Slow: minutes per module.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module -> the fast tests that check it: none builds a full model (a build per mutant would
#: take hours on two cores), so code that only runs while building is checked elsewhere.
MODULES: dict[str, tuple[str, ...]] = {
    "skel2mjcf/skel/forward.py": (
        "tests/test_reference.py",
        "tests/test_reference_by_hand.py",
        "tests/test_reference_body_models.py",
        # the DOF axes the fit differentiates by, and the corrective skin's vertices
        "tests/test_convert_fit_units.py",
        "tests/test_synthetic_correctives.py",
        # the float32 pass
        "tests/test_reference_blending.py",
    ),
    "skel2mjcf/skel/blending.py": (
        "tests/test_reference_blending.py",
        "tests/test_reference.py",
        "tests/test_reference_by_hand.py",
    ),
    "skel2mjcf/mjcf/mapping.py": (
        "tests/test_mapping_roundtrip.py::test_non_unit_axes_scale_the_hinge_angle",
        "tests/test_mapping_roundtrip.py::test_pelvis_axes_far_from_orthonormal_are_refused",
        "tests/test_mapping_roundtrip.py::test_pelvis_angles_for_nearly_orthonormal_axes",
        "tests/test_mapping_roundtrip.py::test_input_errors",
        "tests/test_mapping_roundtrip.py::test_free_root_poses_every_body",
        "tests/test_mapping_roundtrip.py::test_lifted_fixed_root_is_read_as_trans",
        "tests/test_mapping_roundtrip.py::test_coupled_slides_take_their_exact_values",
    ),
    "skel2mjcf/mjcf/couplings.py": (
        "tests/test_build_couplings.py::test_slides_sum_to_the_reference_offsets",
        "tests/test_build_couplings.py::test_quartic_fit_of_each_slide",
        "tests/test_build_couplings.py::test_couplings_on_a_bare_tree",
    ),
    "skel2mjcf/mjcf/skin.py": ("tests/test_skin_binding.py",),
    # The fit's unit tests run on the random test model (loaded in 0.2 s, against 3 s for
    # the synthetic one, which each mutant would load again).
    "skel2mjcf/convert/fit.py": (
        "tests/test_convert_fit_units.py",
        "tests/test_convert_fit_jacobian.py::test_clipped_dofs_counts_the_frames_on_each_bound",
    ),
    "skel2mjcf/convert/postprocess.py": (
        "tests/test_convert_postprocess_units.py",
        "tests/test_convert_floor_treadmill.py",
        "tests/test_convert.py::test_lowpass_has_zero_lag",
        "tests/test_convert.py::test_bsm_file_round_trip",
        "tests/test_convert.py::test_treadmill_is_detected_and_the_belt_added",
        "tests/test_convert.py::test_floor_puts_a_lifted_walk_back_on_the_floor",
        "tests/test_convert.py::test_floor_follows_a_drifting_walk_step_by_step",
        "tests/test_convert.py::test_floor_ignores_a_step_cut_before_the_foot_is_flat",
    ),
    # The tracking modules' tests build the walk's body (motors, no skin: a few seconds per
    # mutant) and track at most 0.3 s of it; the whole-walk LQR test (a minute) is left out.
    "skel2mjcf/tracking/lqr.py": (
        "tests/test_tracking_lqr.py::test_riccati_converges_to_the_infinite_horizon_regulator",
        "tests/test_tracking_lqr.py::test_affine_policy_solves_the_whole_horizon_least_squares",
        "tests/test_tracking_lqr.py::test_gains_do_not_depend_on_the_threads",
        "tests/test_tracking_lqr.py::test_linearizing_while_the_run_is_recorded_gives_the_same_gains",
        "tests/test_tracking_lqr.py::test_gains_interpolate_the_jacobians_between_the_grid_steps",
        "tests/test_tracking_lqr.py::test_defect_is_what_removing_the_residual_changes",
        "tests/test_tracking_lqr.py::test_lqr_settings_refuse_nonsense",
        "tests/test_tracking_claims.py::test_feedforward_cancels_what_removing_the_residual_changes",
        "tests/test_tracking_claims.py::test_default_weights_are_the_documented_ones",
    ),
    "skel2mjcf/tracking/stance.py": (
        "tests/test_tracking_stance.py",
        "tests/test_tracking_stance_rules.py",
    ),
    # The reference's stage tests build the walk's body once per process, at import, which
    # the mutants' sessions then share (building runs no code of the reference module).
    "skel2mjcf/tracking/reference.py": (
        "tests/test_tracking_reference_units.py",
        "tests/test_tracking_reference.py::test_smooth_envelope_covers_a_plateau",
    ),
}


def _copy_checkout(target: Path) -> None:
    """Tracked and untracked-but-not-ignored files of the checkout, copied to ``target``."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout.split()  # fmt: skip
    if target.exists():
        shutil.rmtree(target)
    for name in listed:
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)


def _configure(target: Path, module: str, tests: tuple[str, ...]) -> None:
    """Write ``target/pyproject.toml``: the checkout's, plus mutmut's settings for ``module``."""
    config = "\n".join(
        [
            "",
            "[tool.mutmut]",
            'source_paths = ["skel2mjcf/"]',
            f"only_mutate = [{json.dumps(module)}]",
            f"pytest_add_cli_args_test_selection = {json.dumps(list(tests))}",
            'pytest_add_cli_args = ["-p", "no:cacheprovider"]',
            "",
        ]
    )
    base = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    (target / "pyproject.toml").write_text(base + config, encoding="utf-8")


def _folder(workdir: Path, module: str) -> Path:
    return workdir / Path(module).with_suffix("").as_posix().replace("/", "__")


def run_module(workdir: Path, module: str, max_children: int) -> float:
    """Mutate ``module`` in a fresh copy; returns the wall time in seconds."""
    target = _folder(workdir, module)
    _copy_checkout(target)
    _configure(target, module, MODULES[module])
    start = time.perf_counter()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONPATH="")
    with open(target / "mutmut.log", "w", encoding="utf-8") as log:
        subprocess.run(
            ["mutmut", "run", "--max-children", str(max_children)],
            cwd=target, env=env, stdout=log, stderr=subprocess.STDOUT, check=False,
        )  # fmt: skip
    return time.perf_counter() - start


def statuses(workdir: Path, module: str) -> dict[str, str]:
    """Mutant name -> mutmut status of the last run on ``module`` (empty if none ran)."""
    target = _folder(workdir, module)
    if not (target / "mutants").is_dir():
        return {}
    out = subprocess.run(
        ["mutmut", "results", "--all", "true"],
        cwd=target, check=True, capture_output=True, text=True,
        env=dict(os.environ, PYTHONPATH=""),
    ).stdout  # fmt: skip
    found = {}
    for line in out.splitlines():
        name, _, status = line.strip().rpartition(": ")
        if name:
            found[name] = status
    return found


#: Survivors whose change cannot alter a result: (regex on the mutated line, why).
EQUIVALENT = (
    # convert/fit.py and convert/postprocess.py, ahead of the general patterns below
    (
        r"world_dof_axes\(self\.betas, q, (None)?\)",
        "without the joint transforms world_dof_axes computes the same ones again",
    ),
    (r"\.astype\(None\)", "astype(None) is float64"),
    (
        r"swapaxes\((out\.joints_ori\[:, t\.bones\]|np\.cross\(.*\)), -1, \+2\)",
        "a 4-D array: axis +2 is axis -2",
    ),
    (
        r"^self\.poses\(x, rows\), self\.betas, x\[:, -3:\], (skin=\w+,? ?)?"
        r"(skeleton_mesh=\w+)?\)?$",
        "joints and their frames depend neither on the skin nor on the bone meshes",
    ),
    (r"zip\(LUMBAR, THORAX, \)", "two tuples of three"),
    (
        r"free\[None\] >= dofs\[:, None\]",
        "a DOF's own axis turns it by ω_k × ω_k = 0",
    ),
    (
        r"^unit = raw \* norm$|project = \(np\.eye\(3\) \+ unit",
        "ω_m × ω_k is perpendicular to ω_k: projecting out any multiple of ω_k leaves it",
    ),
    (
        r"if len\(coarse\) >=? 2 (and|or) n >=? 2 [*/] COARSE_STRIDE:",
        "len(coarse) > 2 exactly when n > 2·COARSE_STRIDE: either test alone decides",
    ),
    (r"PoseFit\((None, betas|reference, None), targets\)\.poses", "poses() reads the targets only"),
    (
        r"window = slice\((None, start \+ WINDOW|start, None|start \+ WINDOW)\)|"
        r"range\(0, len\(frames\), \)",
        "frames are independent problems: windows that overlap or run on past WINDOW "
        "give every frame the same solution (the windows only bound the memory)",
    ),
    (
        r"rows = slice\((None, start \+ _CHUNK|start, None|start \+ _CHUNK)\)",
        "chunks that overlap or run on past _CHUNK give the same lowest points (memory only)",
    ),
    (r"turns = np\.zeros_like\(values, (dtype=None)?\)", "the values are floats (rad, m)"),
    (r"zip\(usable, props, \)", "on_props gives one flag per contact: equal lengths"),
    (
        r"reference\.forward\(clip\.poses, clip\.frame_betas, (None, )?(clip\.trans, )?"
        r"(skin=(None|True|False),|skeleton_mesh=False\))|skeleton_mesh=(None|True)\)|^\)  #",
        "joints depend neither on the skin and bone meshes nor, as hip differences, on trans",
    ),
    (r'float\("NAN"\)', "float() reads NaN in any case"),
    (
        r"np\.linalg\.norm\(mean_line\) - 1e-12\)",
        "the guard matters only for a zero motion, whose numerator is 0 either way",
    ),
    (
        r"np\.clip\(cos, (None|-2\.0), 1\.0\)|np\.clip\(cos, -1\.0, (None|2\.0)\)",
        "abs(cos) < 1 already (the 1e-12 in its denominator): the clip only guards arccos",
    ),
    (
        r"- floor <= FOOT_DOWN_HEIGHT|- floor >= FOOT_DOWN_HEIGHT|"
        r"travel_speed <= TREADMILL_TRAVEL|-foot_speed >= TREADMILL_FOOT|"
        r"forward\) <= HEADINGS_CANCEL",
        "differs only at a measured value exactly on the threshold",
    ),
    (
        r"slide_adr = np\.array\(.*(dtype=None|, )\)$",
        "a list of ints makes an int array (an empty one is only zipped)",
    ),
    (r"errstate\(", "floating-point warning settings only"),
    (r"chunk|_BLEND_CHUNK_BYTES", "chunk size of the blending: memory, not values"),
    (r"reshape\(.*-2\b", "numpy infers any negative size, as for -1"),
    (
        r"dtype=None|np\.asarray\(\w+, \)",
        "float32 input, promoted exactly by the float64 math after",
    ),
    (r"np\.where\(theta > 0\.0, theta, 2\.0\)", "the axis vector is 0 there: any divisor gives 0"),
    (r"range\(0, batch, \)", "chunks of one frame overlap but give the same values"),
    (r"norm\([\w.]+, axis=\+1", "a 2-D array: axis +1 is axis -1"),
    (r"einsum\(\"[A-Z,>-]+\"", "the same einsum subscripts in capitals"),
    (r"nan_to_num\(rot, \)", "nan=0.0 is the default"),
    (r"- _EPS_ALIGN", "only s² is used: ±ε give the same result"),
    (
        r"strict=(None|False)|zip\(.*, \):$",
        "zip of equal-length sequences",
    ),
    (r'root == "free" else (\+1|-2)$', "the free joint's address is read only with a free root"),
    (r"gram - np\.eye\(3\)\)\) >= ", "differs only at a deviation of exactly the tolerance"),
    (
        r"^hinges = None$",
        "hinge_adr is -1 only for a free root's pelvis DOFs; their writes to the last column "
        "are overwritten, by the DOF or slide there (forward) or by the Euler angles (inverse)",
    ),
    (r"adr \+ 3 : adr \+ 8\]\[:, _XYZW\]", "_XYZW reads only the slice's first 4 columns"),
    (r"zeros_like\(None\)", "a zero scalar broadcasts as the zeros array does"),
    (
        r"offset_at\((s, None, 2|None, s, 1)\)",
        "the component read does not depend on the angle set to None (NaN)",
    ),
    (
        r"_y_(bending|extension)\".*component\(1, (None|False|True)\)|component\(2, None\)",
        "SKEL's spine y offset is the same function of bending and of extension "
        "(and None is False)",
    ),
    (
        r"arange\(_FIT_NODES\) (- 0\.5|\+ 1\.5)",
        "not equivalent: of 801 Chebyshev nodes one is doubled and the other end's dropped; "
        "the quartic moves far below its stated error, which the fit tests bound",
    ),
    (r"- 0\.5 \* \(fit_hi - fit_lo\) \* nodes", "the Chebyshev nodes are symmetric about 0"),
    (r"np\.stack\(\[x\*\*k .*axis=\+1\)", "1-D arrays stacked: axis +1 is axis -1"),
    (r"lstsq\(basis, slide\.offset\(s\), \)", "rcond=None is numpy's default"),
    (
        r"^fit = CouplingFit\(",
        "the provisional fit is only evaluated: its slide, error and range are unused",
    ),
    (r"hinge_scale\[dof\] \* c\)", "one-angle drivers have c = 1"),
    (r"stacklevel=", "where a warning points, not what it says"),
    (r"CubicSpline\(clip\.times, [\w().]+, \)\(times\)", "axis=0 is CubicSpline's default"),
    (
        r"seat <= STANCE_HEIGHT|lowest\(frame, start\) >= -TOE_TOLERANCE|"
        r"flatnonzero\(heights > 0\)|lowest\(frame, middle\) <= 0",
        "differs only at a height exactly on the bound",
    ),
    (
        r"np\.clip\(hover, 0\.0, None\)",
        "hover is set only below STANCE_HEIGHT: a standing body's lowest point is at most "
        "its feet's, a seated one's is its seat's, both within it",
    ),
    (r"data\.qpos\[adr\] = angle / scale", "the toe hinges' scale is 1 (unit axes)"),
    (r"root_offset\[:, \[0, 2, 1\]\] / \[1\.0, 1\.0, -1\.0\]", "dividing by ±1 is multiplying"),
    (
        r"replay\.replay\(followed\.replace\(trans=trans\), built, (None)?\)",
        "replay compiles the body itself, whose joints are the scene's: the same states",
    ),
)


def _change(target: Path, name: str) -> str:
    """The mutated line(s) of mutant ``name`` (``+`` lines of ``mutmut show``)."""
    shown = subprocess.run(
        ["mutmut", "show", name], cwd=target, capture_output=True, text=True,
        env=dict(os.environ, PYTHONPATH=""), check=False,
    ).stdout  # fmt: skip
    return " | ".join(
        line[1:].strip() for line in shown.splitlines() if line.startswith("+ ") or
        (line.startswith("+") and not line.startswith("+++"))
    )  # fmt: skip


def survivor_table(workdir: Path, modules: list[str]) -> None:
    """Each surviving mutant's change, and why it is equivalent where a pattern says so."""
    print("\n| survivor | change | equivalent because |\n|---|---|---|")
    for module in modules:
        target = _folder(workdir, module)
        for name, status in statuses(workdir, module).items():
            if status != "survived":
                continue
            change = _change(target, name)
            why = next((w for pattern, w in EQUIVALENT if re.search(pattern, change)), "")
            short = name.rsplit(".", 1)[-1]
            print(f"| {short} | `{change.replace('|', '/')}` | {why} |")


def report(workdir: Path, modules: list[str], survivors: bool) -> int:
    """Print the kill-rate table; returns the number of modules without results."""
    print(f"| module | mutants | killed | survived | other | kill rate |\n|{'---|' * 6}")
    missing = 0
    for module in modules:
        found = statuses(workdir, module)
        if not found:
            print(f"| {module} | not run | | | | |")
            missing += 1
            continue
        killed = sum(s in ("killed", "timeout") for s in found.values())
        survived = sum(s == "survived" for s in found.values())
        other = len(found) - killed - survived
        rate = 100.0 * killed / max(1, killed + survived)
        print(f"| {module} | {len(found)} | {killed} | {survived} | {other} | {rate:.1f} % |")
    if survivors:
        survivor_table(workdir, modules)
    return missing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME",
                        help="mutate only the modules whose path contains NAME")  # fmt: skip
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/skel2mjcf-mutation"),
                        help="where the copies and mutmut's results go")  # fmt: skip
    parser.add_argument("--max-children", type=int, default=1, help="parallel mutmut workers")
    parser.add_argument("--report", action="store_true", help="only print the last results")
    parser.add_argument("--survivors", action="store_true", help="list surviving mutants")
    args = parser.parse_args(argv)
    modules = [m for m in MODULES if not args.only or any(n in m for n in args.only)]
    if not args.report:
        for module in modules:
            seconds = run_module(args.workdir, module, args.max_children)
            print(f"{module}: mutmut ran {seconds:.0f} s", file=sys.stderr)
    return 1 if report(args.workdir, modules, args.survivors) else 0


if __name__ == "__main__":
    sys.exit(main())

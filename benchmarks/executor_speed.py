"""Throughput of the batch executors on this machine: items per minute, start-up, overhead.

1. Models per minute for ``--executor local`` and ``--executor ray`` with the same number of
   workers (``--jobs``, default 2): ``--batch`` β rows (default 8) built and written without
   the match report, through :func:`skel2mjcf.cli.batch.run_batch` as the command runs them.
   The local pool's time includes starting its worker processes; Ray's start-up
   (``ray.init`` of a local instance, which also starts its first workers) is given
   separately, and the rate is given without and with it.
2. The overhead per item: ``--tasks`` (default 1000) items that do nothing, local pool vs
   Ray tasks, in milliseconds per item of wall time, less the time of a batch of ``--jobs``
   empty items (which for the local pool is mostly starting its workers; it is printed);
   medians of ``--repeats`` runs.

Run: ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/executor_speed.py
[--batch 8] [--jobs 2] [--tasks 1000]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from skel2mjcf.cli import generate
from skel2mjcf.cli.batch import run_batch


def nothing(item: int) -> int:
    """An item that does no work: what remains is the executor's overhead."""
    return item


def _batch(work, items, names, outputs, executor: str, jobs: int) -> float:
    start = time.perf_counter()
    outcomes = run_batch(
        work, items, names, outputs, describe=lambda o: o.name, executor=executor, jobs=jobs
    )
    assert all(o.status == "done" for o in outcomes), [o.error for o in outcomes]
    return time.perf_counter() - start


def _median(work, outputs: list[Path], executor: str, jobs: int, repeats: int) -> float:
    """Median wall time of ``repeats`` batches of empty items, one per output path."""
    names = [str(p) for p in outputs]
    times = [_batch(work, list(range(len(outputs))), names, outputs, executor, jobs)
             for _ in range(repeats)]  # fmt: skip
    return float(np.median(times))


def _generation_jobs(out: Path, batch: int) -> list[generate.Job]:
    parser = argparse.ArgumentParser()
    generate.add_arguments(parser)
    betas = out / "b.npy"
    np.save(betas, np.random.default_rng(0).normal(scale=0.5, size=(batch, 10)))
    args = parser.parse_args(["--betas", str(betas), "--out", str(out / "models"), "--no-report"])
    return generate.prepare_jobs(args)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=8, help="β rows to generate (8)")
    parser.add_argument("--jobs", type=int, default=2, help="workers of each executor (2)")
    parser.add_argument("--tasks", type=int, default=1000, help="empty items (1000)")
    parser.add_argument("--repeats", type=int, default=3, help="median of this many (3)")
    args = parser.parse_args()
    import ray

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        seconds, starts = {}, {}
        for executor in ("local", "ray"):
            if executor == "ray":
                start = time.perf_counter()
                ray.init(num_cpus=args.jobs, include_dashboard=False, log_to_driver=False)
                startup = time.perf_counter() - start
            out = tmp / executor
            out.mkdir()
            jobs = _generation_jobs(out, args.batch)
            outputs = [Path(j.out) / j.name for j in jobs]
            names = [j.name for j in jobs]
            seconds[executor] = _batch(generate.run_job, jobs, names, outputs, executor, args.jobs)
            empty = [tmp / executor / f"empty_{i}" for i in range(args.tasks)]
            few = _median(nothing, empty[: args.jobs], executor, args.jobs, args.repeats)
            many = _median(nothing, empty, executor, args.jobs, args.repeats)
            overhead = (many - few) / (args.tasks - args.jobs)  # a batch's start cancels out
            starts[executor] = few
            with_startup = seconds[executor] + (startup if executor == "ray" else 0.0)
            per_minute = 60.0 * args.batch / seconds[executor]
            per_minute_all = 60.0 * args.batch / with_startup
            rows.append((executor, per_minute, per_minute_all, 1e3 * overhead))
        ray.shutdown()
    print(f"{args.batch} models (no report), {args.jobs} workers; {args.tasks} empty items")
    print(f"{'executor':<8} | {'models/min':>10} | {'with Ray start-up':>17} | overhead/item")
    for executor, per_minute, with_startup, overhead_ms in rows:
        print(f"{executor:<8} | {per_minute:>10.1f} | {with_startup:>17.1f} | "
              f"{overhead_ms:.2f} ms")  # fmt: skip
    print(f"ray start-up (local instance, {args.jobs} CPUs): {startup:.1f} s")
    for executor, seconds_ in starts.items():
        print(f"a batch of {args.jobs} empty items, {executor}: {seconds_:.2f} s")


if __name__ == "__main__":
    main()

"""Run the items of a batch (models to generate, clips to track): the one worker pool.

Both ``skel2mjcf --betas`` and ``skel2mjcf track`` hand their items to :func:`run_batch`,
which runs ``work(item)`` for each of them

- in this process (``executor="local"``, one job),
- in a pool of ``jobs`` worker processes (``executor="local"``), or
- as one Ray task per item with 1 CPU each (``executor="ray"``), on the cluster named by
  ``ray_address`` / ``RAY_ADDRESS``, else on a local Ray instance it starts and stops.

The rules every executor follows:

- **One thread per worker.** BLAS and OpenMP are pinned to one thread in every worker
  (:data:`THREAD_ENV` set before the worker imports numpy, and ``threadpoolctl`` inside it
  when installed), so ``--jobs N`` uses N cores, not N times the BLAS threads.
- **Resume.** With ``resume=True`` an item whose output folder is complete
  (:func:`skel2mjcf.io.outputs.is_complete`) and, where the caller gives the item's stamp,
  was made by the same code, inputs and options, is skipped.
- **Retries.** An item whose ``work`` raises is run again, up to ``retries`` more times;
  then it is reported failed and the others go on.
- **Interrupts.** :func:`handle_interrupts` turns SIGINT and SIGTERM into
  :class:`Interrupted`. The runner then stops its workers (SIGTERM, then SIGKILL after
  :data:`STOP_GRACE_S`), removes the temporary folders of unfinished items and re-raises,
  so finished folders stay complete, unfinished ones are absent and no process is left.
- **Progress.** One line per finished item with done/total and an ETA, then
  :func:`format_table` of the items done, skipped, retried and failed.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import shutil
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skel2mjcf.cli.extras import missing
from skel2mjcf.cli.status import EXIT_FAILED, EXIT_OK
from skel2mjcf.io.outputs import is_complete
from skel2mjcf.processes import THREAD_ENV, child_start

EXECUTORS = ("local", "ray")
RAY_ADDRESS_ENV = "RAY_ADDRESS"
#: Ray reads this when imported: its C++ failure signal handler would take SIGTERM from this
#: process's own handling (it prints a stack trace and aborts, exit status 134 not 143).
RAY_NO_SIGNAL_HANDLER_ENV = "RAY_DISABLE_FAILURE_SIGNAL_HANDLER"
STOP_GRACE_S = 5.0  # how long stopped workers get to clean up before SIGKILL


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived; ``exit_status`` is 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


class MissingExecutor(RuntimeError):
    """``--executor ray`` without Ray installed."""


def _raise_interrupted(signum: int, _frame: Any) -> None:
    raise Interrupted(signum)


@contextmanager
def handle_interrupts() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` (main thread only)."""
    previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@dataclass
class Outcome:
    """What became of one item: ``value`` is ``work``'s result when it succeeded."""

    index: int
    name: str
    status: str = "pending"  # done | skipped | failed
    attempts: int = 0
    value: Any = None
    error: str | None = None
    seconds: float = 0.0

    @property
    def retried(self) -> bool:
        return self.attempts > 1


def pin_threads() -> None:
    """Pin BLAS / OpenMP of this process to one thread (env for libraries not yet loaded,
    ``threadpoolctl`` for those already loaded, when it is installed)."""
    os.environ.update(THREAD_ENV)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


# --- worker side -------------------------------------------------------------------------

_IN_WORK = False


def _worker_sigterm(signum: int, _frame: Any) -> None:
    if _IN_WORK:  # unwind through the item's cleanup (temporary folders), then exit
        raise Interrupted(signum)
    os._exit(128 + signum)


def _init_worker() -> None:
    signal.signal(signal.SIGTERM, _worker_sigterm)  # SIGINT is ignored from the start
    pin_threads()


def _attempt(work: Callable[[Any], Any], item: Any) -> tuple[bool, Any, float]:
    """Run ``work(item)``: (True, result, s) or (False, 'Type: message', s)."""
    start = time.perf_counter()
    try:
        return True, work(item), time.perf_counter() - start
    except Exception as exc:
        return False, f"{type(exc).__name__}: {exc}", time.perf_counter() - start


def _pool_attempt(work: Callable[[Any], Any], item: Any) -> tuple[bool, Any, float]:
    """One try of an item in a pool worker; stopped by SIGTERM, it unwinds through the
    item's cleanup and ends the worker."""
    global _IN_WORK
    _IN_WORK = True
    try:
        return _attempt(work, item)
    except Interrupted as exc:
        os._exit(exc.exit_status)
    finally:
        _IN_WORK = False


def _ray_attempt(work: Callable[[Any], Any], item: Any) -> tuple[bool, Any, float]:
    """One try of an item inside a Ray task. A task stopped by an interrupt may leave its
    temporary folder, which the runner removes (:func:`remove_partial`)."""
    pin_threads()
    return _attempt(work, item)


# --- the runner --------------------------------------------------------------------------


class _Progress:
    """Prints one line per finished item: ``[done/total] text (ETA ...)``."""

    def __init__(self, total: int, skipped: int, describe: Callable[[Outcome], str]) -> None:
        self.total, self.done, self.to_run = total, skipped, total - skipped
        self.finished_run = 0
        self.start = time.perf_counter()
        self.describe = describe

    def __call__(self, outcome: Outcome) -> None:
        if self.total == 1:  # a single item: the command prints its result itself
            return
        self.done += 1
        self.finished_run += 1
        left = self.to_run - self.finished_run
        elapsed = time.perf_counter() - self.start
        eta = f", ETA {_clock(elapsed / self.finished_run * left)}" if left else ""
        print(f"[{self.done}/{self.total}] {self.describe(outcome)}{eta}", flush=True)


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def say_remade(folders: Sequence[Path], stamps: Sequence[dict | None]) -> None:
    """Print which finished ``folders`` ``--resume`` runs again because another build of
    skel2mjcf, other inputs or other options made them (their stamp is not ``stamps``')."""
    remade = [str(f) for f, made in zip(folders, stamps, strict=True)
              if is_complete(f) and not is_complete(f, made)]  # fmt: skip
    if remade:
        print(f"--resume: {len(remade)} finished folder(s) made by other code, inputs or "
              f"options are made again: {', '.join(remade[:3])}"
              + (" ..." if len(remade) > 3 else ""))  # fmt: skip


def run_batch(
    work: Callable[[Any], Any],
    items: Sequence[Any],
    names: Sequence[str],
    outputs: Sequence[Path],
    *,
    describe: Callable[[Outcome], str],
    executor: str = "local",
    jobs: int = 1,
    retries: int = 1,
    resume: bool = False,
    ray_address: str | None = None,
    stamps: Sequence[dict | None] | None = None,
) -> list[Outcome]:
    """Run ``work`` (a picklable top-level function) on every item; returns the outcomes
    in item order. ``outputs[i]`` is the folder item ``i`` writes (atomically, see
    :func:`skel2mjcf.io.outputs.atomic_folder`): used by ``resume`` and to clean up after an
    interrupt; ``stamps[i]`` (:func:`skel2mjcf.io.outputs.stamp`) what must have made a
    folder that ``resume`` keeps. ``describe(outcome)`` is the progress text of a finished
    item (done or failed). Raises :class:`Interrupted` after stopping the workers."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor {executor!r}: expected one of {', '.join(EXECUTORS)}")
    outcomes = [Outcome(i, name) for i, name in enumerate(names)]
    todo = []
    made_by = list(stamps) if stamps is not None else [None] * len(outputs)
    for outcome, folder, made in zip(outcomes, outputs, made_by, strict=True):
        if resume and is_complete(folder, made):
            outcome.status = "skipped"
        else:
            todo.append(outcome.index)
    progress = _Progress(len(items), len(items) - len(todo), describe)
    try:
        if todo and executor == "ray":
            _run_ray(work, items, outcomes, todo, jobs, retries, ray_address, progress)
        elif todo and (jobs <= 1 or len(todo) == 1):
            _run_here(work, items, outcomes, todo, retries, progress)
        elif todo:
            _run_pool(work, items, outcomes, todo, jobs, retries, progress, outputs)
    except BaseException:
        for outcome, folder in zip(outcomes, outputs, strict=True):
            if outcome.status == "pending":
                remove_partial(folder)
        raise
    return outcomes


def remove_partial(folder: Path) -> None:
    """Remove what an unfinished item may have left: ``.<name>.tmp-*`` beside ``folder``."""
    folder = Path(folder)
    if folder.parent.is_dir():
        for tmp in folder.parent.glob(f".{folder.name}.tmp-*"):
            shutil.rmtree(tmp, ignore_errors=True)


def _record(
    outcome: Outcome, result: tuple[bool, Any, float], retries: int, progress: _Progress
) -> bool:
    """Store one attempt's result; True when the item should be run again."""
    ok, value, seconds = result
    outcome.attempts += 1
    outcome.seconds += seconds
    if ok:
        outcome.status, outcome.value, outcome.error = "done", value, None
    elif outcome.attempts <= retries:
        outcome.error = value
        return True
    else:
        outcome.status, outcome.error = "failed", value
    progress(outcome)
    return False


def _run_here(work, items, outcomes, todo, retries, progress) -> None:
    for index in todo:
        while _record(outcomes[index], _attempt(work, items[index]), retries, progress):
            pass


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop the pool's workers now: SIGTERM, then SIGKILL for any still alive after the grace."""
    # ProcessPoolExecutor has no public way to stop its workers before Python 3.14
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
    pool.shutdown(wait=False, cancel_futures=True)


def _new_pool(jobs: int) -> ProcessPoolExecutor:
    # spawn: workers import numpy afresh under THREAD_ENV (fork would inherit BLAS threads)
    context = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(jobs, mp_context=context, initializer=_init_worker)


def _run_pool(work, items, outcomes, todo, jobs, retries, progress, outputs) -> None:
    queue = list(todo)
    pool = _new_pool(jobs)
    running: dict[Future, int] = {}
    try:
        while queue or running:
            while queue and len(running) < 2 * jobs:  # one queued per worker hides latency
                index = queue.pop(0)
                with child_start():  # workers start on demand, at submit
                    running[pool.submit(_pool_attempt, work, items[index])] = index
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            if any(isinstance(f.exception(), BrokenProcessPool) for f in finished):
                finished = set(running)  # a worker died: every item in flight lost its try
                _stop_pool(pool)
                pool = _new_pool(jobs)
            for future in finished:
                index = running.pop(future)
                error = future.exception()
                if error is None:
                    result = future.result()
                else:
                    result = (False, f"worker process died ({type(error).__name__})", 0.0)
                    # its folder may be complete while the worker still ran: this run wrote it
                    # (resume skips complete folders up front), and the rerun writes it anew
                    if is_complete(outputs[index]):
                        shutil.rmtree(outputs[index])
                if _record(outcomes[index], result, retries, progress):
                    queue.insert(0, index)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _ray_module():
    """Import Ray with its failure signal handler off in this process only (the variable
    is set while importing, so the local instance's workers keep theirs)."""
    previous = os.environ.get(RAY_NO_SIGNAL_HANDLER_ENV)
    os.environ[RAY_NO_SIGNAL_HANDLER_ENV] = "1"
    try:
        import ray
    except ImportError:
        raise MissingExecutor(missing("cluster")) from None
    finally:
        if previous is None:
            os.environ.pop(RAY_NO_SIGNAL_HANDLER_ENV)
        else:
            os.environ[RAY_NO_SIGNAL_HANDLER_ENV] = previous
    return ray


def _connect_ray(ray, address: str | None, jobs: int) -> None:
    """Connect to the Ray cluster at ``address`` (or ``RAY_ADDRESS``), else start a local
    Ray instance of ``jobs`` CPUs; this process keeps its SIGINT / SIGTERM handling."""
    import logging

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    address = address or os.environ.get(RAY_ADDRESS_ENV)
    try:
        ray.init(
            address=address,
            num_cpus=None if address else jobs,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.ERROR,
            runtime_env={"env_vars": dict(THREAD_ENV)},
        )
    except SystemExit:  # Ray's own SIGTERM handler, active while it starts
        raise Interrupted(signal.SIGTERM) from None
    finally:
        for signum, handler in handlers.items():  # Ray replaces them with its own
            signal.signal(signum, handler)


class _DeferredSignals:
    """Records SIGINT / SIGTERM instead of raising: Ray's blocking calls turn an exception
    raised by a signal handler into a SystemError, so the loop polls :meth:`check`."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, _frame: Any) -> None:
        self.signum = self.signum or signum

    def check(self) -> None:
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextmanager
def _deferred_signals() -> Iterator[_DeferredSignals]:
    deferred = _DeferredSignals()
    previous = {s: signal.signal(s, deferred) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield deferred
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run_ray(work, items, outcomes, todo, jobs, retries, ray_address, progress) -> None:
    ray = _ray_module()
    started = not ray.is_initialized()
    running: dict = {}
    with _deferred_signals() as deferred:
        try:
            if started:
                _connect_ray(ray, ray_address, jobs)
            task = ray.remote(num_cpus=1, max_retries=0)(_ray_attempt)
            running = {task.remote(work, items[i]): i for i in todo}
            while running:
                deferred.check()
                finished, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
                for ref in finished:
                    index = running.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # the worker died or Ray failed the task
                        result = (False, f"{type(exc).__name__}: {exc}".splitlines()[0], 0.0)
                    if _record(outcomes[index], result, retries, progress):
                        running[task.remote(work, items[index])] = index
        except BaseException:
            if not started:  # on a cluster: stop this run's tasks; a local instance just stops
                for ref in running:
                    ray.cancel(ref, force=True)
            raise
        finally:
            if started:
                ray.shutdown()
                _stop_own_ray_processes()


def ray_session_processes(pid: int) -> list[int]:
    """Running processes of the local Ray instance that process ``pid`` started: their
    command lines name its session folder, ``.../session_<date>_<pid>/`` (Linux /proc)."""
    tag = f"_{pid}/"
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        _, _, rest = text.partition("/session_")
        if tag in rest.split(" ", 1)[0] + "/" and _running(int(cmdline.parent.name)):
            found.append(int(cmdline.parent.name))
    return found


def _stop_own_ray_processes() -> None:
    """Stop what is left of the local Ray instance this process started, e.g. after an
    interrupt while Ray was still starting (then ``ray.shutdown`` does not know all of it)."""
    pids = ray_session_processes(os.getpid())
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + STOP_GRACE_S
        while sig == signal.SIGTERM and time.monotonic() < deadline and any(map(_running, pids)):
            time.sleep(0.1)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (Linux /proc)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def format_table(outcomes: Sequence[Outcome]) -> str:
    """The final table: how many items were done, skipped, retried and failed, naming the
    retried ones and giving each failure's error."""
    by = {s: [o for o in outcomes if o.status == s] for s in ("done", "skipped", "failed")}
    retried = [o for o in outcomes if o.retried]
    counts = {"done": by["done"], "skipped": by["skipped"], "retried": retried}
    lines = [f"{label:<8} {len(group):>5}" for label, group in counts.items()]
    if retried:
        lines[2] += "  " + ", ".join(o.name for o in retried)
    lines.append(f"{'failed':<8} {len(by['failed']):>5}")
    for outcome in by["failed"]:
        lines.append(f"  {outcome.name}: {outcome.error} ({outcome.attempts} attempts)")
    return "\n".join(lines)


def exit_status(outcomes: Sequence[Outcome]) -> int:
    """0 when every item is done or skipped, 1 when some failed."""
    return EXIT_FAILED if any(o.status == "failed" for o in outcomes) else EXIT_OK


def report_interrupt(exc: Interrupted, prog: str) -> int:
    """Print the one line an interrupted command ends with; returns its exit status."""
    print(f"{prog}: interrupted by {exc}; finished folders are complete", file=sys.stderr)
    return exc.exit_status

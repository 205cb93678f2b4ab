"""A worker process that dies (``os._exit``, SIGKILL) in the middle of a batch: its item is
retried, then reported failed with a clear message, the other items finish, and the
command's exit status says that some failed.

The work functions live here, at module level, so that the spawned workers can import them.
A worker's death costs every item still in flight its try, so each test orders the deaths
and the other items' work through files on disk (an item waits for the files it names, then
a moment more for the runner to hear of them), never through timing alone.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from skel2mjcf.cli import generate
from skel2mjcf.cli.batch import exit_status, format_table, run_batch
from skel2mjcf.cli.main import main
from skel2mjcf.cli.status import EXIT_FAILED, EXIT_OK
from skel2mjcf.io.outputs import atomic_folder, is_complete

WAIT_S = 120.0  # bound on a dying item's wait for the others (shared, busy machine)
SETTLE_S = 1.0  # for the others' results to reach the runner
DIED = "worker process died (BrokenProcessPool)"
#: The models of the command test: three β rows, the middle one's worker dies.
MODELS = ("b_000", "b_001", "b_002")


def _die(how: str) -> None:
    if how == "exit":
        os._exit(3)
    os.kill(os.getpid(), signal.SIGKILL)


def _after(paths: list[str]) -> None:
    """Return once every path in ``paths`` is a complete folder or a file, and a moment
    later (for what was written there to be heard of)."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and not all(
        is_complete(p) or Path(p).is_file() for p in paths
    ):
        time.sleep(0.05)
    time.sleep(SETTLE_S)


def write_or_die(item: tuple[str, list[str], str | None]) -> str:
    """Once the paths ``item[1]`` are there (:func:`_after`), write the folder ``item[0]``
    (one file), or die as ``item[2]`` says: "exit", "kill" (SIGKILL), or "kill-once" at
    once, the first time only (leaving a marker file ``<folder>.died`` just before)."""
    folder, after, how = item
    if how == "kill-once":
        marker = Path(f"{folder}.died")
        if not marker.exists():
            marker.write_text("")
            _die("kill")
    elif after:
        _after(after)
    if how in ("exit", "kill"):
        _die(how)
    with atomic_folder(folder) as tmp:
        (tmp / "value.txt").write_text(Path(folder).name)
    return Path(folder).name


def _run(tmp_path: Path, items: list[tuple[str, list[str], str | None]], **options):
    """The batch of :func:`write_or_die` items (folder name, paths to wait for, how to die)
    under ``tmp_path``."""
    names = [name for name, _, _ in items]
    work = [(str(tmp_path / n), [str(tmp_path / a) for a in after], how)
            for n, after, how in items]  # fmt: skip
    return run_batch(write_or_die, work, names, [tmp_path / n for n in names],
                     describe=lambda o: o.name, **options)  # fmt: skip


@pytest.mark.parametrize("how", ["exit", "kill"])
def test_a_dying_worker_fails_its_item_and_the_others_finish(tmp_path, how) -> None:
    """A worker that ends with ``os._exit`` or is killed (SIGKILL) while on an item: the
    item is tried again in a new pool (``retries=1``), then reported failed as "worker
    process died (BrokenProcessPool)", with nothing of it left on disk; the other items are
    done, once each, and the batch's exit status is 1."""
    items = [("a", [], None), ("dies", ["a", "b"], how), ("b", [], None)]
    outcomes = _run(tmp_path, items, jobs=2, retries=1)
    assert [o.status for o in outcomes] == ["done", "failed", "done"]
    assert [o.attempts for o in outcomes] == [1, 2, 1]
    assert outcomes[1].error == DIED
    assert is_complete(tmp_path / "a") and is_complete(tmp_path / "b")
    assert not (tmp_path / "dies").exists() and not list(tmp_path.glob(".*tmp-*"))
    assert exit_status(outcomes) == EXIT_FAILED
    assert format_table(outcomes).splitlines()[-1] == f"  dies: {DIED} (2 attempts)"


def test_a_worker_that_dies_once_is_retried_with_the_items_it_took_down(tmp_path) -> None:
    """A worker killed once, while three other items are in flight (one running in the
    other worker, two queued; each waits for the death before it writes anything): those
    three lost their try, and they and the dead one's item are run again and done, once
    more each; the item not yet handed to the pool runs once; the batch succeeds."""
    after = ["dies.died"]
    items = [("dies", [], "kill-once"), *[(n, after, None) for n in "abcd"]]
    outcomes = _run(tmp_path, items, jobs=2, retries=1)
    assert [o.status for o in outcomes] == ["done"] * 5
    assert [o.attempts for o in outcomes] == [2, 2, 2, 2, 1]
    assert all(is_complete(tmp_path / n) for n, _, _ in items)
    assert exit_status(outcomes) == EXIT_OK


def generate_or_die(job):
    """``skel2mjcf --betas``'s work, except that the worker of the middle model dies once
    the other two are done (each leaves a file ``<name>.done`` beside the output folder
    when its work has returned)."""
    beside = Path(job.out).parent
    if job.name == MODELS[1]:
        _after([str(beside / f"{n}.done") for n in (MODELS[0], MODELS[2])])
        _die("exit")
    result = generate.run_job(job)
    (beside / f"{job.name}.done").write_text("")
    return result


def test_generation_reports_a_dead_worker_and_exits_1(tmp_path, monkeypatch, capsys) -> None:
    """``skel2mjcf --betas`` with two worker processes, one of which dies on its model:
    the other models are written, the dead one's is reported failed (its progress line and
    the final table say the worker process died), and the command exits with status 1."""
    np.save(tmp_path / "b.npy", np.linspace(-0.5, 0.5, 30).reshape(3, 10))
    monkeypatch.setattr(generate, "run_job", generate_or_die)
    out = tmp_path / "out"
    argv = ["--betas", str(tmp_path / "b.npy"), "--out", str(out), "--no-report", "--jobs", "2"]
    assert main(argv) == EXIT_FAILED
    stdout = capsys.readouterr().out
    assert f"{MODELS[1]}: FAILED ({DIED})" in stdout
    assert f"  {MODELS[1]}: {DIED} (2 attempts)" in stdout.splitlines()
    assert "2 of 3 models written" in stdout
    assert is_complete(out / MODELS[0]) and is_complete(out / MODELS[2])
    assert not (out / MODELS[1]).exists() and not list(out.glob(".*tmp-*"))


def write_then_die_once(item: tuple[str, bool]) -> str:
    """Write the folder ``item[0]``; if ``item[1]``, then, the first time only, die before
    returning (the folder is complete but its result never reaches the runner)."""
    folder, dies = item
    with atomic_folder(folder) as tmp:
        (tmp / "value.txt").write_text(Path(folder).name)
    marker = Path(f"{folder}.died")
    if dies and not marker.exists():
        marker.write_text("")
        _die("kill")
    return Path(folder).name


def test_a_folder_written_by_a_worker_that_then_died_is_written_again(tmp_path) -> None:
    """A worker killed after its item's folder is complete but before the result is sent:
    the item lost its try with the pool, and its rerun writes the folder anew instead of
    failing on "already exists"; the batch succeeds. (The other item may lose its try
    too, depending on when the pool breaks, and is then rerun the same way.)"""
    names = ["late", "other"]
    work = [(str(tmp_path / "late"), True), (str(tmp_path / "other"), False)]
    outcomes = run_batch(write_then_die_once, work, names, [tmp_path / n for n in names],
                         describe=lambda o: o.name, jobs=2, retries=1)  # fmt: skip
    assert [o.status for o in outcomes] == ["done", "done"], [o.error for o in outcomes]
    assert outcomes[0].attempts == 2
    assert all((tmp_path / n / "value.txt").read_text() == n for n in names)
    assert exit_status(outcomes) == EXIT_OK

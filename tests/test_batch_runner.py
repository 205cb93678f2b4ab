"""The batch runner on its own: retries, failures, resume, one BLAS thread per worker."""

from __future__ import annotations

import pytest
from batch_work import blas_threads, write_or_raise

from skel2mjcf.cli.batch import exit_status, format_table, run_batch
from skel2mjcf.io.outputs import is_complete


def _run(tmp_path, fail: set[str], **options):
    names = ["a", "b", "c"]
    items = [(str(tmp_path / n), n in fail) for n in names]
    return run_batch(
        write_or_raise, items, names, [tmp_path / n for n in names],
        describe=lambda o: o.name, **options,
    )  # fmt: skip


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_raising_item_is_retried_then_reported_while_the_others_finish(tmp_path, jobs):
    outcomes = _run(tmp_path, {"b"}, jobs=jobs, retries=2)
    assert [o.status for o in outcomes] == ["done", "failed", "done"]
    assert [o.attempts for o in outcomes] == [1, 3, 1]
    assert outcomes[1].error == "RuntimeError: cannot make b"
    assert is_complete(tmp_path / "a") and is_complete(tmp_path / "c")
    assert not (tmp_path / "b").exists()
    assert exit_status(outcomes) == 1
    table = format_table(outcomes).splitlines()
    assert table[:4] == [
        "done         2", "skipped      0", "retried      1  b", "failed       1",
    ]  # fmt: skip
    assert table[4] == "  b: RuntimeError: cannot make b (3 attempts)"


def test_resume_skips_complete_folders_only(tmp_path):
    _run(tmp_path, set())
    (tmp_path / "c" / "value.txt").write_text("truncated")  # no longer what the marker lists
    outcomes = _run(tmp_path, set(), resume=True, retries=0)
    assert [o.status for o in outcomes] == ["skipped", "skipped", "failed"]
    assert "already exists" in outcomes[2].error  # redone (and refused: no force)
    assert exit_status(outcomes) == 1


def test_zero_retries_fails_at_once(tmp_path):
    outcomes = _run(tmp_path, {"a"}, retries=0)
    assert outcomes[0].attempts == 1 and outcomes[0].status == "failed"


def test_workers_use_one_blas_thread(tmp_path):
    pytest.importorskip(
        "threadpoolctl", reason="threadpoolctl is not installed (pip install skel2mjcf[cluster])"
    )
    outcomes = run_batch(
        blas_threads, [0, 1], ["x", "y"], [tmp_path / "x", tmp_path / "y"],
        describe=lambda o: o.name, jobs=2,
    )  # fmt: skip
    assert [o.value for o in outcomes] == [(1, "1"), (1, "1")]

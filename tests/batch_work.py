"""Work functions for the batch-runner tests (importable by worker processes)."""

from __future__ import annotations

import os
from pathlib import Path

from skel2mjcf.io.outputs import atomic_folder


def write_or_raise(item: tuple[str, bool]) -> str:
    """Write the folder ``item[0]`` (one file) unless ``item[1]`` asks to raise."""
    folder, fail = item
    if fail:
        raise RuntimeError(f"cannot make {Path(folder).name}")
    with atomic_folder(folder) as tmp:
        (tmp / "value.txt").write_text(Path(folder).name)
    return Path(folder).name


def blas_threads(_item: object) -> tuple[int, str | None]:
    """The BLAS thread count threadpoolctl sees in this process, and OPENBLAS_NUM_THREADS."""
    import numpy as np  # noqa: F401  (loads the BLAS)
    from threadpoolctl import threadpool_info

    blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    return max(blas), os.environ.get("OPENBLAS_NUM_THREADS")

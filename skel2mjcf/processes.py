"""Child processes (batch workers, a video's renderer): what they inherit when they start.

A child must not pick up BLAS / OpenMP threads of its own (the batch runs one item per core)
nor the terminal's Ctrl-C, which only the parent handles, by stopping its children.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: The environment that pins BLAS / OpenMP to one thread, set before numpy loads.
THREAD_ENV = {
    name: "1"
    for name in (
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "BLIS_NUM_THREADS",
        "VECLIB_MAXIMUM_THREADS",
        "NUMEXPR_NUM_THREADS",
    )
}


@contextmanager
def child_start() -> Iterator[None]:
    """While child processes (workers, a video's renderer) start, for them to inherit:
    :data:`THREAD_ENV` in ``os.environ``, and SIGINT ignored (from the main thread), so that
    a Ctrl-C, which the terminal sends to every process of the group, reaches only this
    process (which then stops its children), even while a child is still importing."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)
    main_thread = threading.current_thread() is threading.main_thread()
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        yield
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, sigint)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value

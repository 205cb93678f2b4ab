"""``activations.png``: static optimisation's muscle activations over a tracked clip.

Top: the vertical ground reaction force on each foot (body weights, from the run's
``grf.csv``), which marks the stances; below: one row per muscle (at most
:data:`MAX_ROWS`: the right side's when there are more), activation 0..1 as grey level.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

MAX_ROWS = 60


def plot_activations(
    time: np.ndarray,
    activations: np.ndarray,
    muscles: tuple[str, ...],
    grf: np.ndarray | None,
    path: Path,
) -> Path:
    """Draw ``activations`` (T, M) at ``time`` (T,) s into ``path``; ``grf`` (F, 3): time
    s, right and left vertical force in body weights, or None. Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(range(len(muscles)))
    if len(rows) > MAX_ROWS:
        rows = [k for k in rows if muscles[k].endswith("_r")][:MAX_ROWS]
    fig, (top, bottom) = plt.subplots(
        2, 1, sharex=True, figsize=(10, 2.0 + 0.16 * len(rows)),
        gridspec_kw={"height_ratios": [1.6, 0.16 * len(rows)]},
    )  # fmt: skip
    if grf is not None:
        top.plot(grf[:, 0], grf[:, 1], label="right foot")
        top.plot(grf[:, 0], grf[:, 2], label="left foot")
        top.legend(loc="upper right", fontsize=7)
    top.set_ylabel("vertical GRF (BW)")
    image = bottom.imshow(
        activations[:, rows].T, aspect="auto", cmap="Greys", vmin=0.0, vmax=1.0,
        interpolation="nearest", extent=(time[0], time[-1], len(rows) - 0.5, -0.5),
    )  # fmt: skip
    bottom.set_yticks(range(len(rows)), [muscles[k] for k in rows], fontsize=6)
    bottom.set_xlabel("time (s)")
    fig.colorbar(image, ax=bottom, label="activation", fraction=0.02)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

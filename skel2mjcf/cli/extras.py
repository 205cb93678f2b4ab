"""Optional features and the extras that install them, checked before any work starts.

A command that needs an optional package asks :func:`missing` up front, so a core install
either skips the feature with a one-line note or exits with one line naming the extra,
never with an ImportError after minutes of work.
"""

from __future__ import annotations

from importlib.util import find_spec

#: feature -> (extra, the modules it needs, what it is for)
EXTRAS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "plot": ("plot", ("matplotlib",), "plots of tracking errors"),
    "video": ("video", ("imageio", "imageio_ffmpeg"), "mp4 videos"),
    "opensim": ("opensim", ("opensim",), "OpenSim models"),
    "compare": ("compare", ("body_models",), "the cross-check against body-models"),
    "cluster": ("cluster", ("ray",), "--executor ray"),
    "dataset": ("dataset", ("h5py",), "expert datasets"),
}


def missing(feature: str) -> str | None:
    """None when ``feature``'s packages are importable, else the one-line install hint."""
    extra, modules, what = EXTRAS[feature]
    absent = [m for m in modules if find_spec(m) is None]
    if not absent:
        return None
    return f"{what}: {' and '.join(absent)} not installed (pip install 'skel2mjcf[{extra}]')"

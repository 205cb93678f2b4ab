"""A picture of the synthetic stand-in: translucent skin over the bones, front and side.

Orthographic views drawn with matplotlib (an optional dependency, imported inside) as
depth-sorted, Lambert-shaded triangles. Columns: front and side view of β = 0, then a few
other β (tall/short, heavy/slim). Rows: male and female.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: (label, β) of the columns drawn after β = 0.
PREVIEW_BETAS: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("β0 = +2 (tall)", (2.0,) + (0.0,) * 9),
    ("β0 = -2 (short)", (-2.0,) + (0.0,) * 9),
    ("β1 = +2 (heavy)", (0.0, 2.0) + (0.0,) * 8),
    ("β1 = -2 (slim)", (0.0, -2.0) + (0.0,) * 8),
)


def _draw(ax, verts: np.ndarray, faces: np.ndarray, view: str, color, alpha: float) -> None:
    """Draw one mesh on ``ax``: ``view`` 'front' (looking at the face) or 'side' (its left)."""
    from matplotlib.collections import PolyCollection

    if view == "front":
        screen, depth = verts[:, [0, 1]], verts[:, 2]
    else:  # seen from the body's left (+X): forward (+Z) points to the right of the image
        screen, depth = np.stack([verts[:, 2], verts[:, 1]], axis=1), verts[:, 0]
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    eye = np.array([0.0, 0.0, 1.0]) if view == "front" else np.array([1.0, 0.0, 0.0])
    light = eye + np.array([0.3, 0.5, 0.0]) if view == "front" else eye + np.array([0, 0.5, 0.3])
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.clip(normal @ light, 0.0, 1.0)
    order = np.argsort(depth[faces].mean(axis=1))
    rgb = np.clip(np.asarray(color)[None] * shade[order, None], 0.0, 1.0)
    colors = np.concatenate([rgb, np.full((len(order), 1), alpha)], axis=1)
    ax.add_collection(PolyCollection(screen[faces[order]], facecolors=colors, edgecolors="none"))


def render_preview(
    path: str | Path, dpi: int = 110, genders: tuple[str, ...] = ("male", "female")
) -> Path:
    """Render the stand-in (one row per gender, several β) to the PNG ``path``; returns it."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError("render_preview needs matplotlib: pip install skel2mjcf[plot]") from exc
    from skel2mjcf.skel.forward import SkelReference
    from skel2mjcf.skel.source import load_model

    columns = [("β = 0", (0.0,) * 10, "front"), ("β = 0", (0.0,) * 10, "side")]
    columns += [(label, beta, "front") for label, beta in PREVIEW_BETAS]
    widths = [2.0 if view == "front" else 0.8 for *_, view in columns]
    fig, axes = plt.subplots(
        len(genders), len(columns), figsize=(1.6 * sum(widths), 3.6 * len(genders)),
        gridspec_kw={"width_ratios": widths}, squeeze=False,
    )  # fmt: skip
    for row, gender in enumerate(genders):
        model = load_model(None, gender)
        reference = SkelReference(model)
        for col, (label, beta, view) in enumerate(columns):
            ax = axes[row, col]
            betas = np.asarray(beta)[None]
            skin = reference.shaped_vertices(betas)[0]
            bones = reference.aligned_skeleton(betas)[0]
            _draw(ax, bones, model.skel_template_f, view, (0.95, 0.92, 0.82), 1.0)
            _draw(ax, skin, model.skin_template_f, view, (0.80, 0.55, 0.45), 0.30)
            half = 1.0 if view == "front" else 0.4
            ax.set_xlim(-half, half)
            ax.set_ylim(-1.1, 0.9)
            ax.set_aspect("equal")
            ax.axis("off")
            ax.set_title(f"{gender}, {label}" + (" (side)" if view == "side" else ""), fontsize=8)
    fig.suptitle("skel2mjcf synthetic stand-in body model (not SKEL)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path

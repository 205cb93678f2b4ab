"""Rebuilding the committed skin mesh from the recipe reproduces it."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.synthetic.model_dict import load_skin_mesh


def test_rebuild_matches_committed_mesh():
    pytest.importorskip(
        "skimage", reason="scikit-image is not installed (pip install skel2mjcf[build-synthetic])"
    )
    pytest.importorskip(
        "fast_simplification",
        reason="fast-simplification is not installed (pip install skel2mjcf[build-synthetic])",
    )
    from skel2mjcf.synthetic.rebuild import rebuild_skin_mesh

    verts, faces = rebuild_skin_mesh("female")
    stored_verts, stored_faces = load_skin_mesh("female")
    assert np.array_equal(faces, stored_faces)
    assert np.abs(verts - stored_verts).max() < 1e-6

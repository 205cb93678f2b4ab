"""The preview picture of the synthetic stand-in renders (needs matplotlib)."""

from __future__ import annotations

import pytest


def test_render_preview_writes_a_png(tmp_path):
    pytest.importorskip(
        "matplotlib", reason="matplotlib is not installed (pip install skel2mjcf[plot])"
    )
    from skel2mjcf.synthetic.preview import render_preview

    path = render_preview(tmp_path / "standin.png", dpi=30, genders=("female",))
    data = path.read_bytes()
    assert data[:4] == b"\x89PNG" and len(data) > 5000

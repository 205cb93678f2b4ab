"""The tracking video is lit so that the body stands out (needs an OpenGL backend)."""

from __future__ import annotations

import numpy as np
import pytest
from tracking_fixtures import walk, walk_body

from skel2mjcf.render import BACKGROUND_GREY, RenderUnavailable
from skel2mjcf.tracking.tracker import scene_model
from skel2mjcf.tracking.video import HEIGHT, WIDTH, render_frames


def test_frames_are_bright_and_the_body_stands_out() -> None:
    model, _ = scene_model(walk_body())
    qpos = walk_body().mapping.qpos_from_skel(walk().poses[20:21], walk().trans[20:21])
    try:
        frame = render_frames(model, qpos)[0]
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    assert frame.shape == (HEIGHT, WIDTH, 3)
    grey = frame.mean(axis=2)
    sky = grey[: HEIGHT // 5]  # above the body's head
    assert np.median(sky) == pytest.approx(255 * BACKGROUND_GREY, abs=2)
    floor = np.median(grey[-HEIGHT // 10 :])
    body = np.percentile(grey[HEIGHT // 5 :], 99)  # the lit skin, the brightest part
    assert grey.mean() > 100  # 17.6 with the default headlight and dark background
    assert body - floor > 80  # the lit body against the floor

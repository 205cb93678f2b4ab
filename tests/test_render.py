"""Offscreen pictures: what is drawn for each mode, the PNG writer, ``skel2mjcf render``."""

from __future__ import annotations

import functools
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from skel2mjcf import build
from skel2mjcf.cli.main import main
from skel2mjcf.viz.render import BACKGROUND_GREY, RenderUnavailable, render_qpos, save_png

BACKGROUND = int(255 * BACKGROUND_GREY)


@functools.lru_cache(maxsize=1)
def _built():
    return build(np.zeros(10), collision=None, actuators="none")


def _render(show: str) -> np.ndarray:
    built = _built()
    qpos = built.mapping.qpos_from_skel(np.zeros((1, 46)), np.zeros((1, 3)))
    try:
        return render_qpos(built.compile(), qpos, show=show, width=96, height=128)[0]
    except RenderUnavailable as exc:
        pytest.skip(str(exc))


def _coverage(image: np.ndarray) -> float:
    return float(np.mean(np.any(image != BACKGROUND, axis=-1)))


def test_modes_draw_what_they_say() -> None:
    skin, bones, both = (_render(show) for show in ("skin", "bones", "both"))
    assert 0.05 < _coverage(skin[0]) < 0.6  # the body fills part of the front view
    assert 0.0 < _coverage(bones[0]) < 0.8 * _coverage(skin[0])  # bones lie inside the skin
    assert _coverage(both[0]) == pytest.approx(_coverage(skin[0]), abs=0.02)
    assert not np.array_equal(both[0], skin[0])  # translucent skin shows the bones
    # T pose: the front view is wider than the side view.
    width = [np.ptp(np.flatnonzero(np.any(v != BACKGROUND, axis=(0, 2)))) for v in skin]
    assert width[0] > 1.5 * width[1]


def test_png_writer_round_trip(tmp_path: Path) -> None:
    image = np.random.default_rng(0).integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    data = save_png(tmp_path / "x.png", image).read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (7, 5)
    start = data.index(b"IDAT") + 4
    length = struct.unpack(">I", data[start - 8 : start - 4])[0]
    raw = zlib.decompress(data[start : start + length])
    rows = np.frombuffer(raw, np.uint8).reshape(5, 1 + 7 * 3)
    assert np.all(rows[:, 0] == 0)
    np.testing.assert_array_equal(rows[:, 1:].reshape(5, 7, 3), image)


def test_render_command_writes_pictures(tmp_path: Path, capsys) -> None:
    _render("skin")  # skips when no GL backend
    status = main(["render", "--preset", "rest,stride", "--size", "64x80", "--out", str(tmp_path)])
    assert status == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rest.png", "sheet.png", "stride.png"]
    assert "sheet.png" in capsys.readouterr().out


def test_render_command_rejects_bad_input(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "poses.npy"
    np.save(bad, np.zeros((2, 45)))
    assert main(["render", "--poses", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "expected finite SKEL poses of shape (P, 46)" in capsys.readouterr().err
    assert main(["render", "--preset", "moonwalk"]) == 2
    assert "unknown preset(s) moonwalk" in capsys.readouterr().err
    rows = tmp_path / "two.npy"
    np.save(rows, np.zeros((2, 10)))
    assert main(["render", "--betas", str(rows), "--out", str(tmp_path / "o")]) == 2
    assert "2 β rows; render draws one body" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()

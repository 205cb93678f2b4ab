"""Comparing simulated ground reaction forces with force plates: reading, feet, statistics."""

from __future__ import annotations

import numpy as np
import pytest

from skel2mjcf.tracking.force_plates import (
    best_lag,
    compare_vertical,
    correlation,
    plates_by_side,
    plates_from_loads,
    read_force_plates,
)

PLATE_COLUMNS = [f"{p}ground_force_{k}{a}" for p in ("", "1_") for k in "vp" for a in "xyz"]


def _stance(times: np.ndarray, start: float, period: float = 1.2) -> np.ndarray:
    """A walking-like vertical force (BW): half-sine bumps of 0.7 s every ``period`` s."""
    phase = np.mod(times - start, period)
    return np.where(phase < 0.7, 1.1 * np.sin(np.pi * phase / 0.7), 0.0)


def _write_plates(path, times, right, left, right_z=0.12, left_z=-0.06, stated_rows=None):
    """An OpenSim-style grf .mot: plate "" under the foot at OpenSim z = ``right_z``."""
    rows = []
    for t, r, lf in zip(times, right, left, strict=True):
        rows.append([t, 0, r, 0, 0.4, 0, right_z, 0, lf, 0, 0.6, 0, left_z])
    header = f"grf\nversion=1\nnRows={stated_rows or len(rows)}\nnColumns=13\nendheader\n"
    text = header + "\t".join(["time", *PLATE_COLUMNS]) + "\n"
    text += "\n".join("\t".join(f"{v:.6f}" for v in row) for row in rows) + "\n"
    path.write_text(text)


def test_reads_plates_and_assigns_them_by_side(tmp_path) -> None:
    times = np.linspace(0, 2.5, 1501)
    right, left = 700 * _stance(times, 0.0), 700 * _stance(times, 0.6)
    # the header states more rows than the file has, as in some public files
    _write_plates(tmp_path / "a.mot", times, right, left, stated_rows=9999)
    plates = read_force_plates(tmp_path / "a.mot")
    assert set(plates.force) == {"", "1_"}
    np.testing.assert_allclose(plates.force[""][:, 1], right, atol=1e-5)
    np.testing.assert_allclose(plates.times, times, atol=1e-6)
    assert plates_by_side(plates) == {"right": "", "left": "1_"}
    # the plate further toward +Z is the right foot's, whatever its prefix
    _write_plates(tmp_path / "b.mot", times, right, left, right_z=-0.1, left_z=0.1)
    assert plates_by_side(read_force_plates(tmp_path / "b.mot")) == {"right": "1_", "left": ""}


def test_loads_file_names_each_foots_plate(tmp_path) -> None:
    forces = "".join(
        f"<ExternalForce name='f{k}'><applied_to_body> calcn_{s} </applied_to_body>"
        f"<force_identifier> {p}ground_force_v </force_identifier></ExternalForce>"
        for k, (s, p) in enumerate((("l", ""), ("r", "1_")))
    )
    (tmp_path / "loads.xml").write_text(
        f"<OpenSimDocument><ExternalLoads><objects>{forces}</objects></ExternalLoads>"
        "</OpenSimDocument>"
    )
    assert plates_from_loads(tmp_path / "loads.xml") == {"right": "1_", "left": ""}
    (tmp_path / "bad.xml").write_text("<OpenSimDocument/>")
    with pytest.raises(ValueError, match="calcn_r and calcn_l"):
        plates_from_loads(tmp_path / "bad.xml")


def test_not_a_plate_file_is_a_clear_error(tmp_path) -> None:
    (tmp_path / "ik.mot").write_text("ik\nendheader\ntime\tknee_angle_r\n0\t1\n0.1\t2\n")
    with pytest.raises(ValueError, match="no ground_force_vy columns"):
        read_force_plates(tmp_path / "ik.mot")


def test_correlation_peak_and_rms_of_known_signals() -> None:
    plate_times = np.linspace(0.0, 2.5, 1501)  # 600 Hz plates
    plate = np.stack([_stance(plate_times, 0.0), _stance(plate_times, 0.6)], axis=1)
    times = np.arange(0.5, 3.5, 1 / 60)  # simulated frames, partly outside the record
    simulated = np.stack([0.8 * _stance(times, 0.0), _stance(times, 0.6) + 0.1], axis=1)
    stats = compare_vertical(times, simulated, plate_times, plate)
    assert stats["right"]["correlation"] == pytest.approx(1.0, abs=1e-3)  # scaled copy
    assert stats["right"]["peak_ratio"] == pytest.approx(0.8, abs=2e-3)
    assert stats["left"]["rms_bw"] == pytest.approx(0.1, abs=1e-3)  # offset by 0.1 BW
    assert stats["left"]["peak_ratio"] == pytest.approx(1.2 / 1.1, abs=2e-3)
    assert stats["right"]["best_lag_s"] == pytest.approx(0.0, abs=1e-9)


def test_a_late_simulation_correlates_less_and_its_lag_is_found() -> None:
    plate_times = np.linspace(0.0, 2.5, 1501)
    plate = np.stack([_stance(plate_times, 0.0)] * 2, axis=1)
    times = np.arange(0.0, 2.5, 1 / 60)
    late = np.stack([_stance(times, 0.1)] * 2, axis=1)  # heel strike 0.1 s late
    stats = compare_vertical(times, late, plate_times, plate)["right"]
    # a 0.1 s shift of a 0.7 s half-sine: correlation well below 1, found again by the lag
    assert 0.6 < stats["correlation"] < 0.9
    assert stats["best_lag_s"] == pytest.approx(-0.1, abs=1 / 60)
    assert stats["best_lag_correlation"] > 0.99
    lag, value = best_lag(times, late[:, 0], plate_times, plate[:, 0])
    assert lag == pytest.approx(-0.1, abs=1 / 60) and value == stats["best_lag_correlation"]


def test_correlation_against_numpy_and_without_overlap() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=50), rng.normal(size=50)
    assert correlation(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)
    assert np.isnan(correlation(a, np.ones(50)))
    with pytest.raises(ValueError, match="overlap"):
        compare_vertical(np.arange(3.0, 4.0, 0.1), np.zeros((10, 2)), np.linspace(0, 2, 9),
                         np.zeros((9, 2)))  # fmt: skip

"""Which path segment takes a wrap surface (:func:`skel2mjcf.muscles.paths.wrap_segments`)."""

from __future__ import annotations

import numpy as np

from skel2mjcf.muscles.osim_muscles import OsimMuscle, PathSite, WrapSurface
from skel2mjcf.muscles.paths import wrap_segments

#: A leg's body tree: each body's ancestors up to ground, nearest first.
ANCESTORS = {
    "pelvis": (),
    "femur_r": ("pelvis",),
    "patella_r": ("femur_r", "pelvis"),
    "tibia_r": ("femur_r", "pelvis"),
}


def _muscle(points: list[tuple[str, tuple[float, float, float]]], wrap: WrapSurface):
    sites = tuple(PathSite(body, np.array(at, dtype=float)) for body, at in points)
    return OsimMuscle("m", "Millard2012EquilibriumMuscle", 1000.0, 0.1, 0.2, 0.0, 10.0,
                      (0.01, 0.04), sites, (wrap,), 0.5)  # fmt: skip


def _cylinder(body: str, centre: tuple[float, float, float]) -> WrapSurface:
    return WrapSurface("cyl", body, "cylinder", 0.025, 0.05, np.array(centre, dtype=float),
                       np.eye(3), None, (-1, -1))  # fmt: skip


def test_a_femur_cylinder_goes_where_the_path_leaves_the_femur():
    # nearest the segment between the two patella points (and the patellar ligament's),
    # but those turn with the knee as a whole: the vasti wrap between femur and patella
    knee = _cylinder("femur_r", (0.0, -0.42, 0.0))
    vastus = _muscle([("femur_r", (0.02, -0.2, 0.0)), ("femur_r", (0.03, -0.3, 0.0)),
                      ("patella_r", (0.05, -0.41, 0.0)), ("patella_r", (0.05, -0.43, 0.0)),
                      ("tibia_r", (0.04, -0.5, 0.0))], knee)  # fmt: skip
    assert list(wrap_segments(vastus, ANCESTORS)) == [1]
    assert list(wrap_segments(vastus, {})) == [2]  # by nearness alone
    # from the pelvis, over the femur, to the patella
    rectus = _muscle([("pelvis", (0.03, 0.0, 0.0)), ("patella_r", (0.05, -0.41, 0.0)),
                      ("patella_r", (0.05, -0.43, 0.0)), ("tibia_r", (0.04, -0.5, 0.0))],
                     knee)  # fmt: skip
    assert list(wrap_segments(rectus, ANCESTORS)) == [0]


def test_a_tibia_cylinder_goes_where_the_path_reaches_the_tibia():
    condyles = _cylinder("tibia_r", (-0.03, -0.46, 0.0))
    gracilis = _muscle([("pelvis", (-0.02, -0.05, 0.0)), ("tibia_r", (-0.02, -0.48, 0.0)),
                        ("tibia_r", (0.01, -0.5, 0.0))], condyles)  # fmt: skip
    assert list(wrap_segments(gracilis, ANCESTORS)) == [0]
    # a surface no segment crosses goes to the nearest segment of its range
    shank = _cylinder("tibia_r", (0.0, -0.6, 0.0))
    shin = _muscle([("tibia_r", (0.03, -0.45, 0.0)), ("tibia_r", (0.02, -0.7, 0.0))], shank)
    assert list(wrap_segments(shin, ANCESTORS)) == [0]

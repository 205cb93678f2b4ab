"""A patella coupled to the knee, added to the tests' OpenSim legs model (:mod:`osim_fixture`).

As in Rajagopal 2016 and Lai-Arnold, the right patella hangs from the femur on a joint of
its own, whose coordinate ``knee_angle_r_beta`` a ``CoordinateCouplerConstraint`` makes a
function of ``knee_angle_r`` (here a ``SimmSpline`` through :data:`SPLINE`, rad → rad;
the fixture's knee flexes negatively). Files solved with such a model by AddBiomechanics
leave ``knee_angle_r_beta`` out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: (knee_angle_r, knee_angle_r_beta) points of the coupler's spline, rad.
SPLINE = ((-2.4, -1.3), (-1.6, -0.95), (-0.8, -0.4), (0.0, 0.05), (0.4, 0.2))
DEPENDENT, INDEPENDENT = "knee_angle_r_beta", "knee_angle_r"


def _numbers(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:g}" for v in values)


def _patella_joint() -> str:
    axes = "".join(
        f'<TransformAxis name="{name}"><coordinates>{coordinate}</coordinates>'
        f"<axis>{axis}</axis>{function}</TransformAxis>"
        for name, coordinate, axis, function in (
            ("rotation1", DEPENDENT, "0 0 1",
             "<LinearFunction><coefficients>1 0</coefficients></LinearFunction>"),
            ("rotation2", "", "1 0 0", "<Constant><value>0</value></Constant>"),
            ("rotation3", "", "0 1 0", "<Constant><value>0</value></Constant>"),
            ("translation1", "", "1 0 0", "<Constant><value>0</value></Constant>"),
            ("translation2", "", "0 1 0", "<Constant><value>0</value></Constant>"),
            ("translation3", "", "0 0 1", "<Constant><value>0</value></Constant>"),
        )
    )  # fmt: skip
    return (
        '<CustomJoint name="patellofemoral_r">'
        "<socket_parent_frame>femur_r_patella</socket_parent_frame>"
        "<socket_child_frame>patella_r_offset</socket_child_frame>"
        f'<coordinates><Coordinate name="{DEPENDENT}"><default_value>0</default_value>'
        "<range>-3.1 3.1</range></Coordinate></coordinates><frames>"
        '<PhysicalOffsetFrame name="femur_r_patella"><socket_parent>/bodyset/femur_r'
        "</socket_parent><translation>0.05 -0.38 0</translation>"
        "<orientation>0 0 0</orientation></PhysicalOffsetFrame>"
        '<PhysicalOffsetFrame name="patella_r_offset"><socket_parent>/bodyset/patella_r'
        "</socket_parent><translation>0 0 0</translation><orientation>0 0 0</orientation>"
        f"</PhysicalOffsetFrame></frames><SpatialTransform>{axes}</SpatialTransform>"
        "</CustomJoint>"
    )


def _coupler(enforced: bool) -> str:
    x, y = zip(*SPLINE, strict=True)
    return (
        '<ConstraintSet name="constraintset"><objects>'
        '<CoordinateCouplerConstraint name="patellofemoral_knee_angle_r_con">'
        f"<isEnforced>{str(enforced).lower()}</isEnforced>"
        "<coupled_coordinates_function><SimmSpline>"
        f"<x>{_numbers(x)}</x><y>{_numbers(y)}</y></SimmSpline></coupled_coordinates_function>"
        f"<independent_coordinate_names>{INDEPENDENT}</independent_coordinate_names>"
        f"<dependent_coordinate_name>{DEPENDENT}</dependent_coordinate_name>"
        "<scale_factor>1</scale_factor></CoordinateCouplerConstraint>"
        "</objects></ConstraintSet>"
    )


def add_coupled_patella(legs: Path, path: Path, enforced: bool = True) -> Path:
    """Write ``legs`` (an :func:`osim_fixture.write_skel_legs_osim` model) with the coupled
    right patella (see module doc) to ``path``; returns ``path``."""
    text = legs.read_text()
    body = ('<Body name="patella_r"><mass>0.1</mass><mass_center>0 0 0</mass_center>'
            "<inertia>0.001 0.001 0.001 0 0 0</inertia></Body>")  # fmt: skip
    text = text.replace("</objects></BodySet>", f"{body}</objects></BodySet>", 1)
    text = text.replace("</objects></JointSet>", f"{_patella_joint()}</objects></JointSet>", 1)
    text = text.replace("</JointSet>", f"</JointSet>{_coupler(enforced)}", 1)
    path.write_text(text)
    return path


def assembled(model_path: Path, knee: np.ndarray) -> np.ndarray:
    """``knee_angle_r_beta`` (N,) rad as OpenSim's own assembly puts it for each
    ``knee_angle_r`` (N,) rad, the ground truth of the coupler."""
    import opensim

    model = opensim.Model(str(model_path))
    state = model.initSystem()
    coordinates = model.getCoordinateSet()
    out = np.empty(len(knee))
    for k, value in enumerate(knee):
        coordinates.get(INDEPENDENT).setValue(state, float(value), False)
        coordinates.get(INDEPENDENT).setLocked(state, True)
        model.assemble(state)
        coordinates.get(INDEPENDENT).setLocked(state, False)
        out[k] = coordinates.get(DEPENDENT).getValue(state)
    return out

"""Muscles over a knee that translates and turns with flexion, as Rajagopal 2016's does
(needs opensim).

The fixture is the tests' muscle model (:mod:`muscle_fixtures`, SKEL's own skeleton) with
the right tibia also sliding along the shank and forward, and turning about a second axis,
in proportion to the knee angle (:data:`GLIDE`, :data:`TURN`). SKEL's knee is a hinge, so
the knee-crossing muscles' tibia points ride on a body coupled to the knee
(:mod:`skel2mjcf.muscles.knee`). The quadriceps' tibia point is a ``MovingPathPoint`` that
also slides down the tibia as the knee flexes (:data:`POINT_SLIDE`), as gait2392's do
(:mod:`skel2mjcf.muscles.moving_points`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from skel2mjcf.mjcf import build_from_model
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import write_muscle_osim

from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.knee import knee_body_name
from skel2mjcf.muscles.osim_muscles import OsimMuscleModel

#: The tibia's translation per radian of the OpenSim knee coordinate, m/rad: forward
#: (OpenSim x) and along the shank (y).
GLIDE = {"translation1": 0.012, "translation2": 0.010}
#: Its turn about the joint's second rotation axis per radian of the knee, rad/rad.
TURN = 0.08
#: How far the quadriceps' tibia point moves along the tibia (OpenSim y) per radian, m/rad.
POINT_SLIDE = 0.01
MOVING = "quad_r_p3"  # the OpenSim point; its MuJoCo site is quad_r_p2 (p2 is inactive)
KNEE = DOF_NAMES.index("knee_angle_r")
COORDINATE = "knee_angle_r"
STEP = 1e-4  # rad


def _moving_point(point: ET.Element, knee: str) -> ET.Element:
    """``point`` (a ``PathPoint``) as a ``MovingPathPoint`` sliding by :data:`POINT_SLIDE`."""
    location = [float(v) for v in point.findtext("location").split()]
    slopes = (0.0, POINT_SLIDE, 0.0)
    sockets = "".join(f"<socket_{a}_coordinate>{knee}</socket_{a}_coordinate>" for a in "xyz")
    functions = "".join(
        f"<{a}_location><LinearFunction><coefficients>{slope} {value}</coefficients>"
        f"</LinearFunction></{a}_location>"
        for a, slope, value in zip("xyz", slopes, location, strict=True)
    )
    return ET.fromstring(
        f'<MovingPathPoint name="{point.get("name")}">'
        f"<socket_parent_frame>{point.findtext('socket_parent_frame')}</socket_parent_frame>"
        f"{sockets}{functions}</MovingPathPoint>"
    )


def _gliding_knee(path, out) -> str:
    """``path``'s model with the right tibia moved by the knee and the moving quadriceps
    point (see module doc)."""
    tree = ET.parse(path)
    points = tree.find(".//*[@name='quad_r']").find(".//PathPointSet/objects")
    point = points.find(f"PathPoint[@name='{MOVING}']")
    index = list(points).index(point)
    points.remove(point)
    points.insert(index, _moving_point(point, "/jointset/tibia_r_joint/knee_angle_r"))
    joint = tree.find(".//CustomJoint[@name='tibia_r_joint']")
    for axis in joint.iter("TransformAxis"):
        slope = GLIDE.get(axis.get("name"), TURN if axis.get("name") == "rotation2" else None)
        if slope is not None:
            axis.find("coordinates").text = COORDINATE
            function = axis.find("Constant")
            axis.remove(function)
            axis.append(ET.fromstring(
                f"<LinearFunction><coefficients>{slope} 0</coefficients></LinearFunction>"
            ))  # fmt: skip
    tree.write(out)
    return str(out)


@pytest.fixture(scope="module")
def gliding(tmp_path_factory):
    folder = tmp_path_factory.mktemp("knee")
    skel = load_model(None, "male")
    betas = np.zeros(10)
    hinged = write_muscle_osim(SkelReference(skel), betas, folder)
    path = _gliding_knee(hinged, folder / "gliding.osim")
    built = build_from_model(betas, skel)
    summary = add_muscles(built, path, "legs")
    return str(hinged), path, built, summary


def _moment_arms(built, names: list[str], knees: np.ndarray) -> np.ndarray:
    """MuJoCo's ``-∂L/∂q_knee`` (K, M) m at SKEL knee angles ``knees``, central differences."""
    model = built.compile()
    data = mujoco.MjData(model)
    ids = [model.tendon(n).id for n in names]
    poses = np.zeros((len(knees), 2, 46))
    poses[:, :, KNEE] = knees[:, None] + np.array([STEP, -STEP])
    lengths = np.empty((len(knees) * 2, len(names)))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses.reshape(-1, 46))):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_tendon(model, data)
        lengths[row] = data.ten_length[ids]
    lengths = lengths.reshape(len(knees), 2, -1)
    return -(lengths[:, 0] - lengths[:, 1]) / (2 * STEP)


def _opensim_moment_arms(path: str, names: list[str], knees: np.ndarray) -> np.ndarray:
    """OpenSim's moment arms (K, M) m about its knee coordinate at SKEL knee angles
    ``knees`` (the fixture's knee flexes negatively), sign as SKEL's."""
    source = OsimMuscleModel(path)
    out = np.empty((len(knees), len(names)))
    for row, knee in enumerate(knees):
        source.pose({COORDINATE: -knee})
        out[row] = [-source.moment_arm(n, COORDINATE) for n in names]
    return out


def test_the_knee_crossers_follow_opensims_knee(gliding):
    hinged, path, built, summary = gliding
    (knee,) = summary.knees
    assert knee.body == knee_body_name("tibia_r")
    assert {j.name.rsplit("_", 1)[1] for j in knee.joints} >= {"t0", "t1", "r1"}
    model = built.compile()
    # the tibia points of the knee crossers ride on the knee body, the moving point on a
    # body of its own under it, sliding about as far as OpenSim's point
    assert model.body(model.site("ham_r_p2").bodyid[0]).name == knee.body
    (moving,) = summary.moving_points
    carrier = model.body(model.site("quad_r_p2").bodyid[0])
    assert carrier.name == moving.body and model.body(carrier.parentid[0]).name == knee.body
    slid = [j.offset(np.array(DOF_RANGES[KNEE])) for j in moving.joints]
    assert np.linalg.norm(np.ptp(slid, axis=1)) == pytest.approx(
        POINT_SLIDE * np.ptp(DOF_RANGES[KNEE]), rel=0.05
    )
    names = ["ham_r", "quad_r"]
    knees = np.linspace(0.1, 1.9, 10)
    expected = _opensim_moment_arms(path, names, knees)
    # the glide matters: the same muscles over the hinged knee pull 8-10 mm less or more
    assert np.max(np.abs(expected - _opensim_moment_arms(hinged, names, knees))) > 0.005
    # the knee body's quartics hold its motion within 0.13 mm; their slopes err a little more
    assert np.max(np.abs(_moment_arms(built, names, knees) - expected)) < 1e-3


def test_the_coupled_bodies_simulate_with_their_couplings_held(gliding):
    _, _, built, summary = gliding
    model = built.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    rng = np.random.default_rng(0)
    muscles = np.flatnonzero(model.actuator_trntype == mujoco.mjtTrn.mjTRN_TENDON)
    for step in range(500):
        if step % 50 == 0:
            data.ctrl[muscles] = rng.uniform(0, 1, len(muscles))
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and all(w.number == 0 for w in data.warning)
    (knee,) = summary.knees
    angle = data.joint(DOF_NAMES[KNEE]).qpos[0] / built.mapping.hinge_scale[KNEE]
    for joint in knee.joints + summary.moving_points[0].joints:
        held = data.joint(joint.name).qpos[0]
        assert held == pytest.approx(float(joint.offset(np.array([angle]))[0]), abs=2e-3)

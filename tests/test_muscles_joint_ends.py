"""Muscles over a knee that translates and turns with flexion, as Rajagopal 2016's does, and
over an ankle whose axis SKEL's hinge cannot take (needs opensim).

The fixture is the tests' muscle model (:mod:`muscle_fixtures`, SKEL's own skeleton) with
the right tibia also sliding along the shank and forward, and turning about a second axis,
in proportion to the knee angle (:data:`GLIDE`, :data:`TURN`), and the right ankle's axis
tilted by :data:`ANKLE_TILT`. SKEL's knee and ankle are hinges, so the tibia points of the
knee-crossing muscles and the calcaneus points of the ankle-crossing ones ride on bodies
coupled to those hinges (:mod:`skel2mjcf.muscles.joint_ends`). The quadriceps' tibia point
is a ``MovingPathPoint`` that also slides down the tibia as the knee flexes
(:data:`POINT_SLIDE`), as gait2392's do (:mod:`skel2mjcf.muscles.moving_points`), and an
evertor runs from the side of the tibia behind the ankle to the outside of the heel, as
the peronei do.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from skel2mjcf.convert.frames import OPENSIM_TO_SKEL
from skel2mjcf.mjcf import build_from_model
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import DOF_NAMES, DOF_RANGES, JOINT_NAMES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import _muscle, _point, write_muscle_osim
from scipy.spatial.transform import Rotation

from skel2mjcf.convert.opensim_fit import Mapping, calibrate
from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.joint_ends import end_body_name
from skel2mjcf.muscles.osim_muscles import OsimMuscleModel

#: The tibia's translation per radian of the OpenSim knee coordinate, m/rad: forward
#: (OpenSim x) and along the shank (y).
GLIDE = {"translation1": 0.012, "translation2": 0.010}
#: Its turn about the joint's second rotation axis per radian of the knee, rad/rad.
TURN = 0.08
#: How far the right ankle's axis is turned about the forward axis from SKEL's, rad.
ANKLE_TILT = 0.15
EVERTOR = "evert_r"  # tibia → outside of the heel, as the peronei run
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


def _evertor(reference: SkelReference, betas: np.ndarray) -> ET.Element:
    """A muscle from the side of the tibia, behind the ankle, to the outside of the heel."""
    rest = reference.rest_joints(betas[None])[0] @ OPENSIM_TO_SKEL  # OpenSim axes
    tibia, calcn = rest[JOINT_NAMES.index("tibia_r")], rest[JOINT_NAMES.index("calcn_r")]
    ankle = rest[JOINT_NAMES.index("talus_r")] - tibia
    side, back, up = np.eye(3)[2], -np.eye(3)[0], np.eye(3)[1]
    return ET.fromstring(_muscle("Millard2012EquilibriumMuscle", EVERTOR, [
        _point(f"{EVERTOR}_p1", "tibia_r", 0.5 * ankle + 0.03 * side, tibia),
        _point(f"{EVERTOR}_p2", "tibia_r", ankle + 0.03 * side + 0.02 * back + 0.02 * up, tibia),
        _point(f"{EVERTOR}_p3", "calcn_r", 0.035 * side + 0.01 * back, calcn),
    ]))  # fmt: skip


def _tilted(axis_text: str) -> str:
    axis = Rotation.from_rotvec([ANKLE_TILT, 0.0, 0.0]).apply(np.array(axis_text.split(), float))
    return " ".join(f"{x:.12g}" for x in axis)


def _gliding_knee(path, out, reference: SkelReference, betas: np.ndarray) -> str:
    """``path``'s model with the right tibia moved by the knee, the moving quadriceps
    point, the right ankle's axis tilted and the evertor (see module doc)."""
    tree = ET.parse(path)
    tree.find(".//ForceSet/objects").append(_evertor(reference, betas))
    rotation = tree.find(".//CustomJoint[@name='talus_r_joint']").find(".//TransformAxis")
    rotation.find("axis").text = _tilted(rotation.findtext("axis"))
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
    reference = SkelReference(skel)
    betas = np.zeros(10)
    hinged = write_muscle_osim(reference, betas, folder)
    path = _gliding_knee(hinged, folder / "gliding.osim", reference, betas)
    built = build_from_model(betas, skel)
    summary = add_muscles(built, path, "legs")
    kinematics = OsimMuscleModel(path).kinematics
    neutral = calibrate(reference, betas, kinematics, Mapping.of(kinematics))[0]
    return str(hinged), path, built, summary, neutral


def _moment_arms(built, names: list[str], dof: int, at: np.ndarray, neutral) -> np.ndarray:
    """MuJoCo's ``-∂L/∂q_dof`` (K, M) m with SKEL DOF ``dof`` moved by ``at`` (K,) rad from
    the ``neutral`` pose, central differences."""
    model = built.compile()
    data = mujoco.MjData(model)
    ids = [model.tendon(n).id for n in names]
    poses = np.repeat(neutral[None, None], len(at), axis=0).repeat(2, axis=1)
    poses[:, :, dof] += at[:, None] + np.array([STEP, -STEP])
    lengths = np.empty((len(at) * 2, len(names)))
    for row, qpos in enumerate(built.mapping.qpos_from_skel(poses.reshape(-1, 46))):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_tendon(model, data)
        lengths[row] = data.ten_length[ids]
    lengths = lengths.reshape(len(at), 2, -1)
    return -(lengths[:, 0] - lengths[:, 1]) / (2 * STEP)


def _opensim_moment_arms(
    path: str, names: list[str], coordinate: str, sign: float, at: np.ndarray
) -> np.ndarray:
    """OpenSim's moment arms (K, M) m about ``coordinate`` at ``sign · at`` (SKEL's angles:
    the fixture's knee flexes negatively, ``sign`` -1), sign as SKEL's."""
    source = OsimMuscleModel(path)
    out = np.empty((len(at), len(names)))
    for row, value in enumerate(at):
        source.pose({coordinate: sign * value})
        out[row] = [sign * source.moment_arm(n, coordinate) for n in names]
    return out


def test_the_knee_crossers_follow_opensims_knee(gliding):
    hinged, path, built, summary, neutral = gliding
    knee = next(b for b in summary.joint_ends if b.body == end_body_name("tibia_r", "knee"))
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
    names = ["ham_r", "quad_r", "calf_r"]  # the calf through its calcaneus's knee body
    knees = np.linspace(0.1, 1.9, 10)
    expected = _opensim_moment_arms(path, names, COORDINATE, -1.0, knees)
    # the glide matters: the same muscles over the hinged knee pull 8-10 mm less or more
    hinge = _opensim_moment_arms(hinged, names, COORDINATE, -1.0, knees)
    assert np.max(np.abs(expected - hinge)) > 0.005
    # the knee body's quartics hold its motion within 0.13 mm; their slopes err a little more
    assert np.max(np.abs(_moment_arms(built, names, KNEE, knees, neutral) - expected)) < 1e-3


def test_the_ankle_crossers_follow_opensims_ankle(gliding):
    # SKEL's hinge cannot take OpenSim's tilted ankle axis: the calcaneus's points of the
    # muscles crossing the ankle ride on a body that follows OpenSim's calcaneus, relative
    # to the SKEL tibia (the evertor) or, for those crossing the knee too (the calf), to the
    # knee's body
    _, path, built, summary, neutral = gliding
    bodies = {b.body for b in summary.joint_ends}
    model = built.compile()
    carriers = {name: model.body(model.site(name).bodyid[0]) for name in
                ("calf_r_p1", f"{EVERTOR}_p2")}  # fmt: skip
    assert carriers[f"{EVERTOR}_p2"].name == end_body_name("calcn_r", "ankle")
    assert carriers["calf_r_p1"].name == end_body_name("calcn_r", "knee")
    assert model.body(carriers["calf_r_p1"].parentid[0]).name == end_body_name("tibia_r", "knee")
    assert {c.name for c in carriers.values()} <= bodies
    names, dof = ["calf_r", EVERTOR], DOF_NAMES.index("ankle_angle_r")
    angles = np.linspace(-0.5, 0.3, 9)
    expected = _opensim_moment_arms(path, names, "ankle_angle_r", 1.0, angles)
    error = np.max(np.abs(_moment_arms(built, names, dof, angles, neutral) - expected), axis=0)
    # measured: evertor 0.30 mm, calf 0.03 mm; on the SKEL calcaneus 1.27 and 7.8 mm
    assert np.all(error < 5e-4), error


def test_the_coupled_bodies_simulate_with_their_couplings_held(gliding):
    _, _, built, summary, _ = gliding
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
    for body in summary.joint_ends + summary.moving_points:  # the knee's, an ankle's, a point's
        for joint in body.joints:
            ((dof, _),) = joint.driver
            angle = data.joint(DOF_NAMES[dof]).qpos[0] / built.mapping.hinge_scale[dof]
            held = data.joint(joint.name).qpos[0]
            assert held == pytest.approx(float(joint.offset(np.array([angle]))[0]), abs=2e-3)

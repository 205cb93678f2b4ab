"""Path points on the tibia when SKEL's shank cannot point along OpenSim's (needs opensim).

The fixture is the tests' OpenSim copy of a SKEL body (:mod:`osim_fixture`) with its right
ankle moved :data:`ANKLE_SHIFT` to the side on the tibia: the knee and ankle axes stay
SKEL's, so no calibrated pose turns SKEL's shank onto OpenSim's (as on Rajagopal 2016,
whose shank the stand-in body's misses by 6°). One muscle, ``shin_r``, runs from the front
of the tibia at the knee's level to a point in front of the ankle and on to the top of the
foot, as the tibialis anterior and the toe extensors pass the ankle.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from skel2mjcf.mjcf import build_from_model
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.skeleton import JOINT_NAMES
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import _muscle, _point
from osim_fixture import write_skel_legs_osim

from skel2mjcf.convert.frames import OPENSIM_TO_SKEL
from skel2mjcf.convert.opensim_fit import Mapping, calibrate
from skel2mjcf.muscles import add_muscles
from skel2mjcf.muscles.osim_muscles import OsimMuscleModel
from skel2mjcf.muscles.placement import OPENSIM_TO_MUJOCO

#: How far the OpenSim ankle sits to the side of SKEL's on the tibia (OpenSim +z), m.
ANKLE_SHIFT = 0.03
MUSCLE = "shin_r"


def _write_shifted_ankle_osim(reference: SkelReference, betas: np.ndarray, folder) -> str:
    """The whole-body fixture with the right ankle shifted and the muscle ``shin_r``."""
    path = write_skel_legs_osim(reference, betas, folder / "legs.osim", whole_body=True)
    tree = ET.parse(path)
    joint = tree.find(".//CustomJoint[@name='talus_r_joint']")
    frame = next(
        f for f in joint.iter("PhysicalOffsetFrame")
        if f.findtext("socket_parent") == "/bodyset/tibia_r"
    )  # fmt: skip
    translation = frame.find("translation")
    ankle = np.array(translation.text.split(), dtype=float) + [0.0, 0.0, ANKLE_SHIFT]
    translation.text = " ".join(f"{x:.12g}" for x in ankle)
    rest = reference.rest_joints(betas[None])[0] @ OPENSIM_TO_SKEL  # OpenSim axes
    knee = rest[JOINT_NAMES.index("tibia_r")]
    calcn = knee + ankle + rest[JOINT_NAMES.index("calcn_r")] - rest[JOINT_NAMES.index("talus_r")]
    forward, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    muscle = _muscle("Millard2012EquilibriumMuscle", MUSCLE, [
        _point("shin_r_p1", "tibia_r", 0.04 * forward, knee),
        _point("shin_r_p2", "tibia_r", ankle + 0.035 * forward - 0.005 * up, knee),
        _point("shin_r_p3", "calcn_r", 0.06 * forward + 0.01 * up, calcn),
    ])  # fmt: skip
    model = tree.getroot().find("Model")
    model.append(ET.fromstring(f'<ForceSet name="forceset"><objects>{muscle}</objects></ForceSet>'))
    out = folder / "shifted_ankle.osim"
    tree.write(out)
    return str(out)


def test_tibia_points_keep_their_offsets_from_the_knee_and_from_the_ankle(tmp_path):
    skel = load_model(None, "male")
    reference = SkelReference(skel)
    betas = np.zeros(10)
    path = _write_shifted_ankle_osim(reference, betas, tmp_path)
    built = build_from_model(betas, skel)
    add_muscles(built, path, "legs")
    model = built.compile()
    source = OsimMuscleModel(path)
    neutral = calibrate(reference, betas, source.kinematics, Mapping.of(source.kinematics))[0]
    data = mujoco.MjData(model)
    data.qpos[:] = built.mapping.qpos_from_skel(neutral[None])[0]
    mujoco.mj_kinematics(model, data)
    knee, ankle = source.kinematics.default_pose(("tibia_r", "talus_r")).centres[0]
    rest = reference.rest_joints(betas[None])[0]
    shank = np.linalg.norm(rest[JOINT_NAMES.index("talus_r")] - rest[JOINT_NAMES.index("tibia_r")])
    scale = shank / np.linalg.norm(ankle - knee)
    skel_knee, skel_ankle = data.body("tibia_r").xpos, data.body("talus_r").xpos
    # the fixture's point: a map anchored at the knee alone misses SKEL's ankle
    knee_anchored = skel_knee + scale * OPENSIM_TO_MUJOCO @ (ankle - knee)
    assert np.linalg.norm(knee_anchored - skel_ankle) > 0.01
    points = next(m for m in source.muscles() if m.name == MUSCLE).points
    for k, (joint, skel_joint) in enumerate(((knee, skel_knee), (ankle, skel_ankle))):
        expected = skel_joint + scale * OPENSIM_TO_MUJOCO @ (points[k].ground - joint)
        assert np.linalg.norm(data.site(f"{MUSCLE}_p{k}").xpos - expected) < 1e-4

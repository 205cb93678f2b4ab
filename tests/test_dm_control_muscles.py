"""A muscle-driven ``SkelWalker`` on the tests' own muscle model (needs opensim)."""

from __future__ import annotations

import numpy as np
import pytest
from dm_control import mjcf

from skel2mjcf.mjcf.assemble import stand_poses
from skel2mjcf.skel.forward import SkelReference
from skel2mjcf.skel.source import load_model

pytest.importorskip("opensim", reason="opensim is not installed (pip install skel2mjcf[opensim])")

from muscle_fixtures import LEG_MUSCLES, write_muscle_osim

from skel2mjcf.dm_control import SkelWalker


@pytest.fixture(scope="module")
def walker(tmp_path_factory):
    path = write_muscle_osim(
        SkelReference(load_model(None, "male")), np.zeros(10), tmp_path_factory.mktemp("muscles")
    )
    return SkelWalker(betas=np.zeros(10), muscles=path, collision=None, skin=False, bones=False)


def test_action_spec_is_reserves_then_one_excitation_per_muscle(walker):
    spec = walker.action_spec
    names = spec.name.split("\t")
    muscles = [a.name for a in walker.muscle_actuators]
    assert sorted(muscles) == sorted(LEG_MUSCLES)
    assert names[-len(muscles) :] == muscles
    assert len(names) == len(walker.actuators)
    first = len(names) - len(muscles)
    np.testing.assert_array_equal(spec.minimum[first:], 0.0)
    np.testing.assert_array_equal(spec.maximum[first:], 1.0)
    assert "knee_angle_r" not in names  # the muscles' hinges have no motor
    assert "elbow_flexion_r" in names  # a reserve motor


def _tendon_lengths(walker, excited: str | None) -> np.ndarray:
    """Tendon lengths after 0.2 s with every muscle at rest but ``excited`` (excitation 1),
    the pelvis fixed in the air (the walker unattached)."""
    physics = mjcf.Physics.from_mjcf_model(walker.mjcf_model)
    qpos = walker.mapping.qpos_from_skel(stand_poses())[0]
    physics.bind(walker.mocap_joints).qpos = qpos[walker.mocap_qpos_index]
    action = np.zeros(len(walker.actuators))
    if excited is not None:
        action[walker.actuators.index(walker.mjcf_model.find("actuator", excited))] = 1.0
    for _ in range(int(0.2 / physics.timestep())):
        walker.apply_action(physics, action, None)
        physics.step()
    return {m: physics.named.data.ten_length[m] for m in LEG_MUSCLES}


def test_a_positive_excitation_shortens_its_muscle(walker):
    rest = _tendon_lengths(walker, None)
    for muscle in ("quad_r", "ham_r", "calf_r"):
        assert (
            _tendon_lengths(walker, muscle)[muscle] < rest[muscle] - 0.002
        )  # m (quad_r: 9.5 mm, the others more)

"""What a physics step of the walker is made of in dm_control's ``Floor`` arena (elliptic
friction cones, noslip): its constraint rows standing and after a limp fall, the coupled
slides' drift during the fall, and the two CMU humanoids ``benchmarks/sim_speed.py``
compares with. Speed itself is measured there, not here."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from dm_control.locomotion.arenas import floors
from dm_control.locomotion.walkers import cmu_humanoid

from skel2mjcf.dm_control import SkelWalker
from skel2mjcf.mjcf.collision import FOOT_BOX_JOINTS, FRICTION_JOINTS
from skel2mjcf.mjcf.kinematic_tree import FREE_JOINT_NAME
from skel2mjcf.mjcf.scene import PHYSICS_PRESETS
from skel2mjcf.skel.skeleton import JOINT_NAMES

DROP_HEIGHT = 1.0  # m, the root's height at the start of the drop
DROP_STEPS = 1500  # 3 s: the limp body lies still from ~2 s on
EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY
LIMIT = mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT
FEET = {f"{JOINT_NAMES[j]}_collision" for j in FOOT_BOX_JOINTS}
GRIPS = {f"{JOINT_NAMES[j]}_collision" for j in FRICTION_JOINTS}


def _in_arena(walker) -> mjcf.Physics:
    """``walker`` in a ``Floor`` arena, zero controls."""
    arena = floors.Floor()
    walker.create_root_joints(arena.attach(walker))
    return mjcf.Physics.from_mjcf_model(arena.mjcf_model)


def _stand(walker, physics: mjcf.Physics, height: float | None) -> None:
    """Put ``walker`` upright at its standing pose with zero velocity, the root at
    ``height`` m (None: its own standing height)."""
    physics.data.qvel[:] = 0.0
    pose = walker.upright_pose
    if pose.qpos is not None:
        physics.bind(walker.mocap_joints).qpos = pose.qpos
    z = pose.xpos[2] if height is None else height
    walker.set_pose(physics, position=(0.0, 0.0, z), quaternion=pose.xquat)


def _rows(data: mujoco.MjData, kind: int) -> int:
    return int(np.sum(data.efc_type[: data.nefc] == kind))


def _contact_geoms(physics: mjcf.Physics) -> list[str]:
    """The body geom (its name in the walker) of each contact with the floor."""
    model, data = physics.model.ptr, physics.data.ptr
    names = []
    for contact in data.contact[: data.ncon]:
        geom = next(g for g in contact.geom if model.geom_bodyid[g] > 0)
        names.append(model.geom(geom).name.split("/")[-1])
    return names


def _kinematic_qpos(walker: SkelWalker, physics: mjcf.Physics) -> np.ndarray:
    """The walker's state in the arena as a ``qpos`` of its kinematic model."""
    qpos = np.zeros(walker.kinematic_model.nq)
    adr = walker.kinematic_model.joint(FREE_JOINT_NAME).qposadr[0]
    qpos[adr : adr + 7] = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model)).qpos
    qpos[walker.mocap_qpos_index] = physics.bind(walker.mocap_joints).qpos
    return qpos


@dataclass
class Run:
    """One preset's walker in the arena: ``standing`` (rows by kind, contact geoms, nefc at
    its standing pose), then dropped limp (zero torques) from 1 m: the physics at the
    end, the equality rows and the kinematic qpos of every step."""

    walker: SkelWalker
    physics: mjcf.Physics
    standing: tuple[int, int, list[str], int]
    equality: np.ndarray
    history: np.ndarray


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    out = {}
    for preset in PHYSICS_PRESETS:
        walker = SkelWalker(skin=False, bones=False, physics=preset)
        physics = _in_arena(walker)
        model, data = physics.model.ptr, physics.data.ptr
        _stand(walker, physics, None)
        mujoco.mj_forward(model, data)
        standing = (_rows(data, EQUALITY), _rows(data, LIMIT), _contact_geoms(physics),
                    data.nefc)  # fmt: skip
        _stand(walker, physics, DROP_HEIGHT)
        equality, history = [], []
        for _ in range(DROP_STEPS):
            mujoco.mj_step(model, data)
            equality.append(_rows(data, EQUALITY))
            history.append(_kinematic_qpos(walker, physics))
        out[preset] = Run(walker, physics, standing, np.array(equality), np.array(history))
    return out


@pytest.mark.parametrize("preset", PHYSICS_PRESETS)
def test_standing_body_has_only_its_couplings_and_foot_contacts(runs, preset):
    """At the standing pose no joint is past a limit and only the feet touch the floor,
    each contact with three rows (elliptic cone, the floor's condim 3)."""
    equality, limit, geoms, nefc = runs[preset].standing
    assert equality == (20 if preset == "exact" else 0)
    assert limit == 0
    assert geoms and set(geoms) <= FEET, geoms
    assert nefc == equality + 3 * len(geoms)
    # a limit makes a row only once it is reached
    assert np.all(runs[preset].physics.model.jnt_margin == 0)


def test_limp_exact_body_keeps_its_couplings_and_lies_on_many_contacts(runs):
    run = runs["exact"]
    walker, physics, equality, history = run.walker, run.physics, run.equality, run.history
    model, data = physics.model.ptr, physics.data.ptr
    assert np.all(equality == 20)
    mapping = walker.mapping
    poses, _ = mapping.skel_from_qpos(history)
    exact = np.stack([slide.exact(poses) for slide in mapping.slides], axis=1)
    drift_mm = 1e3 * np.abs(history[:, mapping.slide_adr] - exact).max()
    assert 0.1 < drift_mm < 0.4  # benchmarks/sim_speed.py: 0.335 mm over 6 s
    geoms = _contact_geoms(physics)
    assert 12 <= len(geoms) <= 20, geoms  # the heap: trunk, arms and legs on the floor
    assert sum(g not in GRIPS for g in geoms) > len(geoms) / 2, geoms
    assert data.nefc - 20 - _rows(data, LIMIT) == 3 * data.ncon  # friction everywhere
    # the limit rows of the lying body are joints resting at the ends of their ranges
    limited = data.efc_id[: data.nefc][data.efc_type[: data.nefc] == LIMIT]
    assert len(limited) >= 3
    for joint in limited:
        q = data.qpos[model.jnt_qposadr[joint]]
        assert np.min(np.abs(q - model.jnt_range[joint])) < 0.02, model.joint(joint).name


def test_limp_fast_body_has_one_row_per_frictionless_contact(runs):
    physics, data = runs["fast"].physics, runs["fast"].physics.data.ptr
    assert not runs["fast"].equality.any()
    geoms = _contact_geoms(physics)
    grips = sum(g in GRIPS for g in geoms)
    assert len(geoms) - grips >= 8, geoms
    assert data.nefc - _rows(data, LIMIT) == len(geoms) + 2 * grips


def test_cmu_humanoids_land_stiff_with_servos_and_in_a_heap_without():
    """The V2020 humanoid's position servos hold its pose at zero controls, so it lands on
    a few contacts; the torque-driven one goes limp like the SKEL walker."""
    contacts = {}
    for name, make in (("servo", cmu_humanoid.CMUHumanoidPositionControlledV2020),
                       ("limp", cmu_humanoid.CMUHumanoid)):  # fmt: skip
        walker = make()
        physics = _in_arena(walker)
        _stand(walker, physics, DROP_HEIGHT)
        for _ in range(DROP_STEPS):
            mujoco.mj_step(physics.model.ptr, physics.data.ptr)
        contacts[name] = physics.data.ncon
    assert contacts["servo"] <= 7 and contacts["limp"] >= 2 * contacts["servo"], contacts

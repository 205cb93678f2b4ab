"""Random full-strength motor commands keep the simulation stable (no NaN, no warnings)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from built_models import built

STEPS, HOLD = 1000, 50  # 2 s at 2 ms, a new random command every 0.1 s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_full_range_commands_stay_stable(seed: int) -> None:
    model = built("male", "zero", full=True).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    rng = np.random.default_rng(seed)
    for step in range(STEPS):
        if step % HOLD == 0:
            data.ctrl[:] = rng.uniform(-1.0, 1.0, model.nu)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert sum(int(w.number) for w in data.warning) == 0


#: Written model folders over β and build options: (gender, β key, options).
FOLDER_GRID = [
    ("male", "zero", {"collision": "capsules", "actuators": "motor"}),
    ("female", "+2e0", {"collision": "hulls", "actuators": "position"}),
    ("male", "-2e1", {"collision": "bones", "actuators": "motor", "self_collision": True}),
    ("female", "random", {"collision": "capsules", "actuators": "position", "skin": False}),
]


@pytest.mark.parametrize(("gender", "beta_key", "options"), FOLDER_GRID)
def test_written_scene_steps_noisy_controls_without_warnings(gender, beta_key, options, tmp_path):
    """Each written folder's scene.xml, as a user opens it, runs 1 s from its ``stand``
    keyframe under noisy controls (a new uniform command in the control range every 20 ms)
    with finite state and no MuJoCo warning of any kind."""
    from built_models import BETA_SET, synthetic

    from skel2mjcf.io.model_folder import write_model_folder
    from skel2mjcf.mjcf import build_from_model

    body = build_from_model(BETA_SET[beta_key], model=synthetic(gender), **options)
    folder = write_model_folder(body, tmp_path, "subject")
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    rng = np.random.default_rng(len(beta_key))
    low, high = model.actuator_ctrlrange.T
    for step in range(round(1.0 / model.opt.timestep)):
        if step % 10 == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    warnings = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning)}
    assert not any(warnings.values()), warnings

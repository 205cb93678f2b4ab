"""``skel2mjcf dataset``: expert rollouts written to HDF5 in the documented layout."""

from __future__ import annotations

import numpy as np
import pytest
from built_models import built

from skel2mjcf.cli.main import main
from skel2mjcf.cli.status import EXIT_BAD_INPUT
from skel2mjcf.dm_control import SkelWalker, make_environment
from skel2mjcf.dm_control.dataset import FORMAT
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.motion import read_motion, write_motion

h5py = pytest.importorskip("h5py")


@pytest.fixture(scope="module")
def segment(tmp_path_factory):
    """The first 0.1 s of the bundled walk as a clip file."""
    path = tmp_path_factory.mktemp("clips") / "walk_start.npz"
    write_motion(read_motion(demo_walk_path()).slice(0, 13), path)
    return path


def test_dataset_reopens_with_the_environments_shapes(segment, tmp_path, capsys) -> None:
    out = tmp_path / "data.h5"
    args = ["dataset", str(segment), "--out", str(out), "--rollouts", "2", "--noise", "0.1"]
    assert main(args) == 0
    assert "rollout 2/2: return" in capsys.readouterr().out
    env = make_environment("track", SkelWalker(built=built("male", "zero", full=True)),
                           read_motion(segment), control_timestep=0.01)  # fmt: skip
    specs, action = env.observation_spec(), env.action_spec()
    with h5py.File(out, "r") as f:
        assert f.attrs["format"] == FORMAT and f.attrs["control_timestep"] == 0.01
        assert list(f.attrs["observation_names"]) == list(specs)
        np.testing.assert_array_equal(f["action_spec/minimum"], action.minimum)
        clip = f["clips/0000"]
        np.testing.assert_array_equal(clip["betas"], np.zeros(10))
        assert clip.attrs["frames"] == env.task.reference.n_frames == 11
        for r in ("000", "001"):
            rollout = clip[f"rollouts/{r}"]
            steps = rollout.attrs["steps"]
            assert steps == 10 and not rollout.attrs["terminated_early"]
            for name, spec in specs.items():
                assert rollout[f"observations/{name}"].shape == (steps + 1, *spec.shape), name
            for name in ("actions", "mean_actions"):
                values = rollout[name][()]
                assert values.shape == (steps, *action.shape)
                assert np.all(values >= action.minimum) and np.all(values <= action.maximum)
            assert rollout["rewards"].shape == rollout["discounts"].shape == (steps,)
            noise = rollout["actions"][()] - rollout["mean_actions"][()]
            assert 0.07 < noise.std() < 0.13  # σ = 0.1 (less where clipped)
            assert rollout.attrs["return"] == pytest.approx(rollout["rewards"][()].sum())


def test_dataset_refuses_bad_input_and_writes_nothing(segment, tmp_path, capsys) -> None:
    out = tmp_path / "data.h5"
    assert main(["dataset", str(tmp_path / "none.npz"), "--out", str(out)]) == EXIT_BAD_INPUT
    assert main(["dataset", str(segment), "--out", str(out), "--rollouts", "0"]) == EXIT_BAD_INPUT
    out.write_text("")
    assert main(["dataset", str(segment), "--out", str(out)]) == EXIT_BAD_INPUT
    errors = capsys.readouterr().err
    assert "no such motion file" in errors and "--force" in errors
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.h5"]

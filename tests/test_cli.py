"""The ``skel2mjcf`` entry point: version, help, --write-synthetic."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from skel2mjcf import __version__
from skel2mjcf.cli.main import SUBCOMMANDS, main
from skel2mjcf.skel.source import load_model


def test_version_and_help(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert __version__ in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "--betas" in text and "synthetic stand-in" in text and "SKEL2MJCF_MODEL_DIR" in text
    for name in SUBCOMMANDS:
        assert name in text


def test_write_synthetic_files_load_back(tmp_path: Path, capsys) -> None:
    assert main(["--write-synthetic", str(tmp_path)]) == 0
    written = capsys.readouterr().out
    for gender in ("male", "female"):
        path = tmp_path / f"skel_{gender}.pkl"
        assert str(path) in written
        model = load_model(tmp_path, gender)
        assert model.source == str(path)
        assert model.skin_template_f.shape == (13776, 3)
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".obj"] * 4 + [".pkl"] * 2


@pytest.mark.parametrize(
    "command",
    [
        ["-m", "skel2mjcf.cli.main", "--help"],
        *(["-m", "skel2mjcf.cli.main", name, "--help"] for name in SUBCOMMANDS),
        ["-m", "skel2mjcf.synthetic.rebuild", "--help"],
        ["-m", "skel2mjcf.motion.gait", "--help"],
    ],
)
def test_help_everywhere_explains_and_does_nothing(command, tmp_path: Path) -> None:
    """``--help`` of every entry point prints usage and exits 0 without doing any work."""
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run(
        [sys.executable, *command], cwd=tmp_path, capture_output=True, text=True, timeout=120,
        env=dict(os.environ, PYTHONPATH=str(root)),
    )  # fmt: skip
    assert done.returncode == 0 and done.stderr == ""
    assert done.stdout.startswith("usage:") and "--help" in done.stdout
    assert list(tmp_path.iterdir()) == []

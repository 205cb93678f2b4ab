"""``skel2mjcf track`` inputs at scale: folders, globs, list files; distinct output folders."""

from __future__ import annotations

import json

import pytest

from skel2mjcf.cli.main import main
from skel2mjcf.io.bundled import demo_walk_path
from skel2mjcf.tracking.inputs import ClipListError, find_clips


@pytest.fixture
def clips(tmp_path):
    (tmp_path / "data" / "s1").mkdir(parents=True)
    (tmp_path / "data" / "s2").mkdir()
    for rel in ("data/s1/walk.npz", "data/s1/run.mot", "data/s2/walk.npz"):
        (tmp_path / rel).write_text("")
    (tmp_path / "data" / "notes.md").write_text("")
    return tmp_path


def test_folders_globs_and_list_files(clips, monkeypatch):
    monkeypatch.chdir(clips)
    everything = ["data/s1/run.mot", "data/s1/walk.npz", "data/s2/walk.npz"]
    assert [str(p) for p in find_clips(["data"])] == everything
    assert [str(p) for p in find_clips(["data/**/*.npz"])] == everything[1:]
    (clips / "data" / "list.txt").write_text("# two clips\ns2/walk.npz\n\ns1/*.mot\n")
    assert [str(p) for p in find_clips(["data/list.txt", "data/s2"])] == [
        "data/s2/walk.npz", "data/s1/run.mot",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("spec", "message"),
    [("nope.npz", "no such motion file"), ("data/*.pkl", "matches no motion file"),
     ("empty", "holds no motion file")],
)  # fmt: skip
def test_names_that_give_nothing(clips, monkeypatch, spec, message):
    monkeypatch.chdir(clips)
    (clips / "empty").mkdir()
    with pytest.raises(ClipListError, match=message):
        find_clips([spec])


def test_clips_with_one_stem_get_distinct_folders_and_follow_force(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "walk.npz").write_bytes(demo_walk_path().read_bytes())
    args = ["track", str(tmp_path / "a" / "walk.npz"), str(tmp_path / "b" / "walk.npz"),
            "--duration", "0.05", "--out", str(tmp_path / "tr")]  # fmt: skip
    assert main(args) == 0
    sources = {
        p.parent.parent.name: json.loads(p.read_text())["source"]
        for p in (tmp_path / "tr").rglob("report.json")
    }
    assert sorted(sources) == ["a_walk_npz", "b_walk_npz"]
    assert len(set(sources.values())) == 2
    assert main(args) == 2
    assert "already exist" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0

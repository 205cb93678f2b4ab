"""Output folders: safe and distinct names, umask permissions, the completeness marker and
the stamp of what made a folder."""

from __future__ import annotations

import json
import os
import stat

import pytest

from skel2mjcf.io.outputs import (
    MARKER,
    FolderExistsError,
    atomic_folder,
    file_digest,
    is_complete,
    safe_name,
    source_digest,
    stamp,
    unique_names,
)


@pytest.mark.parametrize(
    ("text", "name"),
    [("my betas (1)", "my_betas_1"), ("subject", "subject"), ("..", "model"),
     ("-x-", "x"), ("ä β", "model"), ("s01.v2", "s01.v2")],
)  # fmt: skip
def test_safe_name(text, name):
    assert safe_name(text) == name


def test_unique_names_keep_stems_and_separate_collisions():
    assert unique_names(["a/walk.mot", "b/run.npz"]) == ["walk", "run"]
    assert unique_names(["walk.mot", "walk.npz", "run.npz"]) == ["walk_mot", "walk_npz", "run"]
    assert unique_names(["x/walk.npz", "y/walk.npz"]) == ["x_walk_npz", "y_walk_npz"]
    assert unique_names(["walk.npz", "walk.npz"]) == ["walk_npz_0", "walk_npz_1"]


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o755), (0o027, 0o750)])
def test_folders_get_mkdir_permissions(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        with atomic_folder(tmp_path / "m") as tmp:
            (tmp / "f.txt").write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "m").stat().st_mode) == mode


def test_marker_is_written_last_and_checked(tmp_path):
    with atomic_folder(tmp_path / "m") as tmp:
        (tmp / "sub").mkdir()
        (tmp / "sub" / "a.txt").write_text("abc")
        assert not (tmp_path / "m").exists()  # nothing in place before the block ends
    folder = tmp_path / "m"
    assert is_complete(folder)
    (folder / "sub" / "a.txt").write_text("abcd")
    assert not is_complete(folder)  # a changed file
    (folder / "sub" / "a.txt").write_text("abc")
    (folder / "extra.txt").write_text("")
    assert not is_complete(folder)  # a file the marker does not list
    (folder / "extra.txt").unlink()
    (folder / MARKER).write_text("{")
    assert not is_complete(folder)  # a torn marker
    assert not is_complete(tmp_path / "absent")


def test_a_failure_leaves_nothing_and_existing_folders_need_force(tmp_path):
    with pytest.raises(RuntimeError), atomic_folder(tmp_path / "m") as tmp:
        (tmp / "a.txt").write_text("x")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with atomic_folder(tmp_path / "m") as tmp:
        (tmp / "a.txt").write_text("old")
    with pytest.raises(FolderExistsError), atomic_folder(tmp_path / "m"):
        pass
    with atomic_folder(tmp_path / "m", force=True) as tmp:
        (tmp / "a.txt").write_text("new")
    assert (tmp_path / "m" / "a.txt").read_text() == "new" and is_complete(tmp_path / "m")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]


def test_a_folder_is_kept_only_for_the_stamp_that_made_it(tmp_path):
    """The marker holds the writer's stamp: the folder is complete for that stamp (and for
    none asked), not for another option, another input file or another build of the code;
    a folder without a stamp is complete for none. A stamp compares equal after its JSON
    round trip (a tuple becomes a list) and carries the package's source digest."""
    clip = tmp_path / "clip.npz"
    clip.write_bytes(b"one motion")
    made = stamp(clip=file_digest(clip), duration=(3.0,), threads=2)
    assert made["duration"] == [3.0] and made["skel2mjcf"] == source_digest()
    assert len(made["skel2mjcf"]) == 64 and source_digest() == source_digest()
    with atomic_folder(tmp_path / "run", made_by=made) as tmp:
        (tmp / "report.json").write_text("{}")
    folder = tmp_path / "run"
    marker = json.loads((folder / MARKER).read_text())
    assert marker["stamp"] == made and marker["files"] == {"report.json": 2}
    assert is_complete(folder) and is_complete(folder, made)
    assert not is_complete(folder, stamp(clip=file_digest(clip), duration=[1.5], threads=2))
    clip.write_bytes(b"another motion")
    assert not is_complete(folder, stamp(clip=file_digest(clip), duration=(3.0,), threads=2))
    other_build = {**made, "skel2mjcf": "0" * 64}
    assert not is_complete(folder, other_build)
    with atomic_folder(tmp_path / "plain") as tmp:
        (tmp / "x.txt").write_text("x")
    assert "stamp" not in json.loads((tmp_path / "plain" / MARKER).read_text())
    assert is_complete(tmp_path / "plain") and not is_complete(tmp_path / "plain", made)

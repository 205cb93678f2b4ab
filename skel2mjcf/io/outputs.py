"""Output folders: safe names, atomic writes with a completeness marker, normal permissions.

Every folder skel2mjcf writes for one item of a batch (a model folder, one tracking run) is
filled in a hidden temporary sibling, finished with the marker file :data:`MARKER` (written
last: the list of files with their sizes) and only then moved into place with
``os.replace``. So a folder is either absent or complete: an interrupted or failed item
leaves nothing behind, and ``--resume`` trusts a folder only when its marker matches its
files (:func:`is_complete`), never because the folder merely exists. The marker also
holds the item's *stamp* (:func:`stamp`: what made it — the skel2mjcf source, the inputs'
contents, the options), and ``--resume`` keeps a folder only when its stamp is the item's
own: a batch resumed after an upgrade, an edit of the code, a changed input file or other
options runs those items again instead of mixing old results with new ones. Folders get
the permissions of a plain ``mkdir`` under the process umask (0755 under the usual 022),
not the 0700 of a temporary folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

#: Written last into every finished folder: {"files": {relative path: size in bytes},
#: "stamp": what made it (:func:`stamp`), when its writer gave one}.
MARKER = ".skel2mjcf-complete.json"
_PACKAGE = Path(__file__).resolve().parents[1]

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_UNSAFE_RE = re.compile(r"[^A-Za-z0-9_.-]+")


class FolderExistsError(FileExistsError):
    """The target folder exists and ``force`` was not given."""


def check_name(name: str) -> str:
    """Return ``name`` if it is a safe folder/file stem, else raise ValueError (for names
    the user gave explicitly, which are never changed behind their back)."""
    if not _NAME_RE.match(name) or name in (".", ".."):
        raise ValueError(
            f"name {name!r} must start with a letter or digit and contain only "
            "letters, digits, '_', '-' and '.'"
        )
    return name


def safe_name(text: str, fallback: str = "model") -> str:
    """A safe folder name derived from any text (a file's stem): runs of other characters
    become ``_``, leading and trailing ``_.-`` are dropped; ``fallback`` when nothing is left.
    ``"my betas (1)"`` -> ``"my_betas_1"``."""
    name = _UNSAFE_RE.sub("_", text).strip("_.-")
    return name if name else fallback


def unique_names(paths: Sequence[str | os.PathLike]) -> list[str]:
    """One distinct, safe folder name per input file, stable for a given list.

    The name is the file's stem; files whose stems collide keep their suffix as well
    (``walk.mot`` -> ``walk_mot``), then their parent folders (``a/walk.npz`` ->
    ``a_walk_npz``), and any remaining tie is numbered.
    """
    paths = [Path(p) for p in paths]

    def candidate(path: Path, level: int) -> str:
        if level == 0:
            return safe_name(path.stem, "clip")
        parts = [*path.parent.parts[-(level - 1) :], path.stem] if level > 1 else [path.stem]
        return safe_name("_".join([*parts, path.suffix.lstrip(".")]), "clip")

    names = [candidate(p, 0) for p in paths]
    for level in range(1, max((len(p.parts) for p in paths), default=1) + 1):
        clashing = {n for n in names if names.count(n) > 1}
        if not clashing:
            return names
        names = [
            candidate(p, level) if n in clashing else n for p, n in zip(paths, names, strict=True)
        ]
    seen: dict[str, int] = {}
    result = []
    for name in names:
        seen[name] = seen.get(name, -1) + 1
        result.append(name if names.count(name) == 1 else f"{name}_{seen[name]}")
    return result


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _file_sizes(folder: Path) -> dict[str, int]:
    return {
        str(p.relative_to(folder)): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != MARKER
    }


@lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 (hex) of the skel2mjcf package's Python sources (their paths and contents):
    the same for one install or checkout, different after any edit or upgrade."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's contents."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def stamp(**parts: object) -> dict:
    """What made an output folder: ``parts`` (options; input files as :func:`file_digest`)
    with the :func:`source_digest` of the code, as JSON gives it back (tuples become
    lists), so that a stamp read from a marker compares equal to one made anew."""
    made = {"skel2mjcf": source_digest(), **parts}
    return json.loads(json.dumps(made, sort_keys=True, default=str))


def is_complete(folder: str | os.PathLike, made_by: dict | None = None) -> bool:
    """True when ``folder`` holds a marker whose file list and sizes match its files and,
    when ``made_by`` (a :func:`stamp`) is given, whose stamp equals it."""
    folder = Path(folder)
    try:
        marker = json.loads((folder / MARKER).read_text())
        listed = marker["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if made_by is not None and marker.get("stamp") != made_by:
        return False
    return isinstance(listed, dict) and listed == _file_sizes(folder)


def _swap_into_place(tmp: Path, target: Path, force: bool) -> None:
    if not target.exists():
        os.replace(tmp, target)
        return
    if not force:
        raise FolderExistsError(f"{target} already exists (use --force to replace it)")
    backup = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.replace(target, backup / target.name)
    try:
        os.replace(tmp, target)
    except BaseException:
        os.replace(backup / target.name, target)
        raise
    finally:
        shutil.rmtree(backup, ignore_errors=True)


@contextmanager
def atomic_folder(
    target: str | os.PathLike, *, force: bool = False, made_by: dict | None = None
) -> Iterator[Path]:
    """Fill a temporary folder (yielded) that becomes ``target`` when the block succeeds.

    On success the marker is written last (with the stamp ``made_by``, when given), the
    folder gets ``mkdir`` permissions (umask respected) and replaces ``target`` (an
    existing one only with ``force``, else :class:`FolderExistsError`, checked before and
    after the work). On any exception, including an interrupt, the temporary folder is
    removed and ``target`` is untouched.
    """
    target = Path(target)
    if target.exists() and not force:
        raise FolderExistsError(f"{target} already exists (use --force to replace it)")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield tmp
        marker = {"files": _file_sizes(tmp)}
        if made_by is not None:
            marker["stamp"] = made_by
        (tmp / MARKER).write_text(json.dumps(marker, indent=1, sort_keys=True) + "\n")
        os.chmod(tmp, 0o777 & ~_umask())
        _swap_into_place(tmp, target, force)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)

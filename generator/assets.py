"""The user files a spec names (a user scene, motion files): found by name and content hash in a search
path, never at a place the spec gives (docs/user_scenes.md, "Where a spec's files are looked for").

A spec records each file as a path relative to the folder it was drawn from (``city.usd``,
``cmu/01_01.npz``) and its sha256. Reading the spec, the file is looked for under each folder of the
search path in turn: the spec's own folder (or, in the run that draws the spec, the ``--scenes`` files'
folders and the ``--motions`` folder), then the folders of ``HCM_ASSET_PATH``. The first file there with
the recorded hash is used; a file of the name with other content is refused, naming the expected hash
only (never the hash of what was found, which would tell the content of any file a spec could name).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path, PurePosixPath
from typing import Any

from hcm.errors import FormatError
from hcm.io.atomic import file_sha256
from hcm.io.validate import resolve_inside

#: Environment variable: more folders (``os.pathsep``-separated) to look for a spec's files in.
ASSET_PATH_ENV = "HCM_ASSET_PATH"

_SHA256 = re.compile(r"[0-9a-f]{64}")


def asset_folders(first: Iterable[str | Path] = ()) -> list[Path]:
    """The search path: the folders ``first`` (in order), then those of ``HCM_ASSET_PATH``."""
    env = [p for p in os.environ.get(ASSET_PATH_ENV, "").split(os.pathsep) if p]
    out: list[Path] = []
    for folder in [*first, *env]:
        p = Path(folder)
        if p not in out:
            out.append(p)
    return out


def recorded_name(path: str | Path, folder: str | Path) -> str:
    """How a spec records ``path``: relative to ``folder`` (the one its search path will hold), POSIX."""
    return Path(path).relative_to(folder).as_posix()


def find_asset(name: Any, sha256: Any, search: Sequence[str | Path], *, file: str | Path, key: str,
               what: str) -> Path:
    """The file a spec names ``name`` (at ``key`` of ``file``) with content hash ``sha256``, under the
    first folder of ``search`` + ``HCM_ASSET_PATH`` that holds it.

    Raises :class:`FormatError`: a malformed hash; a name that is not a relative path inside a folder
    (:func:`hcm.io.validate.resolve_inside`); no such file in any folder; only files with other content.
    An absolute ``name`` (specs written before this rule) is looked for by its last component."""
    if not isinstance(sha256, str) or not _SHA256.fullmatch(sha256):
        raise FormatError(file, key.rsplit(".", 1)[0] + ".sha256", "a sha256 (64 hex digits)", repr(sha256)[:80])
    if isinstance(name, str) and PurePosixPath(name).is_absolute():
        name = PurePosixPath(name).name  # an older spec: the file by its name, in the search path
    folders = asset_folders(search)
    changed = []
    for folder in folders:
        path = resolve_inside(folder, name, file=file, key=key)
        if path.is_file():  # a regular file: no device, fifo or folder is ever opened
            if file_sha256(path) == sha256:
                return path
            changed.append(path)
    where = ("the folders " + ", ".join(str(f) for f in folders)) if folders else "no folder"
    if changed:
        raise FormatError(file, key, f"{what} {name!r} with sha256 {sha256}",
                          f"{changed[0]}, a file with other content (the file changed?)")
    raise FormatError(file, key, f"{what} {name!r} in the spec's folder or a folder of {ASSET_PATH_ENV}",
                      f"no such file in {where}")

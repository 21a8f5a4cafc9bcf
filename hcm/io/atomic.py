"""Atomic writes: write to a temporary name in the same folder, then rename.

An interrupted write never leaves a half file under the final name, and an existing file
is only replaced once the new one is complete.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from hcm.errors import HCMInputError


def _umask() -> int:
    """The process's umask (read by setting and restoring it: there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success it is fsynced and renamed to ``path``.

    A ``path`` that cannot take a file (an existing folder, a file where one of its folders should be, a
    folder without write permission) is an :class:`~hcm.errors.HCMInputError` naming it, before anything
    is written."""
    path = Path(path)
    if path.is_dir():
        raise HCMInputError(f"{path}: expected a file to write, got an existing folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:  # a file where a folder should be, no permission: the path given is at fault
        raise HCMInputError(f"{path}: expected a place to write a file, got {type(exc).__name__}: "
                            f"{exc.strerror} ({exc.filename})") from None
    try:
        # mkstemp creates 0600; give the file the mode open() would (0666 less the umask), so a dataset
        # written under umask 022 is readable by the group like its PNGs.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_npz(path: str | Path, arrays: Mapping[str, np.ndarray], *, compress: bool = True) -> None:
    """Write a plain (pickle-free) ``.npz`` atomically. Object arrays are refused."""
    for key, value in arrays.items():
        if np.asarray(value).dtype == object:
            raise TypeError(f"write_npz({path}): key '{key}' has dtype object; npz files here hold no pickles.")
    with atomic_open(path, "wb") as f:
        (np.savez_compressed if compress else np.savez)(f, **{k: np.asarray(v) for k, v in arrays.items()})


def write_json(path: str | Path, obj: Any, *, sort_keys: bool = True) -> None:
    """Write JSON atomically, indented; sorted keys (the default) make equal objects equal bytes."""
    text = json.dumps(obj, indent=2, sort_keys=sort_keys, allow_nan=False) + "\n"
    with atomic_open(path, "w") as f:
        f.write(text)


def write_text(path: str | Path, text: str) -> None:
    """Write a text file atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks (weights, scenes and motion files)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()

"""Validation helpers shared by the readers of the three formats.

Shapes are written with symbolic dimensions (``("T", 24, 3)``); a name is bound the first time
it is seen in ``dims`` and must agree afterwards, which checks consistency between keys.
"""

from __future__ import annotations

import json
import re
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from hcm.errors import FormatError
from hcm.geometry import det3

#: A sequence's folder name (docs/formats.md): ``seq_`` and five or more digits. A name read from a file
#: (spec, index) becomes a path under the dataset, so anything else (``..``, ``a/b``, an absolute path) is
#: refused before it is used.
SEQUENCE_NAME = re.compile(r"seq_[0-9]{5,}")


def check_sequence_name(value: Any, file: str | Path, key: str) -> str:
    """``value`` if it is a sequence folder name (:data:`SEQUENCE_NAME`), else a :class:`FormatError`."""
    if not isinstance(value, str) or not SEQUENCE_NAME.fullmatch(value):
        raise FormatError(file, key, "a sequence name: seq_ and five or more digits", repr(value)[:60])
    return value


def resolve_inside(base: str | Path, relative: Any, *, file: str | Path, key: str) -> Path:
    """``base / relative`` for a path ``relative`` read from ``file`` (at ``key``), refused with a
    :class:`FormatError` unless it is a non-empty relative path that stays inside ``base``.

    Paths read from files are data, not places (docs/formats.md, "Paths read from files"): an absolute
    path, a ``..`` that climbs out of ``base`` or a NUL byte would let a file's content point a reader
    anywhere. The check is on the name, not on the disk: a link inside ``base`` is followed, as its owner
    placed it there. The result is ``base`` joined with the normalised name (``a/./b`` is ``a/b``)."""
    expected = f"a relative path inside {base}"
    if not isinstance(relative, str) or not relative or "\0" in relative:
        raise FormatError(file, key, expected, repr(relative)[:80])
    rel = PurePosixPath(relative)
    if rel.is_absolute():
        raise FormatError(file, key, expected, f"the absolute path {relative[:80]!r}")
    parts: list[str] = []
    for part in rel.parts:
        if part == "..":
            if not parts:
                raise FormatError(file, key, expected, f"{relative[:80]!r}, which leaves it")
            parts.pop()
        elif part != ".":
            parts.append(part)
    if not parts:
        raise FormatError(file, key, expected, f"{relative[:80]!r}, the folder itself")
    return Path(base).joinpath(*parts)


def _file_above(path: Path) -> Path | None:
    """The nearest folder of ``path`` that exists as something other than a folder (a file): no folder,
    and so nothing, can be made under it."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def _check_out(path: str | Path, kind: str, what: str, flag: str) -> Path:
    """``path`` unless the other kind of thing (a file for a folder, a folder for a file) stands there, or
    a file stands above it, where a command's output ``kind`` ("folder" or "file") for ``what`` is to go."""
    path = Path(path)
    wrong = path.exists() and not path.is_dir() if kind == "folder" else path.is_dir()
    if wrong:
        other = "an existing file" if kind == "folder" else "an existing folder"
        raise FormatError(path, None, f"a {kind} for {what} ({flag})", other)
    blocker = _file_above(path)
    if blocker is not None:
        raise FormatError(path, None, f"a {kind} for {what} ({flag})", f"a path under the file {blocker}")
    return path


def check_out_folder(path: str | Path, what: str, *, flag: str = "--out") -> Path:
    """``path`` as a :class:`~pathlib.Path` unless a file stands there where a command's ``--out`` folder
    for ``what`` (the dataset, the observations, the predictions) is to go, or above it."""
    return _check_out(path, "folder", what, flag)


def check_out_file(path: str | Path, what: str, *, flag: str = "--out") -> Path:
    """``path`` as a :class:`~pathlib.Path` unless a folder stands where a command's output file for
    ``what`` (the results, a report, a motion) is to go, or a file stands above it: told before any work."""
    return _check_out(path, "file", what, flag)


def missing_folder(path: str | Path) -> str:
    """What stands at ``path`` where a folder was expected, for the "got" of a :class:`FormatError`."""
    return "a file, not a folder" if Path(path).exists() else "no such folder"


def missing_file(path: str | Path) -> str:
    """What stands at ``path`` where a file was expected, for the "got" of a :class:`FormatError`."""
    return "a folder, not a file" if Path(path).is_dir() else "no such file"


class NpzArrays(dict):
    """The arrays read from an npz; ``all_keys`` lists every key the file holds."""

    def __init__(self, arrays: dict[str, np.ndarray], all_keys: list[str]):
        super().__init__(arrays)
        self.all_keys = list(all_keys)


_KIND_NAMES = {"f": "float", "i": "integer", "b": "bool", "U": "string"}


def load_npz(path: str | Path, *, keys: Callable[[str], bool] | None = None) -> dict[str, np.ndarray]:
    """The arrays of a pickle-free ``.npz`` (those whose name ``keys`` accepts, default all).

    A missing or unreadable file is a :class:`FormatError`. Keys not read still show in the
    result's ``keys()`` through :class:`NpzArrays`.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "an existing .npz file", missing_file(path))
    _check_readable(path, "a readable pickle-free .npz file")
    if not zipfile.is_zipfile(path):  # numpy would call a text file "pickled data"
        raise FormatError(path, None, "a readable pickle-free .npz file", "a file that is not a zip archive (an .npz is one)")
    key = None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {}
            for key in z.files:
                if keys is None or keys(key):
                    arrays[key] = z[key]
            return NpzArrays(arrays, z.files)
    except Exception as exc:  # a truncated zip, a pickle, not an npz at all
        if key is not None and isinstance(exc, ValueError) and "allow_pickle" in str(exc):
            raise FormatError(path, key, "a plain array (an .npz here holds no pickles)", "an object array") from None
        raise FormatError(path, None, "a readable pickle-free .npz file", f"{type(exc).__name__}: {exc}") from None


def _check_readable(path: Path, expected: str) -> None:
    """A :class:`FormatError` naming the reason when ``path`` cannot be opened (permissions, a folder)."""
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise FormatError(path, None, expected, f"{type(exc).__name__}: {exc.strerror or exc}") from None


def load_json(path: str | Path) -> Any:
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "an existing JSON file", missing_file(path))
    _check_readable(path, "a readable JSON file")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(path, None, "valid JSON", str(exc)) from None


def _shape_str(shape: Sequence[int | str], dims: Mapping[str, int]) -> str:
    parts = [f"{d}={dims[d]}" if isinstance(d, str) and d in dims else str(d) for d in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def check_array(
    file: str | Path,
    key: str,
    value: np.ndarray,
    shape: Sequence[int | str],
    *,
    kind: str,
    dims: dict[str, int],
    finite: bool = True,
) -> np.ndarray:
    """Check dtype kind (``f``, ``i``, ``b``, ``U``), shape and finiteness of one array.

    Named dimensions in ``shape`` are bound in (and checked against) ``dims``.
    Integer arrays are accepted where floats are expected and returned as float64.
    """
    value = np.asarray(value)
    ok_kind = value.dtype.kind == kind or (kind == "f" and value.dtype.kind in "iu") or (
        kind == "i" and value.dtype.kind == "u")
    if not ok_kind:
        raise FormatError(file, key, f"dtype {_KIND_NAMES[kind]}", str(value.dtype))
    if value.ndim != len(shape):
        raise FormatError(file, key, f"shape {_shape_str(shape, dims)}", str(value.shape))
    for d, n in zip(shape, value.shape):
        if isinstance(d, str) and d not in dims:
            dims[d] = n
    expected = tuple(dims[d] if isinstance(d, str) else d for d in shape)
    if value.shape != expected:
        raise FormatError(file, key, f"shape {_shape_str(shape, dims)}", str(value.shape))
    if kind == "f":
        value = value.astype(np.float64, copy=False)
        if finite and not np.all(np.isfinite(value)):
            bad = int(np.sum(~np.isfinite(value)))
            raise FormatError(file, key, "finite values", f"{bad} NaN/inf entries")
    return value


def require(data: Mapping[str, Any], key: str, file: str | Path, what: str = "present") -> Any:
    if key not in data:
        raise FormatError(file, key, what, "missing")
    return data[key]


def check_frames(file: str | Path, key: str, frames: np.ndarray, n_frames: int | None = None) -> np.ndarray:
    """Frame indices ``(Ti,)``: integers, strictly increasing, inside ``[0, n_frames)`` when given."""
    frames = np.asarray(frames)
    if frames.ndim != 1 or frames.dtype.kind not in "iu":
        raise FormatError(file, key, "a 1-D integer array of frame indices", f"{frames.dtype} {frames.shape}")
    if frames.size and np.any(np.diff(frames) <= 0):
        raise FormatError(file, key, "strictly increasing frame indices", "repeated or unsorted frames")
    if frames.size and frames[0] < 0:
        raise FormatError(file, key, "frame indices >= 0", f"frame {int(frames[0])}")
    if n_frames is not None and frames.size and frames[-1] >= n_frames:
        raise FormatError(file, key, f"frame indices inside the ground truth [0, {n_frames})",
                          f"frame {int(frames[-1])}")
    return frames.astype(np.int64)


def check_rotations(file: str | Path, key: str, R: np.ndarray, *, tol: float = 1e-5) -> None:
    """Rotation matrices ``(..., 3, 3)``: orthonormal with determinant +1 to ``tol``."""
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0)
    det = det3(R) if R.size else np.ones(1)
    if err > tol or np.any(np.abs(det - 1.0) > tol):
        raise FormatError(file, key, f"rotation matrices (orthonormal, det +1, to {tol:g})",
                          f"max |RᵀR - I| = {err:.3g}, det in [{det.min():.4g}, {det.max():.4g}]")


def check_boxes(file: str | Path, key: str, boxes: np.ndarray) -> None:
    """Boxes ``(..., 4)`` in xyxy pixels with x1 >= x0 and y1 >= y0."""
    if np.any(boxes[..., 2] < boxes[..., 0]) or np.any(boxes[..., 3] < boxes[..., 1]):
        raise FormatError(file, key, "xyxy boxes with x1 >= x0 and y1 >= y0", "an inverted box")


def check_intrinsics(file: str | Path, key: str, K: np.ndarray) -> None:
    """Intrinsics ``(..., 3, 3)``: upper triangular, last row (0, 0, 1), positive focal lengths."""
    bad_row = np.abs(K[..., 2, :] - np.array([0.0, 0.0, 1.0])).max(initial=0.0) > 1e-9
    bad_low = np.abs(K[..., 1, 0]).max(initial=0.0) > 1e-9
    if bad_row or bad_low or np.any(K[..., 0, 0] <= 0) or np.any(K[..., 1, 1] <= 0):
        raise FormatError(file, key, "pinhole intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
                          "another matrix")

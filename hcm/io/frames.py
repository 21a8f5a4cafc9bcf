"""Per-frame image files of a sequence (docs/formats.md): planar depth as OpenEXR, instance masks as uint16 PNG.

    depth/000000.exr   single-part OpenEXR, one float32 channel ``Z``: planar camera depth in metres,
                       ``inf`` where no surface was hit; ZIP-compressed (lossless)
    masks/000000.png   16-bit greyscale PNG: 0 background, ``i + 1`` person ``i``
    rgb/000000.png     8-bit sRGB PNG

Writers go through a temporary name and a rename, so a killed run never leaves half a file.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import io
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from hcm.errors import FormatError
from hcm.io.validate import missing_file

#: File name of frame ``i`` in each per-frame folder.
FRAME_NAME = "{:06d}"
DEPTH_DIR, MASK_DIR, RGB_DIR = "depth", "masks", "rgb"


def frame_path(seq_dir: str | Path, kind: str, frame: int) -> Path:
    """``seq_dir/kind/000042.ext`` for ``kind`` in ``depth`` (``.exr``), ``masks``, ``rgb`` (``.png``)."""
    ext = {DEPTH_DIR: ".exr", MASK_DIR: ".png", RGB_DIR: ".png"}.get(kind)
    if ext is None:
        raise ValueError(f"kind: expected one of {DEPTH_DIR!r}, {MASK_DIR!r}, {RGB_DIR!r}, got {kind!r}")
    return Path(seq_dir) / kind / (FRAME_NAME.format(int(frame)) + ext)


def _tmp(path: Path) -> Path:
    # Keep the extension: the PNG/EXR writers pick the format from it.
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")


@functools.lru_cache(maxsize=1)
def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None)


@contextlib.contextmanager
def library_output() -> Iterator[list[str]]:
    """Keep what a C/C++ library prints off the user's terminal during the block; yields a list that
    holds its lines once the block ends.

    OpenEXR prints on its own when a file is damaged: its C core on file descriptor 2
    (``t.exr: (EXR_ERR_BAD_CHUNK_LEADER) ...``), its Python binding on ``sys.stdout`` (``Warning:
    Exception raised reading pixel data ...``), both besides raising. A reader turns the error into its
    one line and puts the library's last line in it. Both descriptors and both Python streams are
    redirected (for the few milliseconds of a read, for every thread of the process)."""
    lines: list[str] = []
    py_out = io.StringIO()
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as sink:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_out):
                yield lines
        finally:
            with contextlib.suppress(Exception):  # C stdio buffers, before the descriptors go back
                _libc().fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            # The binding's summary first, the C core's lines (the specific reason) last.
            text = py_out.getvalue() + sink.read().decode("utf-8", errors="replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


def exr_format_error(path: Path, exc: Exception | None, lines: list[str]) -> FormatError:
    """The one-line error of an unreadable EXR: the exception (``None``: the library only printed) and
    the library's last line (its reason)."""
    got = f"{type(exc).__name__}: {exc}" if exc is not None else "a damaged file"
    if lines:
        last = lines[-1].removeprefix(f"{path}: ").removeprefix(f"{path.name}: ")
        got += f" (OpenEXR: {last})"
    return FormatError(path, None, "a readable OpenEXR file", got[:300])


def read_exr_channels(path: Path) -> dict[str, np.ndarray]:
    """Every channel of every part of an OpenEXR file, ``{name: pixels}``; a damaged file is one
    :class:`FormatError` holding OpenEXR's own last line, and nothing OpenEXR prints reaches the terminal."""
    import OpenEXR

    lines: list[str] = []
    try:
        with library_output() as lines, OpenEXR.File(str(path)) as f:
            channels = {name: ch.pixels for part in f.parts for name, ch in part.channels.items()}
    except Exception as exc:  # OpenEXR raises its own error types
        raise exr_format_error(path, exc, lines) from None
    if lines and not channels:  # a cut file: the binding prints its complaint and returns no part
        raise exr_format_error(path, None, lines)
    return channels


def write_depth_exr(path: str | Path, depth: np.ndarray) -> None:
    """Write planar depth ``(H, W)`` (float32, metres, ``inf`` = no hit) as a one-channel EXR."""
    import OpenEXR

    path = Path(path)
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected shape (H, W), got {depth.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    tmp = _tmp(path)
    with library_output(), OpenEXR.File(header, {"Z": depth}) as f:
        f.write(str(tmp))
    os.replace(tmp, path)


def read_depth_exr(path: str | Path) -> np.ndarray:
    """Planar depth ``(H, W)`` float32 from ``depth/*.exr`` (channel ``Z``)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "a depth EXR file", missing_file(path))
    channels = read_exr_channels(path)
    if "Z" not in channels:
        raise FormatError(path, "Z", "a float32 depth channel 'Z'", f"channels {sorted(channels)}")
    z = np.asarray(channels["Z"])
    if z.dtype != np.float32 or z.ndim != 2:
        raise FormatError(path, "Z", "float32 (H, W)", f"{z.dtype} {z.shape}")
    return z


def write_mask_png(path: str | Path, ids: np.ndarray) -> None:
    """Write instance ids ``(H, W)`` uint16 as a 16-bit PNG."""
    from PIL import Image

    path = Path(path)
    ids = np.asarray(ids)
    if ids.ndim != 2 or ids.dtype != np.uint16:
        raise ValueError(f"ids: expected uint16 (H, W), got {ids.dtype} {ids.shape}")
    tmp = _tmp(path)
    Image.fromarray(ids).save(tmp)
    os.replace(tmp, path)


def read_mask_png(path: str | Path) -> np.ndarray:
    """Instance ids ``(H, W)`` uint16 from ``masks/*.png``."""
    from PIL import Image

    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "a 16-bit instance-mask PNG", missing_file(path))
    try:
        with Image.open(path) as im:
            if im.mode not in ("I;16", "I;16B", "I"):
                raise FormatError(path, None, "a 16-bit greyscale PNG", f"mode {im.mode}")
            ids = np.array(im)
    except FormatError:
        raise
    except Exception as exc:
        raise FormatError(path, None, "a readable PNG", f"{type(exc).__name__}: {exc}") from None
    if ids.min(initial=0) < 0 or ids.max(initial=0) > 65535:
        raise FormatError(path, None, "ids in 0 … 65535", f"[{ids.min()}, {ids.max()}]")
    return ids.astype(np.uint16)


def read_rgb_png(path: str | Path) -> np.ndarray:
    """RGB ``(H, W, 3)`` uint8 from ``rgb/*.png``."""
    from PIL import Image

    path = Path(path)
    if not path.is_file():
        raise FormatError(path, None, "an RGB PNG", missing_file(path))
    with Image.open(path) as im:
        return np.array(im.convert("RGB"))

"""Reading Blender's passes back: planar depth and exact instance ids from multilayer OpenEXR files.

Blender 5.0 writes the Z pass of Workbench and Cycles as planar camera depth in metres, with 1e10
where nothing was hit (docs/rendering.md); the dataset stores ``inf`` there. The id render stores instance
id ``k`` as the red value ``k / ID_SCALE`` (exact in float32), with anti-aliasing off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hcm.errors import FormatError
from hcm.io.frames import read_exr_channels

#: Blender's value for "no surface hit" in the Z pass.
BLENDER_NO_HIT = 1e10
#: Instance ids are stored in the red channel as ``id / ID_SCALE`` (exact in float32).
ID_SCALE = 256.0


def _depth(path: Path, channels: dict[str, np.ndarray]) -> np.ndarray:
    name = next((k for k in channels if k.endswith("Depth.Z")), None)
    if name is None:
        raise FormatError(path, "*.Depth.Z", "a depth channel (enable the Z pass)", f"channels {sorted(channels)}")
    depth = np.asarray(channels[name], dtype=np.float32)
    return np.where(depth >= BLENDER_NO_HIT * 0.5, np.float32(np.inf), depth)


def read_exr_depth(path: str | Path) -> np.ndarray:
    """Planar depth ``(H, W)`` float32 from a multilayer EXR's ``*.Depth.Z`` channel; ``inf`` where
    Blender hit nothing."""
    path = Path(path)
    return _depth(path, read_exr_channels(path))


def read_id_exr(path: str | Path, *, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Instance ids ``(H, W)`` uint16 and planar depth ``(H, W)`` float32 (``inf``: no hit; ``None``
    when ``depth=False``) from an id render."""
    path = Path(path)
    channels = read_exr_channels(path)
    name = next((k for k in channels if k.endswith("Combined.R")), None)
    if name is None:
        name = next((k for k in channels if k.endswith("Combined")), None)
    if name is None:
        raise FormatError(path, "*.Combined", "the id render's colour channel", f"channels {sorted(channels)}")
    red = np.asarray(channels[name])
    red = red[..., 0] if red.ndim == 3 else red
    ids = np.rint(red * ID_SCALE).astype(np.uint16)
    return ids, (_depth(path, channels) if depth else None)

"""Auto exposure: the exposure (in stops) that puts the people of a sequence at a set brightness.

Brightness is measured where a viewer and a detector look, on the people: the median *display luma* of
their pixels, Rec. 709 weights on the 8-bit sRGB values scaled to 0-1 (what the PNG shows; an 18% grey
card exposed as a camera meters it displays at about 0.46). The renderer meters a few probe frames before
it renders a sequence (generator/render/blender.py) and sets Blender's ``view_settings.exposure``, which
scales the scene's linear light by ``2 ** exposure`` before the view transform. Pure functions here.
"""

from __future__ import annotations

import numpy as np

#: People's median display luma auto exposure aims at, and the band docs/rendering.md holds it to.
EXPOSURE_TARGET = 0.45
EXPOSURE_BAND = (0.25, 0.65)
#: Stops auto exposure may move (a scene that needs more is lit wrongly, not metered wrongly).
EXPOSURE_RANGE = (-4.0, 8.0)
#: Close enough to the target to stop metering (display luma).
EXPOSURE_TOLERANCE = 0.02
#: Fewer people pixels than this over the probe frames: meter the whole picture instead.
MIN_PEOPLE_PIXELS = 50
REC709 = np.array([0.2126, 0.7152, 0.0722])


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """Linear light of sRGB-encoded values ``v`` in 0-1 (the IEC 61966-2-1 curve)."""
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def display_luma(rgb: np.ndarray) -> np.ndarray:
    """``(H, W)`` display luma in 0-1 of an ``(H, W, 3)`` uint8 sRGB image."""
    return (np.asarray(rgb, dtype=np.float64) / 255.0) @ REC709


def people_luma(rgbs: list[np.ndarray], masks: list[np.ndarray]) -> tuple[float, int]:
    """Median display luma of the pixels of ``masks`` (uint16 ids, ``> 0`` a person) over the frames
    ``rgbs`` (``(H, W, 3)`` uint8), and how many pixels it was taken over; the whole pictures' median
    when fewer than :data:`MIN_PEOPLE_PIXELS` show a person (0 is then the count)."""
    lumas = [display_luma(rgb) for rgb in rgbs]
    people = np.concatenate([y[m > 0] for y, m in zip(lumas, masks)]) if lumas else np.zeros(0)
    if len(people) >= MIN_PEOPLE_PIXELS:
        return float(np.median(people)), int(len(people))
    return float(np.median(np.concatenate([y.ravel() for y in lumas]))), 0


def next_exposure(exposure: float, measured: float, *, target: float = EXPOSURE_TARGET) -> float:
    """The exposure (stops) to try after ``measured`` display luma at ``exposure``: the step that would
    take the measured linear light to the target's under a pure sRGB transform (exact for Blender's
    "Standard" view, a good step for AgX, which is monotonic), clipped to :data:`EXPOSURE_RANGE`."""
    lo = srgb_to_linear(np.float64(1.0 / 255.0))  # a black measurement still moves by a finite step
    step = np.log2(srgb_to_linear(np.float64(target)) / max(float(srgb_to_linear(np.float64(measured))), float(lo)))
    return float(np.clip(exposure + step, *EXPOSURE_RANGE))


__all__ = ["EXPOSURE_BAND", "EXPOSURE_RANGE", "EXPOSURE_TARGET", "EXPOSURE_TOLERANCE", "MIN_PEOPLE_PIXELS",
           "display_luma", "next_exposure", "people_luma", "srgb_to_linear"]

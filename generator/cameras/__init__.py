"""Camera heuristics (issue 4, item 4): plain numpy, no renderer.

    from generator.cameras import SceneQuery, Subject, sample_camera, camera_from_dict

    subject = Subject((joints_p0, joints_p1), target=0)      # (T, 24, 3) world joints per person
    cam = sample_camera("random", rng, subject, scene, n_frames=T, fps=30.0, width=1280, height=720)
    track = cam.trajectory(subject, n_frames=T, fps=30.0, width=1280, height=720)   # CameraTrack
    spec = camera_to_dict(cam)        # {"heuristic": "orbit", "params": {...}}, JSON-ready
    assert camera_from_dict(spec) == cam

``scene`` is anything implementing :class:`SceneQuery` (``extent``, ``terrain_height``, ``obstacle_distance``).
Every heuristic meets, or :meth:`~CameraHeuristic.sample` resamples until it meets, the constraints of
:func:`check_camera`. See docs/cameras.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from generator.cameras.scene import FlatScene, SceneQuery, extent_margin, segment_clear
from generator.cameras.subject import Subject
from generator.cameras.common import (
    DEFAULT_MAX_TRIES, MIN_EXTENT_MARGIN, MIN_IN_VIEW_FRACTION, MIN_JOINTS_IN_VIEW, MIN_OBSTACLE_CLEARANCE,
    MIN_PERSON_CLEARANCE, MIN_TERRAIN_CLEARANCE, CameraCheck, CameraHeuristic, CameraPlacementError, check_camera, people_in_view,
)
from generator.cameras.fixed import PanCamera, StaticCamera
from generator.cameras.moving import ArcCamera, OrbitCamera, TrackingCamera
from generator.cameras.handheld import HandheldCamera
from generator.cameras.dolly_zoom import DollyZoomCamera, image_height
from hcm.errors import HCMInputError

#: The heuristics by ``--camera`` name (``random`` picks one of these).
HEURISTICS: dict[str, type[CameraHeuristic]] = {
    cls.KIND: cls for cls in (DollyZoomCamera, ArcCamera, HandheldCamera, TrackingCamera, OrbitCamera,
                              PanCamera, StaticCamera)
}
#: Every ``--camera`` choice.
CAMERA_CHOICES: tuple[str, ...] = ("random", *HEURISTICS)


def sample_camera(kind: str, rng: np.random.Generator, subject: Subject, scene: SceneQuery, *, n_frames: int,
                  fps: float, width: int, height: int, max_tries: int = DEFAULT_MAX_TRIES) -> CameraHeuristic:
    """Sample heuristic ``kind`` (one of :data:`CAMERA_CHOICES`).

    ``random`` shuffles :data:`HEURISTICS` with ``rng`` and samples them in that order until one finds a
    valid camera (so a scene too tight for an orbit still gets a camera); it raises
    :class:`CameraPlacementError` only when all of them fail.
    """
    if kind not in CAMERA_CHOICES:
        raise HCMInputError(f"--camera: expected one of {', '.join(CAMERA_CHOICES)}, got {kind!r}")
    clip = dict(n_frames=n_frames, fps=fps, width=width, height=height, max_tries=max_tries)
    if kind != "random":
        return HEURISTICS[kind].sample(rng, subject, scene, **clip)
    if not isinstance(rng, np.random.Generator):
        raise HCMInputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    errors = []
    for i in rng.permutation(len(HEURISTICS)):
        try:
            return list(HEURISTICS.values())[int(i)].sample(rng, subject, scene, **clip)
        except CameraPlacementError as e:
            errors.append(str(e))
    raise CameraPlacementError("camera 'random': every heuristic failed: " + " || ".join(errors))


def camera_to_dict(camera: CameraHeuristic) -> dict[str, Any]:
    """``{"heuristic": KIND, "params": camera.to_dict()}`` (meta.json's ``camera``)."""
    return {"heuristic": camera.KIND, "params": camera.to_dict()}


def camera_from_dict(data: dict[str, Any]) -> CameraHeuristic:
    """Inverse of :func:`camera_to_dict`."""
    if not isinstance(data, dict) or set(data) != {"heuristic", "params"}:
        raise HCMInputError(f"camera: expected a dict with keys 'heuristic' and 'params', got {data!r}")
    kind = data["heuristic"]
    if kind not in HEURISTICS:
        raise HCMInputError(f"camera 'heuristic': expected one of {', '.join(HEURISTICS)}, got {kind!r}")
    return HEURISTICS[kind].from_dict(data["params"])


__all__ = [
    "CAMERA_CHOICES", "DEFAULT_MAX_TRIES", "HEURISTICS", "MIN_EXTENT_MARGIN", "MIN_IN_VIEW_FRACTION",
    "MIN_JOINTS_IN_VIEW", "MIN_OBSTACLE_CLEARANCE", "MIN_PERSON_CLEARANCE", "MIN_TERRAIN_CLEARANCE", "ArcCamera", "CameraCheck",
    "CameraHeuristic", "CameraPlacementError", "DollyZoomCamera", "FlatScene", "HandheldCamera", "OrbitCamera",
    "PanCamera", "SceneQuery", "StaticCamera", "Subject", "TrackingCamera", "camera_from_dict", "camera_to_dict",
    "check_camera", "extent_margin", "image_height", "people_in_view", "sample_camera", "segment_clear",
]

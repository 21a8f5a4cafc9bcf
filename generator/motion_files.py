"""``--motions PATH``: clips from a folder of motion files (the project's ``.npz`` format, as
``hcm-motion convert`` writes it from AMASS, CMU ASF/AMC or BVH).

Only ``test``-split motions long enough for the sequence are drawn. A draw picks a motion and a window
start; the description names the file by its path inside the folder and its content hash, so a spec
rebuilds exactly that window, refuses a file that changed, and names no place outside the search path
(generator/assets.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from generator.assets import find_asset, recorded_name
from hcm.errors import HCMInputError
from hcm.io.atomic import file_sha256
from hcm.motion import Motion, load_motion, resample


@lru_cache(maxsize=256)
def _load(path: str, fps: float) -> Motion:
    return resample(load_motion(path), fps)


def _window(motion: Motion, start: int, n_frames: int) -> Motion:
    sl = slice(start, start + n_frames)
    return Motion(id=f"{motion.id}@{start}", source=motion.source, split=motion.split, fps=motion.fps,
                  global_orient=motion.global_orient[sl].copy(), body_pose=motion.body_pose[sl].copy(),
                  transl=motion.transl[sl].copy(), contacts=motion.contacts[sl].copy())


@dataclass
class FileMotions:
    """Draws ``n_frames`` windows of the ``test``-split motions in ``folder`` (``*.npz``, recursively)."""

    folder: str
    n_frames: int
    fps: float = 30.0
    root: Path = field(init=False, default=Path("."))
    files: list[Path] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        root = Path(self.folder)
        if not root.is_dir():
            raise HCMInputError(f"--motions: expected a folder of motion .npz files, got {self.folder!r}")
        # Paths under the resolved folder (not each file resolved): a spec records them relative to it.
        self.root = root.resolve()
        for path in sorted(self.root.rglob("*.npz")):
            m = _load(str(path), float(self.fps))
            if m.split == "test" and m.n_frames >= self.n_frames:
                self.files.append(path)
        if not self.files:
            raise HCMInputError(f"--motions {self.folder}: expected at least one test-split motion of "
                                f">= {self.n_frames} frames at {self.fps:g} fps, found none")

    def __call__(self, rng: np.random.Generator, rest_joints: np.ndarray) -> tuple[Motion, dict]:
        path = self.files[int(rng.integers(len(self.files)))]
        m = _load(str(path), float(self.fps))
        start = int(rng.integers(m.n_frames - self.n_frames + 1))
        desc = {"kind": "file", "path": recorded_name(path, self.root), "sha256": file_sha256(path), "start": start,
                "n_frames": int(self.n_frames), "fps": float(self.fps)}
        return _window(m, start, self.n_frames), desc

    @staticmethod
    def build(desc: dict, *, search: Sequence[str | Path] = (), file: str | Path = "spec",
              key: str = "motion_source.path") -> Motion:
        """Rebuild the window a description names, its file found in ``search`` (then ``HCM_ASSET_PATH``)
        by path and sha256 (:func:`generator.assets.find_asset`); ``file`` and ``key`` name the spec."""
        path = find_asset(desc.get("path"), desc.get("sha256"), search, file=file, key=key, what="the motion file")
        try:
            start, n_frames, fps = int(desc["start"]), int(desc["n_frames"]), float(desc["fps"])
        except (KeyError, TypeError, ValueError) as e:
            raise HCMInputError(f"{file}: key '{key.rsplit('.', 1)[0]}': expected start, n_frames and fps, "
                                f"got {type(e).__name__}: {e}") from None
        return _window(_load(str(path), fps), start, n_frames)

"""Shared machinery of the camera heuristics: intrinsics, smoothing, the constraint check and the
base class with the resample-until-valid loop."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from generator.cameras.scene import SceneQuery, extent_margin, scene_extent, segment_clear
from generator.cameras.subject import Subject
from hcm.conventions import HCM24_JOINT_NAMES, ROOT_JOINT, principal_point_unshifted
from hcm.errors import HCMInputError
from hcm.geometry import camera_centers, look_at_R_cw, project_points
from hcm.io.dataset import CameraTrack

#: The camera centre stays at least this far above the terrain under it (metres).
MIN_TERRAIN_CLEARANCE = 0.3
#: ... and at least this far from every obstacle surface (metres).
MIN_OBSTACLE_CLEARANCE = 0.3
#: ... and at least this far from every joint of every present person (metres).
MIN_PERSON_CLEARANCE = 0.5
#: ... and at least this far inside the scene's ground extent (``SceneQuery.extent``), horizontally
#: (metres): a camera beyond the ground films the edge of the world. 0.5 m, as the navigable area keeps
#: its cell centres 0.5 m inside the extent: a camera stands where a person may stand.
MIN_EXTENT_MARGIN = 0.5
#: Fraction of frames that must show at least one person.
MIN_IN_VIEW_FRACTION = 0.9
#: A person is in view where at least this many of the 24 joints project inside the image in front of
#: the camera (beyond NEAR_Z) and the line of sight to the pelvis or the head misses every obstacle.
MIN_JOINTS_IN_VIEW = 12
NEAR_Z = 0.1
#: Sampling tries before a heuristic gives up.
DEFAULT_MAX_TRIES = 40

_HEAD = HCM24_JOINT_NAMES.index("head")


class CameraPlacementError(HCMInputError):
    """No parameters of a heuristic gave a valid camera for this subject and scene."""


# ----------------------------------------------------------------------------- small numerics


def focal_from_hfov(hfov_deg: float | np.ndarray, width: int) -> np.ndarray:
    """Focal length in pixels from the horizontal field of view (square pixels)."""
    return (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)


def fit_distance(hfov_deg: float, width: int, height: int, size: float) -> float:
    """Distance (m) at which an upright object ``size`` metres tall fills the vertical field of view."""
    half_v = np.arctan(np.tan(np.radians(hfov_deg) / 2.0) * height / width)
    return float(size / 2.0 / np.tan(half_v))


def intrinsics(focal_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """``K (T, 3, 3)`` for per-frame focal lengths ``(T,)``; ``cx = W/2 - 0.5``, ``cy = H/2 - 0.5``."""
    f = np.asarray(focal_px, dtype=np.float64).reshape(-1)
    cx, cy = principal_point_unshifted(width, height)
    K = np.zeros((len(f), 3, 3))
    K[:, 0, 0] = f
    K[:, 1, 1] = f
    K[:, 0, 2] = cx
    K[:, 1, 2] = cy
    K[:, 2, 2] = 1.0
    return K


def critically_damped(target: np.ndarray, omega: float, dt: float) -> np.ndarray:
    """Critically damped follow ``x'' = ω²(g - x) - 2ω x'`` of ``target (T, D)``.

    Exact per step for a target held constant over the step. Starts in the steady state of the
    target's initial velocity ``v`` (mean over the first 0.5 s): ``x0 = g0 - 2 v / ω``, so a target
    moving at constant speed is followed with the constant lag ``2 v / ω`` from the first frame.
    """
    g = np.asarray(target, dtype=np.float64)
    T = len(g)
    n = max(1, min(T - 1, int(round(0.5 / dt))))
    v = (g[n] - g[0]) / (n * dt) if T > 1 else np.zeros(g.shape[1:])
    x = g[0] - 2.0 * v / omega
    out = np.empty_like(g)
    out[0] = x
    decay = math.exp(-omega * dt)
    for t in range(1, T):
        e = x - g[t]
        c = v + omega * e
        x = g[t] + (e + c * dt) * decay
        v = (v - omega * c * dt) * decay
        out[t] = x
    return out


def gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian low-pass of ``x (T, ...)`` along time, edges padded by reflection of the slope
    (odd extension, so linear trends pass unchanged)."""
    x = np.asarray(x, dtype=np.float64)
    if sigma_frames <= 0 or len(x) < 3:
        return x.copy()
    r = int(math.ceil(3 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    k /= k.sum()
    T = len(x)
    idx_lo = np.clip(np.arange(r, 0, -1), 0, T - 1)
    idx_hi = np.clip(T - 1 - np.arange(1, r + 1), 0, T - 1)
    pad = np.concatenate([2 * x[:1] - x[idx_lo], x, 2 * x[-1:] - x[idx_hi]])
    flat = pad.reshape(len(pad), -1)
    out = np.stack([np.convolve(flat[:, c], k, mode="valid") for c in range(flat.shape[1])], axis=-1)
    return out.reshape(x.shape)


def smoothstep(u: np.ndarray) -> np.ndarray:
    """``3u² - 2u³`` on [0, 1] (zero velocity at both ends)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def band_limited_noise(seed: int, n_frames: int, fps: float, channels: int, *, f_lo: float, f_hi: float,
                       n_tones: int = 12) -> np.ndarray:
    """``(n_frames, channels)`` zero-mean, unit-RMS noise with energy between ``f_lo`` and ``f_hi`` Hz.

    A sum of ``n_tones`` sinusoids per channel with log-uniform frequencies, amplitudes ∝ 1/f (handheld
    shake is mostly slow sway) and random phases, all drawn from ``numpy.random.default_rng(seed)``. The
    tones do not depend on ``n_frames``: a longer clip extends a shorter one.
    """
    rng = np.random.default_rng(seed)
    freq = np.exp(rng.uniform(np.log(f_lo), np.log(f_hi), size=(channels, n_tones)))
    phase = rng.uniform(0, 2 * np.pi, size=(channels, n_tones))
    amp = 1.0 / freq
    amp *= np.sqrt(2.0 / np.sum(amp**2, axis=1, keepdims=True))  # RMS of the sum = 1
    t = np.arange(n_frames) / fps
    return np.einsum("ck,tck->tc", amp, np.sin(2 * np.pi * freq[None] * t[:, None, None] + phase[None]))


def look_at_track(eye: np.ndarray, target: np.ndarray, focal_px: np.ndarray, width: int, height: int) -> CameraTrack:
    """``CameraTrack`` of cameras at ``eye (T, 3)`` looking at ``target (T, 3)`` with +Z up (no roll)."""
    eye = np.asarray(eye, dtype=np.float64)
    R = look_at_R_cw(eye, np.asarray(target, dtype=np.float64))
    t = -np.einsum("tij,tj->ti", R, eye)
    f = np.broadcast_to(np.asarray(focal_px, dtype=np.float64), (len(eye),))
    return CameraTrack(K=intrinsics(f, width, height), R_cw=R, t_cw=t)


# ----------------------------------------------------------------------------- parameter checks


def check_float(name: str, value: Any, lo: float, hi: float) -> float:
    """``value`` as a Python float in ``[lo, hi]``, else :class:`HCMInputError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise HCMInputError(f"camera parameter {name!r}: expected a number in [{lo}, {hi}], got {value!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise HCMInputError(f"camera parameter {name!r}: expected a number in [{lo}, {hi}], got {value!r}")
    return v


def check_vec(name: str, value: Any, n: int = 3) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite Python floats."""
    arr = np.asarray(value, dtype=object)
    try:
        out = tuple(float(x) for x in np.asarray(value, dtype=np.float64).reshape(-1))
    except (TypeError, ValueError):
        out = ()
    if arr.shape != (n,) or len(out) != n or not all(math.isfinite(x) for x in out):
        raise HCMInputError(f"camera parameter {name!r}: expected {n} finite numbers, got {value!r}")
    return out


def check_int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= int(value) <= hi:
        raise HCMInputError(f"camera parameter {name!r}: expected an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


# ----------------------------------------------------------------------------- constraint check


@dataclass(frozen=True)
class CameraCheck:
    """Measured constraints of a camera track against a subject and a scene (see the module constants)."""

    min_terrain_clearance: float
    min_obstacle_distance: float
    min_person_distance: float
    in_view_fraction: float
    in_view: np.ndarray  # (T,) bool: some person is in view
    problems: tuple[str, ...]
    #: Least signed horizontal distance of a camera centre inside the extent's border (negative:
    #: outside it; ``+inf``: an unbounded scene).
    min_extent_margin: float = math.inf

    @property
    def ok(self) -> bool:
        return not self.problems


def people_in_view(track: CameraTrack, subject: Subject, scene: SceneQuery | None, width: int, height: int) -> np.ndarray:
    """``(P, T)`` bool: person p is in view at frame t (see :data:`MIN_JOINTS_IN_VIEW`)."""
    T = track.n_frames
    C = camera_centers(track.R_cw, track.t_cw)
    out = np.zeros((subject.n_people, T), dtype=bool)
    for p, (J, present) in enumerate(zip(subject.joints_world, subject.present)):
        Jf = np.where(present[:, None, None], J, 0.0)
        uv, z = project_points(Jf, track.K, track.R_cw, track.t_cw)
        with np.errstate(invalid="ignore"):
            inside = ((z > NEAR_Z) & (uv[..., 0] >= -0.5) & (uv[..., 0] <= width - 0.5)
                      & (uv[..., 1] >= -0.5) & (uv[..., 1] <= height - 0.5))
        ok = present & (inside.sum(axis=1) >= MIN_JOINTS_IN_VIEW)
        if scene is not None and ok.any():
            idx = np.nonzero(ok)[0]
            seen = (segment_clear(scene, C[idx], Jf[idx, ROOT_JOINT])
                    | segment_clear(scene, C[idx], Jf[idx, _HEAD]))
            ok[idx] = seen
        out[p] = ok
    return out


def check_camera(track: CameraTrack, subject: Subject, scene: SceneQuery, *, width: int, height: int) -> CameraCheck:
    """Measure the constraints every heuristic must meet; ``problems`` lists the violated ones."""
    problems = []
    arrays_ok = all(np.all(np.isfinite(a)) for a in (track.K, track.R_cw, track.t_cw))
    if not arrays_ok:
        return CameraCheck(-np.inf, -np.inf, -np.inf, 0.0, np.zeros(track.n_frames, bool), ("non-finite camera arrays",),
                           -np.inf)
    C = camera_centers(track.R_cw, track.t_cw)
    inside = extent_margin(scene_extent(scene), C[:, :2])
    terrain = C[:, 2] - np.asarray(scene.terrain_height(C[:, :2]), dtype=np.float64)
    obstacle = np.asarray(scene.obstacle_distance(C), dtype=np.float64)
    person = np.inf
    for J, present in zip(subject.joints_world, subject.present):
        if present.any():
            d = np.linalg.norm(J[present] - C[present, None, :], axis=-1)
            person = min(person, float(d.min()))
    in_view = people_in_view(track, subject, scene, width, height).any(axis=0)
    frac = float(in_view.mean())
    tmin, omin, emin = float(terrain.min()), float(obstacle.min()), float(inside.min())
    if tmin < MIN_TERRAIN_CLEARANCE:
        problems.append(f"camera {tmin:.2f} m above the terrain at frame {int(terrain.argmin())} "
                        f"(need >= {MIN_TERRAIN_CLEARANCE})")
    if omin < MIN_OBSTACLE_CLEARANCE:
        problems.append(f"camera {omin:.2f} m from an obstacle at frame {int(obstacle.argmin())} "
                        f"(need >= {MIN_OBSTACLE_CLEARANCE})")
    if person < MIN_PERSON_CLEARANCE:
        problems.append(f"camera {person:.2f} m from a person (need >= {MIN_PERSON_CLEARANCE})")
    if emin < MIN_EXTENT_MARGIN:
        where = f"{emin:.2f} m inside" if emin >= 0 else f"{-emin:.2f} m outside"
        problems.append(f"camera {where} the scene's ground extent at frame {int(inside.argmin())} "
                        f"(need >= {MIN_EXTENT_MARGIN} m inside)")
    if frac < MIN_IN_VIEW_FRACTION:
        problems.append(f"a person is in view in {100 * frac:.0f}% of the frames (need >= {100 * MIN_IN_VIEW_FRACTION:.0f}%)")
    return CameraCheck(tmin, omin, person, frac, in_view, tuple(problems), emin)


# ----------------------------------------------------------------------------- base class


@dataclass(frozen=True)
class CameraHeuristic:
    """Base of the heuristics: frozen dataclasses of JSON-ready parameters.

    Subclasses set ``KIND``, validate their fields in ``_validate`` (returning the normalised values),
    draw parameters in ``_draw`` and build the track in ``trajectory``.
    """

    KIND: ClassVar[str] = ""
    #: Whether K may change over the clip.
    ZOOMS: ClassVar[bool] = False

    def __post_init__(self) -> None:
        for name, value in self._validate().items():
            object.__setattr__(self, name, value)

    def _validate(self) -> dict[str, Any]:
        raise NotImplementedError

    # -- serialisation
    def to_dict(self) -> dict[str, Any]:
        """The parameters as JSON-ready Python values (floats, ints, lists)."""
        def plain(v: Any) -> Any:
            if isinstance(v, (tuple, list)):
                return [plain(x) for x in v]
            if isinstance(v, bool) or isinstance(v, int):
                return int(v)
            return float(v)
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, params: dict[str, Any]):
        """Rebuild from :meth:`to_dict`'s output; unknown or missing keys raise :class:`HCMInputError`."""
        if not isinstance(params, dict):
            raise HCMInputError(f"camera {cls.KIND!r} params: expected a dict, got {type(params).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(params) - set(names))
        missing = [n for n in names if n not in params]
        if unknown or missing:
            raise HCMInputError(f"camera {cls.KIND!r} params: unknown keys {unknown}, missing keys {missing}; "
                                f"expected exactly {names}")
        return cls(**{n: params[n] for n in names})

    # -- geometry
    def trajectory(self, subject: Subject, *, n_frames: int, fps: float, width: int, height: int) -> CameraTrack:
        """The camera of every frame: ``K (T,3,3)``, ``R_cw (T,3,3)``, ``t_cw (T,3)``; a pure function of
        the parameters, the people and the clip settings."""
        check_clip(subject, n_frames=n_frames, fps=fps, width=width, height=height)
        return self._trajectory(subject, fps=float(fps), width=int(width), height=int(height))

    def _trajectory(self, subject: Subject, *, fps: float, width: int, height: int) -> CameraTrack:
        raise NotImplementedError

    def extra_problems(self, track: CameraTrack, subject: Subject, *, width: int, height: int) -> list[str]:
        """Heuristic-specific constraint violations (the dolly zoom's image height, for one)."""
        return []

    # -- sampling
    @classmethod
    def _draw(cls, rng: np.random.Generator, subject: Subject, scene: SceneQuery, *, fps: float,
              width: int, height: int):
        raise NotImplementedError

    @classmethod
    def sample(cls, rng: np.random.Generator, subject: Subject, scene: SceneQuery, *, n_frames: int, fps: float,
               width: int, height: int, max_tries: int = DEFAULT_MAX_TRIES):
        """Draw parameters from ``rng`` until the track meets every constraint (:func:`check_camera`,
        the scene's ground extent included).

        Raises :class:`CameraPlacementError` (an :class:`HCMInputError`) after ``max_tries`` failures,
        with the problems of the last tries.
        """
        check_clip(subject, n_frames=n_frames, fps=fps, width=width, height=height)
        check_int("max_tries", max_tries, 1, 10**6)
        if not isinstance(rng, np.random.Generator):
            raise HCMInputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        scene_extent(scene)  # a scene without a valid extent is refused before any draw
        seen: list[str] = []
        for _ in range(int(max_tries)):
            try:
                cam = cls._draw(rng, subject, scene, fps=float(fps), width=int(width), height=int(height))
                track = cam.trajectory(subject, n_frames=n_frames, fps=fps, width=width, height=height)
            except CameraPlacementError as e:  # a draw that cannot be built (the dolly solve failed)
                seen.append(str(e))
                continue
            check = check_camera(track, subject, scene, width=width, height=height)
            problems = list(check.problems) + cam.extra_problems(track, subject, width=width, height=height)
            if not problems:
                return cam
            seen.append("; ".join(problems))
        last = " | ".join(dict.fromkeys(seen[-3:]))
        raise CameraPlacementError(f"camera {cls.KIND!r}: no valid camera in {max_tries} tries for person "
                                   f"{subject.target} ({subject.n_people} people); last problems: {last}")


def check_clip(subject: Subject, *, n_frames: int, fps: float, width: int, height: int) -> None:
    if not isinstance(subject, Subject):
        raise HCMInputError(f"subject: expected a generator.cameras.Subject, got {type(subject).__name__}")
    check_int("n_frames", n_frames, 2, 10**7)
    if n_frames != subject.n_frames:
        raise HCMInputError(f"n_frames: expected the subject's {subject.n_frames} frames, got {n_frames}")
    check_float("fps", fps, 1e-3, 1e4)
    check_int("width", width, 2, 100_000)
    check_int("height", height, 2, 100_000)


def ground_z(scene: SceneQuery, xy: np.ndarray) -> np.ndarray:
    """Terrain height ``(N,)`` under ``xy (N, 2)``."""
    return np.asarray(scene.terrain_height(np.asarray(xy, dtype=np.float64).reshape(-1, 2)), dtype=np.float64)


def unit2(angle_rad: float | np.ndarray) -> np.ndarray:
    """Horizontal unit vectors ``(..., 3)`` at azimuth ``angle_rad``."""
    a = np.asarray(angle_rad, dtype=np.float64)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)

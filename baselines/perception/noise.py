"""Noise presets of the simulated detectors: ``low < paper < high``.

``paper`` is calibrated on the default benchmark (``hcm-generate --n 25 --seed 0 --frames 300``, at
320×180; benchmarks/calibrate_perception.py) so that the direct baseline lands near the paper's "HybrIK +
SLAM" row (W-MPJPE 1137.3, WA-MPJPE 780.3, W-RJE 1100.9, PA-MPJPE 67.6, ACCEL 51.3, ATE 155.8, ATE-S
1670.7, CAM ACCEL 17.1): within ±15% on six columns; W-MPJPE and W-RJE, set by the SLAM's scale gauge
and the camera paths rather than by any noise here, are more than twice the paper's (docs/perception.md).
Angles in radians, lengths in metres, pixel figures in pixels, ``*_rel`` relative to the box height.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from hcm.errors import HCMInputError


@dataclass(frozen=True)
class NoisePreset:
    name: str
    # 2D keypoints (ViTPose-like)
    kp_rel: float = 0.02            # std of a visible joint, times the box height
    kp_floor_px: float = 1.0        # std floor, pixels, grows as ref_box_px / box height for small people
    kp_ref_box_px: float = 60.0
    kp_occluded_gain: float = 3.0   # std multiplier for an occluded joint
    kp_vis_gain: float = 2.0        # std multiplier grows by this times (1 - visible fraction)
    kp_outlier_p: float = 0.02      # chance of a gross error (anywhere in the box)
    kp_drop_occluded_p: float = 0.3  # chance an occluded joint is not reported at all
    # 3D bodies (HybrIK-like), camera frame
    pose_lowpass: float = 0.103     # std of the temporally correlated local-pose error per axis
    pose_rho: float = 0.95          # AR(1) coefficient of that error, per frame
    pose_white: float = 0.025       # per-frame local-pose error per axis
    root_lowpass: float = 0.06
    root_white: float = 0.042
    depth_rel: float = 0.12         # std of the depth error as a fraction of the depth (grows with distance)
    depth_rho: float = 0.9
    shape_std: float = 0.08         # per-track phenotype offset
    shape_white: float = 0.02       # per-frame phenotype jitter
    body_occlusion_gain: float = 1.0  # pose/root std multiplier grows by this times (1 - visible fraction)
    # tracks (ByteTrack-like)
    min_visible_fraction: float = 0.15
    fragment_p: float = 0.0         # chance per frame that a track breaks and continues under a new id
    switch_p: float = 0.0           # chance per frame that two overlapping tracks swap identities
    box_jitter_rel: float = 0.02
    # SLAM (DROID-SLAM-like). Its scale (docs/perception.md, "SLAM scale"): one SLAM unit is the median
    # depth of the scene in the first `slam_scale_frames` frames, times exp(slam_depth_scale_log_std N).
    slam_scale_frames: int = 8       # frames whose scene depth sets the unit (DROID-SLAM's 8 warm-up keyframes)
    slam_depth_scale_log_std: float = 0.2  # log-normal error of that depth estimate
    # None: the model above. A number σ: the earlier scale exp(σ N) around 1 (nearly metric; σ = 0 for
    # tests of a noise-free chain); an older meta.json's noise_params (0.25) reproduce the older SLAM.
    slam_scale_log_std: float | None = None
    slam_trans_step: float = 0.0047  # random-walk std of the position drift per frame, metres
    slam_trans_motion: float = 0.022  # extra drift per metre of camera motion
    # Random-walk std of the rotation drift per frame, radians. Set so that the default benchmark's
    # cameras drift as COLMAP's models of the same rendered frames do (median end-of-sequence drift
    # 2.39° against COLMAP's 2.40°; benchmarks/calibrate_perception.py --colmap prints both): the paper's
    # table measures no rotation, and the earlier 0.0012 drifted 15.9° (docs/perception.md).
    slam_rot_step: float = 0.00018
    slam_step_rho: float = 0.95     # AR(1) coefficient of the drift steps
    slam_jitter: float = 0.0043      # per-frame position jitter, metres
    slam_cover_gain: float = 3.0     # drift multiplier grows by this times the image share people cover
    slam_points: int = 200
    slam_point_std: float = 0.02     # 3D point error, metres
    slam_obs_px: float = 1.0         # per-frame observation noise, pixels

    def to_dict(self) -> dict[str, Any]:
        return {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NoisePreset:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise HCMInputError(f"noise preset: unknown key {unknown[0]!r}; expected keys among {sorted(known)}")
        return cls(**d)

    def scaled(self, name: str, factor: float) -> NoisePreset:
        """Every error magnitude times ``factor`` (probabilities capped at 1; structure kept).

        The SLAM scale is not an error magnitude and is kept: a monocular SLAM's unit is a gauge, as
        right in one preset as in another (``slam_scale_frames``, ``slam_depth_scale_log_std`` and
        ``slam_scale_log_std`` are not scaled), so presets differ in drift, not in scale.
        """
        mags = ("kp_rel", "kp_floor_px", "pose_lowpass", "pose_white", "root_lowpass", "root_white", "depth_rel",
                "shape_std", "shape_white", "box_jitter_rel", "slam_trans_step",
                "slam_trans_motion", "slam_rot_step", "slam_jitter", "slam_point_std", "slam_obs_px")
        probs = ("kp_outlier_p", "kp_drop_occluded_p", "fragment_p", "switch_p")
        kw: dict[str, Any] = {k: getattr(self, k) * factor for k in mags}
        kw.update({k: min(1.0, getattr(self, k) * factor) for k in probs})
        return replace(self, name=name, **kw)


_PAPER = NoisePreset(name="paper")
PRESETS: dict[str, NoisePreset] = {
    "low": _PAPER.scaled("low", 0.4),
    "paper": _PAPER,
    "high": replace(_PAPER.scaled("high", 2.0), fragment_p=0.01, switch_p=0.05),
}


def get_preset(noise: str | NoisePreset) -> NoisePreset:
    if isinstance(noise, NoisePreset):
        return noise
    if noise not in PRESETS:
        raise HCMInputError(f"--noise: expected one of {sorted(PRESETS)}, got {noise!r}")
    return PRESETS[noise]

"""Every number PACE uses: weights, step counts, learning rates and the stage plan, in one dataclass.

The defaults are the paper's appendix table (PACE, 3DV 2024): Adam, 500 steps a stage, lr 0.01
(stage 4: 0.001), λ_2D 0.001 (Geman-McClure, weighted by confidence), λ_β 1, λ_contact 100,
λ_height 10, λ_VAE 0.1, λ_consist 1, λ_smooth 1, λ_pose 1, λ_PCL 1e-4. The numbers the paper leaves
open are ours and say so in their comments (docs/pace.md lists them), σ = 100 px among them. The stage
plan is the paper's (:func:`paper_stages`); :func:`camera_early_stages` is an alternative, shipped as
``benchmarks/pace_camera_in_stages_2_3.json`` for ``--config`` (docs/pace.md, "The camera-early plan").

A config is written into every prediction's record and read back from ``--config FILE.json`` (any
subset of the keys; unknown keys are refused).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from hcm.errors import FormatError, HCMInputError

#: Variable groups an optimisation stage can free.
#:  camera_transform: the SLAM-to-world similarity (log scale s, first-frame height h0, rotation R0);
#:  start: each track's start position on the ground (xy; ours, see docs/pace.md);
#:  shape: each track's phenotype β; root: z_Φ and each window's heading; local: z_θ;
#:  camera: the per-frame camera corrections (R_t, T_t);
#:  camera_scale: s and h0 only, the SLAM's rotations kept (the SLAHMR-style method, docs/baselines.md).
VARIABLE_GROUPS = ("camera_transform", "start", "shape", "root", "local", "camera", "camera_scale")
#: Loss terms (the paper's E_* names without the E).
TERMS = ("2d", "beta", "pose", "smooth", "vae", "consist", "contact", "height", "pcl", "cam_smooth")


@dataclass(frozen=True)
class Stage:
    """One optimisation stage: the variable groups it frees, its terms, steps and learning rate."""

    name: str
    variables: tuple[str, ...]
    terms: tuple[str, ...]
    steps: int = 500
    lr: float = 0.01

    def __post_init__(self) -> None:
        bad = [v for v in self.variables if v not in VARIABLE_GROUPS]
        if bad:
            raise HCMInputError(f"stage {self.name}: unknown variable group {bad[0]!r}; expected among {VARIABLE_GROUPS}")
        bad = [t for t in self.terms if t not in TERMS]
        if bad:
            raise HCMInputError(f"stage {self.name}: unknown term {bad[0]!r}; expected among {TERMS}")
        if self.steps < 0 or not self.lr > 0:
            raise HCMInputError(f"stage {self.name}: expected steps >= 0 and lr > 0, got {self.steps}, {self.lr}")


_BODY = ("2d", "beta", "smooth", "vae", "consist")
_SCENE = ("contact", "height")


def paper_stages(steps: int = 500) -> tuple[Stage, ...]:
    """The paper's four stages (its Table 2 and appendix Table 6)."""
    return (
        Stage("stage1", ("camera_transform", "start", "shape"), ("2d", "beta"), steps, 0.01),
        Stage("stage2", ("camera_transform", "start", "shape", "root"), _BODY + _SCENE, steps, 0.01),
        Stage("stage3", ("camera_transform", "start", "shape", "root", "local"), _BODY + _SCENE + ("pose",), steps, 0.01),
        Stage("stage4", ("start", "shape", "root", "local", "camera"),
              _BODY + _SCENE + ("pose", "pcl", "cam_smooth"), steps, 0.001),
    )


def camera_early_stages(steps: int = 500) -> tuple[Stage, ...]:
    """An alternative plan (ours): the paper's four stages with the per-frame camera, E_PCL and the camera
    smoothness freed in stages 2 and 3 as well, so the people of those stages are not fitted to a camera
    whose per-frame errors nobody may correct. Not the default: on the benchmark it helps some sequences
    and breaks others (docs/pace.md, "The camera-early plan")."""
    paper = paper_stages(steps)
    early = tuple(replace(s, variables=s.variables + ("camera",), terms=s.terms + ("pcl", "cam_smooth"))
                  for s in paper[1:3])
    return (paper[0],) + early + (paper[3],)


def merged(stages: tuple[Stage, ...], name: str) -> Stage:
    """Several stages run as one (the paper's "stages 2-4" and "3-4" ablations): the union of their
    variables and terms, the first one's learning rate, one stage's steps (the paper: 500 a stage)."""
    variables = tuple(v for v in VARIABLE_GROUPS if any(v in s.variables for s in stages))
    terms = tuple(t for t in TERMS if any(t in s.terms for s in stages))
    return Stage(name, variables, terms, stages[0].steps, stages[0].lr)


@dataclass(frozen=True)
class PaceConfig:
    """PACE's numbers. ``steps`` and the learning rates are per stage (the ``stages`` tuple)."""

    # Weights (the paper's λ).
    w_2d: float = 0.001
    w_beta: float = 1.0
    w_pose: float = 1.0
    w_smooth: float = 1.0
    w_vae: float = 0.1
    w_consist: float = 1.0
    w_contact: float = 100.0
    w_height: float = 10.0
    w_pcl: float = 1e-4
    # Ours: the paper names E^c_smooth but gives it no λ. Its terms are squared metres (radians) per
    # frame², a thousandth of a pixel's worth, so λ_smooth = 1 leaves the per-frame corrections free to
    # follow the points' pixel noise; 1000 keeps the camera as smooth as the SLAM's (docs/pace.md).
    w_cam_smooth: float = 1000.0
    # Robust reprojection: Geman-McClure (the paper's) with σ = 100 px (ours; the paper gives no σ).
    sigma_px: float = 100.0
    # E_height: an in-contact joint may be this far from the ground (m; ours, the paper names δ only).
    contact_delta: float = 0.1
    # E_VAE: the encoder's σ is floored here (latent units; ours: the trained encoder's σ is tiny).
    vae_min_sigma: float = 0.1
    # Keypoints below this confidence are not used at all (the detector's dropped joints have 0).
    min_confidence: float = 0.05
    # Points behind or this close to a camera are left out of E_PCL, as a share of the map's median
    # depth (ours): relative, so a stage that shrinks s cannot push the map under the floor (docs/pace.md).
    pcl_min_depth: float = 0.05
    # Stage plan.
    stages: tuple[Stage, ...] = field(default_factory=paper_stages)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name.startswith("w_") or f.name in ("sigma_px", "contact_delta", "vae_min_sigma", "pcl_min_depth"):
                v = getattr(self, f.name)
                if not (isinstance(v, (int, float)) and v >= 0 and v == v):
                    raise HCMInputError(f"PACE config: {f.name}: expected a number >= 0, got {v!r}")
        if not self.stages:
            raise HCMInputError("PACE config: stages: expected at least one stage")

    def with_steps(self, steps: int) -> PaceConfig:
        """Every stage with ``steps`` steps (``--steps N``)."""
        if steps < 0:
            raise HCMInputError(f"--steps: expected a number >= 0, got {steps}")
        return replace(self, stages=tuple(replace(s, steps=int(steps)) for s in self.stages))

    def weight(self, term: str) -> float:
        return float(getattr(self, f"w_{term}"))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["stages"] = [asdict(s) for s in self.stages]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str = "config") -> PaceConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise HCMInputError(f"{source}: unknown key {unknown[0]!r}; expected keys among {sorted(known)}")
        kw = dict(d)
        if "stages" in kw:
            try:
                kw["stages"] = tuple(Stage(**{**s, "variables": tuple(s["variables"]), "terms": tuple(s["terms"])})
                                     for s in kw["stages"])
            except (TypeError, KeyError) as e:
                raise HCMInputError(f"{source}: stages: expected a list of {{name, variables, terms, steps, lr}}, "
                                    f"got {e}") from None
        try:
            return cls(**kw)
        except TypeError as e:
            raise HCMInputError(f"{source}: {e}") from None

    @classmethod
    def from_file(cls, path: str | Path) -> PaceConfig:
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except OSError as e:
            raise HCMInputError(f"{path}: cannot read the PACE config ({e.strerror or type(e).__name__})") from None
        except ValueError as e:
            raise FormatError(path, None, "a JSON object of PACE config keys", f"invalid JSON ({e})") from None
        if not isinstance(d, dict):
            raise FormatError(path, None, "a JSON object of PACE config keys", type(d).__name__)
        base = asdict(cls())
        base.pop("stages")
        return cls.from_dict({**base, **d}, source=str(path))

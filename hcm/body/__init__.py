"""Body models behind one interface (docs/body.md): Anny (default, free) and SMPL (user's files).

    from hcm.body import get_body_model, MID_PHENOTYPE
    body = get_body_model("anny")                     # cached per process: float64, CPU
    rest = body.rest_joints(MID_PHENOTYPE)            # (24, 3) T-pose, pelvis at the origin
    joints = body.joints(MID_PHENOTYPE, go, bp, tr)   # (T, 24, 3) world HCM-24 joints
    out = body.forward(MID_PHENOTYPE, go, bp, tr)     # joints, coco17, vertices
    kp = body.coco17(MID_PHENOTYPE, go, bp, tr)       # (T, 17, 3), no mesh needed
    fast = get_body_model("anny", device="cuda", dtype=torch.float32)  # another cached instance

See docs/body.md for the joint mapping, the T-pose and the conventions.
"""

from __future__ import annotations

import threading
from pathlib import Path

import torch

from hcm.body.base import BODY_FORWARD, BODY_LEFT, DTYPES, PART_NAMES, BodyModel, BodyOutput, as_dtype
from hcm.body.phenotype import (
    MID_PHENOTYPE,
    NUM_PHENOTYPES,
    PHENOTYPE_NAMES,
    age_value_to_years,
    check_phenotype,
    sample_phenotype,
    years_to_age_value,
)
from hcm.errors import HCMInputError

BODY_MODELS: tuple[str, ...] = ("anny", "smpl")

_CACHE: dict[tuple, BodyModel] = {}
_LOCK = threading.Lock()


def _as_device(device) -> torch.device:
    try:
        device = torch.device("cpu" if device is None else device)
    except (RuntimeError, TypeError) as e:
        raise HCMInputError(f"device: expected a torch device such as 'cpu' or 'cuda:0', got {device!r}") from e
    if device.type == "cuda" and device.index is None:
        if not torch.cuda.is_available():
            raise HCMInputError("device: 'cuda' asked for, but torch sees no CUDA device")
        device = torch.device("cuda", torch.cuda.current_device())
    return device


def get_body_model(
    name: str = "anny", *, model_path: str | Path | None = None, gender: str = "neutral",
    device: torch.device | str | None = None, dtype: torch.dtype | str | None = None,
) -> BodyModel:
    """The body model ``name`` (``"anny"`` or ``"smpl"``), built once per process and cached.

    ``model_path`` (SMPL only) is the user's SMPL model file or folder; nothing is downloaded.
    ``gender`` (SMPL only) picks ``neutral``, ``male`` or ``female`` model files.
    ``device`` (default the CPU) and ``dtype`` (``torch.float64``, the default, or
    ``torch.float32``) pick where its torch side computes: each (device, dtype) is a separate
    cached instance, a copy of the float64 CPU one, so the generator and the evaluator (which use
    the default) are never affected by an optimiser's float32 or CUDA model. Cached instances
    refuse to be moved in place (``.to()`` raises HCMInputError); ``body.to_copy(device, dtype)``
    gives a private, uncached copy.
    Raises HCMInputError for an unknown name, device or dtype, or SMPL without ``smplx`` or model files.
    """
    if name not in BODY_MODELS:
        raise HCMInputError(f"body model: expected one of {BODY_MODELS}, got {name!r}")
    dtype = torch.float64 if dtype is None else as_dtype(dtype)
    device = _as_device(device)
    base_key = (name, None if name == "anny" else f"{Path(model_path).expanduser().resolve() if model_path else None}|{gender}")
    key = base_key + (str(device), str(dtype).removeprefix("torch."))
    with _LOCK:
        if key not in _CACHE:
            base = base_key + ("cpu", "float64")
            if base not in _CACHE:
                if name == "anny":
                    from hcm.body.anny_backend import AnnyBody

                    model = AnnyBody()
                else:
                    from hcm.body.smpl_backend import SMPLBody

                    model = SMPLBody(model_path, gender=gender)
                model._shared_key = f"get_body_model({name!r}, device='cpu', dtype=torch.float64)"
                _CACHE[base] = model
            if key != base:
                model = _CACHE[base].to_copy(device, dtype)
                model._shared_key = f"get_body_model({name!r}, device={key[2]!r}, dtype=torch.{key[3]})"
                _CACHE[key] = model
        return _CACHE[key]


__all__ = [
    "BODY_FORWARD",
    "BODY_LEFT",
    "BODY_MODELS",
    "MID_PHENOTYPE",
    "NUM_PHENOTYPES",
    "PART_NAMES",
    "PHENOTYPE_NAMES",
    "BodyModel",
    "BodyOutput",
    "DTYPES",
    "age_value_to_years",
    "check_phenotype",
    "get_body_model",
    "sample_phenotype",
    "years_to_age_value",
]

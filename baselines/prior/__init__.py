"""The motion prior (issue 6): a NeMF-style motion VAE and a global-translation network.

Trained by ``hcm-train-prior`` on the ``train`` split of the motion sources and shipped with the
package (``baselines/prior/weights/``); ``MotionPrior.load()`` is the optimiser's handle
(docs/prior.md). Imports are lazy so that ``import baselines.prior`` stays cheap.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "WINDOW": "data", "FPS": "data", "CONTACT_JOINTS": "data", "WindowSet": "data", "canonicalize": "data",
    "motion_windows": "data", "builtin_motions": "data", "folder_motions": "data", "mid_rest_joints": "data",
    "data_version": "data",
    "TranslationNet": "translation", "local_motion_features": "translation", "translate": "translation",
    "translation_loss": "translation", "translation_metrics": "translation",
    "roundtrip_mpjpe": "evaluate", "latent_fit_mpjpe": "evaluate", "sample_stats": "evaluate",
    "data_stats": "evaluate", "evaluation_windows": "evaluate",
    "MotionVAE": "vae", "SIZES": "vae",
    "TrainConfig": "train", "train_prior": "train",
    "MotionPrior": "api",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'baselines.prior' has no attribute {name!r}")
    return getattr(importlib.import_module(f"baselines.prior.{_EXPORTS[name]}"), name)

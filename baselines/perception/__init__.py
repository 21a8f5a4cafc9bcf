"""Simulated perception (docs/perception.md): what ViTPose, HybrIK, ByteTrack and DROID-SLAM would give a method,
made from the ground truth with seeded, documented noise (docs/perception.md)."""

from baselines.perception.noise import PRESETS, NoisePreset, get_preset
from baselines.perception.perceive import perceive_dataset, perceive_sequence

__all__ = ["PRESETS", "NoisePreset", "get_preset", "perceive_dataset", "perceive_sequence"]

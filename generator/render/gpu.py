"""Which device Cycles renders on: ask Cycles for GPUs, fall back to the CPU.

Cycles lists devices per backend only after ``compute_device_type`` names that backend, so each
backend is tried in turn (OptiX before CUDA: it is faster on NVIDIA cards that support it).
"""

from __future__ import annotations

import subprocess
import sys

from hcm.errors import HCMInputError

#: Backends tried in this order; the first that lists a GPU device wins.
GPU_BACKENDS = ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
DEVICES = ("auto", "cpu", "gpu")


def _cycles_prefs():  # pragma: no cover - bpy
    import bpy

    addon = bpy.context.preferences.addons.get("cycles")
    return None if addon is None else addon.preferences


def detect_gpu() -> str | None:  # pragma: no cover - bpy, exercised in a subprocess test
    """The first Cycles GPU backend with a device (``"OPTIX"``, ``"CUDA"``, …), or ``None``.

    Leaves that backend selected with its GPU devices enabled (CPU devices disabled)."""
    prefs = _cycles_prefs()
    if prefs is None:
        return None
    for backend in GPU_BACKENDS:
        try:
            prefs.compute_device_type = backend
        except (TypeError, ValueError):  # backend not compiled into this build
            continue
        try:
            prefs.refresh_devices()
        except Exception:  # a broken driver must not stop a CPU render
            continue
        gpus = [d for d in prefs.devices if d.type == backend]
        if gpus:
            for d in prefs.devices:
                d.use = d.type == backend
            return backend
    prefs.compute_device_type = "NONE"
    return None


_DETECT = "from generator.render.gpu import detect_gpu; print('GPU=' + (detect_gpu() or ''))"


def detect_gpu_isolated(*, timeout: float = 180.0) -> str | None:
    """:func:`detect_gpu` asked in a fresh interpreter, for a process that starts Blender workers.

    Importing ``bpy`` puts Blender's script folders on ``sys.path``; one of them holds the pure-Python
    half of ``bpy``, so a worker spawned afterwards (it inherits ``sys.path``) imports that half and
    fails on ``_bpy``. The answer is the backend name or None (also when Blender cannot be asked)."""
    try:
        run = subprocess.run([sys.executable, "-c", _DETECT], capture_output=True, text=True, timeout=timeout,
                             check=False)
    except subprocess.TimeoutExpired:
        return None
    found = [line[4:].strip() for line in run.stdout.splitlines() if line.startswith("GPU=")]
    return found[-1] or None if run.returncode == 0 and found else None


def select_device(scene, device: str) -> str:  # pragma: no cover - bpy
    """Set ``scene.cycles.device`` for ``device`` in ``auto|cpu|gpu``; returns what is used
    (``"CPU"`` or the GPU backend). ``gpu`` without a GPU raises :class:`HCMInputError`."""
    if device not in DEVICES:
        raise HCMInputError(f"RenderJob.device: expected one of {DEVICES}, got {device!r}")
    backend = None if device == "cpu" else detect_gpu()
    if backend is None:
        if device == "gpu":
            raise HCMInputError("RenderJob.device: 'gpu' asked for, but Cycles finds no GPU device")
        scene.cycles.device = "CPU"
        return "CPU"
    scene.cycles.device = "GPU"
    return backend

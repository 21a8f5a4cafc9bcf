"""The motion VAE (NeMF-like, issue 6 item 2): convolutional encoders, a time-conditioned MLP decoder.

Two encoders of temporal 1-D convolutions read a window of ``W`` frames: one the root orientation
(6D), giving the latent ``z_root`` (z_Φ), one the 23 local rotations (6D), giving ``z_local`` (z_θ);
each returns a mean and a log-variance. The decoder is an MLP of (positional encoding of the frame
time ``t`` in [0, 1] with ``freqs`` frequencies, ``z_root``, ``z_local``): ``blocks`` × (Linear →
LayerNorm → ReLU) with the input concatenated again at every block, and heads for the root
orientation (6D), the 23 local rotations (6D) and 8 contact logits (``CONTACT_JOINTS`` of data.py).

``decode`` evaluates any set of frames in one parallel call. Each block's Linear on
``[h, PE(t), z]`` is split into three Linears whose z-part is computed once per window and
broadcast over its frames: the same function as one Linear on the concatenation, at about a third
of the cost per frame (the latents are most of the input width).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from hcm.errors import HCMInputError
from hcm.torch_geometry import matrix_to_rot6d, rot6d_to_matrix

N_LOCAL = 23
N_CONTACTS = 8
#: 6D of the identity rotation: the heads predict an offset from it, so an untrained decoder
#: starts at the rest pose instead of at a degenerate Gram-Schmidt input.
_IDENTITY_6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass(frozen=True)
class VAESize:
    """Decoder depth and width and the size of each latent."""

    blocks: int
    width: int
    latent: int


#: Named sizes (docs/prior.md has the measured accuracy and cost of s, m, l).
SIZES: dict[str, VAESize] = {
    "t": VAESize(blocks=2, width=32, latent=8),  # tiny: for tests only
    "s": VAESize(blocks=4, width=256, latent=128),
    "m": VAESize(blocks=6, width=256, latent=128),
    "l": VAESize(blocks=8, width=512, latent=128),
}


def size_config(name: str) -> dict[str, int]:
    """Constructor keywords of the named size (``"s"``, ``"m"``, ``"l"``; ``"t"`` for tests)."""
    if name not in SIZES:
        raise HCMInputError(f"size: expected one of {', '.join(SIZES)}, got {name!r}")
    return asdict(SIZES[name])


def positional_encoding(t: Tensor, freqs: int) -> Tensor:
    """NeRF-style encoding of frame times ``t (..., K)`` in [0, 1] → ``(..., K, 1 + 2 * freqs)``:
    ``t``, then ``sin(2^k π t)`` and ``cos(2^k π t)`` for ``k < freqs``."""
    scales = (2.0 ** torch.arange(freqs, dtype=t.dtype, device=t.device)) * math.pi
    a = t[..., None] * scales
    return torch.cat([t[..., None], torch.sin(a), torch.cos(a)], dim=-1)


class _ConvEncoder(nn.Module):
    """Temporal convolutions ``(N, C, W)`` → mean and log-variance ``(N, latent)`` each.

    A patch convolution (kernel = stride = 4: 4 frames per step), then two stride-2 convolutions
    (W/16 steps left) and an adaptive average pool to 8 steps that is flattened, so the code keeps
    *when* things happen in the window (a global pool would not). Convolutions at full frame rate
    cost several times more here on CPU for no measured gain.
    """

    def __init__(self, in_ch: int, latent: int, *, channels: int = 128, pooled: int = 8):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv1d(in_ch, channels, 4, stride=4), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 3, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 4, stride=2, padding=1), nn.LeakyReLU(0.2),
            nn.Conv1d(channels, channels, 4, stride=2, padding=1), nn.LeakyReLU(0.2))
        self.pooled = pooled
        self.head = nn.Linear(channels * pooled, 2 * latent)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        h = nn.functional.adaptive_avg_pool1d(self.net(x), self.pooled).flatten(1)
        mu, logvar = self.head(h).chunk(2, dim=-1)
        return mu, logvar


class _Block(nn.Module):
    """Linear on ``[h, PE(t), z]`` → LayerNorm → ReLU, with the Linear split by input part."""

    def __init__(self, h_dim: int, pe_dim: int, z_dim: int, width: int):
        super().__init__()
        self.lin_h = nn.Linear(h_dim, width, bias=False) if h_dim else None
        self.lin_pe = nn.Linear(pe_dim, width, bias=False)
        self.lin_z = nn.Linear(z_dim, width)
        self.norm = nn.LayerNorm(width)

    def forward(self, h: Tensor | None, pe_proj_in: Tensor, z: Tensor) -> Tensor:
        # pe_proj_in (N|1, K, pe), z (N, Z) → (N, K, width); the z-part once per window.
        y = self.lin_pe(pe_proj_in) + self.lin_z(z)[:, None, :]
        if self.lin_h is not None:
            y = y + self.lin_h(h)
        return torch.relu(self.norm(y))


class MotionVAE(nn.Module):
    """NeMF-like motion VAE over windows of root orientation and local rotations.

    Args:
        latent: size of each of the two latents (z_root and z_local).
        blocks, width: depth and width of the decoder MLP.
        freqs: frequencies of the positional encoding of t.
        enc_channels: channels of the encoders' convolutions.
    """

    def __init__(self, *, latent: int = 256, blocks: int = 6, width: int = 256, freqs: int = 7,
                 enc_channels: int = 128):
        super().__init__()
        if min(latent, blocks, width, enc_channels) < 1 or freqs < 0:
            raise HCMInputError(f"MotionVAE: expected positive sizes, got latent={latent} blocks={blocks} "
                                f"width={width} freqs={freqs} enc_channels={enc_channels}")
        self.config = {"latent": latent, "blocks": blocks, "width": width, "freqs": freqs,
                       "enc_channels": enc_channels}
        self.latent, self.freqs = latent, freqs
        self.enc_root = _ConvEncoder(6, latent, channels=enc_channels)
        self.enc_local = _ConvEncoder(6 * N_LOCAL, latent, channels=enc_channels)
        pe_dim = 1 + 2 * freqs
        self.blocks = nn.ModuleList(
            [_Block(0 if i == 0 else width, pe_dim, 2 * latent, width) for i in range(blocks)])
        self.head_root = nn.Linear(width, 6)
        self.head_local = nn.Linear(width, 6 * N_LOCAL)
        self.head_contacts = nn.Linear(width, N_CONTACTS)
        self.register_buffer("identity6d", torch.tensor(_IDENTITY_6D), persistent=False)

    @staticmethod
    def _check_window(root_orient: Tensor, local_rot: Tensor) -> None:
        if root_orient.ndim != 4 or root_orient.shape[-2:] != (3, 3):
            raise HCMInputError(f"encode: root_orient: expected shape (N, W, 3, 3), got {tuple(root_orient.shape)}")
        n, w = root_orient.shape[:2]
        if tuple(local_rot.shape) != (n, w, N_LOCAL, 3, 3):
            raise HCMInputError(f"encode: local_rot: expected shape ({n}, {w}, {N_LOCAL}, 3, 3), "
                                f"got {tuple(local_rot.shape)}")
        if w < 16:
            raise HCMInputError(f"encode: expected windows of at least 16 frames, got {w}")

    def encode(self, root_orient: Tensor, local_rot: Tensor) -> dict[str, Tensor]:
        """Windows ``root_orient (N, W, 3, 3)``, ``local_rot (N, W, 23, 3, 3)`` → ``mu_root``,
        ``logvar_root``, ``mu_local``, ``logvar_local``, each ``(N, latent)``."""
        self._check_window(root_orient, local_rot)
        n, w = root_orient.shape[:2]
        x_root = matrix_to_rot6d(root_orient).transpose(1, 2)                      # (N, 6, W)
        x_local = matrix_to_rot6d(local_rot).reshape(n, w, 6 * N_LOCAL).transpose(1, 2)
        mu_r, lv_r = self.enc_root(x_root)
        mu_l, lv_l = self.enc_local(x_local)
        return {"mu_root": mu_r, "logvar_root": lv_r, "mu_local": mu_l, "logvar_local": lv_l}

    def decode(self, z_root: Tensor, z_local: Tensor, t: Tensor) -> dict[str, Tensor]:
        """Latents ``(N, latent)`` each and frame times ``t`` ``(K,)`` or ``(N, K)`` in [0, 1]
        (frame i of a W-frame window is at ``i / (W - 1)``) → ``root_orient (N, K, 3, 3)``,
        ``local_rot (N, K, 23, 3, 3)``, ``contacts (N, K, 8)`` probabilities and ``contact_logits``.
        All frames in one parallel pass."""
        if z_root.ndim != 2 or z_root.shape[-1] != self.latent or z_local.shape != z_root.shape:
            raise HCMInputError(f"decode: expected z_root and z_local of shape (N, {self.latent}), "
                                f"got {tuple(z_root.shape)} and {tuple(z_local.shape)}")
        n = z_root.shape[0]
        if t.ndim == 1:
            t = t[None]
        if t.ndim != 2 or t.shape[0] not in (1, n):
            raise HCMInputError(f"decode: t: expected shape (K,) or ({n}, K), got {tuple(t.shape)}")
        t = t.to(z_root.dtype)
        pe = positional_encoding(t, self.freqs)                                    # (N|1, K, pe)
        z = torch.cat([z_root, z_local], dim=-1)
        h = None
        for block in self.blocks:
            h = block(h, pe, z)
        k = h.shape[1]
        root = rot6d_to_matrix(self.head_root(h) + self.identity6d)                # (N, K, 3, 3)
        local = rot6d_to_matrix(self.head_local(h).reshape(n, k, N_LOCAL, 6) + self.identity6d)
        logits = self.head_contacts(h)
        return {"root_orient": root, "local_rot": local, "contacts": torch.sigmoid(logits),
                "contact_logits": logits}

    def forward(self, root_orient: Tensor, local_rot: Tensor, *, generator: torch.Generator | None = None,
                sample: bool = True, frames: Tensor | None = None) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """Encode, draw z (reparameterised, noise from ``generator``; the mean when not ``sample``)
        and decode the window's ``frames`` (``(K,)`` indices; default all). Returns ``(latents, decoded)``."""
        lat = self.encode(root_orient, local_rot)
        z = {}
        for part in ("root", "local"):
            mu, logvar = lat[f"mu_{part}"], lat[f"logvar_{part}"]
            if sample:
                eps = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
                z[part] = mu + eps * torch.exp(0.5 * logvar)
            else:
                z[part] = mu
        w = root_orient.shape[1]
        t = frame_times(w, device=root_orient.device, dtype=root_orient.dtype)
        if frames is not None:
            t = t[frames]
        return lat, self.decode(z["root"], z["local"], t)


def frame_times(window: int, *, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32) -> Tensor:
    """``(window,)`` times of a window's frames in [0, 1]: frame i at ``i / (window - 1)``."""
    return torch.linspace(0.0, 1.0, window, device=device, dtype=dtype)

"""The ``fitted`` frozen video VAE: a small convolutional autoencoder fitted on a dataset's own views.

At CPU scale a random VAE makes the policy visually blind, and Wan2.2's is too large to run. This one
is fitted on the training frames (mean squared + absolute reconstruction error) as the first step of
Stage A, then frozen; its weights and latent statistics travel in the checkpoint (``model.safetensors``).

It keeps FastWAM's VAE contract (``WanVideoVAE38``): pixels in [-1, 1], 16x spatial and 4x temporal
compression, 48 standardised latent channels. The temporal compression is by key frames: latent frame 0
is video frame 0, latent frame k the last frame of group k (video frame 4k), each encoded alone, so a
frame's latent never depends on its neighbours and can be cached per frame.

A hand-written convolutional stack rather than ``diffusers.AutoencoderKL``: at 64x128 pixels the
smallest five-block ``AutoencoderKL`` takes 2.5 s per fitting step of 32 frames on one core, this one a
few tens of milliseconds (``benchmarks/bench_policy.py``).
"""

from __future__ import annotations

import math

import torch
from lerobot.policies.fastwam.wan import WanVideoVAE38
from torch import Tensor, nn
from tqdm import tqdm

Z_DIM = WanVideoVAE38.z_dim
SPATIAL_FACTOR = WanVideoVAE38.upsampling_factor
TEMPORAL_FACTOR = WanVideoVAE38.temporal_downsample_factor
CHANGE_WEIGHT = 20.0  # extra fitting weight per unit of departure from the mean frame


class ViewAutoencoder(nn.Module):
    """(B, 3, H, W) in [-1, 1] <-> standardised latents (B, 48, H/16, W/16); H and W multiples of 16.

    Four stride-2 convolutions of ``channels`` widths down, four transposed ones up. ``latents_mean`` and
    ``latents_std`` (per channel, measured on the fitting frames) standardise the latents as Wan2.2's
    statistics do for its VAE.
    """

    def __init__(self, channels: tuple[int, ...] = (16, 32, 64, 96)):
        super().__init__()
        if 2 ** len(channels) != SPATIAL_FACTOR:
            raise ValueError(f"the view autoencoder needs {int(math.log2(SPATIAL_FACTOR))} widths (16x compression), got {channels}")
        down, width = [], 3
        for c in channels:
            down += [nn.Conv2d(width, c, 4, stride=2, padding=1), nn.SiLU()]
            width = c
        self.encoder = nn.Sequential(*down, nn.Conv2d(width, Z_DIM, 3, padding=1))
        up = [nn.Conv2d(Z_DIM, width, 3, padding=1), nn.SiLU()]
        for c in [*reversed(channels[:-1]), None]:
            up += [nn.ConvTranspose2d(width, c or 3, 4, stride=2, padding=1)] + ([nn.SiLU()] if c else [])
            width = c
        self.decoder = nn.Sequential(*up)
        self.register_buffer("latents_mean", torch.zeros(Z_DIM))
        self.register_buffer("latents_std", torch.ones(Z_DIM))

    def encode(self, frames: Tensor) -> Tensor:
        z = self.encoder(frames)
        return (z - self.latents_mean.view(1, -1, 1, 1)) / self.latents_std.view(1, -1, 1, 1)

    def decode(self, latents: Tensor) -> Tensor:
        z = latents * self.latents_std.view(1, -1, 1, 1) + self.latents_mean.view(1, -1, 1, 1)
        return self.decoder(z)


class FittedVideoVAE(nn.Module):
    """FastWAM's VAE interface over a ``ViewAutoencoder`` (videos (B, 3, T, H, W), T = 1 + 4k)."""

    upsampling_factor = SPATIAL_FACTOR
    temporal_downsample_factor = TEMPORAL_FACTOR
    z_dim = Z_DIM

    def __init__(self, autoencoder: ViewAutoencoder):
        super().__init__()
        self.autoencoder = autoencoder

    def encode(self, videos: Tensor | list[Tensor], device=None, tiled: bool = False, **_) -> Tensor:
        """Latents (B, 48, 1 + (T - 1) / 4, H / 16, W / 16) of video frames 0, 4, 8, ..."""
        if tiled:
            raise NotImplementedError("the fitted view autoencoder encodes whole frames (no tiling)")
        videos = torch.stack(list(videos)) if isinstance(videos, (list, tuple)) else videos
        keys = videos[:, :, ::TEMPORAL_FACTOR]
        b, c, t, h, w = keys.shape
        param = next(self.autoencoder.parameters())
        z = self.autoencoder.encode(keys.permute(0, 2, 1, 3, 4).reshape(b * t, c, h, w).to(param.device, param.dtype))
        return z.reshape(b, t, *z.shape[1:]).permute(0, 2, 1, 3, 4).float()

    def decode(self, latents: Tensor | list[Tensor], device=None, tiled: bool = False, **_) -> Tensor:
        """Videos (B, 3, 1 + 4 (T' - 1), H, W) in [-1, 1]: each key frame held for its group of 4."""
        latents = torch.stack(list(latents)) if isinstance(latents, (list, tuple)) else latents
        b, c, t, h, w = latents.shape
        param = next(self.autoencoder.parameters())
        x = self.autoencoder.decode(latents.permute(0, 2, 1, 3, 4).reshape(b * t, c, h, w).to(param.device, param.dtype))
        x = x.reshape(b, t, *x.shape[1:]).permute(0, 2, 1, 3, 4).clamp(-1, 1)
        return torch.cat([x[:, :, :1], x[:, :, 1:].repeat_interleave(TEMPORAL_FACTOR, dim=2)], dim=2)


def fit_view_autoencoder(autoencoder: ViewAutoencoder, frames: Tensor, steps: int, batch_size: int, lr: float,
                         seed: int = 0) -> list[float]:
    """Fit ``autoencoder`` in place on ``frames`` (N, 3, H, W) uint8, then set its latent statistics.

    AdamW with a cosine decay of ``lr`` over ``steps``. The loss is the squared plus the absolute error
    in [-1, 1], each pixel weighted by ``1 + CHANGE_WEIGHT * |x - mean frame|``: what differs from the
    dataset's mean frame (the arm's skeleton, the objects it moves) is a few percent of the pixels and
    would otherwise be learnt last. Returns the loss of every step (the fitting curve).
    """
    if frames.ndim != 4 or frames.shape[1] != 3 or frames.dtype != torch.uint8:
        raise ValueError(f"fitting frames must be uint8 (N, 3, H, W), got {frames.dtype} {tuple(frames.shape)}")
    generator = torch.Generator().manual_seed(seed)
    autoencoder.latents_mean.zero_()
    autoencoder.latents_std.fill_(1.0)
    mean_frame = frames.float().mean(dim=0) / 127.5 - 1.0
    params = list(autoencoder.parameters())
    optimizer = torch.optim.AdamW(params, lr=lr, weight_decay=0.0)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 0.5 * (1 + math.cos(math.pi * s / steps)))
    losses = []
    with torch.enable_grad():
        autoencoder.requires_grad_(True)
        for _ in tqdm(range(steps), desc="fitting the view autoencoder", unit="step"):
            pick = torch.randint(len(frames), (min(batch_size, len(frames)),), generator=generator)
            x = frames[pick].float() / 127.5 - 1.0
            error = autoencoder.decoder(autoencoder.encoder(x)) - x
            weight = 1.0 + CHANGE_WEIGHT * (x - mean_frame).abs().mean(dim=1, keepdim=True)
            loss = (weight * (error.square() + error.abs())).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            losses.append(float(loss.detach()))
        autoencoder.requires_grad_(False)
    with torch.no_grad():
        z = torch.cat([autoencoder.encoder(frames[i : i + 256].float() / 127.5 - 1.0) for i in range(0, len(frames), 256)])
        autoencoder.latents_mean.copy_(z.mean(dim=(0, 2, 3)))
        autoencoder.latents_std.copy_(z.std(dim=(0, 2, 3)).clamp_min(1e-4))
    return losses

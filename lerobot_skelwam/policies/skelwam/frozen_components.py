"""The frozen parts of the world model: video VAE, text encoder and tokenizer.

``wan22`` loads Wan2.2-TI2V-5B's VAE and UMT5-XXL through LeRobot's FastWAM loaders (Hugging Face
Hub). ``fitted`` is the local text encoder and tokenizer with ``view_autoencoder``'s small
autoencoder, fitted on the training dataset (``SkelWAMPolicy``). ``local`` builds the same module types
offline: a small ``diffusers.AutoencoderKLWan`` with Wan2.2's 16x spatial / 4x temporal compression and 48 latent channels, a small
``transformers.UMT5EncoderModel`` of width ``text_dim`` and a byte-level tokenizer (ByT5, no
vocabulary file). Their weights are drawn from a fixed seed, so every construction (training, a
reloaded checkpoint, another machine) gives the same modules.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import torch
from lerobot.policies.fastwam.wan import WanVideoVAE38, build_wan_tokenizer, load_pretrained_wan_text_encoder, load_pretrained_wan_vae
from lerobot.policies.fastwam.wan.components import WanTextEncoder, WanTokenizer

from .configuration_skelwam import SkelWAMConfig
from .view_autoencoder import FittedVideoVAE, ViewAutoencoder


@dataclass
class FrozenComponents:
    vae: WanVideoVAE38 | FittedVideoVAE
    text_encoder: WanTextEncoder
    tokenizer: WanTokenizer


class ByteTokenizer(WanTokenizer):
    """WanTokenizer over transformers' ByT5 tokenizer (bytes + 3 specials + 125 sentinels; nothing to download)."""

    def __init__(self, seq_len: int):
        from transformers import ByT5Tokenizer

        self.tokenizer = ByT5Tokenizer()
        self.seq_len = int(seq_len)


def build_frozen_components(config: SkelWAMConfig, dtype: torch.dtype, device: str | torch.device) -> FrozenComponents:
    if config.frozen_components == "wan22":
        return FrozenComponents(
            vae=load_pretrained_wan_vae(torch_dtype=dtype, device=device),
            text_encoder=load_pretrained_wan_text_encoder(model_id=config.text_encoder_model_id, torch_dtype=dtype, device=device),
            tokenizer=build_wan_tokenizer(model_id=config.tokenizer_model_id, tokenizer_max_len=config.tokenizer_max_len),
        )
    local = build_local_components(config, dtype, device)
    if config.frozen_components == "fitted":
        # seeded like the local modules; its fitted weights come from the dataset or the checkpoint
        with torch.random.fork_rng(devices=[]), torch.device("meta" if str(device) == "meta" else "cpu"):
            torch.manual_seed(config.local_components_seed)
            autoencoder = ViewAutoencoder(config.fitted_autoencoder_channels).requires_grad_(False)
        local.vae = FittedVideoVAE(autoencoder.to(device=device, dtype=dtype))
    return local


def build_local_components(config: SkelWAMConfig, dtype: torch.dtype, device: str | torch.device) -> FrozenComponents:
    from diffusers import AutoencoderKLWan
    from transformers import UMT5Config, UMT5EncoderModel

    tokenizer = ByteTokenizer(config.tokenizer_max_len)
    text_dim = int(config.video_dit_config["text_dim"])
    head_dim = min(64, max(text_dim // 4, 1))
    z_dim = WanVideoVAE38.z_dim
    # Drawn on the CPU from a fixed seed, whatever the target device, so the weights never differ.
    build_device = "meta" if str(device) == "meta" else "cpu"
    with torch.random.fork_rng(devices=[]), torch.device(build_device), _quiet_diffusers():
        torch.manual_seed(config.local_components_seed)
        vae = AutoencoderKLWan(
            base_dim=config.local_vae_base_dim,
            decoder_base_dim=config.local_vae_base_dim,
            z_dim=z_dim,
            num_res_blocks=1,
            is_residual=True,
            in_channels=12,
            out_channels=12,
            patch_size=2,
            scale_factor_temporal=WanVideoVAE38.temporal_downsample_factor,
            scale_factor_spatial=WanVideoVAE38.upsampling_factor,
            latents_mean=[0.0] * z_dim,
            latents_std=[1.0] * z_dim,
        )
        encoder = UMT5EncoderModel(
            UMT5Config(
                vocab_size=len(tokenizer.tokenizer),
                d_model=text_dim,
                d_kv=head_dim,
                num_heads=max(text_dim // head_dim, 1),
                d_ff=2 * text_dim,
                num_layers=config.local_text_layers,
                dropout_rate=0.0,
            )
        )
        return FrozenComponents(
            vae=WanVideoVAE38(dtype=dtype, device=device, pretrained=vae),
            text_encoder=WanTextEncoder(dtype=dtype, device=device, pretrained=encoder),
            tokenizer=tokenizer,
        )


@contextmanager
def _quiet_diffusers():
    """diffusers warns about float32 modules on every dtype cast of a VAE built without from_pretrained."""
    from diffusers.utils import logging as diffusers_logging

    level = diffusers_logging.get_verbosity()
    diffusers_logging.set_verbosity_error()
    try:
        yield
    finally:
        diffusers_logging.set_verbosity(level)

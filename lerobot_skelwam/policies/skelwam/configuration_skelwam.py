"""SkelWAM policy configuration: LeRobot's FastWAM configuration retargeted to canonical skeleton space.

Inputs: the canonical external and wrist views (each ``view_size``, concatenated along the width as
FastWAM does), the language instruction and the current 25-D canonical state. Output: a chunk of
``action_horizon`` (32) future absolute canonical states.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig
from lerobot.policies.fastwam.configuration_fastwam import FastWAMConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from ..._assets import policy_config_path
from ...features import view_keys
from ...skeleton import BODY, GEOMETRIC_DIM, STATE_DIM

STAGES = ("A", "B")
FROZEN_COMPONENT_SOURCES = ("wan22", "fitted", "local")


@PreTrainedConfig.register_subclass("skelwam")
@dataclass
class SkelWAMConfig(FastWAMConfig):
    """Configuration of the SkelWAM world-action model (paper, Sec. III-D and IV-B).

    Everything FastWAM configures (expert sizes, schedulers, prompt template, video window) keeps its
    meaning; the fields below are SkelWAM's own.

    Args:
        stage: "A" trains the last ``trainable_video_blocks`` video blocks, the video output head,
            the action expert and the state encoder on lambda_video * L_video + L_action (25-D flow);
            "B" freezes the whole video expert and trains the action expert, the state encoder and
            the jaw-event head on L_flow (24-D) + lambda_jaw * (L_presence + L_timing).
        trainable_video_blocks: number of final video blocks trained in Stage A (paper: 4).
        lambda_jaw: lambda_g, the weight of the jaw-event losses in Stage B.
        skeleton_views: ablation V; False reads the native RGB cameras instead of the canonical views.
        body_supervision: ablation A; False drops the 15 body coordinates from every action loss.
        wrist_view: ablation W; False drops the wrist view (the external view alone is the input).
        view_size: (height, width) of each view in pixels; ``image_size`` is derived from it.
        frozen_components: where the frozen VAE, text encoder and tokenizer come from: "wan22" loads
            Wan2.2's through LeRobot (Hub; paper size); "fitted" fits a small view autoencoder on the
            training dataset's own frames as the first step of Stage A (``view_autoencoder``), keeps it
            frozen in the checkpoint, and uses the seeded local text encoder (CPU scale); "local" builds
            small, seeded random modules offline (tests, meta-device sizing). Only the fitted
            autoencoder is part of the checkpoint.
        fitted_autoencoder_channels / _steps / _batch_size / _lr: the fitted autoencoder's widths (four
            stride-2 levels) and its fitting run (AdamW, cosine decay).
        latent_cache: with "fitted", training reads each frame's latent from a cache built once per
            (dataset, autoencoder) instead of encoding the views at every step (``view_latents``).
        scheduler_warmup_steps / scheduler_decay_steps / scheduler_decay_lr: with both steps set, LeRobot's
            cosine schedule (linear warm-up to ``optimizer_lr``, cosine decay to ``scheduler_decay_lr``,
            shortened by LeRobot when ``--steps`` is fewer); None keeps FastWAM's constant rate.
        cache_dir: where fitted autoencoders and latent caches are kept (None: ``$SKELWAM_CACHE_DIR``,
            else ``$HF_LEROBOT_HOME/skelwam_cache``).
        video_init_model_id: Wan2.2 DiT weights (Hub id or local folder with
            ``diffusion_pytorch_model*.safetensors``) to initialise the video expert; None keeps the
            fresh initialisation. FastWAM weights come in through ``--policy.base_model_id`` or
            ``pretrained_path`` (LeRobot's path), never by default.
        local_vae_base_dim / local_text_layers / local_components_seed: size and seed of the local
            frozen components (the seed makes them identical on every construction).
        render_profile: the render profile of the training images, taken from the dataset's
            ``meta/skelwam.json`` at training (None: not recorded); LIBERO-Cross10 refuses to evaluate
            the checkpoint with another one.
    """

    action_dim: int = STATE_DIM
    proprio_dim: int | None = STATE_DIM
    n_action_steps: int = 10
    num_inference_steps: int = 20
    base_model_id: str | None = None

    stage: str = "A"
    trainable_video_blocks: int = 4
    lambda_jaw: float = 1.0

    skeleton_views: bool = True
    body_supervision: bool = True
    wrist_view: bool = True
    view_size: tuple[int, int] = (224, 224)

    frozen_components: str = "wan22"
    video_init_model_id: str | None = None
    local_vae_base_dim: int = 16
    local_text_layers: int = 2
    local_components_seed: int = 0
    fitted_autoencoder_channels: tuple[int, ...] = (16, 32, 64, 96)
    fitted_autoencoder_steps: int = 1500
    fitted_autoencoder_batch_size: int = 32
    fitted_autoencoder_lr: float = 2e-3
    latent_cache: bool = True
    cache_dir: str | None = None
    scheduler_warmup_steps: int | None = None
    scheduler_decay_steps: int | None = None
    scheduler_decay_lr: float = 1e-5
    render_profile: str | None = None

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            # The skeleton normalisation lives in the model (frozen with the weights), so the
            # processors pass states, actions and images through unchanged.
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"SkelWAM `stage` must be one of {STAGES}, got {self.stage!r}.")
        if self.frozen_components not in FROZEN_COMPONENT_SOURCES:
            raise ValueError(
                f"SkelWAM `frozen_components` must be one of {FROZEN_COMPONENT_SOURCES}, got {self.frozen_components!r}."
            )
        if self.freeze_video_expert and self.stage == "A":
            raise ValueError("`freeze_video_expert` contradicts Stage A (which trains video blocks); use `stage=B`.")
        if self.action_dim != STATE_DIM or self.proprio_dim != STATE_DIM:
            raise ValueError(
                f"SkelWAM acts in the {STATE_DIM}-D canonical skeleton space: action_dim and proprio_dim must be "
                f"{STATE_DIM}, got {self.action_dim} and {self.proprio_dim}."
            )
        self.view_size = tuple(int(v) for v in self.view_size)
        self.fitted_autoencoder_channels = tuple(int(c) for c in self.fitted_autoencoder_channels)
        self.image_size = (self.view_size[0], self.view_size[1] * len(self.view_keys))
        if self.input_features is None:
            self.input_features = self._default_input_features()
        if self.output_features is None:
            self.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(STATE_DIM,))}
        super().__post_init__()
        num_layers = int(self.video_dit_config["num_layers"])
        if not 0 <= self.trainable_video_blocks <= num_layers:
            raise ValueError(
                f"`trainable_video_blocks` must be in [0, {num_layers}] (the video expert's layers), "
                f"got {self.trainable_video_blocks}."
            )

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig | None:
        if self.scheduler_warmup_steps is None or self.scheduler_decay_steps is None:
            return super().get_scheduler_preset()
        return CosineDecayWithWarmupSchedulerConfig(num_warmup_steps=self.scheduler_warmup_steps, num_decay_steps=self.scheduler_decay_steps,
                                                    peak_lr=self.optimizer_lr, decay_lr=self.scheduler_decay_lr)

    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> SkelWAMConfig:
        """The policy section of a shipped training configuration (``policy_configs/<name>.json``)."""
        fields = json.loads(policy_config_path(name).read_text())["policy"]
        if fields.pop("type") != "skelwam":
            raise ValueError(f"training configuration {name!r} is not a SkelWAM configuration")
        return cls(**{**fields, **overrides})

    @property
    def view_keys(self) -> list[str]:
        """Camera keys read by the policy, in concatenation order (external, then wrist)."""
        return view_keys(self.skeleton_views, self.wrist_view)

    def _default_input_features(self) -> dict[str, PolicyFeature]:
        features = {key: PolicyFeature(type=FeatureType.VISUAL, shape=(3, *self.view_size)) for key in self.view_keys}
        features[OBS_STATE] = PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))
        return features

    def set_dataset_feature_metadata(self, dataset_features: dict[str, Any]) -> None:
        """Check a dataset holds what SkelWAM reads (called by ``make_policy``); unknown cameras are ignored."""
        missing = [key for key in [*self.view_keys, OBS_STATE, ACTION] if key not in dataset_features]
        if missing:
            images = sorted(k for k in dataset_features if k.startswith("observation.images."))
            raise ValueError(
                f"Dataset is not a canonical-skeleton dataset for this SkelWAM config "
                f"(skeleton_views={self.skeleton_views}, wrist_view={self.wrist_view}): missing {missing}; "
                f"its cameras are {images}."
            )
        for key in (OBS_STATE, ACTION):
            shape = tuple(dataset_features[key]["shape"])
            if shape != (STATE_DIM,):
                raise ValueError(f"Dataset feature `{key}` must be the {STATE_DIM}-D canonical state, got shape {shape}.")
        self.input_features = self._default_input_features()
        self.validate_features()

    def validate_features(self) -> None:
        super().validate_features()
        if sorted(self.image_features) != sorted(self.view_keys):
            raise ValueError(
                f"SkelWAM reads the cameras {self.view_keys} (skeleton_views={self.skeleton_views}, "
                f"wrist_view={self.wrist_view}), got {sorted(self.image_features)}."
            )

    @property
    def observation_delta_indices(self) -> list[int] | None:
        """Frames LeRobot's dataset stacks per sample: Stage A's video window when it encodes the frames;
        none (the current frame) in Stage B, or when Stage A reads the window's latents from the cache."""
        return self.video_delta_indices if self.stage == "A" and not self.reads_latent_cache else None

    @property
    def video_delta_indices(self) -> list[int]:
        """Stage A's supervised video window: frame offsets 0..32 (FastWAM's; latents at 0, 4, ..., 32)."""
        return super().observation_delta_indices

    @property
    def reads_latent_cache(self) -> bool:
        """Training takes the views' latents from the fitted autoencoder's cache, by frame ``index``."""
        return self.frozen_components == "fitted" and self.latent_cache

    @property
    def supervised_action_dims(self) -> list[int]:
        """Canonical coordinates the flow loss supervises: 25 in Stage A, 24 geometric in Stage B,
        without the 15 body coordinates under ablation A."""
        dims = list(range(STATE_DIM if self.stage == "A" else GEOMETRIC_DIM))
        return dims if self.body_supervision else [d for d in dims if d >= BODY.stop]

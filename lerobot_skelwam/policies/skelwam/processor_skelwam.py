"""SkelWAM's LeRobot processors: FastWAM's pipelines (rename, batch, device; identity normalisation).

States and actions reach the policy unnormalised: the skeleton normalisation is frozen inside the
model (``SkeletonNormalization``), so a target robot's dataset statistics can never change it.
"""

from __future__ import annotations

import torch
from lerobot.policies.fastwam.processor_fastwam import make_fastwam_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline

from .configuration_skelwam import SkelWAMConfig


def make_skelwam_pre_post_processors(
    config: SkelWAMConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
    return make_fastwam_pre_post_processors(config, dataset_stats)

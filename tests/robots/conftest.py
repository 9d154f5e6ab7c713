import pytest
import torch

from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy
from lerobot_skelwam.policies.skelwam.processor_skelwam import make_skelwam_pre_post_processors


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny Stage-B SkelWAM saved the way lerobot-train saves one (config, weights, processors)."""
    path = tmp_path_factory.mktemp("skelwam_tiny")
    torch.manual_seed(0)
    policy = SkelWAMPolicy(SkelWAMConfig.from_preset("skelwam_tiny_stage_b"))
    policy.save_pretrained(path)
    for pipeline in make_skelwam_pre_post_processors(policy.config):
        pipeline.save_pretrained(path)
    return path

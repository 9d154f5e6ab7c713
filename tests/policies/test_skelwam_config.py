"""SkelWAM configuration: LeRobot registration, stage windows, ablation keys, clear errors, weight sources."""

import json
from pathlib import Path

import pytest
import torch

from lerobot_skelwam._assets import policy_config_path
from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW, NATIVE_EXTERNAL_VIEW
from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy

from .conftest import tiny_policy


def test_registered_with_lerobot_factories():
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_policy_config

    assert PreTrainedConfig.get_choice_class("skelwam") is SkelWAMConfig
    assert get_policy_class("skelwam") is SkelWAMPolicy
    assert make_policy_config("skelwam").type == "skelwam"


def test_stage_windows_and_defaults():
    a, b = SkelWAMConfig(stage="A"), SkelWAMConfig(stage="B")
    assert a.observation_delta_indices == [0, 4, 8, 12, 16, 20, 24, 28, 32]  # video targets
    assert b.observation_delta_indices is None  # Stage B reads the current frame only
    assert a.action_delta_indices == list(range(32))
    assert (a.num_inference_steps, a.n_action_steps, a.image_size) == (20, 10, (224, 448))
    assert a.supervised_action_dims == list(range(25)) and b.supervised_action_dims == list(range(24))
    assert SkelWAMConfig(stage="B", body_supervision=False).supervised_action_dims == list(range(15, 24))


def test_ablation_switches_select_cameras():
    assert SkelWAMConfig().view_keys == [CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW]
    no_wrist = SkelWAMConfig(wrist_view=False)
    assert no_wrist.view_keys == [CANONICAL_EXTERNAL_VIEW] and no_wrist.image_size == (224, 224)
    assert SkelWAMConfig(skeleton_views=False).view_keys[0] == NATIVE_EXTERNAL_VIEW


def test_bad_configuration_and_dataset_errors():
    with pytest.raises(ValueError, match="stage"):
        SkelWAMConfig(stage="C")
    with pytest.raises(ValueError, match="25-D canonical"):
        SkelWAMConfig(action_dim=7)
    with pytest.raises(ValueError, match="use `stage=B`"):
        SkelWAMConfig(stage="A", freeze_video_expert=True)
    with pytest.raises(ValueError, match="trainable_video_blocks"):
        SkelWAMConfig(trainable_video_blocks=31)
    config = SkelWAMConfig()
    state = {"dtype": "float32", "shape": (25,)}
    with pytest.raises(ValueError, match=r"missing \['observation.images.wrist'\]"):
        config.set_dataset_feature_metadata({CANONICAL_EXTERNAL_VIEW: {"dtype": "video"}, "observation.state": state, "action": state})
    with pytest.raises(ValueError, match="25-D canonical state"):
        config.set_dataset_feature_metadata(
            {CANONICAL_EXTERNAL_VIEW: {}, CANONICAL_WRIST_VIEW: {}, "observation.state": {"shape": (8,)}, "action": state}
        )
    with pytest.raises(FileNotFoundError, match="known"):
        SkelWAMConfig.from_preset("no_such_preset")


def test_fastwam_base_only_when_asked_for():
    assert SkelWAMConfig().pretrained_path is None
    assert SkelWAMConfig(base_model_id="lerobot/fastwam_base").pretrained_path == Path("lerobot/fastwam_base")


def test_fastwam_checkpoint_loads_with_fresh_skeleton_layers(tmp_path):
    """A FastWAM checkpoint (7-D actions, 8-D proprio): shared tensors load, mismatched ones stay fresh."""
    from safetensors.torch import save_file

    donor = tiny_policy("B").state_dict()
    fresh = tiny_policy("B")
    before = {k: v.clone() for k, v in fresh.state_dict().items()}
    reshaped = {
        "model.mot.mixtures.action.action_encoder.weight": torch.randn(64, 7),
        "model.mot.mixtures.action.head.weight": torch.randn(7, 64),
        "model.proprio_encoder.weight": torch.randn(32, 8),
    }
    checkpoint = {k: reshaped.get(k, v).contiguous() for k, v in donor.items() if "jaw_event_head" not in k}
    save_file(checkpoint, str(tmp_path / "model.safetensors"))
    SkelWAMPolicy._load_as_safetensor(fresh, str(tmp_path / "model.safetensors"), "cpu", False)
    after = fresh.state_dict()
    for key in after:
        fresh_layer = key in reshaped or "jaw_event_head" in key
        assert torch.equal(after[key], before[key] if fresh_layer else donor[key]), key


def test_the_scheduler_preset_is_lerobots_cosine_schedule_when_asked_for():
    from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig

    assert SkelWAMConfig.from_preset("skelwam_tiny_stage_a").get_scheduler_preset() is None  # FastWAM's constant rate
    config = SkelWAMConfig.from_preset("skelwam_tiny_stage_a", scheduler_warmup_steps=10, scheduler_decay_steps=100)
    preset = config.get_scheduler_preset()
    assert isinstance(preset, CosineDecayWithWarmupSchedulerConfig)
    optimizer = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=config.optimizer_lr)
    schedule = preset.build(optimizer, num_training_steps=100)
    rates = []
    for _ in range(100):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        schedule.step()
    assert rates[0] < 0.2 * config.optimizer_lr and max(rates) > 0.95 * config.optimizer_lr  # warm-up to the peak
    assert rates[-1] < 1.1 * config.scheduler_decay_lr  # decayed to the floor


def test_the_small_cpu_recipe_fits_its_autoencoder_and_decays_its_rate():
    for stage in ("a", "b"):
        config = SkelWAMConfig.from_preset(f"skelwam_small_stage_{stage}")
        assert config.stage == stage.upper() and config.frozen_components == "fitted"
        assert config.action_dit_config["hidden_dim"] == config.video_dit_config["hidden_dim"] == 128
        assert config.n_action_steps == 20  # of the 32-state chunk, chosen on held-out trials (docs/transfer_experiment.md)
        assert config.get_scheduler_preset().num_decay_steps == json.loads(
            policy_config_path(f"skelwam_small_stage_{stage}").read_text())["steps"]

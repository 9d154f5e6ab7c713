"""SkelWAM on LeRobot's FastWAM: outputs, attention routing, K/V cache, stages, overfitting, checkpoints."""

import pytest
import torch
from safetensors import safe_open

from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.jaw_events import first_switch, rebuild_jaw_track
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy

from .conftest import HORIZON, make_batch, observation, stage_b_from_stage_a, tiny_policy


def _switches(track: torch.Tensor) -> torch.Tensor:
    return (track[:, 1:] != track[:, :-1]).sum(dim=1)


def test_jaw_events_round_trip():
    current = torch.tensor([1.0, -1.0, 1.0, 1.0])
    chunk = torch.ones(4, HORIZON)
    chunk[0, 7:] = -1.0  # closes at 7
    chunk[1, :] = 1.0  # opens at 0
    chunk[3, 20:] = -1.0  # closes at 20, but padded from 16
    is_pad = torch.zeros(4, HORIZON, dtype=torch.bool)
    is_pad[3, 16:] = True
    presence, index = first_switch(current, chunk, is_pad)
    assert presence.tolist() == [True, True, False, False]
    assert index.tolist() == [7, 0, 0, 0]
    track = rebuild_jaw_track(current, presence, index, HORIZON)
    assert torch.equal(track[:3], chunk[:3])
    assert torch.equal(track[3], torch.ones(HORIZON))


def test_outputs_shapes_dtypes_and_jaw_track(stage):
    policy = tiny_policy(stage)
    batch = make_batch(stage)
    policy.train()
    loss, metrics = policy.forward(batch)
    assert loss.ndim == 0 and loss.dtype == torch.float32 and torch.isfinite(loss)
    expected = {"loss_video", "loss_action"} if stage == "A" else {"loss_flow", "loss_presence", "loss_timing"}
    assert set(metrics) == expected and all(isinstance(v, float) for v in metrics.values())

    obs = observation(batch)
    chunk = policy.predict_action_chunk(obs)
    assert chunk.shape == (2, HORIZON, 25) and chunk.dtype == torch.float32 and torch.isfinite(chunk).all()
    jaw = chunk[..., 24]
    assert set(jaw.unique().tolist()) <= {-1.0, 1.0}
    assert (_switches(torch.cat([obs["observation.state"][:, 24:], jaw], dim=1)) <= 1).all()

    policy.reset()
    first = policy.select_action(obs)
    assert first.shape == (2, 25) and torch.equal(first, chunk[:, 0])
    for _ in range(policy.config.n_action_steps - 1):
        policy.select_action(obs)
    assert len(policy._action_queue) == 0  # 10 states executed, the next call replans


def test_action_attention_sees_current_frame_only():
    """Stage A joint pass: future video latents do not reach the action tokens, the current frame does."""
    policy = tiny_policy("A")
    policy.eval()
    model = policy.model
    batch = make_batch("A")
    sample = {
        "video": policy._views(batch),
        **dict(zip(("context", "context_mask"), policy._context(batch), strict=True)),
        "proprio": policy._current_state(batch)[:, None],
        "action": batch["action"],
    }

    def action_prediction(video):
        torch.manual_seed(1)
        inputs = model.build_inputs({**sample, "video": video})
        targets = model._sample_training_targets(inputs)
        with torch.no_grad():
            return model._run_training_mot(inputs, targets)[1]

    reference = action_prediction(sample["video"])
    future = sample["video"].clone()
    future[:, :, 1:] = torch.rand_like(future[:, :, 1:])
    current = sample["video"].clone()
    current[:, :, 0] = torch.rand_like(current[:, :, 0])
    assert (action_prediction(future) - reference).abs().max() <= 1e-6
    assert (action_prediction(current) - reference).abs().max() > 1e-3


def test_cached_and_uncached_denoising_agree(stage):
    policy = tiny_policy(stage)
    obs = observation(make_batch(stage))
    cached = policy.predict_action_chunk(obs, use_cache=True)
    uncached = policy.predict_action_chunk(obs, use_cache=False)
    assert (cached - uncached).abs().max() <= 1e-5


def _video_parameters(policy):
    return {n: p for n, p in policy.named_parameters() if ".mixtures.video." in n or ".blocks.video." in n}


def _train_steps(policy, stage, steps=3):
    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=1e-2, weight_decay=0.1)
    batch = make_batch(stage)
    policy.train()
    for _ in range(steps):
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()


def test_stage_b_freezes_video_expert_bit_identically(tmp_path):
    policy = stage_b_from_stage_a(tmp_path)
    before = {n: p.detach().clone() for n, p in policy.named_parameters()}
    _train_steps(policy, "B")
    after = dict(policy.named_parameters())
    video = _video_parameters(policy)
    assert video and all(torch.equal(before[n], after[n]) for n in video)
    trained = [n for n in after if not torch.equal(before[n], after[n])]
    assert trained and all(".action." in n or "proprio_encoder" in n or "jaw_event_head" in n for n in trained)
    assert any("jaw_event_head" in n for n in trained)


def test_stage_b_without_a_stage_a_checkpoint_is_refused():
    with pytest.raises(ValueError, match="--policy.pretrained_path="):
        tiny_policy("B").get_optim_params()


def test_stage_a_updates_only_configured_video_blocks(caplog):
    policy = tiny_policy("A")  # built without dataset statistics: training says so, once
    last = len(policy.model.mot.layers) - policy.config.trainable_video_blocks
    before = {n: p.detach().clone() for n, p in policy.named_parameters()}
    with caplog.at_level("WARNING"):
        _train_steps(policy, "A")
    assert caplog.text.count("training without `observation.state` statistics") == 1
    for name, param in _video_parameters(policy).items():
        trainable = any(name.startswith(f"model.mot.layers.{i}.blocks.video.") for i in range(last, len(policy.model.mot.layers)))
        trainable |= name.startswith("model.mot.mixtures.video.head.")
        assert torch.equal(before[name], param) != trainable, name
    head = [n for n, p in policy.named_parameters() if "jaw_event_head" in n]
    assert head and all(torch.equal(before[n], dict(policy.named_parameters())[n]) for n in head)


@pytest.mark.slow
def test_stage_b_overfits_a_fixed_batch(tmp_path):
    policy = stage_b_from_stage_a(tmp_path)
    batch = make_batch("B")
    repeated = {k: v.repeat(4, *([1] * (v.ndim - 1))) if torch.is_tensor(v) else v * 4 for k, v in batch.items()}
    steps = 500
    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=3e-3, weight_decay=0.0)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps)
    policy.train()
    for step in range(steps):
        loss, _ = policy.forward(repeated)
        if step == 0:
            first_loss = loss.item()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
    assert loss.item() < 0.2 * first_loss
    chunk = policy.predict_action_chunk(observation(batch))
    normaliser = policy.skeleton_normalization
    rmse = (normaliser.normalize(chunk)[..., :24] - normaliser.normalize(batch["action"])[..., :24]).pow(2).mean().sqrt()
    print(f"overfit: loss {first_loss:.3f} -> {loss.item():.3f}, 20-step chunk RMSE {rmse:.4f} (normalised)")
    assert rmse < 0.1
    assert torch.equal(chunk[..., 24], batch["action"][..., 24])  # presence and timing of the switch


def test_save_load_round_trip_keeps_outputs_and_normalisation(tmp_path, stage, caplog):
    stats = {"observation.state": {"mean": torch.linspace(-0.2, 0.3, 25), "std": torch.linspace(0.05, 0.6, 25), "count": [100]}}
    config = SkelWAMConfig.from_preset(f"skelwam_tiny_stage_{stage.lower()}")
    policy = SkelWAMPolicy(config, dataset_stats=stats)
    obs = observation(make_batch(stage))
    reference = policy.predict_action_chunk(obs)
    policy.save_pretrained(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "model.safetensors"]
    with safe_open(str(tmp_path / "model.safetensors"), framework="pt") as f:
        keys = set(f.keys())
        assert torch.equal(f.get_tensor("skeleton_normalization.std")[:24], stats["observation.state"]["std"][:24])
    assert {"skeleton_normalization.mean", "skeleton_normalization.std"} <= keys
    assert not any(k.startswith(("model.vae", "model.text_encoder")) for k in keys)  # frozen parts rebuild themselves

    with caplog.at_level("WARNING"):
        loaded = SkelWAMPolicy.from_pretrained(tmp_path)
    assert "without `observation.state` statistics" not in caplog.text  # the buffers bring them
    assert loaded.config.stage == stage
    assert torch.equal(loaded.skeleton_normalization.mean, policy.skeleton_normalization.mean)
    assert torch.equal(loaded.predict_action_chunk(obs), reference)


def test_video_expert_initialises_from_wan22_format_folder(tmp_path):
    from safetensors.torch import save_file

    donor = tiny_policy("A").model.video_expert
    weights = {k: v.contiguous() for k, v in donor.state_dict().items()}
    save_file(weights, str(tmp_path / "diffusion_pytorch_model.safetensors"))
    torch.manual_seed(123)
    policy = SkelWAMPolicy(SkelWAMConfig.from_preset("skelwam_tiny_stage_a", video_init_model_id=str(tmp_path)))
    loaded = policy.model.video_expert.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in weights.items())


def test_full_size_parameter_counts_on_meta_device():
    from lerobot.policies.fastwam.configuration_fastwam import default_action_dit_config, default_video_dit_config
    from lerobot.policies.fastwam.wan import ActionDiT, WanVideoDiT

    config = SkelWAMConfig(stage="B", frozen_components="local")
    assert config.pretrained_path is None  # the lerobot/fastwam_base default never triggers by itself
    config.device = "meta"
    policy = SkelWAMPolicy(config)
    counts = {"video": 0, "action": 0, "state_encoder": 0, "jaw_event_head": 0}
    for name, param in policy.named_parameters():
        assert param.is_meta
        group = "video" if ".video." in name else "action" if ".action." in name else None
        group = group or ("state_encoder" if "proprio_encoder" in name else "jaw_event_head")
        counts[group] += param.numel()
    print("SkelWAM full size:", {k: f"{v:,}" for k, v in counts.items()})
    assert counts["video"] == 4_999_787_712  # Wan2.2-TI2V-5B DiT
    assert counts["action"] == 1_020_922_905
    assert counts["state_encoder"] == 25 * 4096 + 4096
    assert counts["jaw_event_head"] == 2 * 1024 + 2 * (1024 + 1)

    # FastWAM's own experts at their defaults: same tensors, except the 25-D action input/output.
    with torch.device("meta"):
        fastwam = {"video": WanVideoDiT(**default_video_dit_config(7)), "action": ActionDiT(**default_action_dit_config(7))}
    ours = {"video": policy.model.video_expert, "action": policy.model.action_expert}
    for name, expert in fastwam.items():
        theirs = dict(expert.named_parameters())
        mine = dict(ours[name].named_parameters()) | {
            f"blocks.{i}.{k}": p for i, layer in enumerate(policy.model.mot.layers) for k, p in layer.blocks[name].named_parameters()
        }
        assert theirs.keys() == mine.keys()
        differ = {k for k in theirs if theirs[k].shape != mine[k].shape}
        assert differ == (set() if name == "video" else {"action_encoder.weight", "head.weight", "head.bias"})

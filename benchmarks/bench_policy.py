"""SkelWAM policy benchmark: chunk latency (20 flow steps) with and without the video K/V cache,
training step time and peak memory, and training steps per second with and without the fitted view
autoencoder's latent cache.

CPU: the tiny config, and a "proportioned" config (two 224x224 views, video expert 3x wider than the
action expert, as at full size) where the current frame is 98 video tokens. GPU (when present): the
full-size config (Wan2.2-TI2V-5B video expert, 1B action expert) in bfloat16 with random weights and
local frozen components. Goal: cached >= 3x faster than uncached at equal output.

    python benchmarks/bench_policy.py [--repeats 5] [--no-gpu]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch

from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy
from lerobot_skelwam.policies.skelwam.view_latents import LatentCache


def proportioned_config(stage: str) -> SkelWAMConfig:
    tiny = SkelWAMConfig.from_preset(f"skelwam_tiny_stage_{stage.lower()}")
    video = dict(tiny.video_dit_config, hidden_dim=384, ffn_dim=1536, num_heads=6, attn_head_dim=64, num_layers=4, text_dim=64)
    action = dict(tiny.action_dit_config, hidden_dim=128, ffn_dim=512, num_heads=6, attn_head_dim=64, num_layers=4, text_dim=64)
    return SkelWAMConfig.from_preset(
        f"skelwam_tiny_stage_{stage.lower()}", view_size=(224, 224), video_dit_config=video, action_dit_config=action
    )


def full_config(stage: str) -> SkelWAMConfig:
    return SkelWAMConfig(stage=stage, frozen_components="local", torch_dtype="bfloat16", device="cuda", push_to_hub=False)


def batch_for(config: SkelWAMConfig, batch_size: int, device: str) -> dict:
    frames = (batch_size, 9, 3, *config.view_size) if config.stage == "A" else (batch_size, 3, *config.view_size)
    state = torch.randn(batch_size, 25)
    state[:, 24] = 1.0
    chunk = torch.randn(batch_size, 32, 25)
    chunk[..., 24] = 1.0
    batch = {
        CANONICAL_EXTERNAL_VIEW: torch.rand(frames),
        CANONICAL_WRIST_VIEW: torch.rand(frames),
        "observation.state": state[:, None].repeat(1, 9, 1) if config.stage == "A" else state,
        "action": chunk,
        "action_is_pad": torch.zeros(batch_size, 32, dtype=torch.bool),
    }
    batch = {k: v.to(device) for k, v in batch.items()}
    batch["task"] = ["put the bowl on the plate"] * batch_size
    return batch


def observation(batch: dict) -> dict:
    obs = {k: v for k, v in batch.items() if k not in ("action", "action_is_pad")}
    for key in (CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW, "observation.state"):
        obs[key] = obs[key][:, 0] if obs[key].ndim in (3, 5) else obs[key]
    return obs


def _sync(device: str) -> None:
    if device == "cuda":
        torch.cuda.synchronize()


def timed(fn, repeats: int, device: str) -> tuple[float, object]:
    out = fn()  # warm-up
    times = []
    for _ in range(repeats):
        _sync(device)
        start = time.perf_counter()
        out = fn()
        _sync(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def peak_memory_mb(device: str) -> float:
    if device == "cuda":
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # process peak RSS (Linux: KiB)


def bench(name: str, make_config, repeats: int, batch_size: int = 1) -> None:
    policy_b = SkelWAMPolicy(make_config("B"))
    device = str(policy_b.config.device)
    obs = observation(batch_for(policy_b.config, batch_size, device))
    t_cached, cached = timed(lambda: policy_b.predict_action_chunk(obs, use_cache=True), repeats, device)
    t_uncached, uncached = timed(lambda: policy_b.predict_action_chunk(obs, use_cache=False), repeats, device)
    diff = (cached - uncached).abs().max().item()
    print(f"[{name}] chunk (20 flow steps, batch {batch_size}): cached {1e3 * t_cached:.1f} ms, uncached {1e3 * t_uncached:.1f} ms, "
          f"speed-up {t_uncached / t_cached:.2f}x (goal >= 3x), max |cached - uncached| {diff:.2e}")
    # The denoising loop alone (what the cache changes), after encoding the observation once.
    model, state = policy_b.model, policy_b._current_state(obs)
    with torch.no_grad():
        cond = model.encode_current(policy_b._views(obs), *policy_b._context(obs), state)
        loops = [
            timed(lambda c=use_cache: model.sample_chunk(cond, state[:, 24], 32, 20, None, use_cache=c), repeats, device)[0]
            for use_cache in (True, False)
        ]
    print(f"[{name}] denoising loop only: cached {1e3 * loops[0]:.1f} ms, uncached {1e3 * loops[1]:.1f} ms, "
          f"speed-up {loops[1] / loops[0]:.2f}x")
    for stage in ("A", "B"):
        policy = policy_b if stage == "B" else SkelWAMPolicy(make_config("A"))
        t_step = training_step_time(policy, batch_for(policy.config, batch_size, device), repeats, device)
        print(f"[{name}] Stage {stage} training step (batch {batch_size}): {1e3 * t_step:.1f} ms, "
              f"peak memory {peak_memory_mb(device):.0f} MiB")


def training_step_time(policy: SkelWAMPolicy, batch: dict, repeats: int, device: str) -> float:
    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=1e-4)
    policy.train()

    def step():
        loss, _ = policy.forward(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
    return timed(step, repeats, device)[0]


def bench_latent_cache(repeats: int, batch_size: int = 16, frames: int = 512) -> None:
    """Training steps per second of the small CPU recipe (``policy_configs/skelwam_small_stage_*``, 64-px
    views): the seeded random Wan VAE (``local``) and the fitted view autoencoder encoding every step,
    against the fitted one's latent cache."""
    for stage in ("A", "B"):
        times = {}
        for name, source, cached in (("local, encoding", "local", False), ("fitted, encoding", "fitted", False),
                                     ("fitted, latent cache", "fitted", True)):
            config = SkelWAMConfig.from_preset(f"skelwam_small_stage_{stage.lower()}", frozen_components=source)
            config.pretrained_path = "benchmark"  # timing only: no fitting, Stage B's start-from-A check passed
            policy = SkelWAMPolicy(config)
            batch = batch_for(config, batch_size, "cpu")
            batch["index"] = torch.arange(batch_size) * 7
            if cached:
                latents = torch.randn(frames, 48, 4, 8)
                policy.attach_latent_cache(LatentCache(latents, torch.arange(frames), torch.zeros(frames, dtype=torch.long),
                                                       torch.full((frames,), frames)))
            times[name] = training_step_time(policy, batch, repeats, "cpu")
        line = ", ".join(f"{name} {1 / t:.2f} steps/s ({1e3 * t:.0f} ms)" for name, t in times.items())
        print(f"[latent cache] small recipe, Stage {stage}, batch {batch_size}, 64-px views: {line}; cache vs fitted encoding "
              f"{times['fitted, encoding'] / times['fitted, latent cache']:.2f}x, vs local "
              f"{times['local, encoding'] / times['fitted, latent cache']:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-gpu", action="store_true")
    args = parser.parse_args()
    torch.manual_seed(0)
    bench("tiny, CPU", lambda s: SkelWAMConfig.from_preset(f"skelwam_tiny_stage_{s.lower()}"), args.repeats)
    bench("proportioned, CPU", proportioned_config, args.repeats)
    bench_latent_cache(args.repeats)
    if torch.cuda.is_available() and not args.no_gpu:
        bench("full size bf16, " + torch.cuda.get_device_name(), full_config, args.repeats)
    else:
        print("[full size] no GPU here: full-size timings need a CUDA device")


if __name__ == "__main__":
    main()

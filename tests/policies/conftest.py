import pytest
import torch

from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy

HORIZON = 32
TASKS = ["put the bowl on the plate", "open the top drawer"]


def tiny_policy(stage: str, **overrides) -> SkelWAMPolicy:
    torch.manual_seed(0)
    return SkelWAMPolicy(SkelWAMConfig.from_preset(f"skelwam_tiny_stage_{stage.lower()}", **overrides))


def stage_b_from_stage_a(folder) -> SkelWAMPolicy:
    """A tiny Stage B policy started, as lerobot-train starts it, from a saved tiny Stage A checkpoint."""
    tiny_policy("A").save_pretrained(folder)
    config = SkelWAMConfig.from_preset("skelwam_tiny_stage_b")
    config.pretrained_path = folder
    torch.manual_seed(0)
    return SkelWAMPolicy.from_pretrained(folder, config=config)


def make_batch(stage: str, batch_size: int = 2, seed: int = 0) -> dict:
    """A LeRobot-style training batch: views (B, [T,] 3, 96, 96) in [0, 1], state, 32-step chunks.

    Sample 0 closes its jaw at step 12 of the chunk; sample 1 keeps it closed."""
    g = torch.Generator().manual_seed(seed)
    frames = (batch_size, 9, 3, 96, 96) if stage == "A" else (batch_size, 3, 96, 96)
    steps = torch.linspace(0, 1, HORIZON)[None, :, None]
    start, goal = 0.5 * torch.randn(batch_size, 1, 25, generator=g), 0.5 * torch.randn(batch_size, 1, 25, generator=g)
    chunk = start + (goal - start) * steps
    jaw = torch.tensor([1.0, -1.0] * batch_size)[:batch_size]
    chunk[..., 24] = jaw[:, None]
    chunk[0, 12:, 24] = -1.0
    state = start[:, 0].clone()
    state[:, 24] = jaw
    return {
        CANONICAL_EXTERNAL_VIEW: torch.rand(frames, generator=g),
        CANONICAL_WRIST_VIEW: torch.rand(frames, generator=g),
        "observation.state": state[:, None].repeat(1, 9, 1) if stage == "A" else state,
        "action": chunk,
        "action_is_pad": torch.zeros(batch_size, HORIZON, dtype=torch.bool),
        "task": [TASKS[i % 2] for i in range(batch_size)],
    }


def observation(batch: dict) -> dict:
    """The current-frame observation of a training batch (what an env gives at inference)."""
    obs = {k: v for k, v in batch.items() if k not in ("action", "action_is_pad")}
    for key in (CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW, "observation.state"):
        obs[key] = obs[key][:, 0] if obs[key].ndim in (3, 5) else obs[key]
    return obs


@pytest.fixture(params=["A", "B"])
def stage(request):
    return request.param

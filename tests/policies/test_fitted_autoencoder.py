"""``frozen_components=fitted``: the view autoencoder fitted on a dataset's frames carries what moves in
the views, its latent cache gives the latents encoding would give, keyed by dataset and encoder, and
``lerobot-train`` fits it in Stage A, saves it in the checkpoint and hands it to Stage B unchanged."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from safetensors.torch import load_file

from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy
from lerobot_skelwam.policies.skelwam.view_latents import dataset_fingerprint, key_frame_offsets

SIZE, FRAMES, EPISODES = 64, 40, 2
STEPS = 600  # fitting steps of the seeing test (300 leave the object out)
TASK = "put the bowl on the plate"


def _frame(t: int, episode: int) -> np.ndarray:
    """A grey table with a 6-px red object crossing it (one pixel per frame) and a fixed blue mark."""
    image = np.full((SIZE, SIZE, 3), 110, np.uint8)
    image[50:56, 8:20] = (40, 40, 200)
    x = 4 + t + 8 * episode
    image[20:26, x : x + 6] = (220, 30, 30)
    return image


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    """Two short episodes with both canonical views (AV1 video, as the converter writes them)."""
    root = tmp_path_factory.mktemp("fitted") / "canonical"
    video = {"dtype": "video", "shape": (SIZE, SIZE, 3), "names": ["height", "width", "channels"]}
    vector = {"dtype": "float32", "shape": (25,), "names": None}
    features = {CANONICAL_EXTERNAL_VIEW: video, CANONICAL_WRIST_VIEW: video, "observation.state": vector, "action": vector}
    dataset = LeRobotDataset.create("local/fitted", fps=20, features=features, root=root)
    rng = np.random.default_rng(0)
    for episode in range(EPISODES):
        for t in range(FRAMES):
            state = rng.normal(size=25).astype(np.float32)
            state[24] = 1.0 if t < FRAMES // 2 else -1.0
            dataset.add_frame({CANONICAL_EXTERNAL_VIEW: _frame(t, episode), CANONICAL_WRIST_VIEW: _frame(FRAMES - 1 - t, episode),
                               "observation.state": state, "action": state, "task": TASK})
        dataset.save_episode()
    dataset.finalize()
    return root


def _fitted_config(stage: str, cache_dir: Path, **overrides) -> SkelWAMConfig:
    return SkelWAMConfig.from_preset(f"skelwam_tiny_stage_{stage.lower()}", view_size=(SIZE, SIZE), frozen_components="fitted",
                                     fitted_autoencoder_steps=overrides.pop("steps", 20), cache_dir=str(cache_dir), **overrides)


def _red_x(image: torch.Tensor) -> float:
    """Column centroid (pixels) of the red object in an image (3, H, W) in [-1, 1]."""
    redness = image[0] - 0.5 * (image[1] + image[2])
    weight = (redness > 0.6).float().sum(dim=0)
    return float((weight * torch.arange(image.shape[-1])).sum() / weight.sum())


def test_the_fitted_autoencoder_sees_a_small_object_move(dataset_root, tmp_path):
    meta = LeRobotDataset("local/fitted", root=dataset_root).meta
    policy = SkelWAMPolicy(_fitted_config("A", tmp_path, steps=STEPS, wrist_view=False), dataset_stats=meta.stats, dataset_meta=meta)
    autoencoder = policy.model.vae.autoencoder
    frames = torch.from_numpy(np.stack([_frame(t, 0) for t in (0, 16)])).permute(0, 3, 1, 2).float() / 127.5 - 1.0
    with torch.no_grad():
        latents = autoencoder.encode(frames)
        decoded = autoencoder.decode(latents)
    for frame, image in zip(frames, decoded, strict=True):  # the 6-px object is where it was, 16 px apart
        assert abs(_red_x(image) - _red_x(frame)) < 2.0, (_red_x(image), _red_x(frame))
    assert (decoded - frames).abs().mean() < 0.05  # of the [-1, 1] range


@pytest.mark.parametrize("stage", ["A", "B"])
def test_cached_latents_are_the_encoded_ones_and_the_cache_is_keyed(dataset_root, tmp_path, stage):
    meta = LeRobotDataset("local/fitted", root=dataset_root).meta
    config = _fitted_config(stage, tmp_path)
    policy = SkelWAMPolicy(config, dataset_stats=meta.stats, dataset_meta=meta)
    frames = (0, 13, FRAMES - 1, FRAMES, 2 * FRAMES - 3)  # near both episodes' ends: padded windows

    def batch_of(config):
        data = LeRobotDataset("local/fitted", root=dataset_root, delta_timestamps=resolve_delta_timestamps(config, meta))
        return torch.utils.data.default_collate([data[i] for i in frames])

    # with the cache, LeRobot decodes the current frames only; encoding needs Stage A's whole window
    encoding = _fitted_config(stage, tmp_path, latent_cache=False)
    assert config.observation_delta_indices is None and encoding.observation_delta_indices == (
        [0, 4, 8, 12, 16, 20, 24, 28, 32] if stage == "A" else None)
    batch, window_batch = batch_of(config), batch_of(encoding)
    policy.train()
    offsets = key_frame_offsets(config.video_delta_indices) if stage == "A" else [0]
    cached = policy._cached_latents(batch, offsets)
    views = policy._views(window_batch)
    encoded = policy.model._encode_video_latents(views if views.ndim == 5 else views[:, :, None])
    assert cached.shape == encoded.shape
    torch.testing.assert_close(cached, encoded, atol=1e-5, rtol=0)
    # the training loss from the cache is the one from the encoded window, padding included
    twin = SkelWAMPolicy(encoding, dataset_stats=meta.stats, dataset_meta=meta)
    twin.load_state_dict(policy.state_dict())
    losses = []
    for trained, data in ((policy, batch), (twin, window_batch)):
        trained.train()
        torch.manual_seed(1)
        losses.append(trained.forward(data)[0])
    torch.testing.assert_close(losses[0], losses[1], atol=1e-5, rtol=1e-5)
    if stage == "A":
        padded = window_batch[f"{CANONICAL_EXTERNAL_VIEW}_is_pad"]
        assert padded.any() and torch.equal(policy._latent_cache.is_pad(batch["index"], config.video_delta_indices), padded)

    folder = tmp_path / dataset_fingerprint(dataset_root)
    fits = sorted(folder.glob("autoencoder-*.safetensors"))
    caches = sorted(folder.glob("latents-*.safetensors"))
    assert len(fits) == 1 and len(caches) == 1
    stamp = fits[0].stat().st_mtime_ns
    SkelWAMPolicy(_fitted_config(stage, tmp_path), dataset_stats=meta.stats, dataset_meta=meta)
    assert fits[0].stat().st_mtime_ns == stamp  # fitted once per dataset and settings
    SkelWAMPolicy(_fitted_config(stage, tmp_path, steps=21), dataset_stats=meta.stats, dataset_meta=meta)
    assert len(list(folder.glob("autoencoder-*.safetensors"))) == 2  # new settings, a new fit

    changed = tmp_path / "changed"
    shutil.copytree(dataset_root, changed)
    video = sorted((changed / "videos").rglob("*.mp4"))[0]
    video.write_bytes(video.read_bytes() + b"\0")
    assert dataset_fingerprint(changed) != dataset_fingerprint(dataset_root)


def test_fitting_needs_the_dataset():
    with pytest.raises(ValueError, match="fits its view autoencoder on the training dataset"):
        SkelWAMPolicy(SkelWAMConfig.from_preset("skelwam_tiny_stage_a", frozen_components="fitted"))


def test_lerobot_train_fits_in_stage_a_and_stage_b_keeps_it(dataset_root, tmp_path):
    cli = str(Path(sys.executable).with_name("lerobot-train"))
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "SKELWAM_CACHE_DIR": str(tmp_path / "cache")}
    common = ["--dataset.repo_id=local/fitted", f"--dataset.root={dataset_root}", f"--policy.view_size=[{SIZE},{SIZE}]",
              "--policy.frozen_components=fitted", "--policy.fitted_autoencoder_steps=10", "--steps=2", "--batch_size=2",
              "--num_workers=0", "--save_freq=2", "--log_freq=1", "--wandb.enable=false"]
    runs = {}
    for stage in ("a", "b"):
        out = tmp_path / f"stage_{stage}"
        extra = [f"--policy.pretrained_path={runs['a']}"] if stage == "b" else []
        cmd = [cli, f"--config_path={_preset_path(stage)}", *common, *extra, f"--output_dir={out}"]
        run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        assert run.returncode == 0, run.stderr[-3000:]
        runs[stage] = out / "checkpoints" / "last" / "pretrained_model"
    fit = load_file(next((tmp_path / "cache").glob("*/autoencoder-*.safetensors")))
    assert list((tmp_path / "cache").glob("*/latents-*.safetensors"))  # training read the cache
    for stage in ("a", "b"):
        weights = load_file(runs[stage] / "model.safetensors")
        for name, tensor in fit.items():
            assert torch.equal(weights[f"model.view_autoencoder.{name}"], tensor), (stage, name)
    # a checkpoint runs where neither the dataset nor the cache is
    shutil.rmtree(tmp_path / "cache")
    policy = SkelWAMPolicy.from_pretrained(runs["b"])
    frame = torch.from_numpy(_frame(3, 0)).permute(2, 0, 1).float()[None] / 255
    obs = {CANONICAL_EXTERNAL_VIEW: frame, CANONICAL_WRIST_VIEW: frame, "observation.state": torch.zeros(1, 25), "task": [TASK]}
    assert policy.predict_action_chunk(obs).shape == (1, 32, 25)


def _preset_path(stage: str) -> Path:
    from lerobot_skelwam._assets import policy_config_path

    return policy_config_path(f"skelwam_tiny_stage_{stage}")

"""``lerobot-eval --env.type=libero_cross10`` runs whole episodes of a LIBERO-format policy with LIBERO's 7-D EEF action."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

# a trivial policy: LeRobot's ACT, tiny (no pretrained backbone download), trained for 2 steps
TRIVIAL_POLICY = [
    "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
    "--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
    "--policy.n_decoder_layers=1", "--policy.use_vae=false", "--policy.chunk_size=8", "--policy.n_action_steps=8",
]
EPISODE_STEPS = 8
LIBERO_FRAMES = 6


def _libero_format_dataset(root: Path) -> None:
    """A small dataset in LeRobot's LIBERO format (``observation.images.image`` / ``image2``, 8-D state,
    7-D EEF action), recorded from LIBERO-Cross10's Panda with random actions, images as the policy
    sees them after LeRobot's LIBERO processor."""
    image = {"dtype": "image", "shape": (64, 64, 3), "names": ["height", "width", "channel"]}
    features = {"observation.images.image": image, "observation.images.image2": image,
                "observation.state": {"dtype": "float32", "shape": (8,), "names": None},
                "action": {"dtype": "float32", "shape": (7,), "names": None}}
    dataset = LeRobotDataset.create("local/libero_format", fps=20, features=features, root=root, use_videos=False)
    env = LiberoCross10Env("panda", select_tasks("cross_spatial_0")[0], action_type="eef", observation_mode="native",
                           observation_height=64, observation_width=64, hard_reset=False)
    try:
        obs, _ = env.reset()
        for action in np.random.default_rng(0).uniform(-0.3, 0.3, (LIBERO_FRAMES, 7)).astype(np.float32):
            dataset.add_frame({"observation.images.image": obs["pixels"]["image"][::-1, ::-1].copy(),
                               "observation.images.image2": obs["pixels"]["image2"][::-1, ::-1].copy(),
                               "observation.state": env.libero_state().astype(np.float32), "action": action,
                               "task": env.task_description})
            obs, *_ = env.step(action)
    finally:
        env.close()
    dataset.save_episode()
    dataset.finalize()


@pytest.fixture(scope="module")
def libero_checkpoint(tmp_path_factory):
    """A tiny ACT trained by ``lerobot-train`` on LIBERO-format data (2 steps: behaviour is not the point)."""
    root = tmp_path_factory.mktemp("libero_format")
    data, train = root / "data", root / "train"
    _libero_format_dataset(data)
    cmd = [str(Path(sys.executable).with_name("lerobot-train")), *TRIVIAL_POLICY, "--dataset.repo_id=local/libero_format",
           f"--dataset.root={data}", "--steps=2", "--batch_size=2", "--num_workers=0", "--save_freq=2", "--log_freq=1", f"--output_dir={train}",
           "--wandb.enable=false"]
    run = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return train / "checkpoints" / "last" / "pretrained_model"


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "feagine_a03"])
def test_a_libero_format_policy_runs_unchanged_through_lerobot_eval(robot, libero_checkpoint, tmp_path):
    """``lerobot-eval --env.type=libero_cross10`` runs a whole EEF episode of a policy trained through LeRobot
    on LIBERO-format data with no key renaming (LeRobot's image names, its 8-D state, the 7-D action):
    on LIBERO's own Panda, and on the continuum arm through EEF-IK."""
    out = tmp_path / "eval"
    cmd = [str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={libero_checkpoint}", "--policy.device=cpu",
           "--env.type=libero_cross10", f"--env.robot={robot}", "--env.task=cross_spatial_0", "--env.action_type=eef",
           "--env.observation_mode=native", f"--env.episode_length={EPISODE_STEPS}", "--env.observation_height=64",
           "--env.observation_width=64", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}"]
    run = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1 and info["per_group"][f"{robot}-cross_spatial"]["n_episodes"] == 1
    video = out / "videos" / f"{robot}-cross_spatial_0" / "eval_episode_0.mp4"
    assert video.is_file() and video.stat().st_size > 0


def test_a_policy_trained_without_body_supervision_is_refused_the_full_decoder(tmp_path, monkeypatch):
    """Ablation A (body_supervision=false) evaluates with the EEF-only decoder; the full one is refused."""
    from lerobot_skelwam.envs.config_libero_cross10 import LiberoCross10EnvConfig

    checkpoint = tmp_path / "wo_a"
    checkpoint.mkdir()
    (checkpoint / "config.json").write_text(json.dumps({"type": "skelwam", "body_supervision": False}))
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={checkpoint}"])
    with pytest.raises(ValueError, match="--env.decoder=eef"):
        LiberoCross10EnvConfig(robot="ur5e", task="cross_spatial_0").create_envs(1)
    envs = LiberoCross10EnvConfig(robot="ur5e", task="cross_spatial_0", decoder="eef").create_envs(1)
    for vector_envs in envs.values():
        for env in vector_envs.values():
            env.close()

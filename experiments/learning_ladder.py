"""Issue 18's learning ladder, rungs 1 and 2: does SkelWAM learn what it is shown?

Rung 1 (memorise): train Stage B on one converted demo (its frames held in memory, its latents from the
fitted view autoencoder's cache) and run it closed loop on the Franka from that demo's own sampled
scene (``LiberoCross10Env(scene="sampled")``, reset with the demo's ``scene_seed``). Rung 2 (controls):
the same training with blank views (``--control blank_views``) or the state zeroed (``zero_state``), to
show what vision and state carry. The Stage A weights are the seeded initialisation (what Stage B
freezes is then random, as in the ``local`` tests); the optimiser and schedule are the config's LeRobot
presets.

    python experiments/learning_ladder.py --dataset runs/mem1/dataset/canonical --output-dir runs/ladder/w64 \\
        --steps 2000 --set 'action_scheduler={"train_shift":1.0,"infer_shift":5.0,"num_train_timesteps":1000}'

Writes ``result.json`` (settings, loss curve, chunk error on the training frames, the rollout and where
its jaw first closed against the demo), ``loss.png`` (each loss term against step) and the rollout video
into ``--output-dir``.
"""

from __future__ import annotations

import argparse
import json
import random
import shlex
import sys
import time
from pathlib import Path

import torch
from tqdm import tqdm

from lerobot_skelwam.skeleton.canonical_state import JAW, STATE_NAMES, TCP_POSITION

CONTROLS = ("none", "blank_views", "zero_state")


def load_items(root: Path, config, episode: int) -> tuple[list[dict], object]:
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    meta = LeRobotDataset(repo_id=f"local/{root.name}", root=root).meta
    data = LeRobotDataset(repo_id=f"local/{root.name}", root=root, episodes=[episode],
                          delta_timestamps=resolve_delta_timestamps(config, meta), video_backend="pyav")
    return [data[i] for i in tqdm(range(len(data)), desc="loading the demo", unit="frame")], meta


def apply_control(batch: dict, control: str, view_keys: list[str]) -> dict:
    if control == "blank_views":
        batch = {**batch, **{key: torch.zeros_like(batch[key]) for key in view_keys}}
    elif control == "zero_state":
        batch = {**batch, "observation.state": torch.zeros_like(batch["observation.state"])}
    return batch


def chunk_error(policy, items: list[dict], control: str) -> tuple[float, float]:
    """Over 16 of the training frames: the mean |predicted - demonstrated| chunk (normalised units, 24
    geometric coordinates) and the share of chunk steps whose jaw command (+-1) is the demonstrated one."""
    norm, errors, jaw = policy.skeleton_normalization, [], []
    policy.eval()
    for item in items[:: max(1, len(items) // 16)]:
        batch = apply_control(torch.utils.data.default_collate([item]), control, policy.config.view_keys)
        predicted = policy.predict_action_chunk(batch)
        errors.append(float((norm.normalize(predicted) - norm.normalize(batch["action"]))[0, :, :24].abs().mean()))
        jaw.append(float((predicted[0, :, 24] == batch["action"][0, :, 24]).float().mean()))
    return sum(errors) / len(errors), sum(jaw) / len(jaw)


def first_grasp(states) -> tuple[int, list[float]] | None:
    """The first step whose jaw state is closed and the TCP position there (task frame, m); None if the
    jaw never closes. ``states``: (steps, 25) canonical states."""
    states = torch.as_tensor(states)
    closed = torch.nonzero(states[:, JAW] < 0)
    if not len(closed):
        return None
    step = int(closed[0])
    return step, states[step, TCP_POSITION].tolist()


def rollout(policy, meta, task_key: str, scene_seed: int, control: str, episode_length: int, video_dir: Path,
            demo_grasp: tuple[int, list[float]] | None = None) -> dict:
    import gymnasium as gym
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy

    from lerobot_skelwam.envs.config_libero_cross10 import LiberoCross10EnvConfig
    from lerobot_skelwam.envs.cross10_tasks import select_tasks
    from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

    size = policy.config.view_size
    task = select_tasks(task_key)[0]
    env = gym.vector.SyncVectorEnv([lambda: LiberoCross10Env("panda", task, observation_height=size[0], observation_width=size[1],
                                                             episode_length=episode_length, scene="sampled")])
    env_pre, env_post = LiberoCross10EnvConfig(task=task_key, robot="panda").get_env_processors()
    pre, post = make_pre_post_processors(policy.config, dataset_stats=meta.stats)
    if control != "none":  # the control's input change, applied where the policy reads its observation
        predict = policy.predict_action_chunk
        policy.predict_action_chunk = lambda batch, **kw: predict(apply_control(batch, control, policy.config.view_keys), **kw)
    policy.eval()
    policy.reset()
    try:
        result = eval_policy(env, policy, env_pre, env_post, pre, post, n_episodes=1, start_seed=scene_seed,
                             max_episodes_rendered=1, videos_dir=video_dir, return_episode_data=True)
    finally:
        env.close()
    states = result["episodes"]["observation.state"]
    grasp = first_grasp(states)
    run = {"success": bool(result["per_episode"][0]["success"]), "steps": int(len(states)),
           "lowest_tcp_z": float(states[:, TCP_POSITION][:, 2].min()), "videos": result["video_paths"]}
    if grasp and demo_grasp:  # where the jaw first closed, against the demo (task frame, m)
        offset = torch.tensor(grasp[1]) - torch.tensor(demo_grasp[1])
        run |= {"grasp_step": grasp[0], "demo_grasp_step": demo_grasp[0], "grasp_offset_m": [round(float(v), 4) for v in offset]}
    return run


def main(argv: list[str] | None = None) -> None:
    """The command line (``argv``: its arguments, default ``sys.argv[1:]``)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="a converted canonical dataset")
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--task", default="cross_spatial_0", help="the LIBERO-Cross10 task the demo is of")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--preset", default="skelwam_tiny_stage_b")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--control", choices=CONTROLS, default="none")
    parser.add_argument("--episode-length", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0, help="torch's seed (initialisation, flow noise) and the batch sampler's")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=JSON", help="a config field (repeatable)")
    args = parser.parse_args(argv)

    from lerobot_skelwam.dataset_metadata import PAIRED_TRIALS_KEY, read_dataset_metadata
    from lerobot_skelwam.policies.skelwam import SkelWAMConfig
    from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy
    from lerobot_skelwam.training_curves import plot_training_curves

    torch.manual_seed(args.seed)
    overrides = {key: json.loads(value) for key, value in (s.split("=", 1) for s in args.set)}
    if args.control == "blank_views":  # the cache holds the real frames' latents: encode the blanked views instead
        overrides["latent_cache"] = False
    config = SkelWAMConfig.from_preset(args.preset, frozen_components=overrides.pop("frozen_components", "fitted"),
                                       optimizer_lr=args.lr, scheduler_warmup_steps=args.warmup, scheduler_decay_steps=args.steps,
                                       **overrides)
    items, meta = load_items(args.dataset, config, args.episode)
    policy = SkelWAMPolicy(config, dataset_stats=meta.stats, dataset_meta=meta)
    config.pretrained_path = "untrained Stage A (the seeded initialisation)"  # Stage B's start-from-A check
    params = policy.get_optim_params()
    optimizer = config.get_optimizer_preset().build(params)
    schedule = config.get_scheduler_preset().build(optimizer, args.steps)
    pick, losses, start = random.Random(args.seed), [], time.perf_counter()
    policy.train()
    for _ in tqdm(range(args.steps), desc="training", unit="step"):
        batch = torch.utils.data.default_collate(pick.sample(items, min(args.batch_size, len(items))))
        loss, info = policy.forward(apply_control(batch, args.control, config.view_keys))
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, config.get_optimizer_preset().grad_clip_norm)
        optimizer.step()
        schedule.step()
        losses.append(info)
    train_s = time.perf_counter() - start
    error, jaw_agreement = chunk_error(policy, items, args.control)
    scene = read_dataset_metadata(args.dataset)[PAIRED_TRIALS_KEY][args.episode]
    if scene["init_state_index"] is not None:
        raise ValueError(f"episode {args.episode} of {args.dataset} is in an init-state scene; rung 1 replays sampled scenes")
    args.output_dir.mkdir(parents=True, exist_ok=True)
    demo_states = torch.stack([item["observation.state"].reshape(-1, len(STATE_NAMES))[-1] for item in items])
    run = rollout(policy, meta, args.task, scene["scene_seed"], args.control, args.episode_length, args.output_dir / "videos",
                  first_grasp(demo_states))
    command = [sys.executable, *sys.argv] if argv is None else [sys.executable, __file__, *argv]
    result = {"command": shlex.join(command), "train_seconds": round(train_s, 1), "frames": len(items),
              "chunk_error": round(error, 4), "jaw_agreement": round(jaw_agreement, 4), "rollout": run, "losses": losses}
    (args.output_dir / "result.json").write_text(json.dumps(result, indent=1))
    plot_training_curves({term: {"train": [(i + 1, step[term]) for i, step in enumerate(losses)], "eval": []} for term in losses[0]},
                         args.output_dir / "loss.png")
    print(json.dumps({k: v for k, v in result.items() if k != "losses"}, indent=1))


if __name__ == "__main__":
    main()

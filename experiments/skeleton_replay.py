"""The decoders' ceiling on a Cross10 task: the Franka demonstrations' canonical skeleton actions
replayed open loop, through LIBERO-Cross10's ``skeleton`` interface, on the Franka and every target.

Paired trial j starts from LIBERO init state j, the state demo j of the converted dataset was
recorded from (checked on the Franka: its first canonical state must match the episode's). A policy
that reproduced the demonstrations exactly would score what this scores; a target's shortfall is
the decoder's (reach, joint limits, IK) or the target's gripper, not the policy's. Per arm it writes
success with 95% Wilson intervals, the start pose's gap to the demo's (mm, degrees), the TCP
tracking error (mm, task frame: measured TCP after each step against the action's TCP), and how the
decoder ended on the demo's steps (% reached; not reached with a joint on its per-step velocity
bound; not reached with a joint on a position limit only; unreachable with no limit active).

    python experiments/skeleton_replay.py --dataset outputs/transfer/dataset/canonical \\
        --output-dir outputs/transfer/replay --trials 10
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

TRACK = slice(15, 18)  # task-frame TCP position (m) in the 25-D canonical state
ROTATION = slice(18, 24)  # task-frame TCP rotation (6-D) in the 25-D canonical state
STATUSES = ("reached", "velocity", "position", "unreachable")  # how a decode ended, see decode_outcome()


def episode_actions(dataset: Path, episodes: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(T, 25) canonical actions and the (25,) first state of each of episodes 0..episodes-1."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    available = LeRobotDatasetMetadata("local/replay", root=dataset).total_episodes
    if available < episodes:
        raise ValueError(f"{dataset} holds {available} episodes; {episodes} trials need as many (one demo per paired trial)")
    ds = LeRobotDataset("local/replay", root=dataset, episodes=list(range(episodes)))
    table = ds.hf_dataset.with_format("numpy", columns=["episode_index", "action", "observation.state"])[:]
    out = []
    for e in range(episodes):
        rows = table["episode_index"] == e
        out.append((np.stack(table["action"][rows]), np.asarray(table["observation.state"][rows][0])))
    return out


def decode_outcome(info: dict) -> str:
    """One of STATUSES for a step's decode: a clipped one split by the limit that held it."""
    if info["decode_status"] != "clipped":
        return info["decode_status"]
    return "velocity" if info["decode_velocity_limited"] else "position"


def replay_arm(robot: str, task_key: str, demos: list[tuple[np.ndarray, np.ndarray]], episode_length: int) -> dict:
    """Replay every demo on ``robot``; per trial: success, steps, the start pose's gap to the demo's
    (mm, degrees), TCP tracking error (mm), and the % of the demo's steps whose decode ended in each status."""
    from lerobot_skelwam.envs.cross10_tasks import select_tasks
    from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env
    from lerobot_skelwam.skeleton import rot6d_to_matrix, rotation_angle_between

    (task,) = select_tasks(task_key)
    env = LiberoCross10Env(robot, task, action_type="skeleton", cameras=False, episode_length=episode_length)
    trials = []
    try:
        for trial, (actions, first_state) in enumerate(demos):
            env.trial = trial
            obs, _ = env.reset()
            start_gap = float(np.abs(obs["skeleton_state"][TRACK] - first_state[TRACK]).max())
            start_turn = float(rotation_angle_between(*(rot6d_to_matrix(torch.as_tensor(s[ROTATION], dtype=torch.float64))
                                                        for s in (obs["skeleton_state"], first_state))))
            errors, statuses, success, steps = [], [], False, 0
            for t in range(episode_length):
                action = actions[min(t, len(actions) - 1)]  # past its end the demo holds its last command
                obs, _, success, _, info = env.step(action.astype(np.float32))
                steps = t + 1
                p_task = obs["native_state"][env.embodiment.dof : env.embodiment.dof + 3]
                if t < len(actions):
                    errors.append(float(np.linalg.norm(p_task - action[TRACK])))
                    statuses.append(decode_outcome(info))
                if success:
                    break
            trials.append({"trial": trial, "success": bool(success), "steps": steps, "demo_steps": len(actions),
                           "start_tcp_gap_mm": 1000 * start_gap, "start_rotation_gap_deg": float(np.degrees(start_turn)),
                           "tcp_error_mm_mean": 1000 * float(np.mean(errors)),
                           "tcp_error_mm_max": 1000 * float(np.max(errors)),
                           "decode_pct": {s: 100 * statuses.count(s) / len(statuses) for s in STATUSES}})
    finally:
        env.close()
    return {"robot": robot, "trials": trials}


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4))
    names = [r["label"] for r in rows]
    x = np.arange(len(rows))
    rate = np.array([r["success"] for r in rows])
    lo = rate - np.array([r["wilson95"][0] for r in rows])
    hi = np.array([r["wilson95"][1] for r in rows]) - rate
    a.bar(x, rate, yerr=[lo, hi], capsize=3)
    a.set_ylabel("success (%), 95% Wilson interval")
    a.set_ylim(0, 100)
    a.set_title("Franka demos replayed open loop")
    b.bar(x, [r["tcp_error_mm_mean"] for r in rows], label="mean")
    b.plot(x, [r["tcp_error_mm_max"] for r in rows], "k_", markersize=14, label="max")
    b.set_ylabel("TCP tracking error (mm)")
    b.set_yscale("log")
    b.legend()
    for ax in (a, b):
        ax.set_xticks(x, names, rotation=35, ha="right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="canonical LeRobotDataset converted from the task's demos")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--task", default="cross_spatial_0")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--robots", default="all", help="comma-separated registry names, or 'all' (the Franka and the ten targets)")
    parser.add_argument("--episode-length", type=int, default=280)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)

    from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, load_embodiment, target_embodiment_names
    from lerobot_skelwam.envs.cross10_report import wilson_interval

    robots = [SOURCE_EMBODIMENT, *target_embodiment_names()] if args.robots == "all" else args.robots.split(",")
    demos = episode_actions(args.dataset, args.trials)
    arms_dir = args.output_dir / "arms"  # one file per replayed arm: a rerun replays only the missing ones
    arms_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    for robot in robots:
        done = arms_dir / f"{robot}.json"
        if done.exists() and len(trials := json.loads(done.read_text())) == args.trials:
            results[robot] = trials
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn"),
                             initializer=torch.set_num_threads, initargs=(1,)) as pool:  # one core per arm
        futures = [pool.submit(replay_arm, r, args.task, demos, args.episode_length) for r in robots if r not in results]
        for future in tqdm(as_completed(futures), total=len(futures), desc="replay", unit="arm"):
            result = future.result()
            gap = max(t["start_tcp_gap_mm"] for t in result["trials"])
            if result["robot"] == SOURCE_EMBODIMENT and gap > 5.0:
                raise RuntimeError(f"the Franka's first TCP differs from the dataset's by {gap:.1f} mm: episode j was not "
                                   "recorded from paired trial j's init state, so the replay does not pair them")
            results[result["robot"]] = result["trials"]
            (arms_dir / f"{result['robot']}.json").write_text(json.dumps(result["trials"]))
    rows = []
    for robot in robots:
        trials = results[robot]
        k, n = sum(t["success"] for t in trials), len(trials)
        lo, hi = wilson_interval(k, n)
        rows.append({"robot": robot, "label": load_embodiment(robot).display_name.split(" (")[0], "successes": k,
                     "episodes": n, "success": 100 * k / n, "wilson95": [100 * lo, 100 * hi],
                     "start_tcp_gap_mm": float(np.max([t["start_tcp_gap_mm"] for t in trials])),
                     "start_rotation_gap_deg": float(np.max([t["start_rotation_gap_deg"] for t in trials])),
                     "tcp_error_mm_mean": float(np.mean([t["tcp_error_mm_mean"] for t in trials])),
                     "tcp_error_mm_max": float(np.max([t["tcp_error_mm_max"] for t in trials])),
                     "decode_pct": {s: float(np.mean([t["decode_pct"][s] for t in trials])) for s in STATUSES}, "trials": trials})
    (args.output_dir / "replay.json").write_text(json.dumps({"task": args.task, "dataset": str(args.dataset), "arms": rows}, indent=1))
    lines = ["| Arm | success (95% Wilson) | start gap, max (mm / deg) | TCP error mean / max (mm) "
             "| demo steps decoded: reached / velocity-bound / position-limited / unreachable (%) |", "|---|---|---|---|---|"]
    lines += [f"| {r['label']} | {r['success']:.0f} ({r['successes']}/{r['episodes']}, {r['wilson95'][0]:.0f}-{r['wilson95'][1]:.0f}) "
              f"| {r['start_tcp_gap_mm']:.1f} / {r['start_rotation_gap_deg']:.1f} | {r['tcp_error_mm_mean']:.1f} / {r['tcp_error_mm_max']:.1f} | "
              + " / ".join(f"{r['decode_pct'][s]:.0f}" for s in STATUSES) + " |" for r in rows]
    (args.output_dir / "replay.md").write_text("\n".join(lines) + "\n")
    figure(rows, args.output_dir / "replay.png")
    print("\n".join(lines))
    print(f"written to {args.output_dir}")


if __name__ == "__main__":
    main()

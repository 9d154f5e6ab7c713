"""The decoders' ceiling matrix: each Cross10 task's Franka demonstrations (canonical skeleton
actions) replayed open loop through LIBERO-Cross10's ``skeleton`` interface on every arm.

Each demo is replayed in the paired trial it was recorded in (the dataset's ``paired_trials``: LIBERO
init state and fixture seed; checked on the Franka: its first canonical state must match the
episode's). A policy that reproduced the demonstrations exactly would score what this scores; a
target's shortfall is its interface's (reach, joint limits, IK, velocity) or its gripper's, not
the policy's. The interface time-scales what the arm's velocity limits do not allow (at most
``--max-slowdown`` control periods per state); LIBERO's horizon counts control periods, so a slow
arm pays for it. Per (arm, task) cell: success with 95% Wilson intervals, the slow-down (control
periods per demo step), the TCP's distance from the demo's path (mm, task frame), the start pose's
gap, how each demo step's decode ended (reached; not reached with a joint on its velocity bound
after time scaling; on a position limit only; unreachable with no limit active), and the share of
steps in which the arm's body (its links or mount, not the gripper) touched the scene: a collision
the Panda's posture did not have.

    python experiments/skeleton_replay.py --datasets outputs/replay/datasets --output-dir outputs/replay \
        --tasks all --robots all --trials 10 --jobs 2

``--datasets`` holds one converted dataset per task, ``<task>/canonical`` (``skelwam-convert-libero``
of that task's demos). Each finished cell is written to ``cells/`` at once; a rerun replays only the
missing ones.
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


def episode_actions(dataset: Path, episodes: int) -> list[tuple[np.ndarray, np.ndarray, dict]]:
    """(T, 25) canonical actions, the (25,) first state and the paired trial (``init_state_index``,
    ``scene_seed``) of each of episodes 0..episodes-1; a dataset without recorded paired trials
    pairs episode j with trial j."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    from lerobot_skelwam.dataset_metadata import PAIRED_TRIALS_KEY, read_dataset_metadata

    available = LeRobotDatasetMetadata("local/replay", root=dataset).total_episodes
    if available < episodes:
        raise ValueError(f"{dataset} holds {available} episodes; {episodes} trials need as many (one demo per paired trial)")
    trials = read_dataset_metadata(dataset).get(PAIRED_TRIALS_KEY) or [{"init_state_index": j, "scene_seed": None} for j in range(available)]
    sampled = [e for e in range(episodes) if trials[e]["init_state_index"] is None]
    if sampled:
        raise ValueError(f"{dataset}: episodes {sampled} were recorded in sampled scenes, which no paired trial holds; "
                         "the ceiling replays demos made with skelwam-scripted-demos --scenes init_state")
    ds = LeRobotDataset("local/replay", root=dataset, episodes=list(range(episodes)))
    table = ds.hf_dataset.with_format("numpy", columns=["episode_index", "action", "observation.state"])[:]
    out = []
    for e in range(episodes):
        rows = table["episode_index"] == e
        out.append((np.stack(table["action"][rows]), np.asarray(table["observation.state"][rows][0]), trials[e]))
    return out


def decode_outcome(info: dict) -> str:
    """One of STATUSES for a step's decode: a clipped one split by the limit that held it."""
    if info["decode_status"] != "clipped":
        return info["decode_status"]
    return "velocity" if info["decode_velocity_limited"] else "position"


def path_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (m) of each of ``points`` (N, 3) from the polyline ``path`` (M, 3)."""
    if len(path) == 1:
        return np.linalg.norm(points - path[0], axis=1)
    a, d = path[:-1], np.diff(path, axis=0)
    s = np.clip(np.einsum("nmk,mk->nm", points[:, None] - a[None], d) / np.maximum((d * d).sum(1), 1e-18), 0.0, 1.0)
    return np.linalg.norm(points[:, None] - (a[None] + s[..., None] * d[None]), axis=2).min(axis=1)


def replay_arm(robot: str, task_key: str, demos: list[tuple[np.ndarray, np.ndarray, dict]], episode_length: int | None = None,
               max_slowdown: int | None = None) -> dict:
    """Replay every demo on ``robot`` for at most ``episode_length`` control periods (default LIBERO's
    horizon); per trial: success, env steps and control periods, the start pose's gap to the demo's
    (mm, degrees), the TCP's tracking error against each step's target and its distance from the
    demo's path (mm), and the % of the demo's steps whose decode ended in each status."""
    from lerobot_skelwam.decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN
    from lerobot_skelwam.envs.cross10_tasks import select_tasks
    from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env
    from lerobot_skelwam.skeleton import rot6d_to_matrix, rotation_angle_between

    (task,) = select_tasks(task_key)
    # the scene is built once and restored per trial (hard_reset=False: each trial's objects and fixtures
    # are still placed as with a rebuild, see the env's tests), which saves a ~3 s XML compile per trial
    env = LiberoCross10Env(robot, task, action_type="skeleton", cameras=False, episode_length=episode_length,
                           max_slowdown=max_slowdown or DEFAULT_MAX_SLOWDOWN, hard_reset=False)
    trials = []
    try:
        for actions, first_state, paired in demos:
            trial = paired["init_state_index"]
            obs, _ = env.reset(seed=paired["scene_seed"], options={"trial": trial})
            start_gap = float(np.abs(obs["skeleton_state"][TRACK] - first_state[TRACK]).max())
            start_turn = float(rotation_angle_between(*(rot6d_to_matrix(torch.as_tensor(s[ROTATION], dtype=torch.float64))
                                                        for s in (obs["skeleton_state"], first_state))))
            errors, statuses, tcp, slowdowns, bumps, success, steps, truncated, info = [], [], [], [], [], False, 0, False, {}
            while not (success or truncated):
                action = actions[min(steps, len(actions) - 1)]  # past its end the demo holds its last command
                obs, _, success, truncated, info = env.step(action.astype(np.float32))
                p_task = obs["native_state"][env.embodiment.dof : env.embodiment.dof + 3]
                if steps < len(actions):
                    errors.append(float(np.linalg.norm(p_task - action[TRACK])))
                    statuses.append(decode_outcome(info))
                    slowdowns.append(info["decode_slowdown"])
                    bumps.append(bool(env.scene_contacts(gripper=False)))
                    tcp.append(p_task)
                steps += 1
            off_path = path_distance(np.array(tcp), np.vstack([first_state[TRACK], actions[: len(tcp), TRACK]]))
            trials.append({"trial": trial, "success": bool(success), "steps": steps, "periods": info["control_periods"],
                           "demo_steps": len(actions), "start_tcp_gap_mm": 1000 * start_gap,
                           "start_rotation_gap_deg": float(np.degrees(start_turn)),
                           "tcp_error_mm_mean": 1000 * float(np.mean(errors)), "tcp_error_mm_max": 1000 * float(np.max(errors)),
                           "off_path_mm_max": 1000 * float(off_path.max()), "slowdown_mean": float(np.mean(slowdowns)),
                           "slowdown_max": int(np.max(slowdowns)), "body_contact_pct": 100 * float(np.mean(bumps)),
                           "decode_pct": {s: 100 * statuses.count(s) / len(statuses) for s in STATUSES}})
    finally:
        env.close()
    return {"robot": robot, "task": task_key, "trials": trials}


def cell_row(robot: str, task: str, trials: list[dict]) -> dict:
    """Summary of one (arm, task) cell."""
    from lerobot_skelwam.envs.cross10_report import wilson_interval

    k, n = sum(t["success"] for t in trials), len(trials)
    lo, hi = wilson_interval(k, n)
    mean = lambda key: float(np.mean([t[key] for t in trials]))  # noqa: E731
    largest = lambda key: float(np.max([t[key] for t in trials]))  # noqa: E731
    return {"robot": robot, "task": task, "successes": k, "episodes": n, "success": 100 * k / n, "wilson95": [100 * lo, 100 * hi],
            "start_tcp_gap_mm": largest("start_tcp_gap_mm"), "start_rotation_gap_deg": largest("start_rotation_gap_deg"),
            "tcp_error_mm_mean": mean("tcp_error_mm_mean"), "off_path_mm_max": largest("off_path_mm_max"),
            "slowdown_mean": mean("slowdown_mean"), "slowdown_max": int(largest("slowdown_max")),
            "decode_pct": {s: float(np.mean([t["decode_pct"][s] for t in trials])) for s in STATUSES},
            # cells replayed before the body-contact count was kept have none
            "body_contact_pct": mean("body_contact_pct") if all("body_contact_pct" in t for t in trials) else None}


def heatmap(rows: list[dict], robots: list[str], tasks: list[str], labels: dict[str, str], path: Path) -> None:
    """Success (%) per (arm, task) cell, with the mean slow-down written under it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lerobot_skelwam.envs.cross10_report import NOT_EVALUATED, draw_success_matrix

    cells = {(r["robot"], r["task"]): r for r in rows}
    grid = np.full((len(robots), len(tasks)), np.nan)
    for i, robot in enumerate(robots):
        for j, task in enumerate(tasks):
            if (robot, task) in cells:
                grid[i, j] = cells[robot, task]["success"]
    fig, ax = plt.subplots(figsize=(1.1 * len(tasks) + 3, 0.55 * len(robots) + 1.8))
    texts = [[f"{cells[r, t]['successes']}/{cells[r, t]['episodes']}\n x{cells[r, t]['slowdown_mean']:.2f}"
              if (r, t) in cells else None for t in tasks] for r in robots]
    image = draw_success_matrix(ax, grid, [labels[r] for r in robots], [t.removeprefix("cross_") for t in tasks], texts, "RdYlGn")
    ax.set_title(f"Franka demos replayed open loop: success (k/n) and mean slow-down per cell (grey: {NOT_EVALUATED})")
    fig.colorbar(image, ax=ax, label="success (%)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def report(rows: list[dict], robots: list[str], tasks: list[str], labels: dict[str, str]) -> list[str]:
    """Markdown: the success matrix (k/n and 95% Wilson interval), then each cell's slow-down, path
    distance and decode outcomes."""
    from lerobot_skelwam.envs.cross10_report import wilson_interval

    cells = {(r["robot"], r["task"]): r for r in rows}
    lines = ["| Arm | " + " | ".join(t.removeprefix("cross_") for t in tasks) + " | all |", "|---|" + "---|" * (len(tasks) + 1)]
    for robot in robots:
        done = [cells[robot, t] for t in tasks if (robot, t) in cells]
        k, n = sum(r["successes"] for r in done), sum(r["episodes"] for r in done)
        lo, hi = wilson_interval(k, n)
        lines.append(f"| {labels[robot]} | " + " | ".join(
            f"{cells[robot, t]['successes']}/{cells[robot, t]['episodes']}" if (robot, t) in cells else "-" for t in tasks)
            + (f" | {100 * k / n:.0f}% ({100 * lo:.0f}-{100 * hi:.0f}) |" if n else " | - |"))
    lines += ["", "| Arm | task | success (95% Wilson) | slow-down mean / max | TCP off the demo path, max (mm) | start gap (mm / deg) "
              "| demo steps decoded: reached / velocity-bound / position-limited / unreachable (%) | arm body touching the scene (% of steps) |",
              "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {labels[r['robot']]} | {r['task']} | {r['success']:.0f} ({r['wilson95'][0]:.0f}-{r['wilson95'][1]:.0f}) "
              f"| {r['slowdown_mean']:.2f} / {r['slowdown_max']} | {r['off_path_mm_max']:.1f} "
              f"| {r['start_tcp_gap_mm']:.1f} / {r['start_rotation_gap_deg']:.1f} | "
              + " / ".join(f"{r['decode_pct'][s]:.0f}" for s in STATUSES)
              + (" | - |" if r["body_contact_pct"] is None else f" | {r['body_contact_pct']:.0f} |")
              for robot in robots for t in tasks if (r := cells.get((robot, t)))]
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--datasets", type=Path, required=True, help="folder of converted datasets, <task>/canonical")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--tasks", default="all", help="select_tasks syntax; tasks without a dataset are reported and skipped")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--robots", default="all", help="comma-separated registry names, or 'all' (the Franka and the ten targets)")
    parser.add_argument("--max-slowdown", type=int, default=None, help="the interface's time-scaling cap (default the env's)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--report-only", action="store_true", help="write the report of the finished cells, replay nothing")
    args = parser.parse_args(argv)

    from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, load_embodiment, target_embodiment_names
    from lerobot_skelwam.envs.cross10_tasks import select_tasks

    robots = [SOURCE_EMBODIMENT, *target_embodiment_names()] if args.robots == "all" else args.robots.split(",")
    tasks = [t.key for t in select_tasks(args.tasks)]
    missing = [t for t in tasks if not (args.datasets / t / "canonical").is_dir()]
    if missing:
        print(f"no dataset for {missing} in {args.datasets}: skipped")
    tasks = [t for t in tasks if t not in missing]
    cells_dir = args.output_dir / "cells"  # one file per finished (arm, task) cell: a rerun replays only the missing ones
    cells_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    for robot, task in ((r, t) for t in tasks for r in robots):
        done = cells_dir / f"{robot}-{task}.json"
        if done.exists() and len(trials := json.loads(done.read_text())) == args.trials:
            results[robot, task] = trials
    todo = [] if args.report_only else [(r, t) for t in tasks for r in robots if (r, t) not in results]
    demos = {t: episode_actions(args.datasets / t / "canonical", args.trials) for t in {t for _, t in todo}}
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn"),
                             initializer=torch.set_num_threads, initargs=(1,)) as pool:  # one core per cell
        futures = [pool.submit(replay_arm, r, t, demos[t], None, args.max_slowdown) for r, t in todo]
        for future in tqdm(as_completed(futures), total=len(futures), desc="replay", unit="cell"):
            result = future.result()
            gap = max(t["start_tcp_gap_mm"] for t in result["trials"])
            if result["robot"] == SOURCE_EMBODIMENT and gap > 5.0:
                raise RuntimeError(f"the Franka's first TCP differs from the dataset's by {gap:.1f} mm on {result['task']}: episode j "
                                   "was not recorded from paired trial j's init state, so the replay does not pair them")
            results[result["robot"], result["task"]] = result["trials"]
            (cells_dir / f"{result['robot']}-{result['task']}.json").write_text(json.dumps(result["trials"]))
    labels = {r: load_embodiment(r).display_name.split(" (")[0] for r in robots}
    rows = [cell_row(r, t, results[r, t]) for t in tasks for r in robots if (r, t) in results]
    (args.output_dir / "replay.json").write_text(json.dumps({"tasks": tasks, "robots": robots, "cells": rows}, indent=1))
    lines = report(rows, robots, tasks, labels)
    (args.output_dir / "replay.md").write_text("\n".join(lines) + "\n")
    heatmap(rows, robots, tasks, labels, args.output_dir / "replay.png")
    print("\n".join(lines))
    print(f"written to {args.output_dir}")


if __name__ == "__main__":
    main()

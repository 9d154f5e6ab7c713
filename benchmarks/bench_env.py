"""LIBERO-Cross10 env speed per robot and the projected cost of the 1,000-episode protocol.

    python benchmarks/bench_env.py [--steps 20] [--robots ur5e,feagine_a03]

Per robot (in cross_spatial_0, native hold actions): reset time (a second reset; the first also
builds the models), control-step time with the two 224x224 cameras, control-step time without
cameras, and physics-only time (MuJoCo steps of one control period). From the camera step time
and LIBERO's episode lengths it projects episodes per hour per core (every episode running to its
length, the worst case) and the wall time of the 1,000-episode protocol on one core.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from lerobot_skelwam.embodiments import target_embodiment_names
from lerobot_skelwam.envs.cross10_tasks import TRIALS_PER_TASK, all_tasks, select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env


def _step_time(env: LiberoCross10Env, steps: int) -> float:
    hold = np.concatenate([env.measured_configuration().numpy(), [1.0]])
    t = time.perf_counter()
    for _ in range(steps):
        env.step(hold)
    return (time.perf_counter() - t) / steps


def bench_robot(robot: str, steps: int) -> dict:
    task = select_tasks("cross_spatial_0")[0]
    with_cams = LiberoCross10Env(robot, task, action_type="native", observation_height=224, observation_width=224)
    with_cams.reset()
    t = time.perf_counter()
    with_cams.reset()
    reset_s = time.perf_counter() - t
    cam_step = _step_time(with_cams, steps)
    sim = with_cams.sim
    substeps = int(round(1.0 / (with_cams.control_freq * sim.model.opt.timestep)))
    t = time.perf_counter()
    for _ in range(steps):
        for _ in range(substeps):
            sim.step()
    physics = (time.perf_counter() - t) / steps
    with_cams.close()
    no_cams = LiberoCross10Env(robot, task, action_type="native", cameras=False)
    no_cams.reset()
    plain_step = _step_time(no_cams, steps)
    no_cams.close()
    return {"reset_s": reset_s, "step_cameras_s": cam_step, "step_no_cameras_s": plain_step, "physics_s": physics}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--robots", default=",".join(target_embodiment_names()))
    args = parser.parse_args()
    lengths = [t.episode_length for t in all_tasks()]
    mean_length = statistics.mean(lengths)
    print(f"{'robot':14s} {'reset s':>8s} {'step+cams ms':>13s} {'step ms':>8s} {'physics ms':>11s} {'ep/h/core':>10s}")
    episode_hours = []
    for robot in [r.strip() for r in args.robots.split(",") if r.strip()]:
        r = bench_robot(robot, args.steps)
        episode_s = r["reset_s"] + mean_length * r["step_cameras_s"]
        episode_hours.append(episode_s / 3600)
        print(f"{robot:14s} {r['reset_s']:8.2f} {1e3 * r['step_cameras_s']:13.1f} {1e3 * r['step_no_cameras_s']:8.1f} "
              f"{1e3 * r['physics_s']:11.1f} {3600 / episode_s:10.1f}   cameras/physics = {r['step_cameras_s'] / r['physics_s']:.1f}x")
    protocol = len(all_tasks()) * TRIALS_PER_TASK * 10  # ten targets
    hours = statistics.mean(episode_hours) * protocol
    print(f"mean episode length {mean_length:.0f} steps; projected {protocol:,}-episode protocol: {hours:.1f} h on one core "
          "(policy time excluded)")


if __name__ == "__main__":
    main()

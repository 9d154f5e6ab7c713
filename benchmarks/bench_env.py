"""LIBERO-Cross10 env speed per robot, the render profiles side by side, and the projected cost of
the 1,000-episode protocol.

    python benchmarks/bench_env.py [--steps 20] [--robots ur5e,feagine_a03] [--size 64] [--gl-compare]

First, in one process: the Franka in cross_spatial_0 with two canonical cameras (``--size`` px,
native hold actions) rendered with the ``libero`` profile (exactly as LIBERO renders: today's
settings before the ``fast`` profile) and with ``fast`` (the default): step and reset time and the
ratio (goal: the fast step >= 4x faster). Then per robot, in the default profile: reset time (a
second hard reset; the first also builds the scene), control-step time with the two cameras, without
cameras, and physics alone (MuJoCo steps of one control period); from the camera step time and
LIBERO's episode lengths, episodes per hour per core and the protocol's wall time on one core.
``--gl-compare`` reruns the profile figures under MUJOCO_GL=egl and osmesa when a GPU is present.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from lerobot_skelwam.embodiments import target_embodiment_names
from lerobot_skelwam.envs.cross10_tasks import TRIALS_PER_TASK, all_tasks, select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

TASK = "cross_spatial_0"


def _step_time(env: LiberoCross10Env, steps: int) -> float:
    hold = np.concatenate([env.measured_configuration().numpy(), [1.0]])
    env.step(hold)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(hold)
    return (time.perf_counter() - t) / steps


def _reset_time(env: LiberoCross10Env) -> float:
    env.reset()
    t = time.perf_counter()
    env.reset()
    return time.perf_counter() - t


def bench_profiles(steps: int, size: int) -> dict[str, float]:
    """ms per step and per hard reset of the Franka with two canonical cameras, per render profile."""
    figures = {}
    for profile in ("libero", "fast"):
        env = LiberoCross10Env("panda", select_tasks(TASK)[0], action_type="native", observation_height=size,
                               observation_width=size, render_profile=profile)
        figures[f"{profile} reset ms"] = 1e3 * _reset_time(env)
        figures[f"{profile} step ms ({size}-px canonical pair)"] = 1e3 * _step_time(env, steps)
        env.close()
    return figures


def bench_robot(robot: str, steps: int, size: int) -> dict:
    task = select_tasks(TASK)[0]
    with_cams = LiberoCross10Env(robot, task, action_type="native", observation_height=size, observation_width=size)
    reset_s = _reset_time(with_cams)
    cam_step = _step_time(with_cams, steps)
    sim = with_cams.sim
    substeps = int(round(1.0 / (with_cams.control_freq * sim.model.opt.timestep)))
    t = time.perf_counter()
    for _ in range(steps):
        for _ in range(substeps):
            sim.step()
    physics = (time.perf_counter() - t) / steps
    with_cams.close()
    no_cams = LiberoCross10Env(robot, task, action_type="native", cameras=False, hard_reset=False)
    no_cams.reset()
    plain_step = _step_time(no_cams, steps)
    no_cams.close()
    return {"reset_s": reset_s, "step_cameras_s": cam_step, "step_no_cameras_s": plain_step, "physics_s": physics}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--robots", default=",".join(target_embodiment_names()))
    parser.add_argument("--size", type=int, default=64, help="camera image side, pixels")
    parser.add_argument("--gl-compare", action="store_true", help="EGL against OSMesa for the profile figures (GPU only)")
    parser.add_argument("--json", action="store_true", help="print only the profile figures, as JSON (used by --gl-compare)")
    args = parser.parse_args()
    if args.json:
        print(json.dumps(bench_profiles(args.steps, args.size)))
        return
    figures = bench_profiles(args.steps, args.size)
    print(f"Franka in {TASK}, two {args.size}-px canonical cameras, render profiles in one process:")
    for name, value in figures.items():
        print(f"  {name:36s} {value:8.1f}")
    libero, fast = (figures[f"{p} step ms ({args.size}-px canonical pair)"] for p in ("libero", "fast"))
    print(f"  step: libero / fast = {libero / fast:.1f}x (goal >= 4x); reset: {figures['libero reset ms'] / figures['fast reset ms']:.1f}x")
    if args.gl_compare:
        from gl_backends import print_backend_comparison

        print_backend_comparison(__file__, ["--steps", str(args.steps), "--size", str(args.size)])
    lengths = [t.episode_length for t in all_tasks()]
    mean_length = statistics.mean(lengths)
    print(f"\nper robot, default profile, {args.size}-px cameras")
    print(f"{'robot':14s} {'reset s':>8s} {'step+cams ms':>13s} {'step ms':>8s} {'physics ms':>11s} {'ep/h/core':>10s}")
    episode_hours = []
    for robot in [r.strip() for r in args.robots.split(",") if r.strip()]:
        r = bench_robot(robot, args.steps, args.size)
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

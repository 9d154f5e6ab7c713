"""Scale-out figures: what one LIBERO-Cross10 eval worker costs, in time and memory, and the 1,000-episode
protocol's projected wall time on one 16-core machine and on one 8-GPU node.

    python benchmarks/bench_scale.py [--policy-path CKPT] [--robot panda] [--task cross_spatial_0] \\
        [--episodes 4] [--episode-length 0] [--device cpu] [--memory-only] [--worker-peaks ROBOT:TASK ...]

1. Where a worker's memory goes: the resident set after each stage of building one env, in a fresh
   process (imports, the embodiments, the start IK, LIBERO's env, its resets, a step), and how much of
   it is private and how much shared libraries' file pages (mapped once for all workers of a machine),
   and the peak so far. ``--worker-peaks`` gives instead, cell by cell, the peak of a fresh worker that
   keeps its policy once it has evaluated two units of one trial.
2. A unit's cost on one core, two ways: a ``lerobot-eval`` process a unit (the threaded runner), and
   one worker that keeps its policy (``cross10_ray.UnitEvaluator``, what a Ray worker runs). From a
   1-episode and an ``--episodes`` unit the per-unit overhead (process start-up and policy load, or
   only the env's build with a kept policy) and the per-episode time separate; each way's peak
   resident set.
3. The projection: the paper's protocol per method is 10 targets x 10 tasks x 10 trials (100 units of
   10 episodes). On W workers (one a core, or ``--workers-per-gpu`` a GPU) it takes
   ceil(100 / W) x (overhead + 10 x episode), plus a kept-policy worker's first policy load. Episodes
   end at success or at LIBERO's horizon, so the per-episode time depends on the policy's success rate.

Without ``--policy-path`` the policy is a tiny random ACT (the env's cost alone, nearly); with a
checkpoint it is that policy, evaluated as the protocol evaluates it (SkelWAM: ``--env.action_type=skeleton``).
GPU figures are labelled as such and come only from ``--device cuda``. Every figure is of a worker with the
environment that ``skelwam-cross10 run`` gives its workers (``jobs.WORKER_ENV``: glibc's allocator settings, numba
off), unless ``--no-worker-env``; a setting of it in this process's environment is kept (``NUMBA_DISABLE_JIT=0``
measures a worker with numba on).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TRIVIAL_POLICY = ["--policy.type=act", "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
                  "--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
                  "--policy.n_decoder_layers=1", "--policy.use_vae=false", "--policy.chunk_size=8", "--policy.n_action_steps=8"]
PROTOCOL_UNITS, PROTOCOL_TRIALS = 100, 10  # the paper's 1,000 episodes per method: 10 targets x 10 tasks, 10 trials a cell


def _resident_mb() -> tuple[float, float, float, float]:
    """This process's resident set (MB): all of it, its private (anonymous) pages, its file pages
    (shared libraries' code and data, which every worker on a machine maps from the same files), and
    its peak so far (the high-water mark)."""
    with open("/proc/self/status") as f:
        kb = {k: int(v.split()[0]) for k, v in (line.split(":", 1) for line in f) if k in ("VmRSS", "RssAnon", "RssFile", "VmHWM")}
    return kb["VmRSS"] / 1024, kb["RssAnon"] / 1024, kb["RssFile"] / 1024, kb["VmHWM"] / 1024


_LOAD_ALONE = """
import ctypes, sys
def resident():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024
before, pending = resident(), sys.argv[1:]
while pending:  # a library whose dependencies are not loaded yet is tried again after the others
    failed = []
    for path in pending:
        try:
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
        except OSError:
            failed.append(path)
    if len(failed) == len(pending):
        raise SystemExit(f"cannot load {failed}")
    pending = failed
print(resident() - before)
"""


def cuda_libraries_mb() -> tuple[int, float]:
    """How many NVIDIA libraries ``import torch`` maps (PyPI's Linux wheel carries CUDA; a CPU build of torch
    has none) and what loading them alone costs in resident MB (their code pages touched and what their
    initialisers allocate), each in a fresh process. Nothing of theirs runs on a CPU worker."""
    listing = "import torch; print('\\n'.join(sorted({l.split()[-1] for l in open('/proc/self/maps') if '/nvidia/' in l})))"
    paths = subprocess.run([sys.executable, "-c", listing], capture_output=True, text=True, check=True).stdout.split()
    if not paths:
        return 0, 0.0
    cost = subprocess.run([sys.executable, "-c", _LOAD_ALONE, *paths], capture_output=True, text=True, check=True)
    return len(paths), float(cost.stdout)


def memory_stages(robot: str, task: str, action_type: str, size: int) -> list[tuple[str, tuple[float, float, float, float]]]:
    """``_resident_mb()`` after each stage of building and running one env in this process."""
    stages = [("python", _resident_mb())]
    import torch  # noqa: F401

    stages.append(("import torch", _resident_mb()))
    import lerobot.scripts.lerobot_eval  # noqa: F401

    import lerobot_skelwam

    lerobot_skelwam.register()
    stages.append(("import lerobot-eval and lerobot_skelwam", _resident_mb()))
    from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, load_embodiment
    from lerobot_skelwam.envs.cross10_tasks import select_tasks
    from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env
    from lerobot_skelwam.envs.libero_robots import initial_configuration

    load_embodiment(SOURCE_EMBODIMENT)
    load_embodiment(robot)
    stages.append((f"embodiments ({SOURCE_EMBODIMENT}, {robot})", _resident_mb()))
    if robot != SOURCE_EMBODIMENT:
        initial_configuration(robot)
        stages.append(("start configuration (IK)", _resident_mb()))
    env = LiberoCross10Env(robot, select_tasks(task)[0], action_type=action_type, observation_height=size, observation_width=size)
    env._ensure_env()
    stages.append(("LIBERO env built", _resident_mb()))
    env.reset(seed=1000)
    stages.append(("first reset (scene, fixtures, views)", _resident_mb()))
    env.reset(seed=1001)
    stages.append(("second reset", _resident_mb()))
    env.reset(seed=1002)
    import mujoco

    cache_mb = mujoco.mj_getCacheSize(mujoco.mj_getCache()) / 1e6
    stages.append((f"third reset (MuJoCo's asset cache {cache_mb:.0f} MB)", _resident_mb()))
    env.step(env.action_space.sample() * 0)
    stages.append(("a step", _resident_mb()))
    env.close()
    return stages


def _overhead_and_episode(one: float, many: float, episodes: int) -> tuple[float, float]:
    """Per-unit overhead and per-episode seconds from a 1-episode and an ``episodes``-episode unit."""
    episode = (many - one) / max(1, episodes - 1)
    return one - episode, episode


def unit_cost(eval_args: list[str], robot: str, task: str, episodes: int, out: Path) -> dict:
    """Seconds per unit and per episode, two ways: a ``lerobot-eval`` process a unit (the threaded runner)
    and one worker that keeps its policy (``UnitEvaluator``, what a Ray worker runs); the peak resident set
    of each (the processes', and this process's after the worker's units)."""
    from lerobot_skelwam.envs.cross10_protocol import EvalUnit, run_protocol, unit_eval_args
    from lerobot_skelwam.envs.cross10_ray import UnitEvaluator
    from lerobot_skelwam.envs.cross10_tasks import select_tasks

    walls = {}
    for n in (1, episodes):
        start = time.perf_counter()
        run_protocol(f"bench{n}", out / f"n{n}", [robot], task, n, eval_args)
        walls[n] = time.perf_counter() - start
    process = _overhead_and_episode(walls[1], walls[episodes], episodes)
    figures = {"process: overhead s": process[0], "process: episode s": process[1],
               "process: peak RSS MB": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}  # KiB on Linux
    worker, kept = UnitEvaluator(), {}
    for name, first, n in (("build", 0, 1), ("one", 1, 1), ("many", 2, episodes)):
        unit = EvalUnit(robot, select_tasks(task)[0], first, n, split=True)
        start = time.perf_counter()
        worker.evaluate(unit_eval_args(eval_args, unit, out / "kept" / unit.name))
        kept[name] = time.perf_counter() - start
    overhead, episode = _overhead_and_episode(kept["one"], kept["many"], episodes)
    figures.update({"kept policy: first unit s": kept["build"], "kept policy: overhead s": overhead,
                    "kept policy: episode s": episode,
                    "kept policy: peak RSS MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
    return figures


def worker_peak(eval_args: list[str], robot: str, task: str) -> float:
    """The peak resident set (MB) of this process once a worker that keeps its policy (``UnitEvaluator``)
    has evaluated two units of one trial each, from a fresh process: its imports, the policy, and both
    units' scenes (LIBERO builds a scene at the env's first reset, after the first unit has built the
    policy, so each is built while the policy is held)."""
    from lerobot_skelwam.envs.cross10_protocol import EvalUnit, unit_eval_args
    from lerobot_skelwam.envs.cross10_ray import UnitEvaluator
    from lerobot_skelwam.envs.cross10_tasks import select_tasks

    worker = UnitEvaluator()
    with tempfile.TemporaryDirectory() as tmp:
        for first in (0, 1):
            unit = EvalUnit(robot, select_tasks(task)[0], first, 1, split=True)
            worker.evaluate(unit_eval_args(eval_args, unit, Path(tmp) / unit.name))
    return _resident_mb()[3]


def projection(episode_s: float, overhead_s: float, first_unit_s: float, workers: int) -> float:
    """Minutes for the 1,000-episode protocol on ``workers`` workers, every unit a cell of 10 trials: the
    rounds of units, each ``overhead + 10 x episode``, plus one first unit's extra start-up a worker."""
    rounds = math.ceil(PROTOCOL_UNITS / workers)
    return (rounds * (overhead_s + PROTOCOL_TRIALS * episode_s) + first_unit_s) / 60


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy-path", help="a checkpoint (default: a tiny random ACT through the eef interface)")
    p.add_argument("--robot", default="panda")
    p.add_argument("--task", default="cross_spatial_0")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--episode-length", type=int, default=0, help="0: LIBERO's horizon for the task")
    p.add_argument("--size", type=int, default=64, help="view side (px)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers-per-gpu", type=int, default=4, help="for the 8-GPU projection (cuda only)")
    p.add_argument("--memory-only", action="store_true")
    p.add_argument("--worker-peaks", nargs="+", metavar="ROBOT:TASK",
                   help="only: the peak of a fresh worker evaluating two trials of each cell, one a unit (each cell in a process of its own)")
    p.add_argument("--peak-of", metavar="ROBOT:TASK", help=argparse.SUPPRESS)  # one cell of --worker-peaks
    p.add_argument("--no-worker-env", action="store_true",
                   help="measure without the environment the protocol's runners give a worker (jobs.WORKER_ENV)")
    args = p.parse_args()
    from lerobot_skelwam.jobs import worker_env

    missing = worker_env()
    if missing and not args.no_worker_env:  # a worker as the runners start one: glibc and numba read these at start-up
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **missing})

    config = json.loads((Path(args.policy_path) / "config.json").read_text()) if args.policy_path else {"type": "act"}
    action_type = "skeleton" if config["type"] == "skelwam" else "eef"
    if args.memory_only:
        print(f"memory of one eval worker, stage by stage ({args.robot}, {args.task}, {action_type}, {args.size} px):")
        print(f"  {'stage':45s} {'resident MB':>18s} {'private':>8s} {'file pages':>10s} {'peak so far':>11s}")
        count, cuda_mb = cuda_libraries_mb()
        before = 0.0
        for stage, (mb, private, files, peak) in memory_stages(args.robot, args.task, action_type, args.size):
            print(f"  {stage:45s} {mb:7.0f} MB (+{mb - before:4.0f}) {private:8.0f} {files:10.0f} {peak:11.0f}", flush=True)
            before = mb
        if count:
            print(f"  torch's {count} CUDA libraries, loaded alone in a fresh process: {cuda_mb:.0f} MB (a CPU build of torch has none)")
        return
    policy = [f"--policy.path={args.policy_path}"] if args.policy_path else TRIVIAL_POLICY
    eval_args = [*policy, f"--policy.device={args.device}", f"--env.action_type={action_type}",
                 f"--env.observation_height={args.size}", f"--env.observation_width={args.size}"]
    if args.episode_length:
        eval_args.append(f"--env.episode_length={args.episode_length}")
    if config["type"] == "diffusion":  # the baseline reads LIBERO's native views and state
        eval_args.append("--env.observation_mode=native")
    if args.peak_of:
        print(f"peak MB: {worker_peak(eval_args, *args.peak_of.split(':'))}")
        return
    if args.worker_peaks:
        others = [a for a in sys.argv[1:] if not a.startswith("--worker-peaks") and a not in args.worker_peaks]
        print(f"peak of a fresh worker that keeps its policy, two units of one trial ({config['type']}, {args.size} px):")
        for cell in args.worker_peaks:
            run = subprocess.run([sys.executable, __file__, *others, "--peak-of", cell], capture_output=True, text=True)
            if run.returncode:
                raise SystemExit(f"{cell} failed:\n{run.stderr[-3000:]}")
            print(f"  {cell:32s} {float(run.stdout.rsplit('peak MB:', 1)[1]):7.0f} MB", flush=True)
        return
    subprocess.run([sys.executable, __file__, "--memory-only", *sys.argv[1:]], check=True)  # a process of its own
    with tempfile.TemporaryDirectory() as tmp:
        cost = unit_cost(eval_args, args.robot, args.task, args.episodes, Path(tmp))
    label = "GPU" if args.device.startswith("cuda") else "CPU core"
    print(f"\na unit of {args.robot}/{args.task} ({config['type']}, {args.device}):")
    for key, value in cost.items():
        print(f"  {key:28s} {value:9.1f}")
    print(f"  episodes per hour per {label}: {3600 / cost['kept policy: episode s']:.0f} (a worker that keeps its policy)")
    cuda = args.device.startswith("cuda")
    workers = args.workers_per_gpu * 8 if cuda else 16
    where = f"one 8-GPU node, {args.workers_per_gpu} workers a GPU" if cuda else "one 16-core machine, a worker a core"
    print(f"\nthe 1,000-episode protocol (100 cells x 10 trials) on {where} ({workers} workers, "
          f"ceil(100 / {workers}) = {math.ceil(PROTOCOL_UNITS / workers)} rounds):")
    ways = (("a lerobot-eval process a cell", "process: overhead s", "process: episode s", 0.0),
            ("workers that keep their policy (Ray)", "kept policy: overhead s", "kept policy: episode s",
             cost["kept policy: first unit s"] - cost["kept policy: overhead s"] - cost["kept policy: episode s"]))
    for how, overhead, episode, first in ways:
        minutes = projection(cost[episode], cost[overhead], first, workers)
        print(f"  {how}: ceil(100 / {workers}) x ({cost[overhead]:.1f} + 10 x {cost[episode]:.1f}) s + {first:.1f} s "
              f"= {minutes:.1f} min")


if __name__ == "__main__":
    main()

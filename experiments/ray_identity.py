"""Do Ray workers that keep their policy run the same episodes as ``lerobot-eval`` processes, sampler
noise included? (``docs/scale.md``)

    python experiments/ray_identity.py [--output-dir outputs/ray_identity] [--workers 1]

A randomly initialised diffusion policy (LeRobot's DDPM sampler draws its noise from torch's generator)
through the EEF interface on two cells (UR5e and Kinova Gen3, ``cross_goal_8``, 2 trials, 6 steps),
once with the threaded runner (a ``lerobot-eval`` process a cell) and once on a local Ray instance
(``--workers 1``: one worker serves both cells). Prints each episode's ``actions_sha256`` from the env's
episode logs, both ways, and whether they are the same.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from lerobot_skelwam.envs import cross10_protocol
from lerobot_skelwam.envs.cross10_ray import RayOptions
from lerobot_skelwam.pipeline import DIFFUSION_ARGS

ROBOTS, TASK, TRIALS = ["ur5e", "kinova_gen3"], "cross_goal_8", 2
EVAL_ARGS = [*DIFFUSION_ARGS, "--policy.device=cpu", "--env.action_type=eef", "--env.episode_length=6",
             "--env.observation_height=64", "--env.observation_width=64", "--env.observation_mode=native"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--output-dir", type=Path, default=Path("outputs/ray_identity"))
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args()
    import ray

    shutil.rmtree(args.output_dir, ignore_errors=True)
    cross10_protocol.run_protocol("d", args.output_dir / "threads", ROBOTS, TASK, TRIALS, EVAL_ARGS, jobs=2)
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20)
    try:
        cross10_protocol.run_protocol("d", args.output_dir / "ray", ROBOTS, TASK, TRIALS, EVAL_ARGS, ray=RayOptions(workers=args.workers))
    finally:
        ray.shutdown()
    for robot in ROBOTS:
        digests = [[json.loads(line)["actions_sha256"] for line in
                    (args.output_dir / way / "runs" / "d" / f"{robot}-{TASK}" / cross10_protocol.EPISODE_LOG).read_text().splitlines()]
                   for way in ("threads", "ray")]
        print(f"{robot}: lerobot-eval {digests[0]}, Ray {digests[1]}: {'the same' if digests[0] == digests[1] else 'DIFFERENT'}")


if __name__ == "__main__":
    main()

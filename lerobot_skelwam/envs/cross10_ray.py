"""The LIBERO-Cross10 protocol on a Ray cluster: ``skelwam-cross10 run --ray [ADDRESS]``.

Each unit (``EvalUnit``: a cell or a range of its trials) is a Ray actor task. An actor
(``UnitEvaluator``) is one worker with its resources (``cpus_per_unit``, ``gpus_per_unit``: Ray pins
the GPUs, so ``--policy.device=cuda`` is the worker's own); it builds the policy and its processors
once and serves unit after unit, each as ``lerobot-eval``'s ``eval_main`` would: seeded, its envs made,
``eval_policy_all`` from the unit's seed, ``eval_info.json`` and the env's episode log in the unit's
folder. The torch generator's state left by building the policy is kept per seed and restored for
every later unit of that seed, so a whole-cell unit draws the same sampler noise as in a fresh
``lerobot-eval`` and its records are the threaded runner's. (A unit of a split cell, seeded
``base + first``, gets that state only when the worker built its policy for that seed: a policy whose
inference draws from torch's generator then samples other, equally distributed noise.)

The driver writes each finished unit's records to ``units/<method>/<unit>.jsonl`` (a temporary file,
then renamed) and appends them to ``results.jsonl`` under its lock, so resuming and never counting
twice work as with threads. A unit whose task fails (its worker died, or an error) is tried again up
to ``retries`` times, then the error is raised.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from ..jobs import worker_env

UNITS_DIR = "units"  # one records file per finished unit, under units/<method>/


@dataclass(frozen=True)
class RayOptions:
    """Where and how the units run: ``address`` of a running cluster (None: start a local one, or use
    the one this process is connected to), each worker's CPUs and GPUs, the number of workers (0: as
    many as the cluster's free resources allow, at most one a unit) and the retries of a failed unit."""

    address: str | None = None
    cpus_per_unit: float = 1.0
    gpus_per_unit: float = 0.0
    workers: int = 0
    retries: int = 2


@contextmanager
def _argv(args: list[str]):
    """``sys.argv`` as ``lerobot-eval args`` (LeRobot's config parser reads ``--policy.path`` from it)."""
    saved = sys.argv
    sys.argv = ["lerobot-eval", *args]
    try:
        yield
    finally:
        sys.argv = saved


def parse_eval_config(args: list[str]):
    """``lerobot-eval``'s ``EvalPipelineConfig`` from its command-line arguments, in this process."""
    from lerobot.configs import parser
    from lerobot.configs.eval import EvalPipelineConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # as lerobot-eval does: this package's env and policy types among them

    def parsed(cfg):
        return cfg

    parsed.__annotations__ = {"cfg": EvalPipelineConfig}  # the parser reads the config class from it (no string)
    with _argv(args):
        return parser.wrap()(parsed)()


class UnitEvaluator:
    """``lerobot-eval`` for many units of one policy in one process: the policy and its processors are
    built at the first unit and kept; ``evaluate`` runs one unit's ``lerobot-eval`` arguments."""

    def __init__(self, videos: bool = False):
        self.videos = videos
        self.policy = self.policy_cfg = self.preprocessor = self.postprocessor = None
        self._rng_after_build: dict[int, dict] = {}  # seed -> torch generator state once the policy was built

    def _build(self, cfg) -> None:
        from lerobot.policies import make_policy, make_pre_post_processors
        from lerobot.utils.random_utils import serialize_torch_rng_state

        self.policy = make_policy(cfg=cfg.policy, env_cfg=cfg.env, rename_map=cfg.rename_map)
        self.policy.eval()
        self.policy_cfg = cfg.policy
        overrides = {"device_processor": {"device": str(self.policy.config.device)},
                     "rename_observations_processor": {"rename_map": cfg.rename_map}}
        self.preprocessor, self.postprocessor = make_pre_post_processors(
            policy_cfg=cfg.policy, pretrained_path=cfg.policy.pretrained_path, preprocessor_overrides=overrides)
        self._rng_after_build[cfg.seed] = serialize_torch_rng_state()

    def evaluate(self, args: list[str]) -> dict:
        """One unit, as ``eval_main(args)``: ``{"info": eval_info, "episodes": the env's episode log}``
        (the driver writes both into the unit's folder, so workers need no shared file system)."""
        import torch
        from lerobot.envs.factory import make_env, make_env_pre_post_processors
        from lerobot.envs.utils import close_envs
        from lerobot.scripts.lerobot_eval import eval_policy_all
        from lerobot.utils.device_utils import get_safe_torch_device
        from lerobot.utils.random_utils import deserialize_torch_rng_state, set_seed

        cfg = parse_eval_config(args)
        device = get_safe_torch_device(cfg.policy.device)
        torch.backends.cudnn.benchmark = True
        torch.backends.cuda.matmul.allow_tf32 = True
        log = Path(cfg.env.episode_log) if cfg.env.episode_log else None
        if log is not None:
            log.unlink(missing_ok=True)  # a unit tried again starts a fresh log
        set_seed(cfg.seed)
        with _argv(args):  # the env factory reads --policy.path to check the checkpoint against the env
            envs = make_env(cfg.env, n_envs=cfg.eval.batch_size, use_async_envs=cfg.eval.use_async_envs,
                            trust_remote_code=cfg.trust_remote_code)
        try:
            if self.policy is None:
                self._build(cfg)
            elif cfg.seed in self._rng_after_build:
                deserialize_torch_rng_state(self._rng_after_build[cfg.seed])
            env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_cfg=cfg.env, policy_cfg=self.policy_cfg)
            videos = Path(cfg.output_dir) / "videos" if self.videos else None
            autocast = torch.autocast(device_type=device.type) if self.policy_cfg.use_amp else nullcontext()
            with torch.no_grad(), autocast:
                info = eval_policy_all(envs=envs, policy=self.policy, env_preprocessor=env_preprocessor,
                                       env_postprocessor=env_postprocessor, preprocessor=self.preprocessor,
                                       postprocessor=self.postprocessor, n_episodes=cfg.eval.n_episodes,
                                       max_episodes_rendered=10 if self.videos else 0,
                                       videos_dir=videos, return_episode_data=False,
                                       start_seed=cfg.seed, max_parallel_tasks=cfg.env.max_parallel_tasks)
        finally:
            close_envs(envs)
        return {"info": info, "episodes": log.read_text() if log is not None and log.is_file() else ""}


def _write_unit(units_dir: Path, name: str, records: list[dict]) -> None:
    """``units_dir/<name>.jsonl``, whole or not at all (a temporary file renamed into place)."""
    units_dir.mkdir(parents=True, exist_ok=True)
    partial = units_dir / f".{name}.jsonl.partial"
    partial.write_text("".join(json.dumps(r) + "\n" for r in records))
    os.replace(partial, units_dir / f"{name}.jsonl")


def run_units_on_ray(method: str, out: Path, todo: list, total: int, eval_args: list[str], checkpoint: str | None,
                     options: RayOptions, videos: bool = False) -> None:
    """Evaluate the units ``todo`` (of ``total`` in the shard) on Ray with the run's ``lerobot-eval``
    arguments; each finished unit's records are written (``_write_unit``) and appended to ``out/results.jsonl``."""
    try:
        import ray
    except ModuleNotFoundError:
        raise ModuleNotFoundError("skelwam-cross10 run --ray needs Ray: pip install 'lerobot_policy_skelwam[distributed]'") from None

    from .cross10_protocol import EPISODE_LOG, RESULTS_FILE, _append, _unit_records, unit_eval_args

    if not ray.is_initialized():
        ray.init(address=options.address, include_dashboard=False, log_to_driver=False)
    if not todo:
        return
    free = ray.available_resources()
    fits = [free.get("CPU", 0) / options.cpus_per_unit if options.cpus_per_unit else len(todo)]
    if options.gpus_per_unit:
        fits.append(free.get("GPU", 0) / options.gpus_per_unit)
    workers = options.workers or max(1, min(len(todo), int(min(fits))))
    worker = ray.remote(num_cpus=options.cpus_per_unit, num_gpus=options.gpus_per_unit, max_restarts=options.retries,
                        runtime_env={"env_vars": worker_env()})(UnitEvaluator)
    actors = [worker.remote(videos) for _ in range(workers)]
    idle, pending, tries = list(actors), {}, {}
    queue = list(todo)
    results = out / RESULTS_FILE
    bar = tqdm(total=total, initial=total - len(todo), desc=f"LIBERO-Cross10 {method} (Ray, {workers} workers)", unit="unit")
    try:
        while queue or pending:
            while queue and idle:
                unit, actor = queue.pop(0), idle.pop()
                eval_dir = out / "runs" / method / unit.name
                shutil.rmtree(eval_dir, ignore_errors=True)  # an interrupted unit starts again
                pending[actor.evaluate.remote(unit_eval_args(eval_args, unit, eval_dir))] = (unit, actor, eval_dir)
            ready, _ = ray.wait(list(pending), num_returns=1)
            unit, actor, eval_dir = pending.pop(ready[0])
            idle.append(actor)
            try:
                output = ray.get(ready[0])
            except ray.exceptions.RayError as err:
                tries[unit] = tries.get(unit, 0) + 1
                if tries[unit] > options.retries:
                    raise RuntimeError(f"{unit.name} failed {tries[unit]} times on Ray; last error:\n{err}") from err
                queue.append(unit)
                continue
            eval_dir.mkdir(parents=True, exist_ok=True)
            (eval_dir / "eval_info.json").write_text(json.dumps(output["info"], indent=2))
            (eval_dir / EPISODE_LOG).write_text(output["episodes"])
            records = _unit_records(eval_dir, method, unit, checkpoint)
            _write_unit(out / UNITS_DIR / method, unit.name, records)
            _append(results, records)
            bar.update(1)
    finally:
        bar.close()
        for actor in actors:
            ray.kill(actor)

"""``skelwam-cross10``: the LIBERO-Cross10 protocol (targets x tasks x J paired trials) and its report.

    skelwam-cross10 run --method skelwam --output-dir outputs/cross10 --trials 10 -- \\
        --policy.path=<checkpoint> --env.action_type=skeleton
    skelwam-cross10 report --output-dir outputs/cross10
    # a SLURM array: shard I of N into a folder each, then one merged folder and its report
    skelwam-cross10 run ... --output-dir outputs/shard_$I --shard $I/$N -- ...
    skelwam-cross10 merge --output-dir outputs/cross10 outputs/shard_*

``run`` calls ``lerobot-eval`` once per unit, a (robot, task) cell or a range of its trials
(``--env.trial=first``, ``--eval.n_episodes=count``, ``--seed`` = the base seed + first, so episode n of
a unit is paired trial first + n with the scene seed an unsplit cell gives it), and appends one record
per episode to ``results.jsonl`` when the unit has finished, under a file lock (``results.jsonl.lock``:
shards may share a folder). A unit whose records are all there is skipped, so a crashed run continues
where it stopped; an interrupted unit is run again and its records, keyed by (method, robot, task,
trial), never count twice; a cut-off last line (a run killed while writing it) is removed with a
warning. ``--shard I/N`` takes every N-th unit; with more shards than cells each cell is split into
trial ranges. ``merge`` joins several folders' results into one (refusing two checkpoints of one method
and one episode with two outcomes), written atomically; ``report`` reads one folder or several.
``--ray [ADDRESS]`` runs the units on Ray workers that keep their policy (``cross10_ray``).
Records carry the checkpoint's identity (``checkpoint_identity``), and a rerun with another
``--policy.path`` under the same method name is refused. Each unit's ``lerobot-eval`` runs in a
process group of its own, killed with the runner (Ctrl-C, SIGTERM, SIGHUP). Videos are kept only with
``--videos``. Each record also carries the episode's slow-down (control periods per env step, from
the env's ``episode_log``): the time the arm's interface took beyond LIBERO's horizon's pace.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from filelock import FileLock
from tqdm import tqdm

from ..embodiments import load_embodiment, target_embodiment_names
from ..jobs import child_process, in_parallel, shared_core_env, stop_children_on_signals, worker_env
from .cross10_report import check_method_name, read_results, repair_results, validate_record, write_report
from .cross10_tasks import TRIALS_PER_TASK, Cross10Task, select_tasks

RESULTS_FILE = "results.jsonl"
EPISODE_LOG = "episodes.jsonl"  # the env's own record of each episode in a unit's eval folder
DEFAULT_SEED = 1000  # lerobot-eval's --seed when none is given (EvalPipelineConfig.seed)


@dataclass(frozen=True)
class EvalUnit:
    """One ``lerobot-eval`` call: paired trials ``first`` .. ``first + count - 1`` of a (robot, task) cell;
    ``split`` when the cell is cut into trial ranges (the unit's folder then names its range)."""

    robot: str
    task: Cross10Task
    first: int
    count: int
    split: bool = False

    @property
    def trials(self) -> range:
        return range(self.first, self.first + self.count)

    @property
    def name(self) -> str:
        cell = f"{self.robot}-{self.task.key}"
        return f"{cell}-trials{self.first}-{self.first + self.count - 1}" if self.split else cell


def parse_shard(spec: str) -> tuple[int, int]:
    """``"I/N"`` (shard I of N, counted from 0) as ``(I, N)``."""
    try:
        index, count = (int(p) for p in spec.split("/"))
    except ValueError:
        raise ValueError(f"--shard must be I/N (shard I of N, 0 <= I < N), got {spec!r}") from None
    if not 0 <= index < count:
        raise ValueError(f"--shard must be I/N with 0 <= I < N, got {spec!r}")
    return index, count


def protocol_units(robots: list[str], tasks: list[Cross10Task], trials: int, shard: tuple[int, int] = (0, 1)) -> list[EvalUnit]:
    """The units of shard ``(I, N)``: every N-th of the (robot, task) cells in order, each cell cut into
    as many trial ranges as it takes for N shards to get a unit each (at most one trial a range)."""
    index, count = shard
    cells = [(r, t) for r in robots for t in tasks]
    ranges = max(1, min(trials, -(-count // max(1, len(cells)))))
    size = -(-trials // ranges)
    units = [EvalUnit(r, t, first, min(size, trials - first), ranges > 1) for r, t in cells for first in range(0, trials, size)]
    return units[index::count]


def checkpoint_identity(eval_args: list[str]) -> str | None:
    """What ``--policy.path`` evaluates: for a local checkpoint the sha256 (first 16 hex digits) of its
    ``config.json`` and ``model.safetensors``, for a Hub id the id itself; None without a path. Other
    ``--policy.*`` overrides but the device (``--policy.n_action_steps=20``) change what is evaluated:
    they are folded into the identity."""
    path = next((a.split("=", 1)[1] for a in eval_args if a.startswith("--policy.path=")), None)
    if path is None:
        return None
    overrides = sorted(a for a in eval_args if a.startswith("--policy.") and not a.startswith(("--policy.path=", "--policy.device=")))
    digest = hashlib.sha256("\0".join(overrides).encode())
    folder = Path(path)
    if not folder.exists():
        return f"hub:{path}" + (f":{digest.hexdigest()[:16]}" if overrides else "")
    files = [folder / "config.json", folder / "model.safetensors"]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"--policy.path={path} is not a saved policy: no {', '.join(missing)}")
    digest = hashlib.sha256()
    for f in files:
        with f.open("rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
    for override in overrides:
        digest.update(b"\0" + override.encode())
    return digest.hexdigest()[:16]


def _done(results: Path, method: str, checkpoint: str | None) -> set[tuple[str, str, int]]:
    """The (robot, task, trial) episodes of ``method`` already in ``results``; refuses records of the
    same method from another checkpoint (a rerun in the same folder would silently report them)."""
    if not results.is_file():
        return set()
    records = [r for r in read_results(results) if r["method"] == method]
    other = sorted({r.get("checkpoint") for r in records} - {checkpoint, None})
    if checkpoint is not None and other:
        raise ValueError(f"{results} holds {method!r} episodes of another checkpoint ({', '.join(other)}); this run "
                         f"evaluates {checkpoint}. Use another --method name or --output-dir (or remove those records).")
    return {(r["robot"], r["task"], r["trial"]) for r in records}


def _unit_records(eval_dir: Path, method: str, unit: EvalUnit, checkpoint: str | None) -> list[dict]:
    """The unit's records from its ``eval_info.json`` (episode n is paired trial ``unit.first + n``) and
    the env's episode log (the slow-downs)."""
    info = json.loads((eval_dir / "eval_info.json").read_text())
    group = f"{unit.robot}-{unit.task.group}"
    cell = next((t for t in info["per_task"] if t["task_group"] == group), None)
    successes = cell["metrics"]["successes"] if cell else []
    if len(successes) != unit.count:
        raise RuntimeError(f"lerobot-eval reported {len(successes)} episodes for {unit.name}, expected {unit.count} ({eval_dir})")
    log = eval_dir / EPISODE_LOG
    episodes = {int(e["trial"]): e for e in map(json.loads, log.read_text().splitlines())} if log.is_file() else {}
    return [validate_record({"method": method, "robot": unit.robot, "task": unit.task.key, "trial": n, "success": bool(s),
                             **({"slowdown": episodes[n]["slowdown"]} if n in episodes else {}),
                             **({"checkpoint": checkpoint} if checkpoint else {})}) for n, s in zip(unit.trials, successes)]


def unit_eval_args(eval_args: list[str], unit: EvalUnit, eval_dir: Path) -> list[str]:
    """``lerobot-eval``'s arguments for ``unit``: the run's own (``eval_args``), then the unit's trials,
    their scene seeds (``--seed`` of ``eval_args`` or lerobot-eval's default, + the unit's first trial)
    and its folder."""
    seed, eval_args = _base_seed(eval_args)
    args = [*eval_args, "--env.type=libero_cross10", f"--env.robot={unit.robot}", f"--env.task={unit.task.key}",
            f"--env.trial={unit.first}", f"--seed={seed + unit.first}", f"--eval.n_episodes={unit.count}",
            f"--output_dir={eval_dir}", f"--env.episode_log={eval_dir / EPISODE_LOG}"]
    return args if "--eval.batch_size" in " ".join(eval_args) else [*args, "--eval.batch_size=1"]


def _append(results: Path, records: list[dict]) -> None:
    """Append whole records under ``results``' lock (shards may write into one folder)."""
    with FileLock(f"{results}.lock"), results.open("a") as f:
        f.writelines(json.dumps(r) + "\n" for r in records)


def _base_seed(eval_args: list[str]) -> tuple[int, list[str]]:
    """The ``--seed`` among ``eval_args`` (lerobot-eval's default when absent), and the other arguments."""
    seeds = [a for a in eval_args if a.startswith("--seed=")]
    return (int(seeds[-1].split("=", 1)[1]) if seeds else DEFAULT_SEED), [a for a in eval_args if a not in seeds]


def run_protocol(method: str, output_dir: str | Path, robots: list[str], tasks: str, trials: int, eval_args: list[str],
                 videos: bool = False, jobs: int = 1, shard: tuple[int, int] = (0, 1), ray=None) -> Path:
    """Evaluate every unit of shard ``shard`` (``protocol_units``) not yet in ``output_dir/results.jsonl``:
    ``jobs`` ``lerobot-eval`` processes at a time (each then gets one intra-op thread), or, with ``ray``
    (``cross10_ray.RayOptions``), on Ray workers that keep their policy. Returns that file."""
    check_method_name(method)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / RESULTS_FILE
    with FileLock(f"{results}.lock"):
        repair_results(results)
    checkpoint = checkpoint_identity(eval_args)
    done = _done(results, method, checkpoint)
    units = protocol_units(robots, select_tasks(tasks), trials, shard)
    todo = [u for u in units if not all((u.robot, u.task.key, n) in done for n in u.trials)]
    if ray is not None:
        from .cross10_ray import run_units_on_ray

        run_units_on_ray(method, out, todo, len(units), eval_args, checkpoint, ray, videos)
        return results
    env = {**(shared_core_env() if jobs > 1 else os.environ), **worker_env()}
    cli = str(Path(sys.executable).with_name("lerobot-eval"))

    def evaluate(unit: EvalUnit) -> tuple[Path, list[dict]]:
        eval_dir = out / "runs" / method / unit.name
        shutil.rmtree(eval_dir, ignore_errors=True)  # an interrupted unit starts again
        with child_process([cli, *unit_eval_args(eval_args, unit, eval_dir)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as proc:
            _, stderr = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"lerobot-eval failed for {unit.name} (exit {proc.returncode}):\n{stderr[-4000:]}")
        return eval_dir, _unit_records(eval_dir, method, unit, checkpoint)

    with stop_children_on_signals():
        for eval_dir, records in tqdm(in_parallel(evaluate, [(u,) for u in todo], jobs), total=len(units),
                                      initial=len(units) - len(todo), desc=f"LIBERO-Cross10 {method}", unit="unit"):
            _append(results, records)  # a finished unit at a time: what is written is whole
            if not videos:
                shutil.rmtree(eval_dir / "videos", ignore_errors=True)
    return results


def merged_results(folders: list[Path]) -> list[dict]:
    """The records of several protocol folders as one: an episode in several of them counts once;
    one method from two checkpoints, or one episode with two outcomes, is refused, naming the folders."""
    merged: dict[tuple, tuple[dict, Path]] = {}
    checkpoints: dict[str, tuple[str, Path]] = {}
    for folder in folders:
        path = Path(folder) / RESULTS_FILE
        if not path.is_file():
            raise FileNotFoundError(f"no {RESULTS_FILE} in {folder}")
        for record in read_results(path):
            key = (record["method"], record["robot"], record["task"], record["trial"])
            ckpt = record.get("checkpoint")
            if ckpt is not None:
                seen, where = checkpoints.setdefault(record["method"], (ckpt, path))
                if seen != ckpt:
                    raise ValueError(f"method {record['method']!r} comes from checkpoint {seen} in {where} and {ckpt} in {path}")
            if key in merged and merged[key][0]["success"] != record["success"]:
                raise ValueError(f"episode {key} succeeded in one folder and failed in the other: {merged[key][1]}, {path}")
            merged.setdefault(key, (record, path))
    return [record for record, _ in merged.values()]


def merge_folders(folders: list[Path], output_dir: Path) -> Path:
    """``merged_results`` of ``folders`` written to ``output_dir/results.jsonl`` (through a temporary file)."""
    records = merged_results(folders)
    output_dir.mkdir(parents=True, exist_ok=True)
    results = output_dir / RESULTS_FILE
    partial = results.with_name(f".{RESULTS_FILE}.partial")
    partial.write_text("".join(json.dumps(r) + "\n" for r in records))
    os.replace(partial, results)
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="skelwam-cross10", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="evaluate the protocol's units with lerobot-eval (arguments after -- go to it)")
    run.add_argument("--method", required=True, help="name of the evaluated method in the results")
    run.add_argument("--output-dir", required=True)
    run.add_argument("--robots", default="all", help="comma-separated registry names, or 'all' (the ten targets)")
    run.add_argument("--tasks", default="all", help="'all', groups (cross_goal) or task keys (cross_goal_8), comma-separated")
    run.add_argument("--trials", type=int, default=TRIALS_PER_TASK)
    run.add_argument("--videos", action="store_true", help="keep lerobot-eval's rollout videos")
    run.add_argument("--jobs", type=int, default=1, help="units evaluated at once (one per core)")
    run.add_argument("--shard", default="0/1", help="I/N: evaluate shard I of N (a SLURM array task each; merge them after)")
    run.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                     help="evaluate on Ray workers that keep their policy: a running cluster's ADDRESS ('auto'), or none "
                          "for a local one (pip install '.[distributed]')")
    run.add_argument("--cpus-per-unit", type=float, default=1.0, help="with --ray: CPUs of each worker")
    run.add_argument("--gpus-per-unit", type=float, default=0.0, help="with --ray: GPUs of each worker (Ray pins them)")
    run.add_argument("--workers", type=int, default=0, help="with --ray: workers (0: as many as the free resources allow)")
    run.add_argument("--retries", type=int, default=2, help="with --ray: tries again of a unit whose task failed")
    merge = sub.add_parser("merge", help="join several folders' results.jsonl into --output-dir, and report")
    merge.add_argument("--output-dir", required=True)
    merge.add_argument("folders", nargs="+", help="protocol output folders (each with a results.jsonl)")
    report = sub.add_parser("report", help="write report.json / report.md / PNGs from results.jsonl")
    report.add_argument("--output-dir", required=True, help="the folder whose results are reported; the report goes to its report/")
    report.add_argument("folders", nargs="*", help="report these folders' results together instead (nothing is written to them)")
    args, eval_args = parser.parse_known_args(argv)
    eval_args = [a for a in eval_args if a != "--"]
    if eval_args and args.command != "run":
        parser.error(f"unrecognized arguments: {' '.join(eval_args)}")
    out = Path(args.output_dir)
    if args.command == "run":
        robots = target_embodiment_names() if args.robots == "all" else [r.strip() for r in args.robots.split(",") if r.strip()]
        for robot in robots:
            load_embodiment(robot)  # unknown names fail here, listing the known ones
        try:
            shard = parse_shard(args.shard)
        except ValueError as err:
            parser.error(str(err))
        ray = None
        if args.ray is not None:
            from .cross10_ray import RayOptions

            ray = RayOptions(args.ray or None, args.cpus_per_unit, args.gpus_per_unit, args.workers, args.retries)
        run_protocol(args.method, out, robots, args.tasks, args.trials, eval_args, args.videos, args.jobs, shard, ray)
    elif args.command == "merge":
        merge_folders([Path(f) for f in args.folders], out)
    if args.command == "report" and args.folders:
        write_report(merged_results([Path(f) for f in args.folders]), out / "report")
    else:
        results = out / RESULTS_FILE
        if not results.is_file():
            parser.error(f"no {RESULTS_FILE} in {out}")
        write_report(results, out / "report")
    print(f"report written to {out / 'report'}")

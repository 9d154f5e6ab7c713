"""``skelwam-cross10``: the LIBERO-Cross10 protocol (targets x tasks x J paired trials) and its report.

    skelwam-cross10 run --method skelwam --output-dir outputs/cross10 --trials 10 -- \\
        --policy.path=<checkpoint> --env.action_type=skeleton
    skelwam-cross10 report --output-dir outputs/cross10

``run`` calls ``lerobot-eval`` once per (robot, task) cell with trials 0..J-1 (``--env.trial=0``,
``--eval.n_episodes=J``; episode n of a cell is paired trial n) and appends one record per episode
to ``results.jsonl`` when the cell has finished. A cell whose records are all there is skipped, so
a crashed run continues where it stopped; an interrupted cell is run again and its records, keyed
by (method, robot, task, trial), never count twice; a cut-off last line (a run killed while writing
it) is removed with a warning. Records carry the checkpoint's identity (``checkpoint_identity``), and
a rerun with another ``--policy.path`` under the same method name is refused. Each cell's
``lerobot-eval`` runs in a process group of its own, killed with the runner (Ctrl-C, SIGTERM,
SIGHUP). Videos are kept only with ``--videos``. Each
record also carries the episode's slow-down (control periods per env step, from the env's
``episode_log``): the time the arm's interface took beyond LIBERO's horizon's pace.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

from ..embodiments import load_embodiment, target_embodiment_names
from ..jobs import child_process, in_parallel, shared_core_env, stop_children_on_signals
from .cross10_report import check_method_name, read_results, repair_results, validate_record, write_report
from .cross10_tasks import TRIALS_PER_TASK, select_tasks

RESULTS_FILE = "results.jsonl"
EPISODE_LOG = "episodes.jsonl"  # the env's own record of each episode in a cell's eval folder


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


def _cell_records(eval_dir: Path, method: str, robot: str, task_key: str, group: str, trials: int,
                  checkpoint: str | None) -> list[dict]:
    info = json.loads((eval_dir / "eval_info.json").read_text())
    cell = next((t for t in info["per_task"] if t["task_group"] == group), None)
    successes = cell["metrics"]["successes"] if cell else []
    if len(successes) != trials:
        raise RuntimeError(f"lerobot-eval reported {len(successes)} episodes for {robot}/{task_key}, expected {trials} ({eval_dir})")
    log = eval_dir / EPISODE_LOG
    episodes = {int(e["trial"]): e for e in map(json.loads, log.read_text().splitlines())} if log.is_file() else {}
    return [validate_record({"method": method, "robot": robot, "task": task_key, "trial": n, "success": bool(s),
                             **({"slowdown": episodes[n]["slowdown"]} if n in episodes else {}),
                             **({"checkpoint": checkpoint} if checkpoint else {})}) for n, s in enumerate(successes)]


def run_protocol(method: str, output_dir: str | Path, robots: list[str], tasks: str, trials: int, eval_args: list[str],
                 videos: bool = False, jobs: int = 1) -> Path:
    """Evaluate every (robot, task) cell not yet in ``output_dir/results.jsonl``, ``jobs`` cells at a
    time (each ``lerobot-eval`` then gets one intra-op thread); returns that file."""
    check_method_name(method)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / RESULTS_FILE
    repair_results(results)
    checkpoint = checkpoint_identity(eval_args)
    done = _done(results, method, checkpoint)
    cells = [(r, t) for r in robots for t in select_tasks(tasks)]
    todo = [(r, t) for r, t in cells if not all((r, t.key, n) in done for n in range(trials))]
    env = shared_core_env() if jobs > 1 else None
    cli = str(Path(sys.executable).with_name("lerobot-eval"))

    def evaluate(robot: str, task) -> tuple[Path, list[dict]]:
        eval_dir = out / "runs" / method / f"{robot}-{task.key}"
        shutil.rmtree(eval_dir, ignore_errors=True)  # an interrupted cell starts again
        cmd = [cli, *eval_args, "--env.type=libero_cross10", f"--env.robot={robot}", f"--env.task={task.key}",
               "--env.trial=0", f"--eval.n_episodes={trials}", f"--output_dir={eval_dir}", f"--env.episode_log={eval_dir / EPISODE_LOG}"]
        if "--eval.batch_size" not in " ".join(eval_args):
            cmd.append("--eval.batch_size=1")
        with child_process(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as proc:
            _, stderr = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"lerobot-eval failed for {robot}/{task.key} (exit {proc.returncode}):\n{stderr[-4000:]}")
        return eval_dir, _cell_records(eval_dir, method, robot, task.key, f"{robot}-{task.group}", trials, checkpoint)

    with stop_children_on_signals():
        for eval_dir, records in tqdm(in_parallel(evaluate, todo, jobs), total=len(cells), initial=len(cells) - len(todo),
                                      desc=f"LIBERO-Cross10 {method}", unit="cell"):
            with results.open("a") as f:  # a finished cell at a time: what is written is whole
                f.writelines(json.dumps(r) + "\n" for r in records)
            if not videos:
                shutil.rmtree(eval_dir / "videos", ignore_errors=True)
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="skelwam-cross10", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="evaluate the protocol's cells with lerobot-eval (arguments after -- go to it)")
    run.add_argument("--method", required=True, help="name of the evaluated method in the results")
    run.add_argument("--output-dir", required=True)
    run.add_argument("--robots", default="all", help="comma-separated registry names, or 'all' (the ten targets)")
    run.add_argument("--tasks", default="all", help="'all', groups (cross_goal) or task keys (cross_goal_8), comma-separated")
    run.add_argument("--trials", type=int, default=TRIALS_PER_TASK)
    run.add_argument("--videos", action="store_true", help="keep lerobot-eval's rollout videos")
    run.add_argument("--jobs", type=int, default=1, help="cells evaluated at once (one per core)")
    report = sub.add_parser("report", help="write report.json / report.md / PNGs from results.jsonl")
    report.add_argument("--output-dir", required=True)
    args, eval_args = parser.parse_known_args(argv)
    eval_args = [a for a in eval_args if a != "--"]
    out = Path(args.output_dir)
    if args.command == "run":
        robots = target_embodiment_names() if args.robots == "all" else [r.strip() for r in args.robots.split(",") if r.strip()]
        for robot in robots:
            load_embodiment(robot)  # unknown names fail here, listing the known ones
        run_protocol(args.method, out, robots, args.tasks, args.trials, eval_args, args.videos, args.jobs)
    results = out / RESULTS_FILE
    if not results.is_file():
        parser.error(f"no {RESULTS_FILE} in {out}")
    write_report(results, out / "report")
    print(f"report written to {out / 'report'}")

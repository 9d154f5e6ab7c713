"""Source success against training steps: every saved Stage B checkpoint of a pipeline run, evaluated on
the same paired held-out trials (issue 18, item 5: "under-trained" as a measured statement).

    python experiments/success_vs_steps.py --run runs/src48 --robot panda --trials 20 --jobs 2

Each checkpoint ``train/<method>/stage_b/checkpoints/<step>`` (the diffusion baseline's
``train/diffusion/checkpoints/<step>``) is evaluated through the pipeline's own
``lerobot-eval`` arguments into ``<run>/eval_steps/<step>`` (resumable: a finished cell is kept); the
checkpoint the pipeline's eval stage already evaluated (the same weights) is read from ``<run>/eval``.
Writes ``success_vs_steps.json`` and ``success_vs_steps.png`` into ``<run>/eval_steps``; for another
method into ``<run>/eval_steps_<method>``; with ``--n-action-steps N`` (states executed of each chunk)
the folder ends in ``_n<N>``. ``--steps 2500,5000`` evaluates those checkpoints only.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path


def pipeline_of(run: Path, **evaluation):
    """The ``Pipeline`` that wrote ``run``: its settings from ``pipeline.json`` (as its last finished stage
    saved them), the evaluation's from ``evaluation``."""
    from lerobot_skelwam.pipeline import Pipeline, PipelineConfig

    saved = json.loads((run / "pipeline.json").read_text())["config"]
    names = {f.name for f in fields(PipelineConfig)}
    settings = {k: tuple(v) if isinstance(v, list) else v for k, v in saved.items() if k in names}
    return Pipeline(PipelineConfig(**{**settings, **evaluation, "output_dir": run}))


def checkpoints(run: Path, method: str) -> dict[int, Path]:
    folder = run / "train" / method / ("" if method == "diffusion" else "stage_b") / "checkpoints"
    return {int(p.name): p / "pretrained_model" for p in sorted(folder.iterdir()) if p.name.isdigit()}


def plot(rows: list[dict], path: Path, title: str, xlabel: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    rate = [r["success"] for r in rows]
    low = [r["success"] - r["wilson_95"][0] for r in rows]
    high = [r["wilson_95"][1] - r["success"] for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.errorbar(steps, rate, yerr=[low, high], fmt="o-", capsize=4)
    ax.set(xlabel=xlabel, ylabel="success % (95% Wilson)", ylim=(-2, 102), xticks=steps, title=title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, required=True, help="a skelwam-pipeline output folder")
    parser.add_argument("--method", default="skelwam", choices=("skelwam", "skelwam_wo_v", "diffusion"))
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--episode-length", type=int, default=0, help="control steps per episode (0: LIBERO's per-suite length)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--jobs", type=int, default=1, help="lerobot-eval cells at once")
    parser.add_argument("--n-action-steps", type=int, default=0, help="states of each chunk executed (0: each checkpoint's)")
    parser.add_argument("--steps", default="", help="comma-separated checkpoint steps to evaluate (default: every saved one)")
    args = parser.parse_args()

    from lerobot_skelwam.envs.cross10_protocol import RESULTS_FILE, checkpoint_identity, run_protocol
    from lerobot_skelwam.envs.cross10_report import read_results, wilson_interval
    from lerobot_skelwam.jobs import in_parallel

    pipeline = pipeline_of(args.run, episode_length=args.episode_length, device=args.device, n_action_steps=args.n_action_steps)
    out = args.run / ("eval_steps" + ("" if args.method == "skelwam" else f"_{args.method}")
                      + (f"_n{args.n_action_steps}" if args.n_action_steps else ""))
    saved = checkpoints(args.run, args.method)
    if args.steps:
        wanted = [int(step) for step in args.steps.split(",")]
        if missing := sorted(set(wanted) - set(saved)):
            parser.error(f"no checkpoint at steps {missing} in {args.run}; saved: {sorted(saved)}")
        saved = {step: saved[step] for step in wanted}

    def outcomes(results: Path, method: str, identity: str) -> list[bool]:
        records = read_results(results) if results.is_file() else []
        return [r["success"] for r in records if r["method"] == method and r.get("checkpoint") == identity
                and r["robot"] == args.robot and r["trial"] < args.trials]

    def evaluate(step: int, policy: Path) -> list[bool]:
        eval_args = pipeline.eval_args(args.method, policy)
        identity = checkpoint_identity(eval_args)
        evaluated = outcomes(pipeline.paths["eval"] / RESULTS_FILE, args.method, identity)
        if len(evaluated) == args.trials:
            return evaluated
        run_protocol(args.method, out / str(step), [args.robot], pipeline.c.tasks, args.trials, eval_args)
        return outcomes(out / str(step) / RESULTS_FILE, args.method, identity)

    results = dict(in_parallel(lambda step: (step, evaluate(step, saved[step])), [(step,) for step in saved], args.jobs))
    rows = []
    for step, won in sorted(results.items()):
        low, high = wilson_interval(sum(won), len(won))
        rows.append({"step": step, "successes": sum(won), "episodes": len(won), "success": 100.0 * sum(won) / len(won),
                     "wilson_95": [100.0 * low, 100.0 * high]})
    out.mkdir(parents=True, exist_ok=True)
    (out / "success_vs_steps.json").write_text(json.dumps(rows, indent=1))
    plot(rows, out / "success_vs_steps.png", f"{args.method} on {args.robot}, {pipeline.c.tasks}",
         "training steps" if args.method == "diffusion" else "Stage B training steps")
    for r in rows:
        print(f"step {r['step']}: {r['successes']}/{r['episodes']} ({r['success']:.0f}%, 95% {r['wilson_95'][0]:.0f}-{r['wilson_95'][1]:.0f}%)")


if __name__ == "__main__":
    main()

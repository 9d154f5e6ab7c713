"""The first transfer experiment: source-only training on one Cross-Spatial task, zero-shot on the
Franka source and all ten targets, SkelWAM against its w/o-V ablation and a native baseline
(LeRobot's diffusion policy on the same episodes' native Franka data, through EEF-IK), on the same
paired trials. Success is reported per arm with 95% Wilson intervals.

    python experiments/transfer_cross_spatial.py --output-dir outputs/transfer            # the full size
    python experiments/transfer_cross_spatial.py --output-dir outputs/transfer_small \\
        --demos 2 --steps 4 --trials 1 --episode-length 6 --robots panda,ur5e,feagine_a03  # a smoke run

It is ``skelwam-pipeline`` with the experiment's sizes and ``--methods skelwam,skelwam_wo_v,diffusion``
(so it resumes like the pipeline), plus ``transfer.png`` (per-arm success with Wilson intervals)
and ``summary.md`` (command line, wall time, table) in the output folder; ``docs/transfer_experiment.md``
reports a run.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, load_embodiment, target_embodiment_names
from lerobot_skelwam.envs.cross10_report import REPORT_GROUPS
from lerobot_skelwam.pipeline import main as pipeline_main

METHODS = "skelwam,skelwam_wo_v,diffusion"
LABELS = {"skelwam": "SkelWAM", "skelwam_wo_v": "w/o-V (native RGB)", "diffusion": "Diffusion policy (native, EEF-IK)"}


def arm_order() -> list[str]:
    targets = target_embodiment_names()
    return [SOURCE_EMBODIMENT] + [r for g in REPORT_GROUPS for r in targets if load_embodiment(r).group == g]


def per_arm(report: dict, method: str, robot: str) -> dict | None:
    m = report.get(method)
    if m is None:
        return None
    return m["source"] if robot == SOURCE_EMBODIMENT else m["targets"].get(robot)


def figure(report: dict, path: Path, labels: dict[str, str] = LABELS) -> None:
    """Per-arm success bars with 95% Wilson intervals, one bar per method of ``labels`` in ``report``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    arms = [r for r in arm_order() if any(per_arm(report, m, r) for m in report)]
    methods = [m for m in labels if m in report]
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(arms) + 2), 4))
    width = 0.8 / max(len(methods), 1)
    for i, method in enumerate(methods):
        cells = [per_arm(report, method, r) for r in arms]
        rates = np.array([c["success"] if c else np.nan for c in cells])
        lo = np.array([c["success"] - c["wilson95"][0] if c else 0 for c in cells])
        hi = np.array([c["wilson95"][1] - c["success"] if c else 0 for c in cells])
        ax.bar(np.arange(len(arms)) + i * width, rates, width, yerr=[lo, hi], capsize=2, label=labels[method])
    ax.set_xticks(np.arange(len(arms)) + width * (len(methods) - 1) / 2,
                  [load_embodiment(r).display_name.split(" (")[0] for r in arms], rotation=35, ha="right")
    ax.set_ylabel("success (%), 95% Wilson interval")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def summary(report: dict, command: str, seconds: float, stages: dict) -> str:
    lines = ["# Transfer experiment run", "", f"Command: `{command}`", "", f"Wall time: {seconds / 60:.1f} min "
             "(" + ", ".join(f"{k} {v['seconds'] / 60:.1f} min" for k, v in stages.items()) + ")", "",
             "| Arm | " + " | ".join(LABELS[m] for m in LABELS if m in report) + " |", "|---|" + "---|" * len(report)]
    for robot in arm_order():
        cells = [per_arm(report, m, robot) for m in LABELS if m in report]
        if not any(cells):
            continue
        text = [f"{c['success']:.0f} ({c['successes']}/{c['episodes']}, {c['wilson95'][0]:.0f}-{c['wilson95'][1]:.0f})" if c else "-"
                for c in cells]
        lines.append(f"| {load_embodiment(robot).display_name} | " + " | ".join(text) + " |")
    pooled = [report[m]["pooled_targets"] for m in LABELS if m in report]
    lines.append("| **all targets, pooled** | " + " | ".join(
        f"{p['success']:.0f} ({p['successes']}/{p['episodes']}, {p['wilson95'][0]:.0f}-{p['wilson95'][1]:.0f})" for p in pooled) + " |")
    return "\n".join(lines) + "\n\nCells: success % (successes/episodes, 95% Wilson interval).\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output-dir", type=Path, default=Path("outputs/transfer"))
    parser.add_argument("--task", default="cross_spatial_0")
    parser.add_argument("--demos", type=int, default=50, help="scripted attempts, each in a scene LIBERO's samplers draw (none an evaluated trial)")
    parser.add_argument("--steps", type=int, default=1500, help="training steps per SkelWAM stage (the baseline gets both)")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--episode-length", type=int, default=0, help="0: LIBERO's per-suite length")
    parser.add_argument("--robots", default="all")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--train-jobs", type=int, default=2, help="methods trained at once (this machine: 2 cores)")
    parser.add_argument("--eval-jobs", type=int, default=2, help="lerobot-eval cells at once (this machine: 2 cores)")
    args = parser.parse_args(argv)
    pipeline_args = ["--output-dir", str(args.output_dir), "--tasks", args.task, "--demos", str(args.demos),
                     "--steps-a", str(args.steps), "--steps-b", str(args.steps), "--robots", args.robots,
                     "--trials", str(args.trials), "--episode-length", str(args.episode_length), "--device", args.device,
                     "--train-jobs", str(args.train_jobs), "--eval-jobs", str(args.eval_jobs), "--methods", METHODS, "--videos", "6", "--stages", "demos,dataset,train,eval,report"]
    start = time.perf_counter()
    pipeline_main(pipeline_args)
    seconds = time.perf_counter() - start
    out = args.output_dir
    report = json.loads((out / "report" / "report.json").read_text())
    stages = json.loads((out / "pipeline.json").read_text())["stages"]
    figure(report, out / "transfer.png")
    command = shlex.join([sys.executable, *sys.argv]) if argv is None else shlex.join(["transfer_cross_spatial.py", *argv])
    (out / "summary.md").write_text(summary(report, command, sum(v["seconds"] for v in stages.values()), stages))
    print((out / "summary.md").read_text())
    print(f"this invocation took {seconds / 60:.1f} min; figure: {out / 'transfer.png'}")


if __name__ == "__main__":
    main()

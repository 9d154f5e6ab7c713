"""Per-arm success with 95% Wilson intervals for methods drawn from several protocol folders, as
``transfer_cross_spatial.figure`` draws one run: each ``FOLDER:METHOD=LABEL`` takes METHOD's episodes
from ``FOLDER/results.jsonl`` and shows them as LABEL (so two evaluations of one method, e.g. before
and after an env change, stand side by side). A ``COUNTS.json:METHOD=LABEL`` source takes the
per-arm counts recorded in a file instead (``{"methods": {METHOD: {robot: [successes, trials]}}}``,
e.g. ``docs/transfer_counts.json``, for runs whose folders are gone; trial pairing is not kept).
It also prints the table with the pooled row of the arms given by ``--pool``.

    python experiments/transfer_figure.py --output docs/transfer_three_methods.png \\
        --pool ur5e,ur10e,flexiv_rizon4,kuka_iiwa14 \\
        docs/transfer_counts.json:skelwam="SkelWAM" docs/transfer_counts.json:skelwam_wo_v="w/o-V (native RGB)" \\
        runs/src48wv/eval:diffusion="Diffusion policy (native, EEF-IK)"
    python experiments/transfer_figure.py --output docs/transfer_drawn_state.png \\
        --pool ur5e,ur10e,flexiv_rizon4,kuka_iiwa14 \\
        runs/src48/eval_nas20:skelwam="SkelWAM, measured body drawn" \\
        runs/src48/eval_drawzbar:skelwam="SkelWAM, z_bar drawn" \\
        runs/src48/eval_nas20:skelwam_wo_v="w/o-V (native RGB)"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.envs.cross10_report import build_report, read_results, wilson_interval

sys.path.insert(0, str(Path(__file__).resolve().parent))
from transfer_cross_spatial import arm_order, figure, per_arm  # noqa: E402


def parse_source(text: str) -> tuple[Path, str, str]:
    """``FOLDER:METHOD=LABEL`` or ``COUNTS.json:METHOD=LABEL`` -> (folder or file, method, label)."""
    try:
        where, label = text.split("=", 1)
        folder, method = where.rsplit(":", 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FOLDER:METHOD=LABEL, got {text!r}") from None
    if not (folder.endswith(".json") and Path(folder).is_file()) and not (Path(folder) / "results.jsonl").is_file():
        raise argparse.ArgumentTypeError(f"{folder} is neither a counts file nor a folder with results.jsonl")
    return Path(folder), method, label


def episodes_of(source: Path, method: str, task: str) -> list[dict]:
    """``method``'s episodes: a protocol folder's records, or one outcome per trial counted in a counts file."""
    if source.suffix != ".json":
        return [r for r in read_results(source / "results.jsonl") if r["method"] == method]
    recorded = json.loads(source.read_text())
    counts, task = recorded["methods"].get(method, {}), recorded.get("task", task)
    return [{"method": method, "robot": robot, "task": task, "success": i < k}
            for robot, (k, n) in counts.items() for i in range(n)]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="+", type=parse_source, metavar="FOLDER:METHOD=LABEL")
    parser.add_argument("--output", type=Path, required=True, help="the PNG to write")
    parser.add_argument("--pool", default="", help="comma-separated arms of the pooled row (e.g. those with a replay ceiling >= 90%%)")
    parser.add_argument("--task", default="cross_spatial_0", help="the task of the trials of a counts file that names none")
    args = parser.parse_args(argv)
    episodes, labels = [], {}
    for i, (source, method, label) in enumerate(args.sources):
        key = f"m{i}"
        mine = [r | {"method": key} for r in episodes_of(source, method, args.task)]
        if not mine:
            raise SystemExit(f"{source} has no episodes of method {method!r}")
        episodes += mine
        labels[key] = label
    report = build_report(episodes)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    figure(report, args.output, labels)
    pool = [r for r in args.pool.split(",") if r]
    print("| Arm | " + " | ".join(labels.values()) + " |\n|---|" + "---|" * len(labels))
    for robot in arm_order():
        cells = [per_arm(report, key, robot) for key in labels]
        if any(cells):
            print(f"| {load_embodiment(robot).display_name} | " + " | ".join(
                f"{c['successes']}/{c['episodes']} ({c['wilson95'][0]:.0f}-{c['wilson95'][1]:.0f}%)" if c else "-" for c in cells) + " |")
    if pool:
        row = []
        for key in labels:
            outcomes = [r["success"] for r in episodes if r["method"] == key and r["robot"] in pool]
            lo, hi = wilson_interval(sum(outcomes), len(outcomes))
            row.append(f"{sum(outcomes)}/{len(outcomes)} ({100 * lo:.0f}-{100 * hi:.0f}%)" if outcomes else "-")
        print("| **pooled: " + ", ".join(pool) + "** | " + " | ".join(row) + " |")
    print(f"figure: {args.output}")


if __name__ == "__main__":
    main()

"""Training and held-out validation loss read back from ``lerobot-train`` logs, and drawn.

``lerobot-train`` logs its running training loss every ``log_freq`` steps (``step:1K ... loss:0.123``,
the step rounded to thousands) and, with ``--eval_steps`` and a held-out split, the loss on the held-out
episodes (``step 600: eval_loss=0.1234``, exact). A resumed run appends to the same log after a
``RESUME_MARK`` line giving the step it went on from.
"""

from __future__ import annotations

import re
from pathlib import Path

RESUME_MARK = "[pipeline] resuming from step"
_TRAIN = re.compile(r"step:\S+ .*?\bloss:([0-9.eE+-]+)")
_EVAL = re.compile(r"step (\d+): eval_loss=([0-9.eE+-]+)")
_RESUME = re.compile(re.escape(RESUME_MARK) + r" (\d+)")


def read_training_log(path: str | Path, log_freq: int) -> dict[str, list[tuple[int, float]]]:
    """``{"train": [(step, loss)], "eval": [(step, loss)]}`` from one ``lerobot-train`` log.

    Training lines carry their step only to the nearest thousand, so the n-th line since the start (or
    since a resume at step s) is taken as step ``s + n * log_freq``, which is when LeRobot writes it."""
    curves: dict[str, list[tuple[int, float]]] = {"train": [], "eval": []}
    step = 0
    for line in Path(path).read_text(errors="replace").replace("\r", "\n").splitlines():
        if (m := _RESUME.search(line)) is not None:
            resumed = int(m.group(1))  # what was logged past the checkpoint is trained again
            curves = {k: [(s, v) for s, v in c if s <= resumed] for k, c in curves.items()}
            step = resumed - resumed % log_freq
        elif (m := _EVAL.search(line)) is not None:
            curves["eval"].append((int(m.group(1)), float(m.group(2))))
        elif (m := _TRAIN.search(line)) is not None:
            step += log_freq
            curves["train"].append((step, float(m.group(1))))
    return curves


def plot_training_curves(runs: dict[str, dict[str, list[tuple[int, float]]]], path: str | Path) -> Path:
    """One panel per run (its name as title): training loss and held-out validation loss against step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(4.5 * len(runs), 3.4), squeeze=False)
    for ax, (name, curves) in zip(axes[0], runs.items(), strict=True):
        for key, label, style in (("train", "training", "-"), ("eval", "held-out validation", "o-")):
            if curves[key]:
                steps, losses = zip(*curves[key], strict=True)
                ax.plot(steps, losses, style, label=label, markersize=3)
        ax.set(title=name, xlabel="step", ylabel="loss", yscale="log")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)

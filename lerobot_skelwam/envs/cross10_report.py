"""LIBERO-Cross10 reports from per-episode results (paper, Table 2 and Fig. 5).

A results file is JSON lines, one episode each: ``{"method", "robot", "task", "trial", "success"}``
(``task`` a Cross10 task key such as ``cross_goal_8``), optionally ``slowdown`` and ``checkpoint``;
every record is validated when it is written and when it is read. ``build_report`` gives per-target success
(%), the group means (Industrial / Redundant / Lightweight / Continuum, from the registry), the
equally weighted mean over targets (the Franka source reported separately), per-suite success
with 95% Wilson intervals and the target x task matrix; ``write_report`` writes it as JSON,
Markdown and PNGs.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections import defaultdict
from pathlib import Path

from ..embodiments import SOURCE_EMBODIMENT, embodiment_names, load_embodiment, target_embodiment_names
from .cross10_tasks import INIT_STATES_PER_TASK, SUITE_GROUPS, all_tasks

logger = logging.getLogger(__name__)
REPORT_GROUPS = ("industrial", "redundant", "lightweight", "continuum")
RECORD_FIELDS = ("method", "robot", "task", "trial", "success")
OPTIONAL_FIELDS = ("slowdown", "checkpoint")  # control periods per env step; the policy checkpoint's identity
METHOD_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (fractions in [0, 1]); (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return min(max(0.0, centre - half), p), max(min(1.0, centre + half), p)  # rounding never leaves p outside


def check_method_name(name: str) -> str:
    """A method name is a results key and a folder name: letters, digits, ``_ . + -``, no path."""
    if not isinstance(name, str) or not METHOD_NAME.fullmatch(name) or ".." in name:
        raise ValueError(f"method name {name!r} must be 1-64 letters, digits or _ . + - (it names a folder; no '/' or '..')")
    return name


def validate_record(record) -> dict:
    """One episode record checked as the protocol writes it; raises ValueError naming the field."""
    if not isinstance(record, dict):
        raise ValueError(f"a record is a JSON object, got {type(record).__name__}")
    missing = [k for k in RECORD_FIELDS if k not in record]
    unknown = [k for k in record if k not in RECORD_FIELDS and k not in OPTIONAL_FIELDS]
    if missing or unknown:
        raise ValueError(f"record fields missing {missing}, unknown {unknown}")
    check_method_name(record["method"])
    if record["robot"] not in embodiment_names():
        raise ValueError(f"unknown robot {record['robot']!r}")
    if record["task"] not in {t.key for t in all_tasks()}:
        raise ValueError(f"unknown LIBERO-Cross10 task {record['task']!r}")
    trial = record["trial"]
    if isinstance(trial, bool) or not isinstance(trial, int) or not 0 <= trial < INIT_STATES_PER_TASK:
        raise ValueError(f"trial must be an integer in [0, {INIT_STATES_PER_TASK}), got {trial!r}")
    if not isinstance(record["success"], bool):
        raise ValueError(f"success must be true or false, got {record['success']!r}")
    slowdown = record.get("slowdown", 1.0)
    if isinstance(slowdown, bool) or not isinstance(slowdown, (int, float)) or not 1.0 <= slowdown < math.inf:
        raise ValueError(f"slowdown must be a finite number >= 1, got {slowdown!r}")
    if not isinstance(record.get("checkpoint", ""), str):
        raise ValueError(f"checkpoint must be a string, got {record['checkpoint']!r}")
    return record


def read_results(path: str | Path) -> list[dict]:
    """Episodes of a results file, each record validated; the last record of a (method, robot,
    task, trial) wins. A cut-off last line (a run killed mid-write) is skipped with a warning."""
    text = Path(path).read_text()
    lines = text.splitlines()
    episodes = {}
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = validate_record(json.loads(line))
        except json.JSONDecodeError as err:
            if number == len(lines) and not text.endswith("\n"):
                logger.warning("%s:%d: a cut-off last record (a run killed while writing it) is skipped", path, number)
                continue
            raise ValueError(f"{path}:{number}: not a LIBERO-Cross10 episode record ({err}): {line[:120]}") from err
        except ValueError as err:
            raise ValueError(f"{path}:{number}: not a LIBERO-Cross10 episode record ({err}): {line[:120]}") from err
        episodes[(record["method"], record["robot"], record["task"], record["trial"])] = record
    return list(episodes.values())


def repair_results(path: Path) -> None:
    """Cut a results file's unfinished last line (a run killed while writing it), with a warning, so
    that appended records start on a line of their own."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        logger.warning("%s: cut-off last record removed (%d bytes, a run killed while writing it)", path, len(data) - keep)
        path.write_bytes(data[:keep])


def _rate(outcomes: list[bool]) -> dict:
    n, k = len(outcomes), sum(outcomes)
    low, high = wilson_interval(k, n)
    return {"episodes": n, "successes": k, "success": 100.0 * k / n if n else None, "wilson95": [100.0 * low, 100.0 * high]}


def build_report(episodes: list[dict]) -> dict:
    """Per method: targets, groups, mean over targets, source, suites, and the target x task matrix."""
    task_group = {t.key: t.group for t in all_tasks()}
    by_method: dict[str, list[dict]] = defaultdict(list)
    for e in episodes:
        if e["task"] not in task_group:
            raise ValueError(f"unknown LIBERO-Cross10 task {e['task']!r} in results")
        by_method[e["method"]].append(e)
    targets = target_embodiment_names()
    report = {}
    for method, eps in sorted(by_method.items()):
        per_robot = defaultdict(list)
        slowdowns = defaultdict(list)
        per_cell = defaultdict(list)
        per_suite = defaultdict(list)
        for e in eps:
            per_robot[e["robot"]].append(e["success"])
            if "slowdown" in e:
                slowdowns[e["robot"]].append(float(e["slowdown"]))
            per_cell[(e["robot"], e["task"])].append(e["success"])
            if e["robot"] != SOURCE_EMBODIMENT:
                per_suite[task_group[e["task"]]].append(e["success"])
        target_rates = {r: _rate(per_robot[r]) for r in targets if r in per_robot}
        groups = {}
        for g in REPORT_GROUPS:
            members = [target_rates[r]["success"] for r in targets if r in target_rates and load_embodiment(r).group == g]
            groups[g] = sum(members) / len(members) if members else None
        means = [v["success"] for v in target_rates.values()]
        report[method] = {
            "targets": target_rates,
            "groups": groups,
            "mean_over_targets": sum(means) / len(means) if means else None,
            "pooled_targets": _rate([s for r in targets for s in per_robot.get(r, [])]),
            "source": _rate(per_robot[SOURCE_EMBODIMENT]) if SOURCE_EMBODIMENT in per_robot else None,
            "suites": {g: _rate(per_suite[g]) for g in SUITE_GROUPS if g in per_suite},
            "matrix": {f"{r}|{t}": 100.0 * sum(v) / len(v) for (r, t), v in sorted(per_cell.items())},
            # control periods per env step, mean over the robot's episodes (1: no time scaling)
            "slowdown": {r: sum(v) / len(v) for r, v in slowdowns.items()},
        }
    return report


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.1f}"


def report_markdown(report: dict) -> str:
    targets = target_embodiment_names()
    ordered = [r for g in REPORT_GROUPS for r in targets if load_embodiment(r).group == g]
    head = "| Method | " + " | ".join(load_embodiment(r).display_name for r in ordered) + " | Mean | Franka (source) |"
    lines = ["## Zero-shot success per target (%)", "", head, "|" + "---|" * (len(ordered) + 3)]
    for method, m in report.items():
        cells = [_fmt(m["targets"].get(r, {}).get("success")) for r in ordered]
        source = m["source"]["success"] if m["source"] else None
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {_fmt(m['mean_over_targets'])} | {_fmt(source)} |")
    lines += ["", "## Slow-down per target (control periods per env step, mean over episodes; 1: none)", "",
              head.replace(" | Mean |", " |"), "|" + "---|" * (len(ordered) + 2)]
    for method, m in report.items():
        slow = m.get("slowdown", {})
        cells = ["-" if r not in slow else f"{slow[r]:.2f}" for r in ordered]
        lines.append(f"| {method} | " + " | ".join(cells) + " | " + ("-" if SOURCE_EMBODIMENT not in slow else f"{slow[SOURCE_EMBODIMENT]:.2f}") + " |")
    lines += ["", "## Group means (%)", "", "| Method | " + " | ".join(g.capitalize() for g in REPORT_GROUPS) + " |",
              "|" + "---|" * (len(REPORT_GROUPS) + 1)]
    for method, m in report.items():
        lines.append(f"| {method} | " + " | ".join(_fmt(m["groups"][g]) for g in REPORT_GROUPS) + " |")
    lines += ["", "## Per suite, pooled over targets (%, 95% Wilson interval)", "", "| Method | Suite | Episodes | Success | 95% CI |", "|---|---|---|---|---|"]
    for method, m in report.items():
        for g, s in m["suites"].items():
            lines.append(f"| {method} | {g} | {s['episodes']} | {_fmt(s['success'])} | {s['wilson95'][0]:.1f}-{s['wilson95'][1]:.1f} |")
    return "\n".join(lines) + "\n"


NOT_EVALUATED = "not evaluated"


def draw_success_matrix(ax, grid, row_labels: list[str], col_labels: list[str], texts=None, cmap: str = "viridis"):
    """Success (%) per cell on ``ax``; NaN cells were not evaluated: grey and labelled so (never drawn
    as 0). ``texts[i][j]`` is written on evaluated cells (default: the rate). Returns the image."""
    import matplotlib
    import numpy as np

    grid = np.asarray(grid, dtype=float)
    image = ax.imshow(np.ma.masked_invalid(grid), cmap=matplotlib.colormaps[cmap].with_extremes(bad="#d0d0d0"),
                      vmin=0, vmax=100, aspect="auto")
    for i, j in np.ndindex(grid.shape):
        if np.isnan(grid[i, j]):
            ax.text(j, i, NOT_EVALUATED.replace(" ", "\n"), ha="center", va="center", fontsize=6, color="#555555")
        else:
            r, g, b, _ = image.cmap(image.norm(grid[i, j]))
            ax.text(j, i, f"{grid[i, j]:.0f}" if texts is None else texts[i][j], ha="center", va="center", fontsize=7,
                    color="black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white")  # legible on the cell's colour
    ax.set_xticks(range(len(col_labels)), col_labels, rotation=35, ha="right")
    ax.set_yticks(range(len(row_labels)), row_labels)
    return image


def suites_figure(report: dict):
    """Per-suite success pooled over targets, one bar group per method with its 95% Wilson interval;
    a suite a method was not evaluated on is written "not evaluated" in its slot, not drawn as 0."""
    import matplotlib.pyplot as plt
    import numpy as np

    suites = list(SUITE_GROUPS)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    width = 0.8 / max(len(report), 1)
    for i, (method, m) in enumerate(report.items()):
        x = np.arange(len(suites)) + i * width
        done = [k for k, g in enumerate(suites) if g in m["suites"]]
        rates = [m["suites"][suites[k]]["success"] for k in done]
        low = [r - m["suites"][suites[k]]["wilson95"][0] for r, k in zip(rates, done)]
        high = [m["suites"][suites[k]]["wilson95"][1] - r for r, k in zip(rates, done)]
        ax.bar(x[done], rates, width, yerr=[low, high], capsize=3, label=method)
        for k in set(range(len(suites))) - set(done):
            ax.text(x[k], 2, NOT_EVALUATED, rotation=90, ha="center", va="bottom", fontsize=8, color="#555555")
    ax.set_xticks(np.arange(len(suites)) + width * (len(report) - 1) / 2, suites)
    ax.set_xlim(-0.6, len(suites) - 0.4 + width * (len(report) - 1))  # every suite's slot, evaluated or not
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.legend()
    fig.tight_layout()
    return fig


def write_report(results: str | Path | list[dict], output_dir: str | Path) -> dict:
    """Write ``report.json``, ``report.md``, ``suites.png`` and ``heatmap_<method>.png`` into ``output_dir``,
    from a results file or its records."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    report = build_report(results if isinstance(results, list) else read_results(results))
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(report_markdown(report))
    fig = suites_figure(report)
    fig.savefig(out / "suites.png", dpi=120)
    plt.close(fig)
    robots, tasks = target_embodiment_names(), [t.key for t in all_tasks()]
    for method, m in report.items():
        grid = np.full((len(robots), len(tasks)), np.nan)
        for key, v in m["matrix"].items():
            r, t = key.split("|")
            if r in robots:
                grid[robots.index(r), tasks.index(t)] = v
        fig, ax = plt.subplots(figsize=(10, 5.5))
        image = draw_success_matrix(ax, grid, robots, [t.removeprefix("cross_") for t in tasks])
        fig.colorbar(image, ax=ax, label="success (%)")
        ax.set_title(f"{method}: zero-shot success per target and task (grey: {NOT_EVALUATED})")
        fig.tight_layout()
        fig.savefig(out / f"heatmap_{method}.png", dpi=120)
        plt.close(fig)
    return report

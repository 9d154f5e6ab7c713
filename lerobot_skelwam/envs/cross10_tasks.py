"""The ten LIBERO-Cross10 tasks and the paired-trial protocol (paper, Sec. IV-A/B).

Tasks: Spatial 0, 2, 3 (``cross_spatial``), Object 0, 2, 3 (``cross_object``), Goal 5, 8
(``cross_goal``), LIBERO-10 5, 8 (``cross_long``), with LIBERO's language, BDDL success
predicates, object reset states and episode lengths.

Paired trials: trial j (0-based) of a task starts from LIBERO init state j of that task, for
every robot and every method: the Panda from the whole (Panda-recorded) state, another arm from its
objects with its TCP at the Panda's start TCP pose (``libero_cross10``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from .._assets import check_libero_config

SUITE_GROUPS = {
    "cross_spatial": ("libero_spatial", (0, 2, 3)),
    "cross_object": ("libero_object", (0, 2, 3)),
    "cross_goal": ("libero_goal", (5, 8)),
    "cross_long": ("libero_10", (5, 8)),
}
# LeRobot's LIBERO episode lengths (steps at 20 Hz), per suite
EPISODE_LENGTHS = {"libero_spatial": 280, "libero_object": 280, "libero_goal": 300, "libero_10": 520}
TRIALS_PER_TASK = 10
INIT_STATES_PER_TASK = 50


@dataclass(frozen=True)
class Cross10Task:
    group: str  # cross_spatial | cross_object | cross_goal | cross_long
    suite: str  # LIBERO suite name
    task_id: int  # index in the suite

    @property
    def key(self) -> str:
        """``<group>_<task_id>``, e.g. ``cross_spatial_0``."""
        return f"{self.group}_{self.task_id}"

    @property
    def episode_length(self) -> int:
        return EPISODE_LENGTHS[self.suite]


def all_tasks() -> list[Cross10Task]:
    return [Cross10Task(g, suite, t) for g, (suite, ids) in SUITE_GROUPS.items() for t in ids]


def select_tasks(spec: str) -> list[Cross10Task]:
    """Tasks from a CLI string: ``all``, a group (``cross_goal``), task keys (``cross_goal_8``),
    comma-separated combinations of these."""
    tasks, known = [], {t.key: t for t in all_tasks()}
    for part in (p.strip() for p in spec.split(",") if p.strip()):
        if part == "all":
            tasks += all_tasks()
        elif part in SUITE_GROUPS:
            tasks += [t for t in all_tasks() if t.group == part]
        elif part in known:
            tasks.append(known[part])
        else:
            raise ValueError(f"unknown LIBERO-Cross10 task {part!r}; use 'all', one of {list(SUITE_GROUPS)} or one of {list(known)}")
    if not tasks:
        raise ValueError("no LIBERO-Cross10 task selected")
    return list(dict.fromkeys(tasks))


def init_state_index(trial: int) -> int:
    """LIBERO init-state index of paired trial ``trial`` (the identity, fixed)."""
    if not 0 <= trial < INIT_STATES_PER_TASK:
        raise ValueError(f"trial index must be in [0, {INIT_STATES_PER_TASK}), got {trial}")
    return trial


@dataclass(frozen=True)
class TaskFiles:
    language: str
    bddl_file: str
    init_states: object  # (N, state_dim) numpy array recorded with LIBERO's Panda


def task_files(task: Cross10Task) -> TaskFiles:
    """Language, BDDL path and init states of a task, from hf-libero's benchmark tables."""
    from libero.libero import benchmark, get_libero_path
    from lerobot.envs.libero import get_task_init_states

    check_libero_config()
    suite = benchmark.get_benchmark_dict()[task.suite]()
    info = suite.get_task(task.task_id)
    bddl = os.path.join(get_libero_path("bddl_files"), info.problem_folder, info.bddl_file)
    return TaskFiles(info.language, bddl, get_task_init_states(suite, task.task_id))

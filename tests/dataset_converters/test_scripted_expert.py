"""The scripted Franka expert in the real LIBERO-Cross10 scenes."""

import pytest

from lerobot_skelwam.dataset_converters.scripted_expert import OPEN, ScriptedExpert, UnsupportedTask
from lerobot_skelwam.envs.cross10_tasks import all_tasks, select_tasks

SEEDS = 5  # paired trials per task here; `skelwam-scripted-demos --episodes 10` gives the 10-seed table
LONG_SEEDS = 2  # the moka-pot task takes ~500 steps a trial


@pytest.mark.slow
@pytest.mark.parametrize("task", [t.key for t in all_tasks()])
def test_scripted_expert_solves_most_paired_trials(task):
    seeds = LONG_SEEDS if task == "cross_long_8" else SEEDS
    expert = ScriptedExpert(select_tasks(task)[0])
    try:
        results = [expert.rollout(trial) for trial in range(seeds)]
    finally:
        expert.close()
    successes = sum(ok for ok, _ in results)
    assert successes / seeds >= 0.5, f"{task}: {successes}/{seeds}"
    ok, demo = results[0]
    assert len(demo) == len(demo.states) == len(demo.obs["joint_states"]) and demo.init_state_index == 0
    assert demo.actions.shape[1] == 7 and abs(demo.actions[:, :6]).max() <= 1.0


def test_the_moka_pots_go_side_by_side_and_a_goal_without_a_strategy_is_declared_unsupported():
    """LIBERO-10's moka-pot task: the stove starts switched on, so the plan is the two pots, the
    farther first, each into its own slot of the cook region; a goal the expert has no strategy for
    (switching the stove off) raises UnsupportedTask."""
    expert = ScriptedExpert(select_tasks("cross_long_8")[0])
    try:
        expert.env.reset()
        scene = expert.env.scene
        assert scene._eval_predicate(["turnon", "flat_stove_1"])
        first, second = expert.plan()
        releases = [next(w.p for w in leg() if w.grip == OPEN and w.hold) for leg in (first, second)]  # where each opens
        assert abs(releases[0][0] - releases[1][0]) > 0.08  # slots 9 cm apart: a pot is 6.7 cm wide
        site = scene.sim.data.get_site_xpos("flat_stove_1_cook_region")
        assert all(abs(r[1] - site[1]) < 1e-9 for r in releases)
        scene.parsed_problem["goal_state"] = [["turnoff", "flat_stove_1"]]
        with pytest.raises(UnsupportedTask, match="cross_long_8: goal predicates"):
            expert.plan()
    finally:
        expert.close()

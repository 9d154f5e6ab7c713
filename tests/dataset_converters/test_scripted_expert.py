"""The scripted Franka expert in the real LIBERO-Cross10 scenes."""

import numpy as np
import pytest

from lerobot_skelwam.dataset_converters.scripted_expert import CLOSE, OPEN, ScriptedExpert, UnsupportedTask, tcp_rotation, thin_side_yaw
from lerobot_skelwam.envs.cross10_tasks import TRIALS_PER_TASK, all_tasks, select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

SEEDS = 3  # paired trials per task here (the expert solves 10/10 of each task's; `skelwam-scripted-demos --episodes 10`)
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
    farther first, each into its own slot of the cook region, more than 2 cm apart; a goal the
    expert has no strategy for (switching the stove off) raises UnsupportedTask."""
    expert = ScriptedExpert(select_tasks("cross_long_8")[0])
    try:
        expert.env.reset()
        scene = expert.env.scene
        assert scene._eval_predicate(["turnon", "flat_stove_1"])
        first, second = expert.plan()
        releases = [next(w.p for w in leg() if w.grip == OPEN and w.hold) for leg in (first, second)]  # where each opens
        lo, hi = expert._bounds("moka_pot_1")
        gap = abs(releases[0][0] - releases[1][0]) - (hi - lo)[0]  # between the pots, along the slots (x)
        assert gap > 0.02, f"the pots stand {1e3 * gap:.0f} mm apart"  # room for a pot held a centimetre off
        site = scene.sim.data.get_site_xpos("flat_stove_1_cook_region")
        assert all(abs(r[1] - site[1]) < 1e-9 for r in releases)
        scene.parsed_problem["goal_state"] = [["turnoff", "flat_stove_1"]]
        with pytest.raises(UnsupportedTask, match="cross_long_8: goal predicates"):
            expert.plan()
    finally:
        expert.close()


def _box_corners(width: float, length: float, turn: float) -> np.ndarray:
    """Corners (8, 3) of a width x length x 0.1 m box turned by ``turn`` (rad) about world z."""
    c, s = np.cos(turn), np.sin(turn)
    local = np.array([[x, y, z] for x in (-width / 2, width / 2) for y in (-length / 2, length / 2) for z in (0.0, 0.1)])
    return local @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T


def test_a_grasp_closes_across_the_thinnest_side_of_the_footprint():
    """A 29 x 114 mm footprint turned 50 deg is grasped across its 29 mm; one turned 2 deg (4 mm
    thinner than its world bounds) and an axis-aligned one keep the world-axis grasp."""
    yaw = thin_side_yaw(_box_corners(0.029, 0.114, np.radians(50)))
    across = np.ptp(_box_corners(0.029, 0.114, np.radians(50))[:, :2] @ tcp_rotation(yaw)[:2, 1])
    assert abs(np.degrees(yaw) + 40) <= 1 and across < 0.0295
    assert thin_side_yaw(_box_corners(0.030, 0.114, np.radians(2))) == np.pi / 2  # closes across world x
    assert thin_side_yaw(_box_corners(0.053, 0.036, 0.0)) == 0.0  # thinner along world y


def test_a_turned_book_is_grasped_across_its_thickness():
    """LIBERO-10's book stands turned 40 deg in trial 0: 29 mm thick but 93 mm across its thinner
    world axis, wider than the ViperX's open jaw (73 mm); the fingers close across its thickness."""
    expert = ScriptedExpert(select_tasks("cross_long_5")[0])
    try:
        expert.env.reset(options={"trial": 0})
        grasp = next(w for w in expert.plan() if w.grip == CLOSE)
        corners = expert._corners("black_book_1")
        across = np.ptp(corners[:, :2] @ tcp_rotation(grasp.yaw)[:2, 1])  # along the fingers' travel
        assert min(np.ptp(corners[:, 0]), np.ptp(corners[:, 1])) > 0.08 and across < 0.032, f"{1e3 * across:.0f} mm"
    finally:
        expert.close()


def _object_positions(env) -> np.ndarray:
    """(n, 3) positions of the scene's free-joint objects (world, m)."""
    model, data = env.sim.model._model, env.sim.data._data
    free = [j for j in range(model.njnt) if model.jnt_type[j] == 0]
    return np.stack([data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + 3] for j in free])


@pytest.mark.slow
def test_a_sampled_scene_is_no_evaluation_trial_is_reproducible_and_solved():
    """``--scenes sampled``: LIBERO's placement samplers draw the objects for the seed. The scene is none
    of the task's init states (some object 1 cm or more from where every init state has it), the same
    seed draws it again, and the expert solves it; its demo records no init state."""
    from lerobot_skelwam.dataset_converters.scripted_expert import SAMPLED_SCENE_SEED

    expert = ScriptedExpert(select_tasks("cross_spatial_0")[0], scene="sampled")
    try:
        env = expert.env
        env.reset(seed=SAMPLED_SCENE_SEED)
        sampled = _object_positions(env)
        env.reset(seed=SAMPLED_SCENE_SEED)
        assert np.abs(_object_positions(env) - sampled).max() < 1e-9
        trials = LiberoCross10Env("panda", select_tasks("cross_spatial_0")[0], cameras=False, hard_reset=False)
        try:
            for trial in range(TRIALS_PER_TASK):
                trials.reset(options={"trial": trial})
                assert np.abs(_object_positions(trials) - sampled).max() > 0.01, f"the sampled scene is trial {trial}'s"
        finally:
            trials.close()
        ok, demo = expert.rollout(0)
    finally:
        expert.close()
    assert ok and demo.init_state_index is None and demo.scene_seed == SAMPLED_SCENE_SEED

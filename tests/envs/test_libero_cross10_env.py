"""LIBERO-Cross10 env in real LIBERO scenes (MuJoCo, robosuite, hf-libero; assets from PyPI)."""

import numpy as np
import pytest

from lerobot_skelwam.embodiments import target_embodiment_names
from lerobot_skelwam.envs.cross10_tasks import all_tasks, select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

HOLD_STEPS = 20  # 1 s at 20 Hz


def _env(robot, task_key, action_type="native", **kw):
    return LiberoCross10Env(robot, select_tasks(task_key)[0], action_type=action_type, cameras=False, **kw)


def _hold_drift(env, action_type):
    p0, _ = env.tcp_pose_world()
    x0 = env.measured_configuration().numpy()
    hold = np.concatenate([x0, [1.0]]) if action_type == "native" else np.array([0, 0, 0, 0, 0, 0, -1.0])
    for _ in range(HOLD_STEPS):
        env.step(hold)
    return float(np.linalg.norm(env.tcp_pose_world()[0] - p0))


@pytest.mark.slow
@pytest.mark.parametrize(
    "robot,task",
    [(r, t.key) for r in target_embodiment_names() for t in all_tasks()],
)
def test_every_target_builds_resets_and_holds_in_every_task(robot, task):
    env = _env(robot, task)
    try:
        obs, info = env.reset()
        assert obs["skeleton_state"].shape == (25,) and np.isfinite(obs["skeleton_state"]).all()
        assert _hold_drift(env, "native") < 2e-3
    finally:
        env.close()


@pytest.mark.parametrize("robot", ["ur5e", "kuka_iiwa14"])
def test_zero_eef_delta_holds_and_eef_moves_in_the_commanded_direction(robot):
    env = _env(robot, "cross_spatial_0", "eef")
    try:
        env.reset()
        assert _hold_drift(env, "eef") < 2e-3
        p0, _ = env.tcp_pose_world()
        for _ in range(10):  # +x at 0.4 of LIBERO's 0.05 m per step
            env.step(np.array([0.4, 0, 0, 0, 0, 0, -1.0]))
        d = env.tcp_pose_world()[0] - p0
        assert d[0] > 0.03 and abs(d[1]) < 0.3 * d[0] and abs(d[2]) < 0.3 * d[0]
    finally:
        env.close()


def test_native_joint_targets_move_the_joint():
    env = _env("ur5e", "cross_spatial_0")
    try:
        env.reset()
        x0 = env.measured_configuration().numpy()
        target = x0.copy()
        target[0] += 0.2
        for _ in range(20):
            env.step(np.concatenate([target, [1.0]]))
        x1 = env.measured_configuration().numpy()
        assert x1[0] - x0[0] > 0.15 and np.abs(np.delete(x1 - x0, 0)).max() < 0.05
    finally:
        env.close()


def _object_qpos(env):
    model, data = env.sim.model._model, env.sim.data._data
    robot = env._env.env.robots[0]
    skip = set(robot.robot_joints) | set(robot.gripper_joints)
    return {model.joint(j).name: data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + 7].copy()
            for j in range(model.njnt) if model.jnt_type[j] == 0 and model.joint(j).name not in skip}


def test_objects_start_at_the_same_poses_on_every_robot_for_a_trial():
    poses = {}
    for robot in ("panda", "ur5e", "viperx_300s"):
        env = _env(robot, "cross_goal_8", num_steps_wait=0, trial=3)
        try:
            env.reset()
            poses[robot] = _object_qpos(env)
        finally:
            env.close()
    assert poses["panda"] and poses["panda"].keys() == poses["ur5e"].keys() == poses["viperx_300s"].keys()
    for name, q in poses["panda"].items():
        assert np.abs(poses["ur5e"][name] - q).max() < 1e-9 and np.abs(poses["viperx_300s"][name] - q).max() < 1e-9


def test_success_predicate_bowl_on_plate():
    env = _env("ur5e", "cross_goal_8")
    try:
        env.reset()
        assert not env._env.check_success()
        model, data = env.sim.model._model, env.sim.data._data
        bowl = next(model.joint(j) for j in range(model.njnt) if "bowl" in model.joint(j).name and model.jnt_type[j] == 0)
        plate = next(model.body(b) for b in range(model.nbody) if model.body(b).name.startswith("plate"))
        adr = model.jnt_qposadr[bowl.id]
        data.qpos[adr : adr + 3] = data.xpos[plate.id] + [0, 0, 0.03]
        data.qpos[adr + 3 : adr + 7] = [1, 0, 0, 0]
        env.sim.forward()
        hold = np.concatenate([env.measured_configuration().numpy(), [1.0]])
        for _ in range(15):
            _, reward, terminated, _, info = env.step(hold)
        assert info["is_success"] and terminated and reward == 1.0
    finally:
        env.close()

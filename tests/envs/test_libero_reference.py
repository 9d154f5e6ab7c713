"""LIBERO-Cross10's Panda against LeRobot's own ``libero`` env (lerobot.envs.libero.LiberoEnv, LIBERO's
OSC_POSE relative control, ``pixels_agent_pos``): same reset, same renders, same response to actions."""

import mujoco
import numpy as np
import pytest
import torch
from lerobot.envs.libero import LiberoEnv, _get_suite
from lerobot.processor.env_processor import LiberoProcessorStep

from lerobot_skelwam._assets import use_libero_assets
from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT
from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.envs.libero_cross10 import LiberoCross10Env

SIZE = 96  # pixels: both envs render the same cameras at this size
TRIAL, SEED = 2, 7


def _lerobot_state(obs: dict) -> np.ndarray:
    """LeRobot's 8-D observation.state of a LiberoEnv observation (its processor's own conversion)."""
    s = obs["robot_state"]
    quat = torch.as_tensor(s["eef"]["quat"], dtype=torch.float64)[None]
    return np.concatenate([s["eef"]["pos"], LiberoProcessorStep()._quat2axisangle(quat)[0].numpy(), s["gripper"]["qpos"]])


def _scene_poses(sim) -> np.ndarray:
    """Every body pose of the scene (positions and quaternions): objects and fixtures alike."""
    data = sim.data._data
    return np.concatenate([data.xpos.ravel(), data.xquat.ravel()])


def _rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1.0, 1.0)))


@pytest.fixture(scope="module", params=["cross_spatial_0", "cross_goal_5"])
def pair(request):
    task = select_tasks(request.param)[0]
    use_libero_assets()  # LeRobot's env reads LIBERO's assets where hf-libero finds them (offline: the PyPI packages)
    reference = LiberoEnv(_get_suite(task.suite), task.task_id, task.suite, obs_type="pixels_agent_pos", episode_index=TRIAL,
                          observation_height=SIZE, observation_width=SIZE)
    ours = LiberoCross10Env(SOURCE_EMBODIMENT, task, action_type="eef", observation_mode="native", trial=TRIAL,
                            observation_height=SIZE, observation_width=SIZE, render_profile="libero")
    try:
        yield reference, ours, reference.reset(seed=SEED)[0], ours.reset(seed=SEED)[0]
    finally:
        reference.close()
        ours.close()


def test_reset_matches_lerobot_libero_joints_objects_fixtures_tcp_and_state(pair):
    reference, ours, ref_obs, obs = pair
    assert np.abs(_scene_poses(ours.sim) - _scene_poses(reference._env.sim)).max() < 1e-9  # objects, fixtures, arm
    assert np.abs(obs["robot_state"]["joints"]["pos"] - ref_obs["robot_state"]["joints"]["pos"]).max() < 1e-9
    assert np.linalg.norm(ours.tcp_pose_world()[0] - _grip_site_now(ours.sim)) < 1e-6  # the registry TCP is LIBERO's grip site
    for key in ("pos", "quat", "mat"):
        assert np.abs(obs["robot_state"]["eef"][key] - ref_obs["robot_state"]["eef"][key]).max() < 1e-9, key
    assert np.abs(ours.libero_state() - _lerobot_state(ref_obs)).max() < 1e-6
    assert set(obs["pixels"]) == set(ref_obs["pixels"]) == {"image", "image2"}


def test_renders_match_lerobot_libero_at_an_identical_state(pair):
    reference, ours, _, _ = pair
    ours.set_sim_state(reference._env.sim.get_state().flatten(), 1.0)
    # robosuite renders in whichever GL context is current (its MjRenderContext.render does not make its
    # own current), and ours may be: with another scene's meshes uploaded, its images are another scene's
    reference._env.sim._render_context_offscreen.gl_ctx.make_current()
    raw = reference._env.env._get_observations(force_update=True)
    images = ours._observation()["pixels"]
    for camera, key in reference.camera_name_mapping.items():
        diff = np.abs(images[key].astype(float) - raw[camera].astype(float)).mean()
        assert diff < 0.5, f"{key}: mean difference {diff:.2f} grey levels"


def test_ten_random_actions_move_the_tcp_as_lerobot_libero_does(pair):
    reference, ours, _, _ = pair
    ours.set_sim_state(reference._env.sim.get_state().flatten(), 1.0)
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 7))
    for action in actions:
        ref_obs, *_ = reference.step(action)
        obs, *_ = ours.step(action)
    for a, b in ((obs, ref_obs), (_grip_site(ours.sim), _grip_site(reference._env.sim))):  # what the policy reads, what the sim holds
        assert np.linalg.norm(a["robot_state"]["eef"]["pos"] - b["robot_state"]["eef"]["pos"]) < 1e-3
        assert _rotation_angle(a["robot_state"]["eef"]["mat"], b["robot_state"]["eef"]["mat"]) < 0.01


def _grip_site_now(sim) -> np.ndarray:
    """The grip site's position (world, m) at the current joints (MuJoCo's data holds it from before the last substep)."""
    model = sim.model._model
    data = mujoco.MjData(model)
    data.qpos[:] = sim.data.qpos
    mujoco.mj_kinematics(model, data)
    return data.site("gripper0_grip_site").xpos.copy()


def _grip_site(sim) -> dict:
    data = sim.data._data
    site = data.site("gripper0_grip_site")
    return {"robot_state": {"eef": {"pos": site.xpos.copy(), "mat": site.xmat.reshape(3, 3).copy()}}}

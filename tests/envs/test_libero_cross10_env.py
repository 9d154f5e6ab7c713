"""LIBERO-Cross10 env in real LIBERO scenes (MuJoCo, robosuite, hf-libero; assets from PyPI)."""

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, target_embodiment_names
from lerobot_skelwam.envs.cross10_tasks import TRIALS_PER_TASK, all_tasks, select_tasks
from lerobot_skelwam.envs.libero_cross10 import ASSET_CACHE_MB, LiberoCross10Env
from lerobot_skelwam.envs.libero_robots import initial_configuration, panda_initial_tcp, panda_tcp
from lerobot_skelwam.envs.libero_scene import RobotBlock, panda_arm_joints
from lerobot_skelwam.envs.robosuite_models import Pose, mount_transform
from lerobot_skelwam.vision.mesh_simplification import from_simplified_file, visual_only_meshes
from lerobot_skelwam.vision.render_profile import render_profile

HOLD_STEPS = 20  # 1 s at 20 Hz


def _env(robot, task_key, action_type="native", **kw):
    return LiberoCross10Env(robot, select_tasks(task_key)[0], action_type=action_type, cameras=False, **kw)


def _hold_drift(env, action_type):
    p0, _ = env.tcp_pose_world()
    x0 = env.measured_configuration().numpy()
    hold = np.concatenate([x0, [1.0]]) if action_type == "native" else np.zeros(7)  # a zero delta, the jaw held
    for _ in range(HOLD_STEPS):
        env.step(hold)
    return float(np.linalg.norm(env.tcp_pose_world()[0] - p0))


def _start_offset(env, q_panda) -> tuple[float, float]:
    """Position (m) and rotation (rad) gap between the arm's TCP and where ``start_configuration`` puts
    it: the Panda's TCP at ``q_panda`` carrying the offset of the arm's initial configuration."""
    name = env.robot
    if name == SOURCE_EMBODIMENT:
        goal = panda_tcp(q_panda)
    else:
        e = env.embodiment
        p0, R0 = e.tcp_pose(initial_configuration(name))
        goal = mount_transform(e).inverse() * panda_tcp(q_panda) * panda_initial_tcp().inverse() * mount_transform(e) * Pose.of(p0.numpy(), R0.numpy())
    p, R = env.embodiment.tcp_pose(env.measured_configuration())
    R_goal = goal.matrix()[:3, :3]
    angle = np.arccos(np.clip((np.trace(R.numpy().T @ R_goal) - 1) / 2, -1, 1))
    return float(np.linalg.norm(p.numpy() - goal.pos)), float(angle)


FINGERTIP_TOLERANCE = 1.5e-3  # metres: every gripper's fingertips lie as far past its TCP as the Panda's


def _fingertip_reach(env) -> float:
    """How far (m) the gripper's collision geometry reaches past the TCP along the approach axis."""
    m, d = env.sim.model._model, env.sim.data._data
    p, R = env.tcp_pose_world()
    reach = -np.inf
    for g in range(m.ngeom):
        if not m.body(m.geom_bodyid[g]).name.startswith("gripper0_") or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = m.geom_dataid[g]
            local = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            local = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * m.geom_size[g]
        else:
            raise AssertionError(f"{env.robot}: gripper geom type {m.geom_type[g]} not measured here")
        points = d.geom_xpos[g] + local @ d.geom_xmat[g].reshape(3, 3).T
        reach = max(reach, float(((points - p) @ R[:, 2]).max()))
    return reach


# metres, radians from the start pose: the continuum arm's mount puts the Panda's start at its bend
# limits, so some trials' starts are only as near as its limits allow
START_TOLERANCE = {"feagine_a03": (0.04, 0.12)}


@pytest.mark.slow
@pytest.mark.parametrize("task", [t.key for t in all_tasks()])
def test_every_target_builds_resets_from_every_paired_init_and_holds(task):
    """Per task: the Panda and every target reset from the ten paired inits: objects and fixtures at the
    Panda's poses, the Panda at the init state's joints and every target with its TCP where the Panda's
    is (as its initial configuration reached it), touching nothing of the scene; then each holds still
    for 1 s."""
    reference = None
    for robot in [SOURCE_EMBODIMENT, *target_embodiment_names()]:
        env = _env(robot, task, num_steps_wait=0, hard_reset=False)
        try:
            poses = []
            for trial in range(TRIALS_PER_TASK):
                obs, info = env.reset()
                assert info["trial"] == trial and np.isfinite(obs["skeleton_state"]).all(), robot
                # the continuum arm's start is only as near as its bend limits allow: in cross_long_5 its
                # gripper rests on the desk caddy (docs/ceilings.md), so only its body is checked
                contacts = env.scene_contacts(gripper=robot not in START_TOLERANCE)
                assert not contacts, f"{robot} trial {trial}: touches the scene at its start: {contacts}"
                poses.append(_object_qpos(env))
                block = RobotBlock.of(env.sim.model._model, env.scene.robots[0])
                q_panda = panda_arm_joints(np.asarray(env._init_states[trial]), env.sim.model._model, block)
                gap, angle = _start_offset(env, q_panda)
                max_gap, max_angle = START_TOLERANCE.get(robot, (2e-3, 0.02))
                assert gap < max_gap and angle < max_angle, f"{robot} trial {trial}: starts {1e3 * gap:.1f} mm, {angle:.3f} rad from the Panda's TCP"
            reference = reference or poses
            for trial, (mine, panda) in enumerate(zip(poses, reference)):
                assert mine.keys() == panda.keys(), robot
                assert max(np.abs(mine[k] - panda[k]).max() for k in panda) < 1e-9, f"{robot} trial {trial}: objects differ from the Panda's"
            env.num_steps_wait = 10  # LIBERO's settling steps, then hold for 1 s
            env.reset()
            drift = _hold_drift(env, "native")
            assert drift < 2e-3, f"{robot}: TCP drifted {1e3 * drift:.2f} mm in 1 s under its current joint targets"
        finally:
            env.close()


PROBE_AXIS, PROBE_ACTION, PROBE_STEPS = 2, 0.5, 10  # +z at half of LIBERO's scale (0.025 m per step) for 0.5 s
PROBE_TOLERANCE = 0.2  # of the Panda's displacement under LIBERO's OSC


def _probe(env) -> tuple[np.ndarray, list]:
    """TCP displacement (world, m) after the probe from the start, and each step's decode status."""
    p0, _ = env.tcp_pose_world()
    action = np.zeros(7)
    action[PROBE_AXIS] = PROBE_ACTION
    statuses = [env.step(action)[4].get("decode_status") for _ in range(PROBE_STEPS)]
    return env.tcp_pose_world()[0] - p0, statuses


CLOSE_STEPS = 10


def _close_jaw(env) -> None:
    for _ in range(CLOSE_STEPS):
        env.step(np.array([0, 0, 0, 0, 0, 0, 1.0]))  # LIBERO's +1 closes


@pytest.fixture(scope="module")
def panda_probe():
    """The Panda's +z probe displacement (world, m) and its closed fingertips' reach past the TCP (m)."""
    env = _env(SOURCE_EMBODIMENT, "cross_spatial_0", "eef")
    try:
        env.reset()
        displacement = _probe(env)[0]
        _close_jaw(env)
        return displacement, _fingertip_reach(env)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot", target_embodiment_names())
def test_eef_actions_mean_on_every_arm_what_osc_makes_them_mean_on_the_panda(robot, panda_probe):
    """LIBERO's 7-D action on a target arm: a zero delta holds (with a zero gripper command holding the
    jaw), a +z probe moves the TCP as LIBERO's OSC_POSE moves the Panda's, within 20%, and the closed
    fingertips reach as far past the TCP as the Panda's (the skeleton's TCP is the same contact point)."""
    env = _env(robot, "cross_spatial_0", "eef")
    probe, fingertips = panda_probe
    try:
        env.reset()
        assert _hold_drift(env, "eef") < 2e-3
        d, statuses = _probe(env)
        along, reference = d[PROBE_AXIS], probe[PROBE_AXIS]
        assert abs(along / reference - 1) < PROBE_TOLERANCE, f"moved {1e3 * along:.1f} mm, the Panda {1e3 * reference:.1f} mm"
        assert np.abs(np.delete(d, PROBE_AXIS)).max() < PROBE_TOLERANCE * reference, f"moved {d}"
        assert statuses.count("reached") >= PROBE_STEPS - 2, statuses  # every step reports its IK outcome
        fingers_open = env._finger_state(env.sim.data.qpos, "pos")
        _close_jaw(env)
        fingers_closed = env._finger_state(env.sim.data.qpos, "pos")
        reach = _fingertip_reach(env)
        assert abs(reach - fingertips) < FINGERTIP_TOLERANCE, f"fingertips {1e3 * reach:.1f} mm past the TCP, the Panda's {1e3 * fingertips:.1f}"
        for bad in (np.nan, np.inf):  # refused before anything takes it: no goal kept, the jaw not touched
            for index in (PROBE_AXIS, 6):
                action = np.zeros(7)
                action[index] = bad
                with pytest.raises(ValueError, match="not finite"):
                    env.step(action)
        for _ in range(5):
            obs, *_ = env.step(np.zeros(7))  # 0 holds: the jaw does not open again (nor did the refused NaN touch it)
        fingers = env._finger_state(env.sim.data.qpos, "pos")
        assert obs["skeleton_state"][-1] == -1.0
        assert np.linalg.norm(fingers - fingers_open) >= np.linalg.norm(fingers_closed - fingers_open) - 1e-3 > 5e-3
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot", target_embodiment_names())
def test_native_targets_move_the_commanded_coordinate(robot):
    env = _env(robot, "cross_spatial_0")
    try:
        env.reset()
        x0 = env.measured_configuration().numpy()
        lower, upper = env.embodiment.position_limits.numpy()[0]
        step = 0.2 if upper - x0[0] > x0[0] - lower else -0.2  # away from the nearer limit
        target = x0.copy()
        target[0] += step
        with pytest.raises(ValueError, match="not finite"):  # a NaN jaw no longer closes the gripper
            env.step(np.concatenate([target, [np.nan]]))
        for _ in range(20):
            env.step(np.concatenate([target, [1.0]]))
        moved = env.measured_configuration().numpy() - x0
        assert moved[0] * np.sign(step) > 0.15 and np.abs(moved[1:]).max() < 0.05, moved
    finally:
        env.close()


def _object_qpos(env):
    """Free-joint object poses and fixture (cabinet, stove) body poses."""
    model, data = env.sim.model._model, env.sim.data._data
    robot = env._env.env.robots[0]
    skip = set(robot.robot_joints) | set(robot.gripper_joints)
    objects = {model.joint(j).name: data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + 7].copy()
               for j in range(model.njnt) if model.jnt_type[j] == 0 and model.joint(j).name not in skip}
    fixtures = {f.root_body: np.concatenate([data.body(f.root_body).xpos, data.body(f.root_body).xquat])
                for f in env._env.env.fixtures_dict.values()}
    return objects | fixtures


@pytest.fixture(scope="module")
def ur5e_goal_8():
    env = _env("ur5e", "cross_goal_8", num_steps_wait=0)
    yield env
    env.close()


def test_success_predicate_bowl_on_plate(ur5e_goal_8):
    env = ur5e_goal_8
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


def test_a_hard_reset_releases_the_old_scenes_renderer_before_it_compiles_the_new_scene(ur5e_goal_8, monkeypatch):
    """A hard reset (LIBERO's default) compiles a new scene; the renderer of the old one, which holds the
    old model, is closed first, so the two scenes' models are never held at once."""
    env = ur5e_goal_8
    env.reset()
    before = env.render()
    old_views, problem = env._views, env.scene
    assert old_views is not None and old_views.model is env.sim.model._model
    held_at_compile = []
    load_model = type(problem)._load_model

    def recording_load_model(self):
        held_at_compile.append(env._views)
        return load_model(self)

    monkeypatch.setattr(type(problem), "_load_model", recording_load_model)
    env.reset(options={"trial": env.current_trial})  # the same trial, so the same scene again
    assert held_at_compile == [None]
    after = env.render()
    assert env._views is not old_views and env._views.model is env.sim.model._model
    assert after.shape == before.shape


def _assert_drawn_from_simplified_meshes(env) -> None:
    model, budget = env.sim.model._model, render_profile(env.render_profile).max_mesh_triangles
    assert model.nmeshvert == model.mesh_vertnum.sum() < 100_000
    assert all(model.mesh_facenum[i] <= budget or from_simplified_file(model, i) for i in visual_only_meshes(model))


def test_every_scene_holds_only_simplified_visual_meshes_and_the_asset_cache_stays_small(ur5e_goal_8, tmp_path):
    """Under the ``fast`` profile every scene is compiled from simplified mesh files, the one LIBERO compiles
    while the env is built (through the problem class's XML hook) as well as each hard reset's: the
    compiled model's mesh arrays are as long as what it draws (simplifying in place left them full
    length, 0.6M vertices for this cell), each visual-only mesh is within the budget or came from such
    a file, and MuJoCo's asset cache (500 MiB by default, 170-270 MB of a LIBERO scene's files) stays
    within ``ASSET_CACHE_MB``. MuJoCo keeps no copy of a compiled scene's XML spec (83 MB of the UR10e's
    ``cross_long_8``). LIBERO's and robosuite's registries keep their own classes."""
    from libero.libero.envs.bddl_base_domain import TASK_MAPPING
    from robosuite.environments.base import REGISTERED_ENVS

    def assert_no_xml_spec_kept(model: mujoco.MjModel) -> None:
        with pytest.raises(mujoco.FatalError, match="No XML model loaded"):
            mujoco.mj_saveLastXML(str(tmp_path / "last.xml"), model)

    built = _env("ur5e", "cross_goal_8")
    try:
        built._ensure_env()
        _assert_drawn_from_simplified_meshes(built)
        assert_no_xml_spec_kept(built.sim.model._model)
        problem = type(built.scene).__mro__[1]
        assert TASK_MAPPING[problem.__name__.lower()] is REGISTERED_ENVS[problem.__name__] is problem
    finally:
        built.close()
    env = ur5e_goal_8
    env.reset()
    env.reset(options={"trial": env.current_trial})
    _assert_drawn_from_simplified_meshes(env)
    assert_no_xml_spec_kept(env.sim.model._model)
    cache = mujoco.mj_getCache()
    assert mujoco.mj_getCacheCapacity(cache) <= ASSET_CACHE_MB * 10**6
    assert 0 < mujoco.mj_getCacheSize(cache) <= ASSET_CACHE_MB * 10**6


def test_a_seeded_reset_is_reproducible_and_new_seeds_keep_the_paired_order(ur5e_goal_8):
    """A seed this env has seen repeats its reset exactly (trial, objects, fixtures, arm); new seeds, as
    ``lerobot-eval`` gives every reset, take the paired trials in order; ``options`` picks a trial."""
    env = ur5e_goal_8
    obs, info = env.reset(seed=11)
    first, scene = info["trial"], _object_qpos(env)
    assert [env.reset(seed=s)[1]["trial"] for s in (12, 13)] == [first + 1, first + 2]
    moved = _object_qpos(env)
    again, info_again = env.reset(seed=11)
    assert info_again == info
    assert max(np.abs(_object_qpos(env)[k] - scene[k]).max() for k in scene) < 1e-12
    assert max(np.abs(moved[k] - scene[k]).max() for k in scene) > 0.01  # the trials' scenes differ
    assert np.abs(again["skeleton_state"] - obs["skeleton_state"]).max() < 1e-12  # MuJoCo's warm start: 1e-16
    assert env.reset()[1]["trial"] == first + 3 and env.reset(options={"trial": 7})[1]["trial"] == 7
    with pytest.raises(ValueError, match="paired-trial index"):
        env.reset(options={"trial": -1})


def test_a_seed_gives_one_fixture_layout_with_or_without_hard_resets():
    """In ``cross_long_8`` LIBERO adds a stove-knob sampler at every hard reset and draws from all of them,
    which moved the stove with each reset (by 1-2 cm, for the same seed). Now a seed gives one scene:
    again after other resets, and the same without hard resets (the converters' envs)."""
    scenes = {}
    for hard in (True, False):
        env = _env(SOURCE_EMBODIMENT, "cross_long_8", num_steps_wait=0, hard_reset=hard)
        try:
            scenes[hard] = [(env.reset(seed=seed), _object_qpos(env))[1] for seed in (5, 6, 5)]
        finally:
            env.close()
    for first, other, again in scenes.values():
        assert max(np.abs(again[k] - first[k]).max() for k in first) < 1e-12
        assert np.abs(other["flat_stove_1_main"] - first["flat_stove_1_main"]).max() > 1e-3  # another seed, another layout
    assert max(np.abs(scenes[True][0][k] - scenes[False][0][k]).max() for k in scenes[True][0]) < 1e-12


def test_skeleton_states_hold_and_move_the_tcp_through_the_decoder():
    env = _env("ur5e", "cross_spatial_0", "skeleton")
    try:
        obs, _ = env.reset()
        z = obs["agent_pos"].copy()  # the feedback-rule state of the measured configuration
        p0, _ = env.tcp_pose_world()
        for _ in range(HOLD_STEPS):
            obs, _, _, _, info = env.step(z)
        assert info["decode_status"] == "reached" and np.linalg.norm(env.tcp_pose_world()[0] - p0) < 2e-3
        z_up = z.copy()
        z_up[17] += 0.05  # task-frame TCP z (metres: the env's task frame has unit scale)
        for _ in range(HOLD_STEPS):
            obs, _, _, _, info = env.step(z_up)
        d = env.tcp_pose_world()[0] - p0
        assert abs(d[2] - 0.05) < 5e-3 and np.abs(d[:2]).max() < 5e-3, d
        assert np.abs(obs["agent_pos"][15:18] - z_up[15:18]).max() < 5e-3  # measured TCP fed back
    finally:
        env.close()


def _fast_path(max_slowdown: int, steps: int = 6, step_m: float = 0.015):
    """JAKA mini2 in cross_spatial_0 driven along a straight horizontal TCP path across its base's
    direction (at a constant distance from it, which its searched mount leaves room for) at 0.3 m/s;
    returns the TCP's largest distance from the path (m), each step's info and whether it truncated."""
    env = _env("jaka_mini2", "cross_spatial_0", "skeleton", max_slowdown=max_slowdown, episode_length=3 * steps)
    try:
        obs, _ = env.reset()
        z0 = obs["agent_pos"].copy()
        base = env.task_frame.normalize_position(env.T_world_base[:3, 3]).numpy()
        d = base - z0[15:18]
        d = np.array([-d[1], d[0], 0.0]) / np.linalg.norm(d[:2])
        infos, off, truncated = [], [], False
        for k in range(1, steps + 1):
            z = z0.copy()
            z[15:18] += k * step_m * d
            obs, _, _, truncated, info = env.step(z)
            infos.append(info)
            rel = obs["native_state"][6:9] - z0[15:18]
            off.append(np.linalg.norm(rel - (rel @ d) * d))
        return max(off), infos, truncated
    finally:
        env.close()


def test_the_skeleton_interface_slows_a_fast_path_down_instead_of_cutting_its_corner():
    """Through the env (MuJoCo, the joint controller): the JAKA's velocity limits hold a 1.5 cm step
    back; unscaled, the TCP leaves the path by several mm, time-scaled it stays within 2 mm, and
    LIBERO's horizon counts the control periods the slow-down took."""
    off_plain, plain, _ = _fast_path(max_slowdown=1)
    off_scaled, scaled, truncated = _fast_path(max_slowdown=4)
    assert all(i["decode_slowdown"] == 1 for i in plain) and any(i["decode_velocity_limited"] for i in plain)
    assert any(i["decode_slowdown"] > 1 for i in scaled)
    assert off_scaled < 2e-3 and off_plain > 2 * off_scaled, (off_scaled, off_plain)
    assert scaled[-1]["control_periods"] == sum(i["decode_slowdown"] for i in scaled) > len(scaled)
    assert truncated == (scaled[-1]["control_periods"] >= 18)


def test_a_libero_config_left_by_another_environment_is_named_with_the_fix(tmp_path):
    """hf-libero's config.yaml outlives the environment that wrote it; a stale one is refused by name."""
    (tmp_path / "config.yaml").write_text("".join(f"{k}: {tmp_path / 'gone' / k}\n" for k in
                                                  ("benchmark_root", "bddl_files", "init_states", "datasets", "assets")))
    code = ("from lerobot_skelwam.envs.cross10_tasks import select_tasks, task_files; "
            "task_files(select_tasks('cross_spatial_0')[0])")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "LIBERO_CONFIG_PATH": str(tmp_path)})
    assert run.returncode != 0
    assert "AssetNotFoundError" in run.stderr and str(tmp_path / "config.yaml") in run.stderr and "LIBERO_CONFIG_PATH" in run.stderr

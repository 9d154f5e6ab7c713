"""LIBERO-Cross10 as a gymnasium env: one registry embodiment in one LIBERO-Cross10 task.

Frames and units: the world is LIBERO's; the task frame F is axis-aligned at LIBERO's workspace
offset (the table top, or the floor for libero_object). Metres, radians; 20 Hz control.

Action interfaces (``action_type``):
- ``native``: arm coordinates (dof: joints, PCC parameters for the continuum arm) then the jaw
  command (+1 open, -1 closed), clipped to the position and velocity limits;
- ``skeleton``: one 25-D canonical state per step (task frame), decoded by the embodiment's
  decoder from the measured configuration; the policy's action queue is the receding horizon
  (SkelWAM executes 10 of its 32 states) and the observed state follows the feedback rule;
- ``eef``: LIBERO's 7-D delta-EEF action (world-frame translation x 0.05 m, axis-angle x 0.5 rad,
  gripper -1 open / +1 close, robosuite's OSC_POSE scaling) accumulated on a goal pose that stays
  within 5 cm of the measured TCP, realised by the EEF-only decoder.
Every interface ends in joint targets for robosuite's joint-position controller.

Observations: ``pixels`` by ``observation_mode``: ``canonical`` gives ``external`` and ``wrist``
(robot hidden, skeleton drawn; ``lerobot_skelwam.vision.SceneViews``), ``native`` the native
agent-view and eye-in-hand renders (``camera_name_mapping``), ``both`` all four. LeRobot's LIBERO
processor turns every image by 180 degrees: native images come in LIBERO's own layout (rows
bottom-up, so policies see what LeRobot's LIBERO datasets hold: ``libero_policy_image``),
canonical views turned by 180 degrees, so policies see them upright (as the physical pipeline and
the converted datasets give them), ``skeleton_state``
(25-D canonical state; also ``agent_pos``, i.e. ``observation.state``, except for ``eef``),
``native_state`` (arm coordinates, TCP position and quaternion (w, x, y, z; w >= 0) in F, jaw)
and, for ``eef``, LIBERO's ``robot_state`` layout with the target's TCP, so that LeRobot's LIBERO
processor gives LIBERO-trained policies the state they expect.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import torch
from gymnasium import spaces

from .._assets import use_libero_assets
from ..decoders import DecoderConfig, make_decoder, next_policy_state
from ..embodiments import SOURCE_EMBODIMENT, ContinuumEmbodiment, load_embodiment
from ..skeleton.canonical_state import STATE_DIM
from ..skeleton.task_frame import TaskFrame
from .cross10_tasks import Cross10Task, init_state_index, task_files
from .libero_robots import initial_configuration, register_libero_robot
from ..vision import SceneViews
from ..vision.render_profile import DEFAULT_RENDER_PROFILE
from ..vision.render_profile import render_profile as get_render_profile
from .robosuite_models import ROOT_BODY, base_pose_in_world

ACTION_TYPES = ("native", "skeleton", "eef")
OBSERVATION_MODES = ("canonical", "native", "both")
CANONICAL_VIEWS = ("external", "wrist")
AGENT_VIEW, WRIST_VIEW = "agentview", "robot0_eye_in_hand"
DEFAULT_CAMERA_MAPPING = {f"{AGENT_VIEW}_image": "native_external", f"{WRIST_VIEW}_image": "native_wrist"}
JOINT_KP = 300.0  # joint-position controller stiffness (robosuite scales it by the mass matrix)
SCENE_SEED = 0  # NumPy seed of paired trial 0's fixture placement; trial j uses SCENE_SEED + j
EEF_GOAL_LEAD = 0.05  # metres: how far the eef interface's goal may run ahead of the measured TCP
_IDENTITY_SCALE = 100.0  # controller input/output range: deltas pass through unscaled
_PREFIX = "robot0_"


def libero_policy_image(upright: np.ndarray) -> np.ndarray:
    """A native LIBERO camera image (H, W, 3), row 0 at the top, as a LeRobot policy sees it after the
    LIBERO processor (LIBERO's bottom-up rows turned by 180 degrees: mirrored left-right), which
    is also the layout of LeRobot's LIBERO datasets."""
    return np.ascontiguousarray(upright[:, ::-1])


def image_keys(observation_mode: str, camera_name_mapping: dict[str, str] | None = None) -> list[str]:
    """Keys of ``pixels``: the canonical views, then the native ones, as ``observation_mode`` selects."""
    canonical = list(CANONICAL_VIEWS) if observation_mode != "native" else []
    native = list((camera_name_mapping or DEFAULT_CAMERA_MAPPING).values()) if observation_mode != "canonical" else []
    return canonical + native


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, sign fixed by w >= 0."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=np.float64).reshape(9))
    return -q if q[0] < 0 else q


def _axis_angle_matrix(v: np.ndarray) -> np.ndarray:
    q, R = np.zeros(4), np.zeros(9)
    angle = float(np.linalg.norm(v))
    mujoco.mju_axisAngle2Quat(q, v / angle if angle > 1e-12 else np.array([1.0, 0, 0]), angle)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


def _robosuite_render_option() -> mujoco.MjvOption:
    """The visibility options robosuite renders LIBERO with: visual meshes (group 1), no collision ones (group 0)."""
    option = mujoco.MjvOption()
    option.geomgroup[0], option.geomgroup[1] = 0, 1
    return option


@functools.cache
def _osc_pose_scale() -> tuple[float, float]:
    """robosuite's OSC_POSE output scale: metres and radians per unit of LIBERO's action."""
    import robosuite

    cfg = robosuite.load_controller_config(default_controller="OSC_POSE")
    return float(cfg["output_max"][0]), float(cfg["output_max"][3])


class LiberoCross10Env(gym.Env):
    """One embodiment (``robot``, a registry name) in one LIBERO-Cross10 task.

    Args:
        trial: paired-trial index of the first episode; each reset advances it by ``trial_stride``.
        observation_mode: ``canonical``, ``native`` or ``both`` (see the module docstring).
        observation_height, observation_width: camera image size (pixels); ``cameras=False`` renders none.
        hard_reset: LIBERO rebuilds the scene on every reset (its default); False only restores the state.
        render_profile: how images are rendered (``lerobot_skelwam.vision.render_profile``): ``fast``
            (the default) or ``libero`` (exactly as LIBERO renders, for policies trained on its data).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        robot: str,
        task: Cross10Task,
        action_type: str = "skeleton",
        observation_mode: str = "canonical",
        trial: int = 0,
        trial_stride: int = 1,
        episode_length: int | None = None,
        observation_height: int = 224,
        observation_width: int = 224,
        cameras: bool = True,
        camera_name_mapping: dict[str, str] | None = None,
        num_steps_wait: int = 10,
        control_freq: int = 20,
        decoder: str = "full",
        hard_reset: bool = True,
        render_profile: str = DEFAULT_RENDER_PROFILE,
    ):
        super().__init__()
        self.render_profile = get_render_profile(render_profile).name  # unknown names raise, listing the known ones
        if action_type not in ACTION_TYPES:
            raise ValueError(f"unknown action_type {action_type!r}; choose one of {ACTION_TYPES}")
        if observation_mode not in OBSERVATION_MODES:
            raise ValueError(f"unknown observation_mode {observation_mode!r}; choose one of {OBSERVATION_MODES}")
        self.observation_mode = observation_mode
        self.embodiment = load_embodiment(robot)
        self.robot, self.cross10_task, self.action_type = robot, task, action_type
        self.task = task.key  # LeRobot reads ``task`` and ``task_description`` from every sub-env
        self.trial, self.trial_stride = trial, trial_stride
        self.cameras, self.num_steps_wait, self.control_freq = cameras, num_steps_wait, control_freq
        self.observation_height, self.observation_width = observation_height, observation_width
        self.camera_name_mapping = camera_name_mapping or DEFAULT_CAMERA_MAPPING
        self.decoder_kind, self.hard_reset = decoder, hard_reset
        self._max_episode_steps = episode_length or task.episode_length
        files = task_files(task)
        self.task_description, self._bddl, self._init_states = files.language, files.bddl_file, files.init_states
        self._env = self.decoder = self._views = None
        self._resets, self._shown = 0, None  # _shown: (resets, steps) and the external view of that observation
        dof = self.embodiment.dof
        image = spaces.Box(0, 255, (observation_height, observation_width, 3), np.uint8)
        vector = lambda n: spaces.Box(-np.inf, np.inf, (n,), np.float64)  # noqa: E731
        obs = {"skeleton_state": vector(STATE_DIM), "native_state": vector(dof + 8)}
        if cameras:
            obs["pixels"] = spaces.Dict({name: image for name in self.image_keys})
        if action_type == "eef":
            obs["robot_state"] = spaces.Dict({
                "eef": spaces.Dict({"pos": vector(3), "quat": vector(4), "mat": spaces.Box(-np.inf, np.inf, (3, 3), np.float64)}),
                "gripper": spaces.Dict({"qpos": vector(2), "qvel": vector(2)}),
                "joints": spaces.Dict({"pos": vector(dof), "vel": vector(dof)}),
            })
        else:
            obs["agent_pos"] = vector(STATE_DIM)
        self.observation_space = spaces.Dict(obs)
        n_action = {"native": dof + 1, "skeleton": STATE_DIM, "eef": 7}[action_type]
        bound = 1.0 if action_type == "eef" else np.inf
        self.action_space = spaces.Box(-bound, bound, (n_action,), np.float32)

    # ---- simulation ------------------------------------------------------------------------
    def _ensure_env(self) -> None:
        if self._env is not None:
            return
        from libero.libero.envs.env_wrapper import ControlEnv

        use_libero_assets()
        key = "Panda" if self.robot == SOURCE_EMBODIMENT else register_libero_robot(self.robot)
        # LIBERO's OffScreenRenderEnv with robosuite's own offscreen context left out: SceneViews
        # renders every image, and building that unused context cost ~1 s per scene build
        env = ControlEnv(
            has_renderer=False,
            has_offscreen_renderer=False,
            bddl_file_name=self._bddl,
            robots=[key],
            controller="JOINT_POSITION",
            camera_heights=self.observation_height,
            camera_widths=self.observation_width,
            use_camera_obs=False,  # SceneViews renders every image
            control_freq=self.control_freq,
            hard_reset=self.hard_reset,
        )
        robot_config = env.env.robot_configs[0]
        n = len(self.embodiment.kinematic_joint_names)
        robot_config["controller_config"].update(
            input_max=_IDENTITY_SCALE, input_min=-_IDENTITY_SCALE, output_max=_IDENTITY_SCALE, output_min=-_IDENTITY_SCALE, kp=JOINT_KP
        )
        x0 = initial_configuration(self.robot) if self.robot != SOURCE_EMBODIMENT else None
        if x0 is not None:
            robot_config["initial_qpos"] = self.embodiment.kinematic_joint_positions(x0).numpy()
        if n != len(env.env.robots[0].robot_joints):
            raise RuntimeError(f"{self.robot}: robosuite arm has {len(env.env.robots[0].robot_joints)} joints, the embodiment {n}")
        # robots (and their controllers) are built from robot_configs only on a hard reset: rebuild once
        env.env.hard_reset = True
        env.reset()
        env.env.hard_reset = self.hard_reset
        self._env = env

    @property
    def image_keys(self) -> list[str]:
        return image_keys(self.observation_mode, self.camera_name_mapping)

    @property
    def sim(self):
        return self._env.env.sim

    @property
    def scene(self):
        """LIBERO's problem env of the current task (objects, fixtures, regions, success predicate)."""
        self._ensure_env()
        return self._env.env

    def _ensure_views(self) -> SceneViews:
        """The renderer of the current scene (a hard reset compiles a new model)."""
        model = self.sim.model._model
        if self._views is None or self._views.source_model is not model:
            if self._views is not None:
                self._views.close()
            root = f"{_PREFIX}base" if self.robot == SOURCE_EMBODIMENT else f"{_PREFIX}{ROOT_BODY}"
            self._views = SceneViews(model, root, AGENT_VIEW, WRIST_VIEW, self.observation_height, self.observation_width,
                                     option=_robosuite_render_option(), profile=self.render_profile)
        return self._views

    @property
    def eef_goal(self) -> tuple[np.ndarray, np.ndarray]:
        """The ``eef`` interface's accumulated goal: TCP position (3,) and rotation (3, 3), world."""
        return self._p_goal.copy(), self._R_goal.copy()

    def libero_state(self) -> np.ndarray:
        """LIBERO's 8-D ``observation.state`` of this robot: TCP position (world, m), TCP axis-angle
        (rad, quaternion w >= 0) and the first two finger joints, as LeRobot's LIBERO processor builds it."""
        p, R = self.tcp_pose_world()
        rotvec = np.zeros(3)
        mujoco.mju_quat2Vel(rotvec, _quat_wxyz(R), 1.0)
        return np.concatenate([p, rotvec, self._finger_state(self.sim.data.qpos, "pos")])

    def _finger_state(self, values: np.ndarray, kind: str) -> np.ndarray:
        """The first two gripper joints' positions or velocities (``kind`` pos | vel), zero-padded to two."""
        indexes = getattr(self.scene.robots[0], f"_ref_gripper_joint_{kind}_indexes")
        g = values[indexes][:2]
        return np.pad(g, (0, 2 - len(g)))

    def centerline_world(self) -> np.ndarray:
        """The measured configuration's six centerline samples (6, 3) in the world, metres."""
        T = self.T_world_base.numpy()
        return self.embodiment.centerline(self.measured_configuration()).numpy() @ T[:3, :3].T + T[:3, 3]

    def images(self) -> dict[str, np.ndarray]:
        """The ``pixels`` observation now, row 0 at the top (OpenCV layout)."""
        views, data = self._ensure_views(), self.sim.data._data
        out = {}
        if self.observation_mode != "native":
            p, R = self.tcp_pose_world()
            T_world_tcp = np.eye(4)
            T_world_tcp[:3, :3], T_world_tcp[:3, 3] = R, p
            out.update(views.views(data, self.centerline_world(), T_world_tcp, self._jaw))
        if self.observation_mode != "canonical":
            for camera, name in self.camera_name_mapping.items():
                out[name] = views.render(data, camera.removesuffix("_image"))
        external = out.get("external" if self.observation_mode != "native" else self.camera_name_mapping.get(f"{AGENT_VIEW}_image"))
        self._shown = ((self._resets, self._steps), external) if external is not None else None
        return out

    def _qpos_addresses(self, names) -> np.ndarray:
        model = self.sim.model._model
        return np.array([model.jnt_qposadr[model.joint(f"{_PREFIX}{n}").id] for n in names])

    def measured_configuration(self) -> torch.Tensor:
        """Arm coordinates (dof,) of the simulated robot (measured once per control step)."""
        return self._x_measured.clone()

    def _measure(self) -> None:
        q = self.sim.data.qpos[self._sim_qpos]
        self._x_measured = self.embodiment.coordinates_from_kinematic_joints(q, self._x_measured)

    def _transfer_objects(self, init_state: np.ndarray) -> np.ndarray:
        """A full sim state: the robot as it is, every other joint from a Panda-recorded LIBERO
        state. The Panda scene's qpos/qvel equal this scene's with the robot block (arm and
        gripper joints, contiguous) replaced by the Panda's 9 coordinates."""
        model = self.sim.model._model
        robot_robot = self._env.env.robots[0]
        joints = [model.joint(j).id for j in [*robot_robot.robot_joints, *robot_robot.gripper_joints]]
        qadr = sorted(int(model.jnt_qposadr[j]) for j in joints)
        vadr = sorted(int(model.jnt_dofadr[j]) for j in joints)
        if qadr != list(range(qadr[0], qadr[0] + len(qadr))) or vadr != list(range(vadr[0], vadr[0] + len(vadr))):
            raise RuntimeError("the robot's joints are not one contiguous block of the scene's state")
        state = self.sim.get_state().flatten()
        nq, nv = model.nq, model.nv
        panda_nq, panda_nv = nq - len(qadr) + 9, nv - len(vadr) + 9
        if init_state.shape[0] != 1 + panda_nq + panda_nv:
            raise RuntimeError(f"init state has {init_state.shape[0]} values, expected {1 + panda_nq + panda_nv} for this scene")
        p_qpos, p_qvel = init_state[1 : 1 + panda_nq], init_state[1 + panda_nq :]
        q0, v0 = qadr[0], vadr[0]
        qpos, qvel = state[1 : 1 + nq].copy(), state[1 + nq : 1 + nq + nv].copy()
        qpos[:q0], qpos[q0 + len(qadr) :] = p_qpos[:q0], p_qpos[q0 + 9 :]
        qvel[:v0], qvel[v0 + len(vadr) :] = p_qvel[:v0], p_qvel[v0 + 9 :]
        return np.concatenate([[init_state[0]], qpos, qvel])

    def _place_fixtures(self, trial: int) -> None:
        """Fixtures (cabinets, stoves) are body poses, not state: LIBERO samples them on every reset
        from NumPy's global generator, after the robot's own draws (one per joint). Re-sample them from
        a generator seeded by the paired trial, so every embodiment gets the same layout."""
        env = self._env.env
        state = np.random.get_state()
        np.random.seed(SCENE_SEED + init_state_index(trial))
        try:
            placements = env.placement_initializer.sample()
            placements = env.conditional_placement_initializer.sample(env.sim, placements)
            placements = env.conditional_placement_on_objects_initializer.sample(placements)
        finally:
            np.random.set_state(state)
        for pos, quat, obj in placements.values():
            if obj.name in env.fixtures_dict:
                body = env.sim.model.body_name2id(obj.root_body)
                env.sim.model.body_pos[body], env.sim.model.body_quat[body] = pos, quat

    def set_sim_state(self, state: np.ndarray, jaw: float) -> None:
        """Replay a recorded scene: the flattened MuJoCo state (time, qpos, qvel) of this scene and the
        jaw command then in effect (+1 open); after ``reset`` (which places the fixtures)."""
        self._env.set_init_state(np.asarray(state, dtype=np.float64))
        self._measure()
        self._jaw = 1.0 if jaw >= 0 else -1.0

    # ---- gym API ---------------------------------------------------------------------------
    def reset(self, seed=None, **kwargs):
        self._ensure_env()
        super().reset(seed=seed)
        self._env.reset()
        self._place_fixtures(self.trial)
        self._sim_qpos = self._qpos_addresses(self.embodiment.kinematic_joint_names)
        self._x_measured = None
        index = init_state_index(self.trial)
        self.current_trial = self.trial
        self.trial += self.trial_stride
        self._env.set_init_state(self._transfer_objects(np.asarray(self._init_states[index])))
        self._measure()
        workspace = np.asarray(self._env.env.workspace_offset, dtype=np.float64)
        self.task_frame = TaskFrame.from_position(workspace)
        # LIBERO's own Panda: its root body ``base`` coincides with link0, the registry's base frame
        root = f"{_PREFIX}base" if self.robot == SOURCE_EMBODIMENT else f"{_PREFIX}{ROOT_BODY}"
        self.T_world_base = torch.from_numpy(base_pose_in_world(self.sim.data._data, root))
        x = self.measured_configuration()
        self._x_command, self._jaw, self._intent = x, 1.0, None
        if self.decoder is None:  # the scene, and so the base pose and task frame, stay fixed across resets
            config = DecoderConfig(control_dt=1.0 / self.control_freq)
            kind = "eef" if self.action_type == "eef" else self.decoder_kind
            self.decoder = make_decoder(self.embodiment, kind, task_frame=self.task_frame, T_world_base=self.T_world_base, config=config, x_init=x)
        for _ in range(self.num_steps_wait):
            self._apply(self._x_command, self._jaw)
        self._p_goal, self._R_goal = self.tcp_pose_world(self._x_command)
        self._steps = 0
        self._resets += 1
        return self._observation(), {"is_success": False, "trial": self.current_trial}

    def _apply(self, x_target: torch.Tensor, jaw: float):
        """One control step towards arm coordinates ``x_target`` with jaw command ``jaw`` (+1 open)."""
        q_target = self.embodiment.kinematic_joint_positions(torch.as_tensor(x_target, dtype=torch.float64)).numpy()
        delta = q_target - self.sim.data.qpos[self._sim_qpos]
        self._env.step(np.concatenate([delta, [-float(np.sign(jaw) or 1.0)]]))
        self._measure()

    def _target_from_action(self, action: np.ndarray) -> tuple[torch.Tensor, float, Any]:
        x_now = self.measured_configuration()
        e = self.embodiment
        if self.action_type == "native":
            x = e.clip_step(torch.as_tensor(action[: e.dof], dtype=torch.float64), self._x_command, 1.0 / self.control_freq)
            return x, float(action[e.dof]), None
        if self.action_type == "skeleton":
            result = self.decoder.decode_state(action, x_now, self._x_command)
            self._intent = torch.as_tensor(action, dtype=torch.float64)
            return result.x, float(action[STATE_DIM - 1]), result
        dpos, drot = _osc_pose_scale()
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        # the deltas accumulate on a goal pose (a zero delta holds still, velocity-limited steps do not
        # bend the path), kept within EEF_GOAL_LEAD of the measured TCP so it never winds up
        p_now, _ = self.tcp_pose_world()
        p_goal = self._p_goal + dpos * a[:3]
        lead = p_goal - p_now
        if np.linalg.norm(lead) > EEF_GOAL_LEAD:
            p_goal = p_now + lead * (EEF_GOAL_LEAD / np.linalg.norm(lead))
        self._p_goal, self._R_goal = p_goal, _axis_angle_matrix(drot * a[3:6]) @ self._R_goal
        result = self.decoder.decode_pose(torch.from_numpy(self._p_goal), torch.from_numpy(self._R_goal), x_now, self._x_command)
        return result.x, -float(a[6]), result

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"{self.action_type} action for {self.robot} has shape {self.action_space.shape}, got {action.shape}")
        x, jaw, result = self._target_from_action(action)
        self._x_command, self._jaw = x, 1.0 if jaw >= 0 else -1.0
        self._apply(x, self._jaw)
        self._steps += 1
        success = bool(self._env.check_success())
        truncated = self._steps >= self._max_episode_steps
        info = {"is_success": success, "task": self.task, "trial": self.current_trial}
        if result is not None:
            info["decode_status"] = result.status.value
            info["decode_velocity_limited"] = result.velocity_limited
        return self._observation(), 0.0 if not success else 1.0, success, truncated, info

    # ---- observations ------------------------------------------------------------------------
    def tcp_pose_world(self, x: torch.Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) and rotation (3, 3) in the world at arm coordinates ``x`` (default: measured)."""
        p, R = self.embodiment.tcp_pose(self.measured_configuration() if x is None else x)
        T = self.T_world_base.numpy()
        return T[:3, :3] @ p.numpy() + T[:3, 3], T[:3, :3] @ R.numpy()

    def _observation(self) -> dict:
        x = self.measured_configuration()
        measured = self.embodiment.canonical_state(x, self._jaw, self.task_frame, self.T_world_base)
        policy_state = next_policy_state(measured, self._intent, isinstance(self.embodiment, ContinuumEmbodiment))
        p, R = self.tcp_pose_world()
        p_task = self.task_frame.vectors_to_task(torch.from_numpy(p) - self.task_frame.T_world_task[:3, 3]).numpy()
        R_task = self.task_frame.rotation_to_task(torch.from_numpy(R)).numpy()
        obs = {
            "skeleton_state": policy_state.numpy(),
            "native_state": np.concatenate([x.numpy(), p_task, _quat_wxyz(R_task), [self._jaw]]),
        }
        if self.cameras:
            obs["pixels"] = {name: np.ascontiguousarray(image[::-1, ::-1] if name in CANONICAL_VIEWS else image[::-1])
                             for name, image in self.images().items()}
        if self.action_type == "eef":
            q = _quat_wxyz(R)
            obs["robot_state"] = {
                "eef": {"pos": p, "quat": np.array([q[1], q[2], q[3], q[0]]), "mat": R},  # LIBERO: (x, y, z, w)
                "gripper": {"qpos": self._finger_state(self.sim.data.qpos, "pos"), "qvel": self._finger_state(self.sim.data.qvel, "vel")},
                "joints": {"pos": x.numpy(), "vel": np.zeros(self.embodiment.dof)},
            }
        else:
            obs["agent_pos"] = policy_state.numpy()
        return obs

    def render(self):
        """The external view (canonical unless ``observation_mode`` is native), upright: the last
        observation's when the state has not changed since (lerobot-eval renders after every step)."""
        if self._shown is not None and self._shown[0] == (self._resets, self._steps):
            return self._shown[1].copy()
        self._ensure_env()
        views = self._ensure_views()
        return views.external_view(self.sim.data._data, self.centerline_world(), self.observation_mode != "native")

    def close(self):
        if self._views is not None:
            self._views.close()
            self._views = None
        if self._env is not None:
            try:
                self._env.close()
            finally:
                self._env = None

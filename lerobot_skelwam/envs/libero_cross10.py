"""LIBERO-Cross10 as a gymnasium env: one registry embodiment in one LIBERO-Cross10 task.

Frames and units: the world is LIBERO's; the task frame F is axis-aligned at LIBERO's workspace
offset (the table top, or the floor for libero_object). Metres, radians; 20 Hz control.

Scenes: paired trial j loads LIBERO init state j. The Panda starts from it whole (objects and arm),
as in LeRobot's ``libero`` env; a target arm takes its objects and starts with its TCP where the
Panda's TCP is (``libero_robots.start_configuration``). Fixtures are placed as LIBERO places them
after ``env.seed(seed)`` with the reset's ``seed`` (default ``SCENE_SEED + j``), the same for every arm
(``libero_scene``), and as at an env's first reset: LIBERO's hard reset adds a sampler for each
articulated fixture to those of all earlier scenes, so in LeRobot's ``libero`` env ``cross_long_8``'s
stove moves with the number of resets before; here it does not (``_reset_sim``). A reset with a seed
the env has seen repeats that trial (``_take_trial``).

Action interfaces (``action_type``):
- ``native``: arm coordinates (dof: joints, PCC parameters for the continuum arm) then the jaw
  command (+1 open, -1 closed, 0 holds), clipped to the position and velocity limits;
- ``skeleton``: one 25-D canonical state per step (task frame), realised by the arm's
  ``SkeletonInterface`` (the embodiment's decoder from the measured configuration, time-scaled: a
  state the arm's velocity limits do not allow in one control period takes up to ``max_slowdown``
  periods along the same path); the policy's action queue is the receding horizon (SkelWAM
  executes 10 of its 32 states) and the observed state follows the feedback rule. The episode
  length counts control periods, so a slowed arm pays for its slowness within LIBERO's horizon;
- ``eef``: LIBERO's 7-D delta-EEF action (``libero_conventions``). The Panda runs LIBERO's own
  OSC_POSE controller; another arm solves IK for the OSC goal (its current TCP pose plus the delta)
  within its position limits and tracks the joints with OSC's stiffness and damping, so that the
  TCP follows a delta as OSC makes the Panda's follow it.
``native`` and ``skeleton`` (and ``eef`` on a target arm) end in joint targets for robosuite's
joint-position controller.

Observations: ``pixels`` by ``observation_mode``: ``canonical`` gives ``external`` and ``wrist``
(robot hidden, the policy state's skeleton drawn: z_bar of the feedback rule, whose body after the
first skeleton action is the intent's; ``lerobot_skelwam.vision.SceneViews``), ``native`` the native
agent-view and eye-in-hand renders under LeRobot's names (``image``, ``image2``;
``camera_name_mapping``), ``both`` all four. LeRobot's LIBERO processor turns every image by 180
degrees: native images come in LIBERO's own layout (rows bottom-up, so policies see what LeRobot's
LIBERO datasets hold: ``libero_policy_image``), canonical views turned by 180 degrees, so policies
see them upright (as the physical pipeline and the converted datasets give them); ``skeleton_state``
(25-D canonical state; also ``agent_pos``, i.e. ``observation.state``, except for ``eef``),
``native_state`` (arm coordinates, TCP position and quaternion (w, x, y, z; w >= 0) in F, jaw)
and, for ``eef``, LeRobot's ``robot_state`` (LIBERO's own for the Panda), which LeRobot's LIBERO
processor turns into the 8-D ``observation.state`` LIBERO-trained policies expect.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import gc
import hashlib
import json
import threading
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import torch
from gymnasium import spaces

from .._assets import use_libero_assets
from ..decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN, SkeletonInterface
from ..embodiments import SOURCE_EMBODIMENT, ContinuumEmbodiment, load_embodiment
from ..skeleton.canonical_state import STATE_DIM, jaw_state
from ..skeleton.task_frame import TaskFrame
from ..vision import SceneViews
from ..vision.render_profile import DEFAULT_RENDER_PROFILE
from ..vision.render_profile import render_profile as get_render_profile
from .cross10_tasks import Cross10Task, init_state_index, task_files
from .libero_conventions import (
    GRIPPER_OPEN,
    LEROBOT_CAMERA_MAPPING,
    compensate_joint_dynamics,
    held_jaw,
    libero_axis_angle,
    matrix_quat_wxyz,
    nearest_sign,
    osc_goal,
    osc_pose_config,
    panda_frames,
)
from .libero_robots import initial_configuration, panda_initial_joints, register_libero_robot, start_configuration
from .libero_scene import RobotBlock, panda_arm_joints, place_fixtures, state_with_robot
from .robosuite_models import ROOT_BODY, Pose, base_pose_in_world, mount_transform

ACTION_TYPES = ("native", "skeleton", "eef")
OBSERVATION_MODES = ("canonical", "native", "both")
CANONICAL_VIEWS = ("external", "wrist")
AGENT_VIEW, WRIST_VIEW = "agentview", "robot0_eye_in_hand"
DEFAULT_CAMERA_MAPPING = LEROBOT_CAMERA_MAPPING
JOINT_KP = 1000.0  # joint-position controller stiffness (robosuite scales it by the mass matrix): a 31 rad/s bandwidth
SCENES = ("init_state", "sampled")  # where a reset's objects come from (see LiberoCross10Env)
SCENE_SEED = 0  # fixture seed of paired trial 0 when reset is given none; trial j uses SCENE_SEED + j
ASSET_CACHE_MB = 128  # MuJoCo's asset cache per process (see _limit_asset_cache)
_TASK_MAPPING_LOCK = threading.Lock()  # LIBERO's problem classes are swapped while an env is built
_IDENTITY_SCALE = 100.0  # controller input/output range: deltas pass through unscaled
_PREFIX = "robot0_"
_DUMMY_ACTION = np.array([0, 0, 0, 0, 0, 0, GRIPPER_OPEN])  # LeRobot's get_libero_dummy_action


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
    """Unit quaternion (w, x, y, z) of a rotation matrix, sign fixed by w >= 0 (``native_state``)."""
    q = matrix_quat_wxyz(R)
    return -q if q[0] < 0 else q


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.array([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]])


@functools.cache
def _freeze_long_lived_objects() -> None:
    """Once per process, before its first scene: robosuite's ``MjSim.free`` runs a full garbage collection
    at every hard reset and close (0.28 s over the ~700k objects of LeRobot's and LIBERO's imports). The
    objects alive now (imports, mostly) go to the permanent generation (``gc.freeze``), so each of those
    collections scans only what came after, scenes included."""
    gc.collect()
    gc.freeze()


@functools.cache
def _limit_asset_cache() -> None:
    """Once per process, before its first scene: MuJoCo's asset cache (decoded meshes and textures,
    kept across compiles; 500 MiB by default) holds at most ``ASSET_CACHE_MB``. A LIBERO scene's files
    filled 170-270 MB of it, which every worker kept. At 128 MB a hard reset decodes again what the
    cache let go: at most 0.25 s more a reset, 78-208 MB less at the peak (UR5e, four tasks, five
    resets each; docs/scale.md). A smaller capacity set before is kept. The cache is emptied first:
    MuJoCo 3.3.7 can crash or hang trimming a filled cache to a smaller capacity."""
    cache = mujoco.mj_getCache()
    capacity = min(mujoco.mj_getCacheCapacity(cache), ASSET_CACHE_MB * 10**6)
    mujoco.mj_clearCache(cache)
    mujoco.mj_setCacheCapacity(cache, capacity)


@functools.cache
def _mujoco_library() -> ctypes.CDLL | None:
    """The MuJoCo C library the ``mujoco`` package itself loaded (its wheel bundles it beside the
    bindings), for a C function the bindings leave out; None if that package holds none."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) or sorted(folder.glob("libmujoco*.dylib"))
    return ctypes.CDLL(str(found[0])) if found else None


def _free_last_xml() -> None:
    """Free the spec MuJoCo keeps of the last XML it loaded (``mj_freeLastXML``; kept for
    ``mj_saveLastXML``, which nothing here calls, and replaced only at the next load). A LIBERO scene's
    holds every decoded mesh: 83 MB of a worker for UR10e ``cross_long_8``, held through the scene's
    life and beside the next scene's during its compile (docs/scale.md)."""
    if (library := _mujoco_library()) is not None:
        library.mj_freeLastXML()


@functools.cache
def _with_xml_hook(problem_class: type) -> type:
    """LIBERO problem class ``problem_class`` taking ``xml_processor`` (robosuite's XML hook, MJCF text ->
    MJCF text) as an argument, so that every scene it compiles goes through it, the one compiled while
    the env is built included: robosuite's ``set_xml_processor`` can only be called on a built env,
    after that first compile (which, from the full meshes, was a worker's peak: docs/scale.md). After
    each compile MuJoCo's copy of the scene's XML spec goes (``_free_last_xml``)."""

    def __init__(self, *args, xml_processor=None, **kwargs):
        self._first_xml_processor = xml_processor
        problem_class.__init__(self, *args, **kwargs)

    def _initialize_sim(self, xml_string=None):
        if self._xml_processor is None:  # robosuite's __init__ resets it before the first compile
            self.set_xml_processor(self._first_xml_processor)
        problem_class._initialize_sim(self, xml_string)
        _free_last_xml()

    # the same name: LIBERO checks the BDDL's problem name against it
    hooked = type(problem_class.__name__, (problem_class,), {"__init__": __init__, "_initialize_sim": _initialize_sim})
    from robosuite.environments.base import REGISTERED_ENVS

    REGISTERED_ENVS[problem_class.__name__] = problem_class  # robosuite's metaclass registered the subclass by that name
    return hooked


@contextlib.contextmanager
def _problem_class_with_xml_hook(bddl_file: str):
    """While LIBERO builds the env of ``bddl_file`` (``ControlEnv``, which takes the problem class from
    ``TASK_MAPPING`` by the BDDL's problem name): that class is ``_with_xml_hook``'s (one build at a
    time, so that threads building envs each restore LIBERO's own class)."""
    from libero.libero.envs.bddl_base_domain import TASK_MAPPING
    from libero.libero.envs.bddl_utils import get_problem_info

    name = get_problem_info(bddl_file)["problem_name"]
    with _TASK_MAPPING_LOCK:
        problem_class = TASK_MAPPING[name]
        TASK_MAPPING[name] = _with_xml_hook(problem_class)
        try:
            yield
        finally:
            TASK_MAPPING[name] = problem_class


def _robosuite_render_option() -> mujoco.MjvOption:
    """The visibility options robosuite renders LIBERO with: visual meshes (group 1), no collision ones (group 0)."""
    option = mujoco.MjvOption()
    option.geomgroup[0], option.geomgroup[1] = 0, 1
    return option


class LiberoCross10Env(gym.Env):
    """One embodiment (``robot``, a registry name) in one LIBERO-Cross10 task.

    Args:
        trial: paired-trial index of the first episode; each reset with a new (or no) seed advances it
            by ``trial_stride``; a seed used before repeats its trial, ``options={"trial": j}`` picks one.
        observation_mode: ``canonical``, ``native`` or ``both`` (see the module docstring).
        observation_height, observation_width: camera image size (pixels); ``cameras=False`` renders none.
        hard_reset: LIBERO rebuilds the scene on every reset (its default); False only restores the state.
        render_profile: how images are rendered (``lerobot_skelwam.vision.render_profile``): ``fast``
            (the default) or ``libero`` (exactly as LIBERO renders, for policies trained on its data).
        episode_log: a JSONL file each finished episode appends one line to: its trial, success, env
            steps, control periods and slow-down (periods per step), which ``lerobot-eval`` does not keep.
        scene: ``init_state`` (LIBERO's fixed init state of the paired trial: evaluation) or ``sampled``
            (the Panda only: the objects where LIBERO's own placement samplers put them for the reset
            seed, a scene no init state holds: training demonstrations).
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
        max_slowdown: int = DEFAULT_MAX_SLOWDOWN,
        hard_reset: bool = True,
        render_profile: str = DEFAULT_RENDER_PROFILE,
        episode_log: str | None = None,
        scene: str = "init_state",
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
        self._seed_trials: dict[int, int] = {}  # seed -> the paired trial its first reset took
        self.cameras, self.num_steps_wait, self.control_freq = cameras, num_steps_wait, control_freq
        self.observation_height, self.observation_width = observation_height, observation_width
        self.camera_name_mapping = camera_name_mapping or DEFAULT_CAMERA_MAPPING
        self.decoder_kind, self.max_slowdown, self.hard_reset = decoder, max_slowdown, hard_reset
        self.episode_log = Path(episode_log) if episode_log else None
        if scene not in SCENES:
            raise ValueError(f"unknown scene {scene!r}; choose one of {SCENES}")
        if scene == "sampled" and robot != SOURCE_EMBODIMENT:
            raise ValueError(f"scene='sampled' is for the source ({SOURCE_EMBODIMENT}) demonstrations; {robot} starts from "
                             "LIBERO's init states (scene='init_state')")
        self.scene_source = scene
        self.is_source = robot == SOURCE_EMBODIMENT
        self.osc = self.is_source and action_type == "eef"  # LIBERO's own controller drives the Panda
        self._max_episode_steps = episode_length or task.episode_length
        files = task_files(task)
        self.task_description, self._bddl, self._init_states = files.language, files.bddl_file, files.init_states
        self._env = self.interface = self._views = None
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

        _freeze_long_lived_objects()
        _limit_asset_cache()
        profile = get_render_profile(self.render_profile)
        use_libero_assets(profile.max_texture_size)
        key = "Panda" if self.is_source else register_libero_robot(self.robot)
        # the asset cache lets go of what was compiled before (the robot models' full meshes, which no scene reads)
        mujoco.mj_clearCache(mujoco.mj_getCache())
        # LIBERO's OffScreenRenderEnv with robosuite's own offscreen context left out: SceneViews
        # renders every image, and building that unused context cost ~1 s per scene build
        with _problem_class_with_xml_hook(self._bddl):
            env = ControlEnv(
                has_renderer=False,
                has_offscreen_renderer=False,
                bddl_file_name=self._bddl,
                robots=[key],
                controller="OSC_POSE" if self.osc else "JOINT_POSITION",
                camera_heights=self.observation_height,
                camera_widths=self.observation_width,
                use_camera_obs=False,  # SceneViews renders every image
                control_freq=self.control_freq,
                hard_reset=self.hard_reset,
                xml_processor=profile.prepare_xml,  # every scene, the first one too, from the profile's meshes
            )
        # the robot's controller and initial joints: in robot_configs, from which a hard reset rebuilds the
        # robot, and on the robot built already, whose every reset loads its controller anew (no rebuild here)
        robot_config, robot = env.env.robot_configs[0], env.env.robots[0]
        if not self.osc:
            osc = osc_pose_config()
            # eef on a target arm: OSC's stiffness and damping, so a joint goal is followed as OSC follows its pose goal
            kp, damping = (osc["kp"], osc["damping_ratio"]) if self.action_type == "eef" else (JOINT_KP, 1.0)
            gains = dict(input_max=_IDENTITY_SCALE, input_min=-_IDENTITY_SCALE, output_max=_IDENTITY_SCALE,
                         output_min=-_IDENTITY_SCALE, kp=kp, damping_ratio=damping)
            robot_config["controller_config"].update(gains)
            robot.controller_config.update(gains)
        if not self.is_source:
            robot_config["initial_qpos"] = robot.init_qpos = \
                self.embodiment.kinematic_joint_positions(initial_configuration(self.robot)).numpy()
        n = len(self.embodiment.kinematic_joint_names)
        if n != len(robot.robot_joints):
            raise RuntimeError(f"{self.robot}: robosuite arm has {len(robot.robot_joints)} joints, the embodiment {n}")
        self._env = env

    def _reset_sim(self) -> None:
        """LIBERO's reset, which builds the robot's controller anew (on a target arm one that cancels
        the arm's own joint damping and friction: ``compensate_joint_dynamics``). A hard reset compiles
        a new scene; the old scene's renderer (which holds its model) goes first, so that a process
        never holds two scenes' models. LIBERO appends the new scene's articulated-fixture samplers
        (a stove's knob in ``cross_long_8``) to those of every scene before and draws from them all, so
        a seed's fixture layout moved with each hard reset; the list is emptied first, and a seed gives
        one layout, the one LIBERO gives it at an env's first reset (with or without hard resets)."""
        if self.hard_reset:
            self._close_views()
            self.scene.object_property_initializers.clear()
        use_libero_assets(get_render_profile(self.render_profile).max_texture_size)  # the scene is built anew from them
        self._env.reset()
        if not self.is_source:
            compensate_joint_dynamics(self.scene.robots[0].controller)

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
        if self._views is None or self._views.model is not model:
            self._close_views()
            root = f"{_PREFIX}base" if self.robot == SOURCE_EMBODIMENT else f"{_PREFIX}{ROOT_BODY}"
            self._views = SceneViews(model, root, AGENT_VIEW, WRIST_VIEW, self.observation_height, self.observation_width,
                                     option=_robosuite_render_option(), profile=self.render_profile)
        return self._views

    def libero_state(self) -> np.ndarray:
        """LIBERO's 8-D ``observation.state`` of this robot, as LeRobot's LIBERO processor builds it from
        ``robot_state``: grip-site position (world, m), axis-angle of ``eef.quat`` (rad), two finger joints."""
        state = self.robot_state()
        return np.concatenate([state["eef"]["pos"], libero_axis_angle(state["eef"]["quat"]), state["gripper"]["qpos"]])

    def robot_state(self) -> dict:
        """LeRobot's LIBERO ``robot_state`` (``libero_conventions``): LIBERO's own values for the Panda;
        for another arm its TCP carrying the Panda's grip-site and ``right_hand`` frames, the quaternion
        continuous from the Panda's at the start of the trial."""
        data = self.sim.data
        if self.is_source:  # LIBERO's observation (robosuite samples it within the control step), as LeRobot's env reads it
            obs, controller = self._libero_obs, self.scene.robots[0].controller
            return {
                "eef": {"pos": obs[f"{_PREFIX}eef_pos"], "quat": obs[f"{_PREFIX}eef_quat"], "mat": np.array(controller.ee_ori_mat)},
                "gripper": {"qpos": obs[f"{_PREFIX}gripper_qpos"], "qvel": obs[f"{_PREFIX}gripper_qvel"]},
                "joints": {"pos": obs[f"{_PREFIX}joint_pos"], "vel": obs[f"{_PREFIX}joint_vel"]},
            }
        frames = panda_frames()
        pos, R = self.tcp_pose_world()
        self._quat_reference = nearest_sign(matrix_quat_wxyz(R @ frames.R_tcp_hand), self._quat_reference)
        return {
            "eef": {"pos": pos, "quat": _xyzw(self._quat_reference), "mat": R @ frames.R_tcp_site},
            "gripper": {"qpos": self._finger_state(data.qpos, "pos"), "qvel": self._finger_state(data.qvel, "vel")},
            "joints": {"pos": self.measured_configuration().numpy(), "vel": self._coordinate_velocity()},
        }

    def _finger_state(self, values: np.ndarray, kind: str) -> np.ndarray:
        """The first two gripper joints' positions or velocities (``kind`` pos | vel), zero-padded to two."""
        indexes = getattr(self.scene.robots[0], f"_ref_gripper_joint_{kind}_indexes")
        g = values[indexes][:2]
        return np.pad(g, (0, 2 - len(g)))

    def centerline_world(self) -> np.ndarray:
        """The six centerline samples (6, 3; world, metres) the canonical views draw: the policy
        state's (``SkeletonInterface.policy_centerline``), which is the measured configuration's
        until the first skeleton action."""
        return self.interface.policy_centerline(self.measured_configuration(), self._jaw).numpy()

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

    def _joint_addresses(self, names) -> tuple[np.ndarray, np.ndarray]:
        model = self.sim.model._model
        ids = [model.joint(f"{_PREFIX}{n}").id for n in names]
        return model.jnt_qposadr[ids], model.jnt_dofadr[ids]

    def measured_configuration(self) -> torch.Tensor:
        """Arm coordinates (dof,) of the simulated robot (measured once per control step)."""
        return self._x_measured.clone()

    def _measure(self) -> None:
        q = self.sim.data.qpos[self._sim_qpos]
        self._x_previous = self._x_measured
        self._x_measured = self.embodiment.coordinates_from_kinematic_joints(q, self._x_measured)

    def _coordinate_velocity(self) -> np.ndarray:
        """Arm coordinate velocities (dof,): the joints' for a jointed arm, over the last control step for the continuum arm."""
        if not isinstance(self.embodiment, ContinuumEmbodiment):
            return np.array(self.sim.data.qvel[self._sim_qvel])
        if self._x_previous is None:
            return np.zeros(self.embodiment.dof)
        return ((self._x_measured - self._x_previous) * self.control_freq).numpy()

    def set_sim_state(self, state: np.ndarray, jaw: float) -> None:
        """Replay a recorded scene: the flattened MuJoCo state (time, qpos, qvel) of this scene and the
        jaw state then in effect (+1 open); after ``reset`` (which places the fixtures)."""
        self._libero_obs = self._env.set_init_state(np.asarray(state, dtype=np.float64))
        self._measure()
        self._jaw = 1.0 if jaw >= 0 else -1.0
        self.interface.reset(self.measured_configuration(), self._jaw)  # a recorded state: z_bar = z

    def _start_state(self, init_state: np.ndarray) -> np.ndarray:
        """The sim state a trial starts from: LIBERO's init state for the Panda; for another arm its
        objects, with the arm at ``start_configuration`` of the Panda's recorded joints, jaw open."""
        if self.is_source:
            return init_state
        model, robot = self.sim.model._model, self.scene.robots[0]
        block = RobotBlock.of(model, robot)
        q_panda = panda_arm_joints(init_state, model, block)
        x = start_configuration(self.robot, q_panda)
        gripper = self.sim.data.qpos[block.q0 + len(robot.robot_joints) : block.q0 + block.nq]  # open, from the reset
        self._quat_reference = self._panda_hand_quat(q_panda)
        return state_with_robot(init_state, model, block, np.concatenate([self.embodiment.kinematic_joint_positions(x).numpy(), gripper]))

    def _panda_hand_quat(self, q_panda: np.ndarray) -> np.ndarray:
        """The quaternion (w, x, y, z; world) LIBERO's Panda reports in this scene's placement at joints ``q_panda``."""
        T = self._T_world_root()
        T_world_panda = Pose.of(T[:3, 3], T[:3, :3]) * mount_transform(self.embodiment).inverse()
        return (T_world_panda * Pose(np.zeros(3), panda_frames().hand_quat_wxyz(q_panda))).quat

    def _T_world_root(self) -> np.ndarray:
        """(4, 4) pose of the robot's root body, the registry's base frame (LIBERO's Panda: ``base`` = link0)."""
        root = f"{_PREFIX}base" if self.is_source else f"{_PREFIX}{ROOT_BODY}"
        return base_pose_in_world(self.sim.data._data, root)

    # ---- gym API ---------------------------------------------------------------------------
    def reset(self, seed=None, options=None):
        """One paired trial (``_take_trial``). ``seed`` seeds LIBERO's fixture placement as LeRobot's
        ``libero`` env does (``env.seed(seed)``), default ``SCENE_SEED + trial``; info gives both."""
        self._ensure_env()
        super().reset(seed=seed)
        self.current_trial = self._take_trial(seed, options)
        index = init_state_index(self.current_trial)
        self.scene_seed = scene_seed = SCENE_SEED + index if seed is None else int(seed)
        np.random.seed(scene_seed)  # LIBERO's env.seed: its reset samples from NumPy's global generator
        self._reset_sim()
        place_fixtures(self.scene, scene_seed)
        self._sim_qpos, self._sim_qvel = self._joint_addresses(self.embodiment.kinematic_joint_names)
        self._x_measured = self._x_previous = None
        # a sampled scene: the objects where LIBERO's reset just placed them (NumPy's generator, seeded above)
        init_state = self.sim.get_state().flatten() if self.scene_source == "sampled" else np.asarray(self._init_states[index])
        with self._libero_controller():
            self._libero_obs = self._env.set_init_state(self._start_state(init_state))
            self._measure()
            self._x_command, self._jaw = self.measured_configuration(), 1.0
            self._settle()
        workspace = np.asarray(self._env.env.workspace_offset, dtype=np.float64)
        self.task_frame = TaskFrame.from_position(workspace)
        self.T_world_base = torch.from_numpy(self._T_world_root())
        self._x_command = self.measured_configuration()
        if self.interface is None:  # the scene, and so the base pose and task frame, stay fixed across resets
            kind = "eef" if self.action_type == "eef" else self.decoder_kind
            # the centerline length is measured at the arm's fixed initial configuration, whatever the first trial
            x_init = torch.as_tensor(panda_initial_joints()) if self.is_source else initial_configuration(self.robot)
            self.interface = SkeletonInterface(self.embodiment, self.task_frame, 1.0 / self.control_freq, self.T_world_base,
                                               kind, x_init, self.max_slowdown)
        self.interface.reset(self._x_command, self._jaw)
        self._steps = self._env_steps = 0
        self._actions = hashlib.sha256()
        self._resets += 1
        return self._observation(), {"is_success": False, "trial": self.current_trial, "seed": scene_seed}

    def _take_trial(self, seed, options) -> int:
        """The paired trial a reset starts: ``options["trial"]`` when given; else the trial an earlier reset
        of this env with the same ``seed`` took, so that a seeded reset is reproducible; else the next in
        the paired order (``self.trial``, then advanced by ``trial_stride``, as LeRobot's ``libero`` env
        advances ``init_state_id``: ``lerobot-eval`` seeds every reset with a new seed)."""
        trial = (options or {}).get("trial")
        if trial is not None:
            if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or trial < 0:
                raise ValueError(f"options['trial'] must be a paired-trial index (an int >= 0), got {trial!r}")
            trial = int(trial)
        elif seed is not None and int(seed) in self._seed_trials:
            return self._seed_trials[int(seed)]
        else:
            trial, self.trial = self.trial, self.trial + self.trial_stride
        if seed is not None:
            self._seed_trials[int(seed)] = trial
        return trial

    @contextlib.contextmanager
    def _libero_controller(self):
        """The Panda under a joint interface: LIBERO's OSC_POSE (built before the init state is loaded,
        as LIBERO's reset builds it) for the init state and the settling steps, then the interface's
        controller again. LIBERO's first dummy step pulls the arm towards the pose the controller last
        saw, a few mm off the init state; so every interface starts where LeRobot's env and
        LIBERO-recorded demos start."""
        if not self.is_source or self.osc:
            yield
            return
        robot, problem = self.scene.robots[0], self.scene
        interface_config = robot.controller_config
        robot.controller_config = dict(osc_pose_config())
        robot._load_controller()
        problem._action_dim = robot.action_dim
        try:
            yield
        finally:
            robot.controller_config = interface_config
            robot._load_controller()
            problem._action_dim = robot.action_dim

    def _settle(self) -> None:
        """LeRobot's settling steps after a reset: LIBERO's dummy action for the Panda (under OSC_POSE,
        ``_libero_controller``), a target arm holding its start configuration."""
        for _ in range(self.num_steps_wait):
            if self.is_source:
                self._libero_obs, *_ = self._env.step(_DUMMY_ACTION)
            else:
                self._apply(self._x_command, self._jaw)
        self._measure()

    def _apply(self, x_target: torch.Tensor, jaw: float):
        """One joint-controller step towards arm coordinates ``x_target`` with jaw state ``jaw`` (+1 open)."""
        q_target = self.embodiment.kinematic_joint_positions(torch.as_tensor(x_target, dtype=torch.float64)).numpy()
        delta = q_target - self.sim.data.qpos[self._sim_qpos]
        self._libero_obs, *_ = self._env.step(np.concatenate([delta, [-jaw]]))  # robosuite's gripper: -1 opens
        self._measure()

    @property
    def decoder(self):
        """The arm's decoder (its ``SkeletonInterface``'s), from the first reset on."""
        return None if self.interface is None else self.interface.decoder

    def _step_sim(self, action: np.ndarray) -> tuple[int, dict]:
        """One action of any interface; returns the control periods it took and its decode facts for ``info``."""
        if self.osc:
            self._libero_obs, *_ = self._env.step(action)
            self._jaw = held_jaw(float(action[6]), self._jaw)
            self._measure()
            return 1, {}
        if self.action_type == "skeleton":
            step = self.interface.command(action, self.measured_configuration, self._apply)
            self._x_command, self._jaw = self.interface.x_command, step.jaw
            return step.slowdown, {"decode_status": step.status.value, "decode_velocity_limited": step.velocity_limited,
                                   "decode_slowdown": step.slowdown}
        x, self._jaw, result = self._target_from_action(action)
        self._x_command = x
        self._apply(x, self._jaw)
        facts = {} if result is None else {"decode_status": result.status.value, "decode_velocity_limited": result.velocity_limited}
        return 1, facts

    def _target_from_action(self, action: np.ndarray) -> tuple[torch.Tensor, float, Any]:
        """``native`` or ``eef`` on a target arm: arm coordinates to command, the jaw state after the
        action, and the decode result (None for native)."""
        x_now = self.measured_configuration()
        e = self.embodiment
        if self.action_type == "native":
            x = e.clip_step(torch.as_tensor(action[: e.dof], dtype=torch.float64), self._x_command, 1.0 / self.control_freq)
            return x, jaw_state(float(action[e.dof]), self._jaw), None
        # eef on a target arm: OSC's goal, reached by IK within the position limits; the joint
        # controller's OSC gains then bound how fast the arm gets there, as OSC bounds the Panda
        p_goal, R_goal = osc_goal(*self.tcp_pose_world(), action)
        target = self.decoder.targets.from_pose(torch.from_numpy(p_goal), torch.from_numpy(R_goal))
        result = self.decoder.decode_target(target, x_now, self._x_command, bound_velocity=False)
        return result.x, held_jaw(float(action[6]), self._jaw), result

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"{self.action_type} action for {self.robot} has shape {self.action_space.shape}, got {action.shape}")
        bad = np.flatnonzero(~np.isfinite(action))
        if bad.size:  # refused before any goal or jaw state takes it: the next finite action works as before
            raise ValueError(f"{self.action_type} action for {self.robot} is not finite at indices {bad.tolist()} "
                             f"({action[bad].tolist()}); refused, nothing applied")
        self._actions.update(action.tobytes())
        periods, facts = self._step_sim(action)
        self._steps += periods
        self._env_steps += 1
        success = bool(self._env.check_success())
        truncated = self._steps >= self._max_episode_steps
        if (success or truncated) and self.episode_log is not None:
            self._log_episode(success)
        info = {"is_success": success, "task": self.task, "trial": self.current_trial, "control_periods": self._steps, **facts}
        return self._observation(), 0.0 if not success else 1.0, success, truncated, info

    def _log_episode(self, success: bool) -> None:
        record = {"robot": self.robot, "task": self.task, "trial": self.current_trial, "seed": self.scene_seed, "success": success,
                  "env_steps": self._env_steps, "control_periods": self._steps, "slowdown": self._steps / self._env_steps,
                  "actions_sha256": self._actions.hexdigest()[:16]}  # the episode's actions as sent (float64): two runs compare
        self.episode_log.parent.mkdir(parents=True, exist_ok=True)
        with self.episode_log.open("a") as f:  # one whole line per episode
            f.write(json.dumps(record) + "\n")

    # ---- observations ------------------------------------------------------------------------
    def scene_contacts(self, gripper: bool = True) -> list[tuple[str, str]]:
        """(robot body, scene body) pairs in contact now: the arm, its mount or (with ``gripper``) its
        gripper touching the table, a fixture or an object."""
        m, d = self.sim.model._model, self.sim.data._data
        ours = (_PREFIX, "mount0_", "gripper0_") if gripper else (_PREFIX, "mount0_")
        robot = (_PREFIX, "mount0_", "gripper0_")
        pairs = []
        for i in range(d.ncon):
            a, b = (m.body(m.geom_bodyid[g]).name for g in (d.contact[i].geom1, d.contact[i].geom2))
            if a.startswith(robot) != b.startswith(robot):
                a, b = (a, b) if a.startswith(robot) else (b, a)
                if a.startswith(ours):
                    pairs.append((a, b))
        return pairs

    def tcp_pose_world(self, x: torch.Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) and rotation (3, 3) in the world at arm coordinates ``x`` (default: measured)."""
        p, R = self.embodiment.tcp_pose(self.measured_configuration() if x is None else x)
        T = self.T_world_base.numpy()
        return T[:3, :3] @ p.numpy() + T[:3, 3], T[:3, :3] @ R.numpy()

    def _observation(self) -> dict:
        x = self.measured_configuration()
        policy_state = self.interface.policy_state(x, self._jaw)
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
            obs["robot_state"] = self.robot_state()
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

    def _close_views(self) -> None:
        if self._views is not None:
            self._views.close()
            self._views = None

    def close(self):
        self._close_views()
        if self._env is not None:
            try:
                self._env.close()
            finally:
                self._env = None

"""``--env.type=libero_cross10``: LIBERO-Cross10 through LeRobot's env factory.

    lerobot-eval --policy.path=... --env.type=libero_cross10 --env.robot=ur5e --env.task=cross_spatial \\
        --env.action_type=eef --eval.n_episodes=10 --eval.batch_size=1

``robot`` and ``task`` take comma-separated lists (``task`` also ``all`` or task keys such as
``cross_goal_8``). ``create_envs`` returns ``{"<robot>-<group>": {task_id: VectorEnv}}``; sub-env
i of a task runs paired trials ``trial + i``, ``trial + i + n_envs``, ...

``render_profile`` (``fast`` | ``libero``, see ``lerobot_skelwam.vision.render_profile``) must be
the one the policy's training images were rendered with: run from ``lerobot-eval --policy.path=...``,
``create_envs`` refuses a checkpoint trained on another one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.env_processor import LiberoProcessorStep
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from ..decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN
from ..skeleton.canonical_state import STATE_DIM
from ..vision.render_profile import DEFAULT_RENDER_PROFILE, check_render_profile, checkpoint_config, render_profile
from .cross10_tasks import select_tasks

LIBERO_STATE_DIM = 8  # LeRobot's LIBERO state: eef position, axis-angle, two gripper joints


@EnvConfig.register_subclass("libero_cross10")
@dataclass
class LiberoCross10EnvConfig(EnvConfig):
    task: str = "all"
    robot: str = "ur5e"
    action_type: str = "skeleton"  # native | skeleton | eef
    observation_mode: str = "canonical"  # canonical (external, wrist) | native (camera_name_mapping) | both
    decoder: str = "full"  # skeleton decoding: full (TCP + centerline posture) or eef ("w/o D")
    max_slowdown: int = DEFAULT_MAX_SLOWDOWN  # skeleton: most control periods one state may take (time scaling)
    trial: int = 0  # first paired trial
    fps: int = 20
    episode_length: int | None = None  # default: LIBERO's per-suite length
    observation_height: int = 224
    observation_width: int = 224
    hard_reset: bool = True  # LIBERO's default; False restores the state without rebuilding the scene
    render_profile: str = DEFAULT_RENDER_PROFILE  # fast | libero (exactly as LIBERO renders)
    episode_log: str | None = None  # JSONL file: one line per finished episode (trial, success, steps, slow-down)
    camera_name_mapping: dict[str, str] | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        from ..embodiments import load_embodiment
        from .libero_cross10 import ACTION_TYPES, OBSERVATION_MODES, image_keys

        if self.action_type not in ACTION_TYPES:
            raise ValueError(f"env.action_type must be one of {ACTION_TYPES}, got {self.action_type!r}")
        if self.observation_mode not in OBSERVATION_MODES:
            raise ValueError(f"env.observation_mode must be one of {OBSERVATION_MODES}, got {self.observation_mode!r}")
        robots = self.robots
        select_tasks(self.task)  # validates
        render_profile(self.render_profile)  # validates
        embodiments = [load_embodiment(r) for r in robots]  # unknown names raise, listing the known ones
        if self.action_type == "native":
            dofs = {e.dof for e in embodiments}
            if len(dofs) > 1:
                raise ValueError(f"native actions differ in size across robots {robots}; evaluate one robot at a time")
            n_action = dofs.pop() + 1
        else:
            n_action = STATE_DIM if self.action_type == "skeleton" else 7
        self.features[ACTION] = PolicyFeature(type=FeatureType.ACTION, shape=(n_action,))
        self.features_map[ACTION] = ACTION
        state_key = "robot_state" if self.action_type == "eef" else "agent_pos"
        self.features[state_key] = PolicyFeature(type=FeatureType.STATE, shape=(LIBERO_STATE_DIM if state_key == "robot_state" else STATE_DIM,))
        self.features_map[state_key] = OBS_STATE
        for name in image_keys(self.observation_mode, self.camera_name_mapping):
            self.features[name] = PolicyFeature(type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3))
            self.features_map[name] = f"{OBS_IMAGES}.{name}"

    @property
    def robots(self) -> list[str]:
        return [r.strip() for r in self.robot.split(",") if r.strip()]

    @property
    def gym_kwargs(self) -> dict:
        return {
            "action_type": self.action_type,
            "observation_mode": self.observation_mode,
            "decoder": self.decoder,
            "max_slowdown": self.max_slowdown,
            "episode_length": self.episode_length,
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "camera_name_mapping": self.camera_name_mapping,
            "control_freq": self.fps,
            "hard_reset": self.hard_reset,
            "render_profile": self.render_profile,
            "episode_log": self.episode_log,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        from lerobot.configs import parser

        from .libero_cross10 import LiberoCross10Env

        policy_path = parser.get_path_arg("policy")  # how lerobot-eval itself finds --policy.path
        if policy_path:
            check_render_profile(policy_path, self.render_profile)
            self.check_decoder(checkpoint_config(policy_path), policy_path)
        env_cls = gym.vector.AsyncVectorEnv if (use_async_envs and n_envs > 1) else gym.vector.SyncVectorEnv
        out: dict[str, dict[int, gym.vector.VectorEnv]] = {}
        for robot in self.robots:
            for task in select_tasks(self.task):
                fns = [
                    partial(LiberoCross10Env, robot, task, trial=self.trial + i, trial_stride=n_envs, **self.gym_kwargs)
                    for i in range(n_envs)
                ]
                kwargs = {"context": "forkserver"} if env_cls is gym.vector.AsyncVectorEnv else {}
                out.setdefault(f"{robot}-{task.group}", {})[task.task_id] = env_cls(fns, **kwargs)
        return out

    def check_decoder(self, policy_config: dict, policy_path: str) -> None:
        """Refuse the full decoder for a policy trained without body supervision (ablation A): its 15 body
        coordinates are not learned, so only the TCP and jaw of its states mean anything."""
        if self.action_type == "skeleton" and self.decoder == "full" and policy_config.get("body_supervision") is False:
            raise ValueError(f"the policy at {policy_path} was trained with body_supervision=false (ablation A): its body "
                             "coordinates are untrained, and the full decoder would follow them. Evaluate it with "
                             "--env.decoder=eef (the paper evaluates A with the EEF-only decoder).")

    def get_env_processors(self):
        # LeRobot's LIBERO step: images turned 180 degrees (its convention), robot_state -> observation.state
        return PolicyProcessorPipeline(steps=[LiberoProcessorStep()]), PolicyProcessorPipeline(steps=[])

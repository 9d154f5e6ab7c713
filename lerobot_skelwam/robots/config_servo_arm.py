"""Configuration shared by the arm drivers (``jaka_mini2``, ``feagine_a03``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.robots import RobotConfig

from ..decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN

INTERFACES = ("native", "skeleton")
# the ranges the safety settings may take: (low, high], each physically sensible for an arm beside people
SAFETY_RANGES = {
    "max_joint_step_rad": (0.0, 0.5),  # a target may move at most ~29 deg per action
    "speed_fraction": (0.0, 0.8),  # set points keep a fifth of every speed limit in reserve
    "watchdog_timeout_s": (0.0, 5.0),  # motion stops within 5 s of the last action
    "start_speed_rad_s": (0.0, 1.0),  # the slow move to start_pose
}
MAX_LIMIT_MARGIN_RAD = 0.2


@dataclass(kw_only=True)
class ServoArmConfig(RobotConfig):
    # cameras by name, LeRobot camera configs; the canonical pipeline needs `external` and `wrist`
    cameras: dict[str, CameraConfig] = field(default_factory=dict)
    camera_max_age_ms: int = 1000  # an older latest frame is an error (a stalled camera)
    # native: joint positions + jaw in and out; skeleton: the 25-D canonical state and canonical
    # views in, 25-D canonical actions decoded on the robot (deploy a SkelWAM policy as is)
    interface: str = "native"
    # cell calibration (task frame, cameras): a path, or None for robot_configs/calibration/<robot>.yaml
    cell_calibration: str | None = None
    decoder: str = "full"  # skeleton interface: "full" (TCP + centerline posture) or "eef"
    canonical_image_size: int = 224  # skeleton interface: side of the square canonical views (pixels)
    # skeleton interface: seconds between actions (the policy's rate, 1/fps); the decoder bounds an
    # action's joint step by speed_fraction of the velocity limits over it, and an action that needs
    # longer is time-scaled over up to max_slowdown such periods
    control_period_s: float = 0.05
    max_slowdown: int = DEFAULT_MAX_SLOWDOWN
    # safety
    max_joint_step_rad: float = 0.1  # largest change of the target per action
    speed_fraction: float = 0.5  # streamed set points move at most this fraction of the joint speed limits
    limit_margin_rad: float = 0.01  # targets stay this far inside the joint limits
    watchdog_timeout_s: float = 0.5  # no action for this long stops motion
    # start pose: joint-move there (slowly) when connecting; None keeps the arm where it is
    start_pose: list[float] | None = None
    start_speed_rad_s: float = 0.3

    def __post_init__(self):
        super().__post_init__()
        if self.interface not in INTERFACES:
            raise ValueError(f"interface must be one of {INTERFACES}, got {self.interface!r}")
        if self.interface == "skeleton":
            missing = [c for c in ("external", "wrist") if c not in self.cameras]
            if missing:
                raise ValueError(f"interface=skeleton needs cameras named external and wrist; missing {missing}")
        for name, (low, high) in SAFETY_RANGES.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and low < value <= high):
                raise ValueError(f"{name} must be a number in ({low}, {high}], got {value!r}")
        if not 0 <= self.limit_margin_rad <= MAX_LIMIT_MARGIN_RAD:
            raise ValueError(f"limit_margin_rad must be in [0, {MAX_LIMIT_MARGIN_RAD}], got {self.limit_margin_rad!r}")
        if self.start_pose is not None and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in self.start_pose):
            raise ValueError(f"start_pose must hold finite joint values (radians), got {self.start_pose!r}")
        if self.control_period_s <= 0 or self.max_slowdown < 1:
            raise ValueError(f"control_period_s must be positive and max_slowdown >= 1, got {self.control_period_s} and {self.max_slowdown}")

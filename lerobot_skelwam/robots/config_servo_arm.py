"""Configuration shared by the arm drivers (``jaka_mini2``, ``feagine_a03``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.robots import RobotConfig

from ..decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN

INTERFACES = ("native", "skeleton")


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
        if self.watchdog_timeout_s <= 0 or self.max_joint_step_rad <= 0 or not 0 < self.speed_fraction <= 1:
            raise ValueError("watchdog_timeout_s and max_joint_step_rad must be positive, speed_fraction in (0, 1]")
        if self.control_period_s <= 0 or self.max_slowdown < 1:
            raise ValueError(f"control_period_s must be positive and max_slowdown >= 1, got {self.control_period_s} and {self.max_slowdown}")

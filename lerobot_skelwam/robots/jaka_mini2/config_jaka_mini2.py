from __future__ import annotations

from dataclasses import dataclass

from lerobot.robots import RobotConfig

from ..config_servo_arm import ServoArmConfig
from . import jaka_protocol as jp

GRIPPER_DRIVERS = ("tool_io",)


@RobotConfig.register_subclass("jaka_mini2")
@dataclass(kw_only=True)
class JakaMini2Config(ServoArmConfig):
    """JAKA mini2 over JAKA's TCP/IP protocol. For the simulated controller on this machine:
    ``skelwam-sim-jaka`` and ``--robot.host=127.0.0.1``."""

    host: str = "10.5.5.100"
    command_port: int = jp.COMMAND_PORT
    state_port: int = jp.STATE_PORT
    timeout_s: float = 1.0  # a reply or a state later than this is a lost link
    # start-up stages, each awaited in the state stream: power on, enable, then servo mode
    # (polled with is_in_servomove) and a settle pause before the first servo_j
    power_on_timeout_s: float = 30.0
    enable_timeout_s: float = 30.0
    servo_settle_s: float = 0.5
    # gripper driver: "tool_io" drives a parallel jaw from a tool-flange digital output
    gripper: str = "tool_io"
    gripper_output: int = 0  # tool output index
    gripper_open_value: int = 1  # output value that opens the jaw
    # drag teaching: the operator holds the free-drive button on the tool flange (JAKA's TCP/IP
    # protocol has no command that enters drag mode); connect waits up to drag_wait_s for the
    # stream's drag_status, and actions are the measured joints
    drag_teach: bool = False
    drag_wait_s: float = 30.0

    def __post_init__(self):
        super().__post_init__()
        if self.gripper not in GRIPPER_DRIVERS:
            raise ValueError(f"unknown gripper driver {self.gripper!r}; available: {GRIPPER_DRIVERS}")

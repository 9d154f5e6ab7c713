"""Drag-teach teleoperator (``--teleop.type=jaka_mini2_drag``): reads the hand-guided arm's measured
joints and jaw from the controller's state stream (a second reader beside the robot's connection),
so ``lerobot-record`` records demonstrations whose actions are the measured joints."""

from __future__ import annotations

from lerobot.teleoperators import Teleoperator
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from ...embodiments import load_embodiment
from ...robots.jaka_mini2.jaka_client import JakaClient
from ...robots.jaka_mini2.jaka_mini2 import ToolIOGripper
from ...robots.servo_arm_robot import native_feature_keys
from .config_jaka_mini2_drag import JakaMini2DragConfig


class JakaMini2Drag(Teleoperator):
    config_class = JakaMini2DragConfig
    name = "jaka_mini2_drag"

    def __init__(self, config: JakaMini2DragConfig):
        super().__init__(config)
        self.config = config
        self.keys = native_feature_keys(load_embodiment("jaka_mini2").joint_names)
        self.client: JakaClient | None = None
        self.gripper: ToolIOGripper | None = None

    @property
    def action_features(self) -> dict:
        return dict.fromkeys(self.keys, float)

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self.client is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate: the arm's own encoders are the leader."""

    def configure(self) -> None:
        """Nothing to configure: drag mode is the robot's (``--robot.drag_teach=true``)."""

    def connect(self, calibrate: bool = True) -> None:
        if self.client is not None:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        c = self.config
        self.client = JakaClient(c.host, state_port=c.state_port, dof=len(self.keys) - 1, timeout_s=c.timeout_s, command=False)
        self.client.connect()
        self.gripper = ToolIOGripper(self.client, c.gripper_output, c.gripper_open_value)

    def get_action(self) -> dict:
        if self.client is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        state = self.client.state()
        return dict(zip(self.keys, (*state.joints, self.gripper.measured(state))))

    def send_feedback(self, feedback: dict) -> None:
        """No feedback channel (the operator holds the arm itself)."""

    def disconnect(self) -> None:
        if self.client is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self.client.close()
        self.client = None

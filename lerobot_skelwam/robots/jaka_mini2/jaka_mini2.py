"""JAKA mini2 as a LeRobot robot (``--robot.type=jaka_mini2``), over JAKA's TCP/IP protocol."""

from __future__ import annotations

import logging
import time

import numpy as np

from ..backend import ArmBackend, ArmState
from ..errors import OperatorTimeout, ProtocolError, RobotFault
from ..servo_arm_robot import ServoArmRobot
from .config_jaka_mini2 import JakaMini2Config
from .jaka_client import JakaClient
from .jaka_protocol import SERVO_CYCLE_S, ControllerState


logger = logging.getLogger(__name__)


class ToolIOGripper:
    """A parallel jaw on a tool-flange digital output (``value`` opens it, the other value closes it)."""

    def __init__(self, client: JakaClient, output: int, open_value: int):
        self.client, self.output, self.open_value = client, output, open_value

    def command(self, jaw: float) -> None:
        self.client.set_tool_output(self.output, self.open_value if jaw >= 0 else 1 - self.open_value)

    def measured(self, state: ControllerState) -> float:
        outputs = state.tool_outputs
        if self.output >= len(outputs):
            return 1.0
        return 1.0 if outputs[self.output] == self.open_value else -1.0


class JakaBackend(ArmBackend):
    cycle_s = SERVO_CYCLE_S

    def __init__(self, config: JakaMini2Config, dof: int):
        self.config = config
        self.client = JakaClient(config.host, config.command_port, config.state_port, dof, config.timeout_s)
        self.gripper = ToolIOGripper(self.client, config.gripper_output, config.gripper_open_value)

    def connect(self) -> None:
        self.client.connect()

    def enable(self) -> None:
        fault = self.client.state().fault
        if fault:
            raise_fault(fault)
        self.client.power_on_and_enable(self.config.power_on_timeout_s, self.config.enable_timeout_s)

    def read(self) -> ArmState:
        s = self.client.state()
        return ArmState(np.asarray(s.joints), self.gripper.measured(s), s.fault)

    def servo_mode(self, on: bool) -> None:
        self.client.servo_mode(on, settle_s=self.config.servo_settle_s)

    def servo(self, x: np.ndarray) -> None:
        self.client.servo_j(x, step_num=1)

    def move_to(self, x: np.ndarray, speed: float, timeout_s: float) -> None:
        self.client.joint_move(x, speed)
        deadline = time.monotonic() + timeout_s
        while np.abs(np.asarray(self.client.state().joints) - x).max() > 1e-3:
            if time.monotonic() > deadline:
                raise TimeoutError(f"joint_move did not reach {np.round(x, 3).tolist()} within {timeout_s:.0f} s")
            fault = self.client.state().fault
            if fault:
                raise_fault(fault)
            time.sleep(0.02)

    def set_jaw(self, jaw: float) -> None:
        self.gripper.command(jaw)

    def drag_mode(self, on: bool) -> None:
        """Drag teaching is the operator's: no command enters it (the protocol only streams
        ``drag_status``), so entering waits for the operator to hold free drive."""
        if not on:
            logger.info("JAKA mini2: drag teaching over; release the free-drive button")
            return
        logger.warning("JAKA mini2: press and hold the free-drive button on the tool flange (drag teaching)")
        try:
            state = self.client.wait_state(lambda s: s.drag_status or s.fault is not None, self.config.drag_wait_s,
                                           "drag_status")
        except ProtocolError as err:
            raise OperatorTimeout(
                f"JAKA mini2: free drive was not engaged within {self.config.drag_wait_s:.0f} s. JAKA's TCP/IP protocol "
                "has no command that enters drag mode: hold the free-drive button on the tool flange (or enable free "
                "drive in the JAKA App) while connecting, or raise --robot.drag_wait_s") from err
        if state.fault:
            raise_fault(state.fault)

    def clear_fault(self) -> None:
        self.client.clear_error()

    def disconnect(self) -> None:
        try:
            self.client.disable_and_power_off()
        finally:
            self.client.close()


def raise_fault(fault: str):
    raise RobotFault(f"JAKA mini2: {fault}; no motion until it is cleared")


class JakaMini2(ServoArmRobot):
    """JAKA mini2 (6 joints) with a parallel jaw; see ``JakaMini2Config``."""

    config_class = JakaMini2Config
    name = "jaka_mini2"
    embodiment_name = "jaka_mini2"

    def __init__(self, config: JakaMini2Config):
        super().__init__(config)
        self._drag = config.drag_teach

    def _make_backend(self) -> ArmBackend:
        return JakaBackend(self.config, self.embodiment.dof)

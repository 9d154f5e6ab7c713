"""``ServoArmRobot``: a LeRobot ``Robot`` over an ``ArmBackend``, with the safety layer, LeRobot
cameras, and the native or skeleton interface. Subclasses choose the embodiment and the backend.

Features (LeRobot's convention): native ``<joint>.pos`` (radians) for every arm joint and
``jaw.pos`` (+1 open / -1 closed), plus one image per camera; skeleton: the 25 canonical values
``<name>.pos`` and the canonical ``external`` / ``wrist`` views.
"""

from __future__ import annotations

import abc
import logging
import time
from collections import Counter

import numpy as np
from lerobot.cameras import make_cameras_from_configs
from lerobot.robots import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from ..embodiments import load_embodiment
from ..skeleton.canonical_state import JAW_OPEN, jaw_state
from ..vision import load_calibration
from .backend import ArmBackend, ArmState
from .config_servo_arm import ServoArmConfig
from .errors import RobotFault
from .safety import SafetyLimits, ServoStreamer
from .skeleton_deployment import SKELETON_KEYS, SkeletonDeployment, skeleton_observation_features

logger = logging.getLogger(__name__)
JAW_KEY = "jaw.pos"
FINISH_TIMEOUT_S = 1.0  # disconnect waits at most this long for the last action's motion to be streamed


def action_values(action: dict, keys, robot) -> np.ndarray:
    """The action's ``keys`` as finite floats; a missing key, a non-number (a string, a bool, None)
    or a NaN / inf is refused by name before anything reaches the arm."""
    missing = [k for k in keys if k not in action]
    if missing:
        raise KeyError(f"{robot} action lacks {missing[:3]}{'...' if len(missing) > 3 else ''}")
    values = []
    for k in keys:
        v = action[k]
        if isinstance(v, (str, bytes, bool)) or v is None:
            raise TypeError(f"{robot} action {k!r} must be a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not np.isfinite(v):
            raise ValueError(f"{robot} action {k!r} is {v}: refused (no motion, the jaw unchanged)")
        values.append(v)
    return np.array(values)


def native_feature_keys(joint_names) -> tuple[str, ...]:
    """LeRobot feature names of the native interface: ``<joint>.pos`` for each arm joint, then ``jaw.pos``."""
    return (*(f"{j}.pos" for j in joint_names), JAW_KEY)


class ServoArmRobot(Robot):
    embodiment_name: str

    def __init__(self, config: ServoArmConfig):
        super().__init__(config)
        self.config = config
        self.embodiment = load_embodiment(self.embodiment_name)
        self.joint_keys = native_feature_keys(self.embodiment.joint_names)[:-1]
        self.cameras = make_cameras_from_configs(config.cameras)
        self.limits = SafetyLimits.for_embodiment(self.embodiment, config.max_joint_step_rad, config.speed_fraction,
                                                  config.limit_margin_rad)
        self.cell = None
        self.deployment: SkeletonDeployment | None = None
        self.backend: ArmBackend | None = None
        self.streamer: ServoStreamer | None = None
        self._x_command: np.ndarray | None = None
        self._jaw_command: float | None = None
        self._drag = False
        self._period_start: float | None = None  # when the skeleton interface's last period was streamed
        self.stats: Counter = Counter()  # actions applied, clipped, decoder statuses (skeleton interface)

    def __str__(self) -> str:
        return f"{self.id or self.name} {type(self).__name__}"  # LeRobot prints the id, None unless --robot.id is set

    @abc.abstractmethod
    def _make_backend(self) -> ArmBackend:
        """The controller link this robot drives."""

    # ---- features -----------------------------------------------------------------------------
    def _camera_features(self) -> dict:
        return {name: (cfg.height, cfg.width, 3) for name, cfg in self.config.cameras.items()}

    @property
    def _native_features(self) -> dict:
        return dict.fromkeys(native_feature_keys(self.embodiment.joint_names), float)

    @property
    def observation_features(self) -> dict:
        if self.config.interface == "skeleton":
            return skeleton_observation_features(self.config.canonical_image_size)
        return {**self._native_features, **self._camera_features()}

    @property
    def action_features(self) -> dict:
        if self.config.interface == "skeleton":
            return {k: float for k in SKELETON_KEYS}
        return self._native_features

    # ---- lifecycle ----------------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self.backend is not None and all(cam.is_connected for cam in self.cameras.values())

    @property
    def is_calibrated(self) -> bool:
        return self.cell is not None

    def calibrate(self) -> None:
        """Load the cell calibration (task frame, tool, cameras); raises CalibrationError if it is missing or malformed."""
        self.cell = load_calibration(self.config.cell_calibration or self.embodiment_name)

    def configure(self) -> None:
        """Set the start pose and the control mode (servo streaming, or drag mode for teaching)."""
        if self.config.start_pose is not None and not self._drag:
            goal = np.asarray(self.config.start_pose, dtype=np.float64)
            lower, upper = self.limits.lower, self.limits.upper
            if goal.shape != lower.shape or not np.all((goal >= lower) & (goal <= upper)):  # NaN fails too
                raise ValueError(f"start_pose {goal.tolist()} is not {lower.size} values inside the joint limits")
            self.backend.move_to(goal, self.config.start_speed_rad_s, timeout_s=60.0)
        if self._drag:
            self.backend.drag_mode(True)
        self._start_streaming(self._state())

    def _start_streaming(self, state: ArmState) -> None:
        """A fresh set-point stream from the measured configuration (servo mode is entered with the next action)."""
        if self.streamer is not None:
            self.streamer.stop()
        self._x_command, self._jaw_command = state.x.copy(), None
        self.streamer = ServoStreamer(self.backend, self.limits, state.x, self.config.watchdog_timeout_s).start()
        if self.deployment is not None:
            self.deployment.reset(state.x, state.jaw)

    def connect(self, calibrate: bool = True) -> None:
        if self.backend is not None:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        if not self.is_calibrated:
            if not calibrate:
                raise RobotFault(f"{self} is not calibrated: no motion without a cell calibration (connect with calibrate=True)")
            self.calibrate()
        if self.config.interface == "skeleton":
            c = self.config
            self.deployment = SkeletonDeployment(self.embodiment, self.cell, c.control_period_s * c.speed_fraction,
                                                 c.canonical_image_size, c.decoder, c.max_slowdown)
        backend = self._make_backend()
        backend.connect()
        self.backend = backend
        try:
            backend.enable()
            for cam in self.cameras.values():
                cam.connect()
            self.configure()
        except Exception:
            self.disconnect()
            raise
        logger.info("%s connected (%s interface%s)", self, self.config.interface, ", drag mode" if self._drag else "")

    def disconnect(self) -> None:
        if self.backend is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        backend, self.backend = self.backend, None
        logger.info("%s: %s", self, ", ".join(f"{k}={v}" for k, v in sorted(self.stats.items())) or "no actions")
        if self.streamer is not None:
            self.streamer.finish(FINISH_TIMEOUT_S)  # the last action's segment, already within the limits
            self.streamer.stop()
        for cam in self.cameras.values():  # before the backend, which may be what serves them
            if cam.is_connected:
                cam.disconnect()
        for step in ((lambda: backend.drag_mode(False)) if self._drag else (lambda: backend.servo_mode(False)), backend.disconnect):
            try:
                step()
            except Exception as err:  # a lost link must not keep the rest from closing
                logger.warning("%s: %s while disconnecting", self, err)

    def clear_fault(self, timeout_s: float = 5.0) -> None:
        """Acknowledge a controller fault once its cause is removed (an operator's decision): the
        controller's error is cleared (JAKA: ``clear_error``), the drives are enabled again if the
        fault dropped them (an emergency stop cuts the power), and the next action resumes motion from
        the measured configuration. Raises RobotFault if the controller still reports a fault."""
        if self.backend is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self.backend.clear_fault()
        deadline = time.monotonic() + timeout_s
        while (fault := self.backend.read().fault) is not None:
            if time.monotonic() > deadline:
                raise RobotFault(f"{self}: the fault is still reported {timeout_s:.0f} s after clearing it: {fault}")
            time.sleep(0.02)
        self.backend.enable()
        self._start_streaming(self._state())
        logger.info("%s: fault cleared; motion resumes with the next action", self)

    # ---- observation and action ---------------------------------------------------------------
    def _state(self) -> ArmState:
        state = self.backend.read()
        if state.fault:
            if self.streamer is not None:
                self.streamer.stop()
            raise RobotFault(f"{self}: {state.fault}; motion stopped. Remove the cause, then call clear_fault() to resume.")
        return state

    def _check(self) -> ArmState:
        if self.backend is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        state = self._state()  # a controller fault first: it says why a command was refused
        if self.streamer is not None:
            self.streamer.check()
        return state

    def get_observation(self) -> dict:
        state = self._check()
        frames = {name: cam.read_latest(self.config.camera_max_age_ms) for name, cam in self.cameras.items()}
        if self.deployment is not None:
            return self.deployment.observe(state.x, state.jaw, frames)
        return {**dict(zip(self.joint_keys, state.x.tolist())), JAW_KEY: float(state.jaw), **frames}

    def send_action(self, action: dict) -> dict:
        """Native (or canonical, with the skeleton interface) action -> a safe target streamed to the arm.
        Returns the action as applied (native: clamped values)."""
        state = self._check()
        if self._drag:
            return action  # drag teaching: the hand moves the arm, the actions are the measured joints
        if self.deployment is not None:
            action_values(action, SKELETON_KEYS, self)
            # a time-scaled action streams its later periods one control period apart (this call then
            # takes that long: the arm's own slowness slows the loop)
            self._period_start = None
            step = self.deployment.command(action, lambda: self._check().x, self._stream_period)
            self.stats["actions"] += 1
            self.stats[f"decode_{step.status.value}"] += 1
            self.stats["slowed"] += step.slowdown > 1
            return action
        values = action_values(action, (*self.joint_keys, JAW_KEY), self)
        self.stats["actions"] += 1
        safe, jaw = self._stream(values[:-1], values[-1], state.x)
        return {**dict(zip(self.joint_keys, safe.tolist())), JAW_KEY: jaw}

    def _stream_period(self, x, jaw: float) -> None:
        """One control period of the skeleton interface: the targets streamed a period after the last."""
        if self._period_start is not None:
            delay = self._period_start + self.config.control_period_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        self._period_start = time.monotonic()
        self._stream(np.asarray(x, dtype=np.float64), jaw, self._check().x)

    def _stream(self, x: np.ndarray, jaw_command: float, x_measured: np.ndarray) -> tuple[np.ndarray, float]:
        """Clamp ``x`` by the safety layer, stream it, and set the jaw (``jaw_state`` of the command);
        returns the target and jaw state applied."""
        safe, clipped = self.limits.clamp(x, self._x_command)
        self.stats["clipped"] += clipped
        self._x_command = safe
        self.streamer.set_target(safe, x_measured)
        jaw = jaw_state(jaw_command, JAW_OPEN if self._jaw_command is None else self._jaw_command)
        if jaw != self._jaw_command:
            self.backend.set_jaw(jaw)
            self._jaw_command = jaw
        return safe, jaw

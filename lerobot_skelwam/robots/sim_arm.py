"""A simulated position-servoed arm: the registry's MuJoCo model driven by a controller-style servo
loop, with its cell's cameras published over ZMQ. The backend of the simulated controllers
(``skelwam-sim-jaka``) and of the Feagine A03's ``sim`` backend.

Servo semantics follow an industrial controller: a servo target is reached by linear
interpolation over a given number of cycles, the drives saturating at the joint speed limits; a
target outside the joint limits, or one further from the target it replaces than the speed limit
allows, is refused and the arm holds (a controller error the client must handle). Every cycle runs MuJoCo kinematics, so the TCP reported is the model's.
"""

from __future__ import annotations

import base64
import json
import threading
import time
from collections.abc import Callable

import cv2
import mujoco
import numpy as np

from ..embodiments import Embodiment
from ..embodiments.model import SITE_TCP

SPEED_TOLERANCE = 1.05  # the controller refuses a step faster than this times the speed limit
ERR_LIMIT, ERR_SPEED = 0x10F0001, 0x10F0002  # error codes the simulation reports


class SimulatedArm:
    """Arm coordinates ``x`` (radians), jaw (+1 open / -1 closed) and the servo state of one arm.
    All methods are thread safe; ``step()`` advances one controller cycle of ``cycle_s`` seconds."""

    def __init__(self, embodiment: Embodiment, cycle_s: float, x0=None):
        self.embodiment, self.cycle_s = embodiment, cycle_s
        self.lower, self.upper = (embodiment.position_limits[:, i].numpy() for i in (0, 1))
        self.max_speed = embodiment.velocity_limits.numpy()
        self.x = np.asarray(embodiment.home if x0 is None else x0, dtype=np.float64).copy()
        self.jaw = 1.0
        self.lock = threading.RLock()
        self._goal: np.ndarray | None = None
        self._step: np.ndarray = np.zeros_like(self.x)  # per-cycle increment towards _goal
        self._steps_left = 0
        self.guide: Callable[[float], np.ndarray] | None = None  # a hand moving the arm (drag mode)
        self._guide_t = 0.0
        self.cycles = 0
        self.max_cycle_step = 0.0  # largest joint change in one cycle so far
        self.model = embodiment.mujoco_model()
        self.data = mujoco.MjData(self.model)
        self._kinematics()

    def _kinematics(self) -> None:
        self.embodiment.set_mujoco_configuration(self.model, self.data, self.x)
        mujoco.mj_kinematics(self.model, self.data)

    def check_target(self, goal: np.ndarray) -> tuple[int, str] | None:
        """(error code, message) when the controller must refuse ``goal``."""
        if goal.shape != self.x.shape or not np.all(np.isfinite(goal)):
            return ERR_LIMIT, f"target must be {self.x.size} finite joint values"
        outside = np.flatnonzero((goal < self.lower - 1e-9) | (goal > self.upper + 1e-9))
        if outside.size:
            return ERR_LIMIT, f"joint {int(outside[0]) + 1} target {goal[outside[0]]:.4f} rad is beyond its limits"
        return None

    def servo(self, goal, steps: int = 1) -> tuple[int, str] | None:
        """Reach ``goal`` linearly over ``steps`` cycles; refused (and the arm holds) when beyond limits
        or faster than the speed limit. Returns the refusal, or None."""
        goal = np.asarray(goal, dtype=np.float64)
        steps = max(int(steps), 1)
        with self.lock:
            refusal = self.check_target(goal)
            if refusal is None:  # the speed the new target asks for, from the one it replaces
                speed = np.abs(goal - (self.x if self._goal is None else self._goal)) / (steps * self.cycle_s)
                fast = np.flatnonzero(speed > SPEED_TOLERANCE * self.max_speed)
                if fast.size:
                    j = int(fast[0])
                    refusal = ERR_SPEED, f"joint {j + 1} would move at {speed[j]:.2f} rad/s (limit {self.max_speed[j]:.2f})"
            if refusal is not None:
                self.hold()
                return refusal
            self._goal, self._steps_left = goal, steps
            self._step = (goal - self.x) / steps
            return None

    def move(self, goal, speed: float) -> tuple[int, str] | None:
        """A joint move to ``goal`` at ``speed`` rad/s for the joint that moves furthest."""
        goal = np.asarray(goal, dtype=np.float64)
        with self.lock:
            refusal = self.check_target(goal)
            if refusal is not None:
                return refusal
            speed = min(float(speed), float(self.max_speed.min()))
            steps = int(np.ceil(np.abs(goal - self.x).max() / max(speed * self.cycle_s, 1e-9)))
            return self.servo(goal, max(steps, 1))

    def hold(self) -> None:
        with self.lock:
            self._goal, self._steps_left = None, 0

    @property
    def moving(self) -> bool:
        with self.lock:
            return self._steps_left > 0 or self.guide is not None

    def step(self) -> None:
        with self.lock:
            before = self.x.copy()
            if self.guide is not None:
                self._guide_t += self.cycle_s
                self.x = np.clip(self.guide(self._guide_t), self.lower, self.upper)
            elif self._steps_left > 0:  # the drives saturate at the speed limit: a late target lags, never jumps
                self._steps_left -= 1
                wanted = self._goal if self._steps_left == 0 else self.x + self._step
                bound = self.max_speed * self.cycle_s
                self.x = self.x + np.clip(wanted - self.x, -bound, bound)
                if self._steps_left == 0 and np.any(self.x != self._goal):
                    self._steps_left = 1
            self.max_cycle_step = max(self.max_cycle_step, float(np.abs(self.x - before).max()))
            self.cycles += 1
            self._kinematics()

    def start_guide(self, guide: Callable[[float], np.ndarray]) -> None:
        with self.lock:
            self.hold()
            self.guide, self._guide_t = guide, 0.0

    @property
    def guide_time(self) -> float:
        """Seconds the hand has been guiding the arm."""
        with self.lock:
            return self._guide_t

    def stop_guide(self) -> None:
        with self.lock:
            self.guide = None

    def tcp_position(self) -> np.ndarray:
        """TCP position in the base frame (metres), from MuJoCo kinematics."""
        with self.lock:
            return self.data.site(SITE_TCP).xpos.copy()

    def snapshot(self) -> tuple[np.ndarray, float]:
        with self.lock:
            return self.x.copy(), self.jaw



def hand_guide(x0: np.ndarray, lower: np.ndarray, upper: np.ndarray, amplitude: float = 0.25,
               period_s: float = 4.0) -> Callable[[float], np.ndarray]:
    """A smooth hand-guided motion from ``x0`` (each joint a phase-shifted sine of ``amplitude``
    radians, kept inside the limits): what drag-teaching does to the arm in the simulation."""
    x0 = np.clip(x0, lower + amplitude, upper - amplitude)
    phases = np.linspace(0.0, np.pi, x0.size)

    def guide(t: float) -> np.ndarray:
        return x0 + amplitude * (np.sin(2 * np.pi * t / period_s + phases) - np.sin(phases))

    return guide


def encode_jpeg(image: np.ndarray, quality: int = 90) -> str:
    """RGB uint8 image -> base64 JPEG, as LeRobot's ZMQ camera expects (it decodes without a colour swap)."""
    ok, buffer = cv2.imencode(".jpg", image, [int(cv2.IMWRITE_JPEG_QUALITY), quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return base64.b64encode(buffer).decode()


class CameraPublisher:
    """Renders the arm's calibrated cell (``SyntheticCell``) at ``fps`` and publishes the frames on a
    ZMQ PUB socket in the message format of LeRobot's ``ZMQCamera`` (``--robot.cameras`` entries of
    ``type: zmq`` with ``camera_name`` external / wrist). ``port`` 0 picks a free port."""

    def __init__(self, arm: SimulatedArm, calibration, host: str = "127.0.0.1", port: int = 0, fps: float = 15.0,
                 noise: float = 2.0, seed: int = 0):
        import zmq

        from ..vision.synthetic_cell import SyntheticCell

        self.arm, self.fps, self.noise = arm, fps, noise
        self.cell = SyntheticCell(arm.embodiment, calibration, seed=seed)
        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.PUB)
        self._socket.setsockopt(zmq.SNDHWM, 4)
        self._socket.setsockopt(zmq.LINGER, 0)
        address = f"tcp://{host}"
        self.port = self._socket.bind_to_random_port(address) if port == 0 else port
        if port:
            self._socket.bind(f"{address}:{port}")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-cameras", daemon=True)

    def start(self) -> CameraPublisher:
        self._thread.start()
        return self

    def render(self) -> dict[str, np.ndarray]:
        x, jaw = self.arm.snapshot()
        self.cell.set_configuration(x, jaw)
        frames = {"external": self.cell.external(noise=self.noise)}
        if "wrist" in self.cell.views:
            frames["wrist"] = self.cell.wrist(noise=self.noise)
        return frames

    def _run(self) -> None:
        period = 1.0 / self.fps
        while not self._stop.is_set():
            start = time.perf_counter()
            frames = self.render()
            stamp = time.time()
            message = {"timestamps": {k: stamp for k in frames}, "images": {k: encode_jpeg(v) for k, v in frames.items()}}
            self._socket.send_string(json.dumps(message))
            self._stop.wait(max(period - (time.perf_counter() - start), 0.0))

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._socket.close()
        self._context.term()
        self.cell.close()

"""Motion safety shared by the arm drivers: every commanded target is clamped to the joint limits
and to a maximum change per action; set points are streamed at the controller cycle under a
per-cycle speed bound; a watchdog stops motion when actions stop arriving; a controller fault or a
lost link stops the stream and is raised on the next call."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .backend import ArmBackend
from .errors import RobotConnectionError, RobotFault
from .timing import run_at_rate

logger = logging.getLogger(__name__)


@dataclass
class SafetyLimits:
    """``lower``/``upper`` (dof,) joint limits shrunk by ``margin`` (rad); ``max_step`` (rad) the largest
    change of the target per action; ``max_speed`` (dof,) rad/s for the streamed set points."""

    lower: np.ndarray
    upper: np.ndarray
    max_step: float
    max_speed: np.ndarray

    @classmethod
    def for_embodiment(cls, embodiment, max_step: float, speed_fraction: float, margin: float) -> SafetyLimits:
        limits = embodiment.position_limits.numpy()
        return cls(limits[:, 0] + margin, limits[:, 1] - margin, float(max_step),
                   embodiment.velocity_limits.numpy() * float(speed_fraction))

    def clamp(self, x: np.ndarray, x_prev: np.ndarray) -> tuple[np.ndarray, bool]:
        """(safe target, whether anything was clipped)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != x_prev.shape or not np.all(np.isfinite(x)):
            raise ValueError(f"target must be {x_prev.size} finite values, got {x}")
        safe = np.clip(x_prev + np.clip(x - x_prev, -self.max_step, self.max_step), self.lower, self.upper)
        return safe, bool(np.any(np.abs(safe - x) > 1e-12))


class ServoStreamer:
    """Streams set points to ``backend`` at its cycle, interpolating linearly from the previous target
    to the newest one over the measured action period (the policy rate). ``watchdog_s`` without a new
    target stops motion (the backend leaves servo mode); the next target resumes from the measured
    configuration (servo mode is first entered with the first target). Errors of the backend stop the stream and are kept in ``error``."""

    def __init__(self, backend: ArmBackend, limits: SafetyLimits, x0: np.ndarray, watchdog_s: float):
        self.backend, self.limits, self.watchdog_s = backend, limits, watchdog_s
        self._lock = threading.Lock()
        self._point = np.asarray(x0, dtype=np.float64).copy()  # the last streamed set point
        self._start, self._goal = self._point.copy(), self._point.copy()
        self._t_goal = self._last_action = time.monotonic()
        self._period = 0.1
        self.tripped = True  # idle until the first target: servo mode is entered then
        self.error: Exception | None = None
        self.watchdog_trips = 0
        self.cycle_times: deque[float] = deque(maxlen=4096)  # start of the latest streamed cycles (monotonic s)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="servo-streamer", daemon=True)

    def start(self) -> ServoStreamer:
        self._thread.start()
        return self

    def set_target(self, x: np.ndarray, x_measured: np.ndarray) -> None:
        """A new target (already clamped). After a watchdog stop, motion resumes from ``x_measured``."""
        resumed = self.tripped
        if resumed:
            self.backend.servo_mode(True)  # may take the controller's settle time
        now = time.monotonic()
        with self._lock:
            if resumed:
                self._point = np.asarray(x_measured, dtype=np.float64).copy()
            elif (dt := now - self._last_action) < 5 * self._period:  # the action period, smoothed; a long gap does not count
                self._period = float(np.clip(0.7 * self._period + 0.3 * dt, self.backend.cycle_s, 0.5))
            self._start, self._goal = self._point.copy(), np.asarray(x, dtype=np.float64).copy()
            self._t_goal, self._last_action = now, now
        if resumed:
            self.tripped = False  # only now: the watchdog counts from this action
            if self.watchdog_trips:
                logger.warning("actions resumed after a watchdog stop: servo re-entered at the measured configuration")

    def _next_point(self, now: float) -> np.ndarray:
        with self._lock:
            s = min((now - self._t_goal) / self._period, 1.0)
            wanted = self._start + s * (self._goal - self._start)
            bound = self.limits.max_speed * self.backend.cycle_s
            self._point = np.clip(self._point + np.clip(wanted - self._point, -bound, bound), self.limits.lower, self.limits.upper)
            return self._point.copy()

    def _cycle(self) -> bool:
        now = time.monotonic()
        try:
            if not self.tripped and now - self._last_action > self.watchdog_s:
                self.tripped = True
                self.watchdog_trips += 1
                self.backend.servo_mode(False)
                logger.warning("watchdog: no action for %.2f s (limit %.2f s); motion stopped",
                               now - self._last_action, self.watchdog_s)
            elif not self.tripped:
                self.cycle_times.append(now)
                self.backend.servo(self._next_point(now))
        except Exception as err:  # the backend's link or controller failed: stop streaming
            self.error = err
            logger.error("servo stream stopped: %s", err)
            return False
        return True

    def _run(self) -> None:
        run_at_rate(self.backend.cycle_s, self._stop, self._cycle)

    def check(self) -> None:
        """Raise what stopped the stream, if anything did."""
        if self.error is not None:
            if isinstance(self.error, (RobotConnectionError, RobotFault)):
                raise self.error
            raise RobotFault(f"motion stopped: {self.error}") from self.error

    def finish(self, timeout_s: float) -> bool:
        """Wait, at most ``timeout_s``, until the streamed set point has reached the last target (the
        arm ends where it was last sent, however late its cycles ran), then one more cycle for the
        controller to apply it. False when the stream is stopped or tripped, or the time runs out."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.tripped and self.error is None and self._thread.is_alive():
            with self._lock:
                reached = np.allclose(self._point, np.clip(self._goal, self.limits.lower, self.limits.upper), rtol=0.0, atol=1e-12)
            time.sleep(self.backend.cycle_s)
            if reached:
                return True
        return False

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)

"""Client of JAKA's TCP/IP control protocol: one command connection (port 10001) and a state-stream
reader thread (port 10000). Malformed or truncated bytes are skipped and counted, never raised;
a lost connection or a missing reply raises a clear error. Start-up follows the controller: each
stage (power on, enable, servo mode) is commanded, then awaited in the state stream (or with
``is_in_servomove``) with its own timeout."""

from __future__ import annotations

import logging
import select
import socket
import threading
import time

from ..errors import CommandRefused, ProtocolError, RobotConnectionError, RobotFault
from ..timing import close_socket
from . import jaka_protocol as jp

logger = logging.getLogger(__name__)


class JakaClient:
    """``host`` with ``command_port`` / ``state_port``; ``command=False`` reads the state stream only
    (a second reader, e.g. the drag-teach teleoperator, beside the robot's own connection)."""

    def __init__(self, host: str, command_port: int = jp.COMMAND_PORT, state_port: int = jp.STATE_PORT, dof: int = 6,
                 timeout_s: float = 1.0, command: bool = True):
        self.host, self.command_port, self.state_port = host, command_port, state_port
        self.dof, self.timeout_s, self.has_command = dof, timeout_s, command
        self._cmd: socket.socket | None = None
        self._state_sock: socket.socket | None = None
        self._cmd_stream, self._state_stream = jp.JsonStream(), jp.JsonStream()
        self._cmd_lock = threading.Lock()
        self._state_cond = threading.Condition()
        self._state: jp.ControllerState | None = None
        self.lost: str | None = None  # why the connection is gone, once it is
        self._reader: threading.Thread | None = None
        self._closing = False

    @property
    def malformed(self) -> int:
        """Objects dropped as malformed on both connections so far."""
        return self._cmd_stream.malformed + self._state_stream.malformed

    def _open(self, port: int) -> socket.socket:
        try:
            sock = socket.create_connection((self.host, port), timeout=self.timeout_s)
        except OSError as err:
            raise RobotConnectionError(f"cannot reach the JAKA controller at {self.host}:{port} ({err}); "
                                       "check the address, or start the simulated one: skelwam-sim-jaka") from err
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return sock

    def connect(self) -> None:
        self._state_sock = self._open(self.state_port)
        if self.has_command:
            self._cmd = self._open(self.command_port)
        self._reader = threading.Thread(target=self._read_states, name="jaka-state-reader", daemon=True)
        self._reader.start()
        self.wait_state(lambda s: True, self.timeout_s * 2)

    def close(self) -> None:
        self._closing = True
        for sock in (self._cmd, self._state_sock):
            close_socket(sock)
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        self._cmd = self._state_sock = None

    def _lose(self, why: str) -> None:
        if self.lost is None and not self._closing:
            self.lost = why
            logger.error("JAKA controller connection lost: %s", why)
        with self._state_cond:
            self._state_cond.notify_all()

    def _read_states(self) -> None:
        sock = self._state_sock
        sock.settimeout(0.5)
        while not self._closing:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as err:
                return self._lose(f"state stream: {err}")
            if not data:
                return self._lose("state stream closed by the controller")
            now = time.monotonic()
            self._check_command_link()
            for message in self._state_stream.feed(data):
                try:
                    state = jp.ControllerState.parse(message, now, self.dof)
                except (KeyError, TypeError, ValueError):
                    self._state_stream.malformed += 1
                    continue
                with self._state_cond:
                    self._state = state
                    self._state_cond.notify_all()

    def _check_command_link(self) -> None:
        """Between commands, a command connection the controller closed (another client took the
        port, or it restarted) is a lost link now, not at the next command: checked every state frame."""
        sock = self._cmd
        if sock is None or not self._cmd_lock.acquire(blocking=False):  # a command in flight reads its own reply
            return
        try:
            readable, _, _ = select.select([sock], [], [], 0)
            if readable and sock.recv(1, socket.MSG_PEEK) == b"":
                self._lose("the controller closed the command connection (another client may hold its command port)")
        except OSError as err:
            self._lose(f"command connection: {err}")
        finally:
            self._cmd_lock.release()

    def state(self, max_age_s: float | None = None) -> jp.ControllerState:
        """The latest state, at most ``max_age_s`` old. An older one (the caller paused, e.g. to save an
        episode, and the stream is still buffered) waits up to ``max_age_s`` for a fresh one; raises when
        the link is lost or none comes."""
        if self.lost:
            raise RobotConnectionError(f"JAKA controller connection lost ({self.lost}); motion stopped. Reconnect the robot.")
        with self._state_cond:
            state = self._state
        if state is None:
            raise ProtocolError("no state received from the JAKA controller yet")
        max_age_s = self.timeout_s if max_age_s is None else max_age_s
        if time.monotonic() - state.received <= max_age_s:
            return state
        stale = state.received
        try:
            return self.wait_state(lambda s: s.received > stale, max_age_s, "a fresh state")
        except ProtocolError as err:
            raise RobotConnectionError(f"JAKA state stream silent for {time.monotonic() - stale:.2f} s "
                                       f"(nothing new within {max_age_s:.2f} s); motion stopped.") from err

    def wait_state(self, predicate, timeout_s: float, what: str = "a state") -> jp.ControllerState:
        """Block until a streamed state satisfies ``predicate``; raises on timeout or lost link."""
        deadline = time.monotonic() + timeout_s
        with self._state_cond:
            while True:
                if self.lost:
                    raise RobotConnectionError(f"JAKA controller connection lost ({self.lost})")
                if self._state is not None and predicate(self._state):
                    return self._state
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ProtocolError(f"timed out after {timeout_s:.1f} s waiting for {what} from the JAKA controller")
                self._state_cond.wait(left)

    def call(self, cmd: str, **fields) -> dict:
        """Send one command and return its reply; raises CommandRefused on a non-zero errorCode."""
        if self._cmd is None:
            raise RobotConnectionError("JAKA client has no command connection (not connected)")
        if self.lost:
            raise RobotConnectionError(f"JAKA controller connection lost ({self.lost}); motion stopped. Reconnect the robot.")
        with self._cmd_lock:
            try:
                self._cmd.sendall(jp.encode({"cmdName": cmd, **fields}))
                reply = self._read_reply(cmd)
            except OSError as err:
                self._lose(f"command connection: {err}")
                raise RobotConnectionError(f"JAKA command connection failed during {cmd} ({err}); motion stopped.") from err
        if str(reply.get("errorCode")) != jp.OK:
            raise CommandRefused(f"JAKA controller refused {cmd}: errorCode {reply.get('errorCode')}, "
                                 f"{reply.get('errorMsg') or 'no message'}")
        return reply

    def _read_reply(self, cmd: str) -> dict:
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self._cmd_stream.reset()  # nothing else is in flight: a partial object is a lost reply
                raise ProtocolError(f"no valid reply to {cmd} within {self.timeout_s:.1f} s "
                                    f"({self._cmd_stream.malformed} malformed objects skipped so far)")
            self._cmd.settimeout(left)
            try:
                data = self._cmd.recv(65536)
            except TimeoutError:
                continue
            if not data:
                raise OSError("closed by the controller")
            for message in self._cmd_stream.feed(data):
                if message.get("cmdName") == cmd and "errorCode" in message:
                    return message
                self._cmd_stream.malformed += 1  # a stray or foreign object: not this command's reply

    # ---- the commands (radians in, degrees on the wire) ----------------------------------------
    def _await_stage(self, stage: str, done, timeout_s: float, hint: str) -> None:
        """Wait for ``done(state)`` in the stream; a fault, or ``timeout_s`` without it, raises naming ``stage``."""
        try:
            state = self.wait_state(lambda s: done(s) or s.fault is not None, timeout_s, stage)
        except ProtocolError as err:
            raise ProtocolError(f"JAKA start-up: {stage} did not complete within {timeout_s:.1f} s; {hint}") from err
        if not done(state):
            raise RobotFault(f"JAKA start-up: {stage} stopped by the controller: {state.fault}")

    def power_on_and_enable(self, power_timeout_s: float = 30.0, enable_timeout_s: float = 30.0) -> None:
        """Power on, wait until the stream reports ``powered_on``; enable, wait until ``enabled``."""
        if not self.state().powered_on:
            self.call(jp.POWER_ON)
            self._await_stage("power on", lambda s: s.powered_on, power_timeout_s,
                              "check the control cabinet's power and that no emergency stop is engaged")
        if not self.state().enabled:
            self.call(jp.ENABLE)
            self._await_stage("enable", lambda s: s.enabled, enable_timeout_s, "check the drives and the controller's log")

    def in_servo_mode(self) -> bool:
        return bool(self.call(jp.IN_SERVO_MODE).get(jp.IN_SERVO_FIELD))

    def servo_mode(self, on: bool, timeout_s: float = 2.0, settle_s: float = 0.5) -> None:
        """Enter (then poll ``is_in_servomove`` until it holds, and pause ``settle_s`` before the first
        ``servo_j``) or leave servo mode."""
        self.call(jp.SERVO_MODE, relFlag=int(on))
        if not on:
            return
        deadline = time.monotonic() + timeout_s
        while not self.in_servo_mode():
            if time.monotonic() > deadline:
                raise ProtocolError(f"JAKA: servo mode was not entered within {timeout_s:.1f} s of servo_move "
                                    f"({self.state().fault or 'no fault reported'})")
            time.sleep(0.02)
        time.sleep(settle_s)

    def servo_j(self, q_rad, step_num: int = 1) -> None:
        self.call(jp.SERVO_J, jointPosition=jp.to_degrees(q_rad), relFlag=0, stepNum=int(step_num))

    def joint_move(self, q_rad, speed_rad_s: float, accel_rad_s2: float = 1.0) -> None:
        self.call(jp.JOINT_MOVE, jointPosition=jp.to_degrees(q_rad), speed=float(jp.to_degrees([speed_rad_s])[0]),
                  accel=float(jp.to_degrees([accel_rad_s2])[0]), relFlag=0)

    def stop(self) -> None:
        self.call(jp.STOP)

    def set_tool_output(self, index: int, value: int) -> None:
        self.call(jp.SET_OUTPUT, type=jp.TOOL_IO, index=int(index), value=int(value))

    def clear_error(self) -> None:
        self.call(jp.CLEAR_ERROR)

    def disable_and_power_off(self) -> None:
        self.call(jp.DISABLE)
        self.call(jp.POWER_OFF)

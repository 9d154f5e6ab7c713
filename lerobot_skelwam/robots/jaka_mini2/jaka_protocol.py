"""JAKA's public TCP/IP control protocol (https://www.jaka.com/docs/en/guide/tcpip.html), the part
this project speaks, shared by the client and the simulated controller.

Commands go to port 10001 as JSON objects ``{"cmdName": ..., <fields>}``; every command gets one
reply ``{"cmdName": ..., "errorCode": "0" | "1" | "2", "errorMsg": ...}`` (``"0"`` success). Commands
are executed asynchronously: a reply only says the controller accepted it; results are read from
the state stream. Port 10000 streams state objects (about 5 kB each, with nested objects such as
``extio``), one per stream period (about 30 ms by default). JSON objects arrive back to back with no
delimiter and may be split across receives, so a reader frames the byte stream itself
(``JsonStream``).

Units on the wire: joint angles in degrees, joint speeds in degrees per second, Cartesian positions
in millimetres. ``servo_j`` targets are reached over ``stepNum`` controller cycles (8 ms each).
Field types in the stream follow the protocol's field list: ``errcode`` is a hex string (``"0x0"``),
``powered_on`` / ``protective_stop`` / ``emergency_stop`` are 0/1 integers, ``enabled`` /
``drag_status`` / ``inpos`` are booleans. Whether the arm is in servo mode is not streamed: the
``is_in_servomove`` command asks.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

COMMAND_PORT = 10001
STATE_PORT = 10000
SERVO_CYCLE_S = 0.008  # the controller's servo cycle
STATE_PERIOD_S = 0.03  # the state stream's default period measured on real controllers
OK, EXCEPTION, ERROR = "0", "1", "2"  # errorCode values of a reply

# the commands the client sends and the simulated controller serves
POWER_ON, POWER_OFF = "power_on", "power_off"
ENABLE, DISABLE = "enable_robot", "disable_robot"
SERVO_MODE, SERVO_J = "servo_move", "servo_j"  # servo_move relFlag 1 enters servo mode, 0 leaves it
IN_SERVO_MODE = "is_in_servomove"  # reply field IN_SERVO_FIELD
IN_SERVO_FIELD = "in_servomove"
JOINT_MOVE, STOP = "joint_move", "stop_program"
GET_JOINTS, GET_STATE = "get_joint_pos", "get_robot_state"
SET_OUTPUT, CLEAR_ERROR = "set_digital_output", "clear_error"
TOOL_IO = 1  # ``type`` of set_digital_output addressing the tool-flange outputs


def encode(message: dict) -> bytes:
    return json.dumps(message, separators=(",", ":")).encode()


def reply(cmd: str, code: str = OK, msg: str = "", **fields) -> dict:
    return {"cmdName": cmd, "errorCode": code, "errorMsg": msg, **fields}


def to_degrees(q_rad) -> list[float]:
    return [math.degrees(float(v)) for v in q_rad]


def to_radians(q_deg) -> list[float]:
    return [math.radians(float(v)) for v in q_deg]


def hex_code(value) -> int:
    """A protocol error code: a hex string (``"0x0"``, ``"0x42"``) or, leniently, an integer."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise TypeError(f"error code {value!r} is neither a hex string nor an integer")
    return value if isinstance(value, int) else int(value, 16)


# what the framer stops at: a whole string (escapes respected), an unfinished one, or a brace
_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|"|[{}]', re.DOTALL)


class JsonStream:
    """Frames a byte stream into JSON objects: an object ends where the brace depth of its opening
    ``{`` returns to zero, braces inside strings (escapes respected) not counted, so a frame split
    across receives waits for its remaining bytes, whatever nested objects it holds. Bytes between
    objects, and a closed span that does not parse, are dropped and counted in ``malformed``; an
    object still open after ``max_object`` characters is dropped too, and framing restarts at the
    next ``{``. ``reset`` drops a pending partial object (a reply that timed out)."""

    def __init__(self, max_object: int = 1 << 18):
        self.max_object = max_object
        self.malformed = 0
        self._buffer = ""
        self._scan = 0  # where scanning of the pending object resumes
        self._depth = 0

    def reset(self) -> None:
        if self._buffer.strip():
            self.malformed += 1
        self._buffer, self._scan, self._depth = "", 0, 0

    def feed(self, data: bytes) -> list[dict]:
        self._buffer += data.decode("utf-8", errors="replace")
        out: list[dict] = []
        while True:
            if self._depth == 0:  # between objects: skip to the next opening brace
                start = self._buffer.find("{")
                if self._buffer[: len(self._buffer) if start < 0 else start].strip():
                    self.malformed += 1
                if start < 0:
                    self._buffer = ""
                    return out
                self._buffer, self._scan = self._buffer[start:], 0
            end = self._object_end()
            if end is None:
                if len(self._buffer) > self.max_object:
                    self.malformed += 1
                    self._buffer, self._scan, self._depth = self._buffer[1:], 0, 0
                    continue
                return out
            text, self._buffer, self._scan = self._buffer[:end], self._buffer[end:], 0
            try:
                obj = json.loads(text)
            except json.JSONDecodeError:
                self.malformed += 1
                continue
            if isinstance(obj, dict):
                out.append(obj)
            else:
                self.malformed += 1

    def _object_end(self) -> int | None:
        """One past the ``}`` closing the object at the buffer's start, or None (scanning resumes later)."""
        while True:
            token = _TOKEN.search(self._buffer, self._scan)
            if token is None:
                self._scan = len(self._buffer)
                return None
            text = token.group()
            if text == '"':  # a string not yet complete: wait for more bytes
                self._scan = token.start()
                return None
            self._scan = token.end()
            if text == "{":
                self._depth += 1
            elif text == "}":
                self._depth -= 1
                if self._depth == 0:
                    return self._scan


@dataclass
class ControllerState:
    """One state-stream object, parsed (radians, metres). ``received`` is the client's clock (s)."""

    joints: tuple[float, ...]
    tcp_position: tuple[float, float, float]
    powered_on: bool
    enabled: bool
    drag_status: bool
    emergency_stop: bool
    protective_stop: bool
    errcode: int
    errmsg: str
    tool_outputs: tuple[int, ...]
    received: float = 0.0

    @property
    def fault(self) -> str | None:
        """Why the arm cannot move now, or None."""
        code = f"errcode {self.errcode:#x}: {self.errmsg or 'no message'}"
        if self.emergency_stop:
            return f"emergency stop is engaged ({code})"
        if self.protective_stop:
            return f"the controller is in a protective stop ({code})"
        if self.errcode:
            return f"controller error, {code}"
        return None

    @classmethod
    def parse(cls, message: dict, received: float, dof: int) -> ControllerState:
        """Fields as the protocol types them; raises KeyError/ValueError/TypeError on a message that
        is not a state object (a field missing or of another type)."""
        joints = tuple(to_radians(message["joint_actual_position"]))
        if len(joints) != dof or not all(math.isfinite(v) for v in joints):
            raise ValueError(f"joint_actual_position has {len(joints)} finite values, expected {dof}")
        position = message["actual_position"]
        return cls(
            joints=joints,
            tcp_position=tuple(float(v) / 1000.0 for v in position[:3]),
            powered_on=bool(int(message["powered_on"])),
            enabled=bool(message["enabled"]),
            drag_status=bool(message.get("drag_status", False)),
            emergency_stop=bool(int(message.get("emergency_stop", 0))),
            protective_stop=bool(int(message.get("protective_stop", 0))),
            errcode=hex_code(message.get("errcode", "0x0")),
            errmsg=str(message.get("errmsg", "")),
            tool_outputs=tuple(int(v) for v in message.get("tio_dout", [])),
            received=received,
        )

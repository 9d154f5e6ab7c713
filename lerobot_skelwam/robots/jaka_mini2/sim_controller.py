"""A simulated JAKA controller: the project's JAKA mini2 model (``SimulatedArm``) behind JAKA's TCP/IP
protocol on loopback, in the real controller's format, so the robot, its recording and its deployment
run without hardware.

    skelwam-sim-jaka --command-port 10001 --state-port 10000 --camera-port 5555 [--free-drive]

Served: power on/off, enable/disable, servo mode (``servo_move``, ``is_in_servomove``) with
``servo_j`` (absolute or relative, stepNum), ``joint_move``, ``stop_program``, ``get_joint_pos``,
``get_robot_state`` (string states), tool digital outputs (output 0 drives the parallel jaw: 1 open,
0 closed) and ``clear_error``; anything else is refused as an unknown command. As on a real
controller, power-on, enable and servo-mode entry complete a while after their reply (the stream
then reports them), the state stream carries the full public field set (hex ``errcode``, nested
``extio``, ``len``; about 5 kB a frame) every ``state_period_s`` (30 ms), and an emergency stop
drops the power. Drag teaching is the operator's free-drive button (no command enters it):
``free_drive=True`` is an operator who holds it while the arm is enabled and not servoing, until
the arm is disabled after teaching; a simulated hand then guides the arm and works the jaw. Only one command client at a time (a second
one is refused while the first holds the port); any number of state clients. Faults can be
injected for tests. The protocol has no authentication: serve on loopback (a warning says so otherwise).
"""

from __future__ import annotations

import json
import math
import select
import socket
import sys
import threading
import time

import numpy as np

from ...embodiments import load_embodiment
from ..sim_arm import CameraPublisher, SimulatedArm, hand_guide
from ..timing import close_socket, run_at_rate
from . import jaka_protocol as jp

JAW_OUTPUT = 0  # tool output driving the jaw in the simulated cell
DRAG_STROKE_S = 2.0  # the simulated operator's hand-guided stroke (s)
ERR_PROTECTIVE = 0x1F040019  # errcode the simulation reports with an injected protective stop
TASK_STATE = {(False, False): 1, (True, False): 2, (True, True): 4}  # task_state: powered off / on / enabled


def _listener(host: str, port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(8)
    sock.settimeout(0.2)
    return sock


def _open(sock: socket.socket) -> bool:
    """The peer has not closed ``sock`` (no end-of-stream waiting in it)."""
    try:
        readable, _, _ = select.select([sock], [], [], 0)
        return not (readable and sock.recv(1, socket.MSG_PEEK) == b"")
    except OSError:
        return False


def _frame_bytes(frame: dict) -> bytes:
    """A state frame on the wire (JSON with a space after each separator)."""
    return json.dumps(frame).encode()


def _extio() -> dict:
    """The extension-IO object of a frame (no extension modules set up): nested objects and lists."""
    return {"status": 0, "setup": [{"type": 0, "name": "none", "comm": {"ip": "0.0.0.0", "port": 502, "slave_id": 1},
                                     "pinmap": {"din": [0, 0], "dout": [0, 0], "ain": [0, 0], "aout": [0, 0]}}],
            "pinmap": [[0, 0], [0, 0], [0, 0], [0, 0]], "din": [], "dout": [], "ain": [], "aout": []}


def _analog(n: int, lsb: float) -> list[float]:
    """Analog inputs reading converter noise (a few LSB, V)."""
    return [lsb * ((7 * i) % 5) for i in range(n)]


def _monitor_data(x: np.ndarray, dof: int) -> list:
    """``monitor_data``: cabinet figures, then per joint current (A), voltage (V), temperature (C),
    power (W) and a few counters."""
    load = np.abs(np.sin(x))
    joints = [[0.4 + 0.3 * float(load[i]), 47.9 + 0.01 * i, 35.2 + float(load[i]), 11.7 * float(load[i]), 0.0137 * (i + 1),
               1200 + i, 86400 + i, 0.0, 0.0, 0.0, 0.0, 0.0] for i in range(dof)]
    return [1, 0, 31.25, 58.75, 1.22, joints, [0.0] * 6]


class JakaSimController:
    """Serves the protocol for one simulated JAKA mini2. Ports 0 pick free ports (see ``ports``).
    ``power_on_s`` / ``enable_s`` / ``servo_entry_s``: how long after its reply power-on, enable and
    entering servo mode complete; ``free_drive``: the operator holds the free-drive button (one
    teaching session: until the arm is disabled while hand-guided)."""

    def __init__(self, host: str = "127.0.0.1", command_port: int = jp.COMMAND_PORT, state_port: int = jp.STATE_PORT,
                 camera_port: int | None = None, camera_fps: float = 15.0, state_period_s: float = jp.STATE_PERIOD_S,
                 power_on_s: float = 1.0, enable_s: float = 0.5, servo_entry_s: float = 0.1, free_drive: bool = False,
                 robot: str = "jaka_mini2", calibration=None, x0=None):
        self.embodiment = load_embodiment(robot)
        self.arm = SimulatedArm(self.embodiment, jp.SERVO_CYCLE_S, x0)
        self.state_period_s = state_period_s
        self.delays = {"powered": power_on_s, "enabled": enable_s, "servo_mode": servo_entry_s}
        self._pending: dict[str, float] = {}  # state -> when its accepted command completes (monotonic s)
        self.powered = self.enabled = self.servo_mode = self.drag = False
        self.free_drive = free_drive
        self.estop = self.protective = False
        self.state_silenced = False  # fault injection: a hung stream, the connection still open
        self.errcode, self.errmsg = 0, ""
        self.tool_outputs = [1, 0]  # jaw open
        self.servo_j_count = 0
        self._corrupt: list[bytes] = []  # replaced bytes for the next replies (fault injection)
        self._stop = threading.Event()
        self._lock = threading.RLock()  # the controller state, between the command and the servo threads
        self._command_sock = _listener(host, command_port)
        self._state_sock = _listener(host, state_port)
        self._client: socket.socket | None = None
        self._state_clients: list[socket.socket] = []
        self._clients_lock = threading.Lock()
        self.cameras = None
        if camera_port is not None:
            from ...vision import load_calibration

            self.cameras = CameraPublisher(self.arm, calibration or load_calibration(robot), host, camera_port, camera_fps)
        self._threads = [threading.Thread(target=f, name=n, daemon=True) for f, n in (
            (self._serve_commands, "jaka-commands"), (self._accept_state_clients, "jaka-state-accept"),
            (self._stream_state, "jaka-state"), (self._servo_loop, "jaka-servo"))]

    @property
    def ports(self) -> dict[str, int]:
        ports = {"command_port": self._command_sock.getsockname()[1], "state_port": self._state_sock.getsockname()[1]}
        if self.cameras is not None:
            ports["camera_port"] = self.cameras.port
        return ports

    def start(self) -> JakaSimController:
        for t in self._threads:
            t.start()
        if self.cameras is not None:
            self.cameras.start()
        return self

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            if t.ident is not None:  # started
                t.join(timeout=2.0)
        self.drop_connections()
        self._command_sock.close()
        self._state_sock.close()
        if self.cameras is not None:
            self.cameras.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # ---- fault injection ---------------------------------------------------------------------
    def inject_error(self, code: int, message: str) -> None:
        """A controller error: motion stops and the state stream reports ``errcode``."""
        self._fault(code, message)

    def inject_protective_stop(self, message: str = "collision detected", code: int = ERR_PROTECTIVE) -> None:
        """A protective stop (a collision): motion stops; ``clear_error`` recovers."""
        with self._lock:
            self.protective = True
            self._fault(code, message)

    def set_emergency_stop(self, engaged: bool = True) -> None:
        """The e-stop button: motion stops and the drives lose power (power on and enable again after release)."""
        with self._lock:
            self.estop = engaged
            if engaged:
                self._halt()
                self.powered = self.enabled = False
                self._pending.clear()

    def corrupt_next_replies(self, *payloads: bytes) -> None:
        """The next replies are sent as these bytes instead (truncated or malformed JSON)."""
        self._corrupt.extend(payloads)

    def drop_connections(self) -> None:
        """Close every client connection (a cable pulled)."""
        with self._clients_lock:
            for sock in [self._client, *self._state_clients]:
                close_socket(sock)
            self._client, self._state_clients = None, []

    # ---- controller ---------------------------------------------------------------------------
    def _halt(self) -> None:
        self.servo_mode = False
        self._pending.pop("servo_mode", None)
        self.arm.hold()

    def _fault(self, code: int, message: str) -> None:
        with self._lock:
            self.errcode, self.errmsg = code, message
            self._halt()

    def _ready(self) -> str | None:
        if self.estop:
            return "emergency stop is engaged"
        if self.errcode:
            return f"controller error {self.errcode:#x} pending; clear_error first"
        if not (self.powered and self.enabled):
            return "robot is not powered on and enabled"
        return None

    def _end_teaching(self) -> None:
        """The arm is disabled during drag teaching: the operator lets go of free drive for good."""
        if self.drag:
            self.free_drive = False

    def _later(self, state: str) -> None:
        """``state`` becomes true once its delay has passed (the command was accepted now)."""
        self._pending[state] = time.monotonic() + self.delays[state]

    def _set_jaw_from_outputs(self) -> None:
        with self.arm.lock:
            self.arm.jaw = 1.0 if self.tool_outputs[JAW_OUTPUT] else -1.0

    def _joint_target(self, message: dict, relative: bool) -> np.ndarray:
        values = message["jointPosition"]
        if len(values) != self.embodiment.dof:
            raise ValueError(f"jointPosition needs {self.embodiment.dof} values, got {len(values)}")
        goal = np.asarray(jp.to_radians(values))
        return self.arm.snapshot()[0] + goal if relative else goal

    def handle(self, message: dict) -> dict:
        """The reply to one command (also applies it)."""
        cmd = message.get("cmdName")
        if not isinstance(cmd, str):
            return jp.reply(str(cmd), jp.EXCEPTION, "missing cmdName")
        try:
            with self._lock:
                return self._apply(cmd, message)
        except (KeyError, TypeError, ValueError) as err:
            return jp.reply(cmd, jp.EXCEPTION, f"bad {cmd}: {err}")

    def _apply(self, cmd: str, m: dict) -> dict:
        if cmd == jp.POWER_ON:
            if self.estop:
                return jp.reply(cmd, jp.ERROR, "emergency stop is engaged")
            if not self.powered:
                self._later("powered")
            return jp.reply(cmd)
        if cmd == jp.POWER_OFF:
            self._end_teaching()
            self._halt()
            self.powered = self.enabled = False
            self._pending.clear()
            return jp.reply(cmd)
        if cmd == jp.ENABLE:
            if not self.powered:
                return jp.reply(cmd, jp.ERROR, "robot is not powered on")
            if not self.enabled:
                self._later("enabled")
            return jp.reply(cmd)
        if cmd == jp.DISABLE:
            self._end_teaching()
            self._halt()
            self.enabled = False
            self._pending.pop("enabled", None)
            return jp.reply(cmd)
        if cmd == jp.CLEAR_ERROR:
            self.errcode, self.errmsg, self.protective = 0, "", False
            return jp.reply(cmd)
        if cmd == jp.GET_JOINTS:
            return jp.reply(cmd, joint_pos=jp.to_degrees(self.arm.snapshot()[0]))
        if cmd == jp.GET_STATE:
            return jp.reply(cmd, enable="robot_enabled" if self.enabled else "robot_disabled",
                            power="powered_on" if self.powered else "powered_off")
        if cmd == jp.IN_SERVO_MODE:
            return jp.reply(cmd, **{jp.IN_SERVO_FIELD: self.servo_mode})
        if cmd == jp.SET_OUTPUT:
            index, value = int(m["index"]), int(m["value"])
            if int(m.get("type", jp.TOOL_IO)) != jp.TOOL_IO or not 0 <= index < len(self.tool_outputs):
                return jp.reply(cmd, jp.ERROR, f"no tool output {index}")
            self.tool_outputs[index] = 1 if value else 0
            self._set_jaw_from_outputs()
            return jp.reply(cmd)
        if cmd == jp.STOP:
            self._halt()
            return jp.reply(cmd)
        if cmd not in (jp.SERVO_MODE, jp.SERVO_J, jp.JOINT_MOVE):
            return jp.reply(cmd, jp.EXCEPTION, f"unknown command {cmd!r}")
        not_ready = self._ready()
        if not_ready:
            return jp.reply(cmd, jp.ERROR, not_ready)
        if cmd == jp.SERVO_MODE:
            if not int(m["relFlag"]):
                self._halt()
            elif self.drag:
                return jp.reply(cmd, jp.ERROR, "servo mode is refused in drag mode")
            elif not self.servo_mode:
                self.arm.hold()
                self._later("servo_mode")
            return jp.reply(cmd)
        if cmd == jp.SERVO_J:
            if not self.servo_mode:
                return jp.reply(cmd, jp.ERROR, "not in servo mode (servo_move relFlag 1, then is_in_servomove)")
            self.servo_j_count += 1
            refusal = self.arm.servo(self._joint_target(m, bool(int(m.get("relFlag", 0)))), int(m.get("stepNum", 1)))
            if refusal is not None:
                self._fault(*refusal)
                return jp.reply(cmd, jp.ERROR, refusal[1])
            return jp.reply(cmd)
        if self.servo_mode or self.drag:
            return jp.reply(cmd, jp.ERROR, "joint_move is refused in servo or drag mode")
        speed = math.radians(float(m.get("speed", 20.0)))
        refusal = self.arm.move(self._joint_target(m, bool(int(m.get("relFlag", 0)))), speed)
        return jp.reply(cmd) if refusal is None else jp.reply(cmd, jp.ERROR, refusal[1])

    def _update_modes(self) -> None:
        """Complete accepted commands whose delay has passed; the operator's free drive."""
        now = time.monotonic()
        for state, at in list(self._pending.items()):
            if now >= at:
                setattr(self, state, True)
                del self._pending[state]
        drag = self.free_drive and self.enabled and not (self.servo_mode or self.errcode or self.estop)
        if drag != self.drag:
            self.drag = drag
            if drag:
                x, _ = self.arm.snapshot()
                self.arm.start_guide(hand_guide(x, self.arm.lower, self.arm.upper, period_s=2 * DRAG_STROKE_S))
            else:
                self.arm.stop_guide()

    def state_message(self) -> dict:
        """One state-stream frame: the public field set (the driver reads the fields ``ControllerState`` parses)."""
        with self._lock:
            x, _ = self.arm.snapshot()
            tcp = self.arm.tcp_position() * 1000.0
            enabled = self.enabled
            frame = {
                "len": 0,
                "drag_status": self.drag,
                "extio": _extio(),
                "errcode": f"{self.errcode:#x}", "errmsg": self.errmsg,
                "monitor_data": _monitor_data(x, self.embodiment.dof),
                "torqsensor": [[0, "192.168.2.108", 10000, [0.0] * 6, 0, [0.0] * 6, 0, [0.0] * 6], [0, 0, [0.0] * 6, [0.0] * 6]],
                "joint_actual_position": jp.to_degrees(x),
                "actual_position": [*tcp.tolist(), 180.0, 0.0, 0.0],
                "din": [0] * 144, "dout": [0] * 144, "ain": _analog(66, 0.00122), "aout": _analog(66, 0.00061),
                "tio_din": [0] * 8, "tio_dout": list(self.tool_outputs), "tio_ain": [0.0],
                "task_state": TASK_STATE[(self.powered, self.powered and enabled)], "homed": [1] * 9,
                "task_mode": 1, "interp_state": 0, "enabled": enabled, "paused": False, "rapidrate": 1.0,
                "current_tool_id": 0, "current_user_id": 0, "on_soft_limit": 0, "emergency_stop": int(self.estop),
                "drag_near_limit": [0] * self.embodiment.dof, "powered_on": int(self.powered),
                "protective_stop": int(self.protective), "inpos": not self.arm.moving, "motion_mode": 0,
                "curr_tcp_trans_vel": 0.0,
            }
        frame["len"] = len(_frame_bytes(frame))  # the frame's own byte length (the digits it adds are counted too)
        frame["len"] = len(_frame_bytes(frame))
        return frame

    # ---- threads ------------------------------------------------------------------------------
    def _servo_cycle(self) -> None:
        with self._lock:
            self._update_modes()
        self.arm.step()
        if self.drag:  # the simulated operator closes the jaw in the second half of each guided stroke
            self.tool_outputs[JAW_OUTPUT] = int(self.arm.guide_time % DRAG_STROKE_S < DRAG_STROKE_S / 2)
            self._set_jaw_from_outputs()

    def _servo_loop(self) -> None:
        run_at_rate(self.arm.cycle_s, self._stop, self._servo_cycle)

    def _accept(self, sock: socket.socket, on_client) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = sock.accept()
            except (TimeoutError, OSError):
                continue
            with self._clients_lock:
                on_client(conn)

    def _new_command_client(self, conn: socket.socket) -> None:
        if self._client is not None and _open(self._client):  # one commanding client at a time: a second is refused
            close_socket(conn)
            return
        close_socket(self._client)  # one that has just closed its end
        self._client = conn
        threading.Thread(target=self._command_session, args=(conn,), daemon=True).start()

    def close_command_client(self) -> None:
        """Close the commanding client's connection only (the state stream goes on), as a real
        controller does when another client takes its command port."""
        with self._clients_lock:
            close_socket(self._client)
            self._client = None

    def _serve_commands(self) -> None:
        self._accept(self._command_sock, self._new_command_client)

    def _command_session(self, conn: socket.socket) -> None:
        try:
            self._serve_client(conn)
        finally:
            with self._clients_lock:
                if self._client is conn:  # gone: the port is free for the next client
                    close_socket(conn)
                    self._client = None

    def _serve_client(self, conn: socket.socket) -> None:
        stream = jp.JsonStream()
        conn.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data = conn.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            for message in stream.feed(data):
                response = self._corrupt.pop(0) if self._corrupt else jp.encode(self.handle(message))
                try:
                    conn.sendall(response)
                except OSError:
                    return

    def _accept_state_clients(self) -> None:
        self._accept(self._state_sock, lambda conn: self._state_clients.append(conn))  # the list is replaced as clients drop

    def _send_state(self) -> None:
        if self.state_silenced:
            return
        payload = _frame_bytes(self.state_message())
        with self._clients_lock:
            alive = []
            for sock in self._state_clients:
                try:
                    sock.sendall(payload)
                    alive.append(sock)
                except OSError:
                    sock.close()
            self._state_clients = alive

    def _stream_state(self) -> None:
        run_at_rate(self.state_period_s, self._stop, self._send_state)


def exposure_warning(host: str) -> str | None:
    """A warning when ``host`` serves beyond this machine (the protocol has no authentication), else None."""
    if host in ("127.0.0.1", "localhost", "::1"):
        return None
    return (f"skelwam-sim-jaka: serving on {host}: JAKA's TCP/IP protocol has no authentication, so anyone who "
            "reaches these ports can power on and move the arm; serve on 127.0.0.1 unless the network is yours alone")


def main(argv: list[str] | None = None) -> None:
    """``skelwam-sim-jaka``: serve a simulated JAKA mini2 until interrupted; prints its ports as JSON."""
    import argparse
    import signal

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--command-port", type=int, default=jp.COMMAND_PORT, help="0 picks a free port")
    parser.add_argument("--state-port", type=int, default=jp.STATE_PORT, help="0 picks a free port")
    parser.add_argument("--camera-port", type=int, default=None, help="publish the cell's cameras over ZMQ here (0: free port)")
    parser.add_argument("--camera-fps", type=float, default=15.0)
    parser.add_argument("--calibration", default=None, help="cell calibration YAML (default: the robot's)")
    parser.add_argument("--state-period-ms", type=float, default=1e3 * jp.STATE_PERIOD_S, help="state stream period")
    parser.add_argument("--power-on-s", type=float, default=1.0, help="how long power-on takes after its reply")
    parser.add_argument("--free-drive", action="store_true",
                        help="a simulated operator holds the free-drive button while the arm is enabled and not "
                             "servoing, until it is disabled after teaching (one drag-teaching session)")
    args = parser.parse_args(argv)
    warning = exposure_warning(args.host)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    calibration = None
    if args.calibration:
        from ...vision import load_calibration

        calibration = load_calibration(args.calibration)
    sim = JakaSimController(args.host, args.command_port, args.state_port, args.camera_port, args.camera_fps,
                            state_period_s=args.state_period_ms / 1e3, power_on_s=args.power_on_s,
                            free_drive=args.free_drive, calibration=calibration)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with sim:
        print(json.dumps({"host": args.host, **sim.ports}), flush=True)
        stop.wait()

"""JAKA mini2 against the simulated controller on loopback, in the real controller's format: the
frame parser, start-up, the protocol client, servo streaming, joint moves, the safety layer (limits,
per-step bound, watchdog), fault handling and recovery, and drag teaching."""

import json
import socket
import threading
import time

import numpy as np
import pytest
from lerobot.cameras.zmq import ZMQCameraConfig
from lerobot.utils.errors import DeviceNotConnectedError

from lerobot_skelwam.robots import JakaMini2, JakaMini2Config
from lerobot_skelwam.robots.errors import OperatorTimeout, ProtocolError, RobotConnectionError, RobotFault
from lerobot_skelwam.robots.jaka_mini2 import jaka_protocol as jp
from lerobot_skelwam.robots.jaka_mini2.jaka_client import JakaClient
from lerobot_skelwam.robots.jaka_mini2.sim_controller import JakaSimController, _frame_bytes, exposure_warning
from lerobot_skelwam.robots.skeleton_deployment import SKELETON_KEYS
from lerobot_skelwam.skeleton import TCP_POSITION
from lerobot_skelwam.vision.calibration import CalibrationError

from .sim_processes import wait_until


@pytest.fixture
def sim():
    """The real-format controller, power-on and enable shortened (0.3 s, 0.1 s) to keep the tests short."""
    with JakaSimController(command_port=0, state_port=0, power_on_s=0.3, enable_s=0.1) as controller:
        yield controller


def make_robot(sim, **overrides) -> JakaMini2:
    ports = sim.ports
    return JakaMini2(JakaMini2Config(host="127.0.0.1", command_port=ports["command_port"], state_port=ports["state_port"],
                                     **overrides))


def joints(robot, obs) -> np.ndarray:
    return np.array([obs[k] for k in robot.joint_keys])


def test_json_stream_frames_by_outer_braces_and_skips_garbage():
    stream = jp.JsonStream()
    assert stream.feed(b'{"a": "x}\\"{", "b": [1, {"c": 2}]}{"d"') == [{"a": 'x}"{', "b": [1, {"c": 2}]}]
    assert stream.feed(b': 3}noise{"e": 4}') == [{"d": 3}, {"e": 4}]
    assert stream.malformed == 1
    # a nested object arriving first is never taken for the frame: the outer object waits for its end
    assert stream.feed(b'{"extio": {"status": 0}, "err') == []
    assert stream.feed(b'code": "0x0"}') == [{"extio": {"status": 0}, "errcode": "0x0"}]
    assert stream.feed(b'{"broken": tru}{"g": 6}') == [{"g": 6}]
    assert stream.malformed == 2
    stream.feed(b'{"cmdName": "servo_j", "errorCo')  # a reply cut short: dropped when its wait times out
    stream.reset()
    assert stream.feed(b'{"h": 7}') == [{"h": 7}] and stream.malformed == 3


def test_real_format_frames_parse_split_at_every_byte_offset():
    """The controller's frames (the public field set: hex errcode, nested extio, len; ~4 kB) arrive
    split anywhere: every frame is parsed, and its fields typed as the protocol types them."""
    controller = JakaSimController(command_port=0, state_port=0)
    try:
        controller.inject_protective_stop("collision detected", code=0x42)
        frame = _frame_bytes(controller.state_message())
    finally:
        controller.close()
    assert len(frame) > 3500 and b'"extio": {' in frame and b'"errcode": "0x42"' in frame
    message = json.loads(frame)
    assert message["len"] == len(frame)
    state = jp.ControllerState.parse(message, 0.0, 6)
    assert state.errcode == 0x42 and state.protective_stop and "collision detected" in state.fault
    stream = jp.JsonStream()
    for k in range(1, len(frame)):
        assert stream.feed(frame[:k]) == [], k
        assert stream.feed(frame[k:]) == [message], k
    chunks = [(frame * 100)[i:i + 1448] for i in range(0, 100 * len(frame), 1448)]  # one TCP segment each
    assert sum(len(stream.feed(c)) for c in chunks) == 100 and stream.malformed == 0


def test_client_protocol_round_trip_and_refusals(sim):
    client = JakaClient("127.0.0.1", **sim.ports, timeout_s=0.5)
    client.connect()
    try:
        state = client.state()
        assert not state.enabled and state.joints == pytest.approx(tuple(sim.embodiment.home.tolist()))
        with pytest.raises(Exception, match="not powered on and enabled"):  # no motion before enable
            client.servo_mode(True)
        client.power_on_and_enable()
        client.servo_mode(True)
        with pytest.raises(Exception, match="beyond its limits"):
            client.servo_j(np.array(state.joints) + [0, 3.0, 0, 0, 0, 0])
        faulted = client.wait_state(lambda s: s.errcode != 0, 1.0, "the error")  # results arrive on the stream
        assert faulted.fault.startswith("controller error") and not client.in_servo_mode()
        client.clear_error()
        assert client.call(jp.GET_STATE)["enable"] == "robot_enabled"  # states as strings
        with pytest.raises(Exception, match="unknown command 'drag_mode'"):  # not in the public command list
            client.call("drag_mode", enable=1)
        sim.state_silenced = True  # a hung controller, the connection still open
        time.sleep(client.timeout_s * 1.5)
        with pytest.raises(RobotConnectionError, match="state stream silent for"):
            client.state()
        time.sleep(client.timeout_s)  # stale again; the stream resumes while the caller waits: no error
        threading.Timer(client.timeout_s / 4, lambda: setattr(sim, "state_silenced", False)).start()
        assert time.monotonic() - client.state().received < client.timeout_s
        assert client.wait_state(lambda s: s.fault is None, 1.0)
    finally:
        client.close()


def test_servo_streaming_tracks_commands_within_limits_and_step_bound(sim):
    robot = make_robot(sim, max_joint_step_rad=0.1, watchdog_timeout_s=5.0)
    robot.connect()
    try:
        x0 = joints(robot, robot.get_observation())
        sent, lag = [], []
        for i in range(55):  # a sweep, then targets far beyond joint 2's limit
            x = x0 + 0.2 * np.sin(i / 12.0) if i < 30 else x0 + [0.0, 5.0, 0.0, 0.0, 0.0, 0.0]
            applied = robot.send_action({**dict(zip(robot.joint_keys, x)), "jaw.pos": 1.0 if i < 20 else -1.0})
            sent.append(joints(robot, applied))
            time.sleep(1 / 30)
            if i < 30:
                lag.append(np.abs(joints(robot, robot.get_observation()) - sent[-1]).max())
        deadline = time.monotonic() + 5.0
        while np.abs(joints(robot, robot.get_observation()) - sent[-1]).max() > 1e-6 and time.monotonic() < deadline:
            time.sleep(0.05)
        obs = robot.get_observation()
        sent = np.array(sent)
        lower, upper = robot.limits.lower, robot.limits.upper
        assert np.all(sent >= lower - 1e-12) and np.all(sent <= upper + 1e-12)
        assert np.abs(np.diff(np.vstack([x0, sent]), axis=0)).max() <= 0.1 + 1e-9
        assert max(lag) < 0.05  # during the sweep the arm stays within one action's motion of its command
        assert sent[-1][1] == pytest.approx(upper[1])  # held at the limit, never beyond
        # measured joints track the commands: settled on the last target, and the controller never refused one
        assert np.abs(joints(robot, obs) - sent[-1]).max() < 1e-6
        assert sim.errcode == 0 and sim.servo_j_count > 100
        assert sim.arm.max_cycle_step <= sim.arm.max_speed.max() * jp.SERVO_CYCLE_S + 1e-9
        assert obs["jaw.pos"] == -1.0 and sim.tool_outputs[0] == 0
    finally:
        robot.disconnect()
    assert not sim.enabled and not sim.powered


def test_disconnect_right_after_an_action_ends_on_that_action(sim):
    """The last action's segment is streamed to its end before servo mode is left, however late the
    stream's cycles run (lerobot-replay disconnects one action period after its last action)."""
    robot = make_robot(sim, max_joint_step_rad=0.3, watchdog_timeout_s=5.0)
    robot.connect()
    x0 = joints(robot, robot.get_observation())
    applied = robot.send_action({**dict(zip(robot.joint_keys, x0 + 0.2)), "jaw.pos": 1.0})
    robot.disconnect()
    assert np.abs(sim.arm.snapshot()[0] - joints(robot, applied)).max() < 1e-9 and not sim.servo_mode


def test_skeleton_actions_are_decoded_within_the_velocity_bound_and_time_scaled():
    """The robot's skeleton interface (the env's, ``SkeletonInterface``): a canonical action 4 cm away
    is realised over several control periods, each period's joint targets within speed_fraction of
    the velocity limits over the period, and the arm ends where the action puts the TCP."""
    with JakaSimController(command_port=0, state_port=0, camera_port=0, camera_fps=5, power_on_s=0.3, enable_s=0.1) as controller:
        ports = controller.ports
        cameras = {n: ZMQCameraConfig(server_address="127.0.0.1", port=ports["camera_port"], camera_name=n, width=640, height=480, fps=5)
                   for n in ("external", "wrist")}
        robot = make_robot(controller, interface="skeleton", cameras=cameras, canonical_image_size=32, camera_max_age_ms=3000,
                           watchdog_timeout_s=5.0)
        robot.connect()
        try:
            z = np.array([robot.get_observation()[k] for k in SKELETON_KEYS])
            x0 = controller.arm.x.copy()
            goal = z.copy()
            goal[TCP_POSITION.start + 1] += 0.04  # sideways (task-frame y): 4 periods at half speed
            robot.send_action(dict(zip(SKELETON_KEYS, goal)))
            step = robot.deployment.interface.last_step
            targets = np.array([x0, *(r.x.numpy() for r in step.results)])
            bound = robot.embodiment.velocity_limits.numpy() * robot.config.control_period_s * robot.config.speed_fraction
            assert step.slowdown > 1 and step.status.value == "reached"
            assert np.all(np.abs(np.diff(targets, axis=0)) <= bound + 1e-9)
            wait_until(lambda: np.abs(controller.arm.x - targets[-1]).max() < 1e-4, what="the arm at the last target")
            z_end = np.array([robot.get_observation()[k] for k in SKELETON_KEYS])
            assert np.abs(z_end[TCP_POSITION] - goal[TCP_POSITION]).max() < 1e-3
            assert robot.stats["slowed"] == 1 and robot.stats["decode_reached"] == 1
        finally:
            robot.disconnect()


def test_joint_move_reaches_start_pose_and_no_motion_before_connect(sim):
    robot = make_robot(sim, start_pose=[3.0, 0.5, 1.1, 0.1, 1.4, 0.2], start_speed_rad_s=1.0)
    with pytest.raises(DeviceNotConnectedError):
        robot.send_action({**dict.fromkeys(robot.joint_keys, 0.0), "jaw.pos": 1.0})
    assert sim.arm.cycles > 0 and not sim.servo_mode
    robot.connect()
    try:
        assert joints(robot, robot.get_observation()) == pytest.approx([3.0, 0.5, 1.1, 0.1, 1.4, 0.2], abs=1e-6)
    finally:
        robot.disconnect()
    with pytest.raises(CalibrationError, match="calibration"):
        make_robot(sim, cell_calibration="/nonexistent/cell.yaml").connect()


def test_watchdog_stops_motion_and_actions_resume(sim):
    robot = make_robot(sim, watchdog_timeout_s=0.2, max_joint_step_rad=0.5)
    robot.connect()
    try:
        x0 = joints(robot, robot.get_observation())
        robot.send_action({**dict(zip(robot.joint_keys, x0 + 0.4)), "jaw.pos": 1.0})
        # no action: the watchdog fires mid-motion (the 0.4 rad move needs ~0.5 s at half speed)
        wait_until(lambda: robot.streamer.watchdog_trips == 1 and not sim.servo_mode, what="the watchdog")
        held = sim.arm.snapshot()[0]
        time.sleep(0.2)
        assert np.abs(sim.arm.snapshot()[0] - held).max() == 0.0  # motion stopped
        assert np.abs(held - x0).max() < 0.4 - 1e-3
        robot.send_action({**dict(zip(robot.joint_keys, held)), "jaw.pos": 1.0})
        time.sleep(0.05)
        assert sim.servo_mode and not robot.streamer.tripped
    finally:
        robot.disconnect()


def test_controller_error_estop_and_lost_connection_stop_motion_with_clear_errors(sim):
    robot = make_robot(sim)
    robot.connect()
    x0 = joints(robot, robot.get_observation())
    robot.send_action({**dict(zip(robot.joint_keys, x0 + 0.05)), "jaw.pos": 1.0})
    sim.inject_error(0x4A1, "joint 3 overcurrent")
    wait_until(lambda: robot.backend.client.state().fault, what="the error on the state stream")
    with pytest.raises(RobotFault, match="joint 3 overcurrent"):
        robot.send_action({**dict(zip(robot.joint_keys, x0)), "jaw.pos": 1.0})
    assert not sim.servo_mode and not sim.arm.moving
    robot.clear_fault()
    robot.disconnect()

    robot = make_robot(sim)
    robot.connect()
    robot.send_action({**dict(zip(robot.joint_keys, x0)), "jaw.pos": 1.0})
    sim.set_emergency_stop(True)
    wait_until(lambda: robot.backend.client.state().fault, what="the emergency stop on the state stream")
    with pytest.raises(RobotFault, match="emergency stop is engaged"):
        robot.get_observation()
    assert not sim.servo_mode
    robot.disconnect()
    sim.set_emergency_stop(False)

    robot = make_robot(sim)
    robot.connect()
    robot.send_action({**dict(zip(robot.joint_keys, x0)), "jaw.pos": 1.0})
    sim.drop_connections()
    wait_until(lambda: robot.backend.client.lost, what="the lost link")
    with pytest.raises(RobotConnectionError, match="connection lost"):
        robot.get_observation()
    wait_until(lambda: not robot.streamer._thread.is_alive(), what="the stream stopping with the link")
    robot.disconnect()  # closes what is left without raising


def test_malformed_and_truncated_replies_never_crash_the_client(sim):
    client = JakaClient("127.0.0.1", **sim.ports, timeout_s=0.3)
    client.connect()
    try:
        client.power_on_and_enable()
        sim.corrupt_next_replies(b'{"cmdName":"servo_move","errorCo', b"\x00\xff garbage", b'{"unrelated": 1}')
        for _ in range(3):
            with pytest.raises(ProtocolError, match="no valid reply"):
                client.servo_mode(True)
        client.servo_mode(True)  # the next well-formed reply is read again
        assert client.malformed >= 2 and sim.servo_mode
        with socket.create_connection(("127.0.0.1", sim.ports["state_port"])) as raw:  # a second reader is fine
            assert raw.recv(4096).startswith(b"{")
    finally:
        client.close()


def test_start_up_waits_for_each_stage_and_names_the_one_that_did_not_complete():
    """Power-on and enable complete a while after their replies (a real cabinet's seconds): the
    client waits for each in the stream, enters servo mode only once is_in_servomove says so, and a
    stage that does not complete in time, or an e-stop, is an error naming that stage."""
    with JakaSimController(command_port=0, state_port=0, power_on_s=1.0, enable_s=0.5, servo_entry_s=0.2) as controller:
        client = JakaClient("127.0.0.1", **controller.ports, timeout_s=0.5)
        client.connect()
        try:
            with pytest.raises(Exception, match="not powered on"):  # the rushed start: enable straight after power_on
                client.call(jp.POWER_ON)
                client.call(jp.ENABLE)
            t = time.monotonic()
            client.power_on_and_enable()
            assert 1.4 < time.monotonic() - t < 3.0 and client.state().enabled
            client.call(jp.SERVO_MODE, relFlag=1)
            with pytest.raises(Exception, match="not in servo mode"):  # servo_j before the mode is entered
                client.servo_j(client.state().joints)
            client.servo_mode(False)
            client.servo_mode(True, settle_s=0.1)
            client.servo_j(client.state().joints)
            assert controller.servo_j_count == 1
            client.disable_and_power_off()
            client.wait_state(lambda s: not s.powered_on, 1.0, "power off")
            controller.delays["powered"] = 5.0
            with pytest.raises(ProtocolError, match="power on did not complete within 0.3 s"):
                client.power_on_and_enable(power_timeout_s=0.3)
            controller.set_emergency_stop(True)
            with pytest.raises(Exception, match="emergency stop"):
                client.power_on_and_enable(power_timeout_s=0.3)
        finally:
            client.close()


def test_protective_stop_stops_motion_raises_its_errcode_and_clear_fault_resumes(sim):
    robot = make_robot(sim, watchdog_timeout_s=5.0, max_joint_step_rad=0.5)
    robot.connect()
    try:
        x0 = joints(robot, robot.get_observation())
        robot.send_action({**dict(zip(robot.joint_keys, x0 + 0.3)), "jaw.pos": 1.0})
        wait_until(lambda: sim.arm.moving and np.abs(sim.arm.x - x0).max() > 0.02, what="motion")
        sim.inject_protective_stop("collision detected")
        wait_until(lambda: robot.backend.client.state().fault, what="the protective stop on the state stream")
        with pytest.raises(RobotFault, match=r"protective stop \(errcode 0x1f040019: collision detected\)"):
            robot.get_observation()
        held = sim.arm.snapshot()[0]
        time.sleep(0.1)
        assert not sim.servo_mode and np.abs(sim.arm.snapshot()[0] - held).max() == 0.0  # motion stopped
        assert np.abs(held - (x0 + 0.3)).max() > 0.05
        robot.clear_fault()  # clear_error, then the next action resumes from the measured pose
        assert sim.errcode == 0 and not sim.protective
        goal = held + 0.05
        for _ in range(20):
            robot.send_action({**dict(zip(robot.joint_keys, goal)), "jaw.pos": 1.0})
            time.sleep(0.05)
        wait_until(lambda: np.abs(sim.arm.snapshot()[0] - goal).max() < 1e-6, what="the arm at the goal after recovery")
    finally:
        robot.disconnect()


def test_drag_teaching_waits_for_the_operators_free_drive():
    """No command enters drag mode: connect waits for the operator's free-drive button (drag_status in
    the stream), and says what to do when it never comes."""
    with JakaSimController(command_port=0, state_port=0, power_on_s=0.1, enable_s=0.1) as controller:
        with pytest.raises(OperatorTimeout, match="free-drive button"):
            make_robot(controller, drag_teach=True, drag_wait_s=0.5).connect()
        controller.free_drive = True  # the operator holds the button
        robot = make_robot(controller, drag_teach=True, drag_wait_s=5.0)
        robot.connect()
        try:
            first = joints(robot, robot.get_observation())
            time.sleep(0.3)
            assert controller.drag and np.abs(joints(robot, robot.get_observation()) - first).max() > 1e-3  # hand-guided
        finally:
            robot.disconnect()


def test_bad_settings_and_actions_are_refused_before_anything_reaches_the_arm(sim):
    nan = float("nan")
    for setting, match in (({"max_joint_step_rad": 100.0}, r"max_joint_step_rad must be a number in \(0.0, 0.5\]"),
                           ({"watchdog_timeout_s": 1e9}, "watchdog_timeout_s"), ({"speed_fraction": 1.0}, "speed_fraction"),
                           ({"start_pose": [nan] * 6}, "start_pose must hold finite")):
        with pytest.raises(ValueError, match=match):
            make_robot(sim, **setting)
    robot = make_robot(sim, watchdog_timeout_s=5.0)
    assert str(robot) == "jaka_mini2 JakaMini2"  # not "None JakaMini2" when --robot.id is unset
    robot.connect()
    try:
        x0 = joints(robot, robot.get_observation())
        good = {**dict(zip(robot.joint_keys, x0)), "jaw.pos": -1.0}
        for bad, error, match in (({"jaw.pos": nan}, ValueError, "'jaw.pos' is nan"), ({"jaw.pos": float("inf")}, ValueError, "is inf"),
                                  ({"joint_2.pos": "0.1"}, TypeError, "'joint_2.pos' must be a number, got str"),
                                  ({"joint_1.pos": nan}, ValueError, "'joint_1.pos' is nan")):
            with pytest.raises(error, match=match):
                robot.send_action({**good, **bad})
        assert sim.servo_j_count == 0 and sim.tool_outputs[0] == 1  # no set point sent, the jaw still open
        robot.send_action(good)
        wait_until(lambda: sim.tool_outputs[0] == 0, what="the jaw closed by the good action")
    finally:
        robot.disconnect()


def test_one_commanding_client_at_a_time_and_a_closed_command_link_is_lost_at_once(sim):
    robot = make_robot(sim)
    robot.connect()
    try:
        intruder = JakaClient("127.0.0.1", **sim.ports, timeout_s=0.5)
        with pytest.raises(RobotConnectionError, match="another client may hold its command port"):
            intruder.connect()
        intruder.close()
        assert robot.backend.client.call(jp.GET_STATE)["power"] == "powered_on"  # the robot still commands the arm
        sim.close_command_client()  # as a controller does when another client takes the port
        t = time.monotonic()
        wait_until(lambda: robot.backend.client.lost, what="the lost command link")
        assert time.monotonic() - t < 0.25  # within a few 30 ms stream periods, not at the next command
        with pytest.raises(RobotConnectionError, match="connection lost"):
            robot.get_observation()
    finally:
        robot.disconnect()
    assert exposure_warning("127.0.0.1") is None and "no authentication" in exposure_warning("0.0.0.0")

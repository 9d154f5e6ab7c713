"""Feagine A03 through its command interface on the MuJoCo PCC simulation backend: bending-angle
and roll set points, jaw, the safety layer, and the vendor-SDK adapter point."""

import sys
import time
import types

import numpy as np
import pytest

from lerobot_skelwam.robots import FeagineA03, FeagineA03Config
from lerobot_skelwam.robots.backend import ArmBackend

from .sim_processes import wait_until


def test_bend_angles_roll_and_jaw_tracked_within_limits():
    robot = FeagineA03(FeagineA03Config(max_joint_step_rad=0.05, watchdog_timeout_s=5.0))
    assert list(robot.action_features) == [
        "s1_bend_x.pos", "s1_bend_y.pos", "s2_bend_x.pos", "s2_bend_y.pos", "s3_bend_x.pos", "s3_bend_y.pos", "roll.pos", "jaw.pos"]
    robot.connect()
    try:
        obs = robot.get_observation()
        x0 = np.array([obs[k] for k in robot.joint_keys])
        goal = x0 + [0.5, -0.3, 0.2, 0.3, 0.5, -0.2, 1.0]  # sections 1 and 3 beyond their +-0.8 rad bend limits
        sent = []
        for _ in range(30):
            applied = robot.send_action({**dict(zip(robot.joint_keys, goal)), "jaw.pos": -1.0})
            sent.append([applied[k] for k in robot.joint_keys])
            time.sleep(0.03)
        last = np.array([applied[k] for k in robot.joint_keys])
        # the measured coordinates settle on the last target (however slowly a loaded machine streams them)
        wait_until(lambda: np.abs(robot.backend.read().x - last).max() < 1e-6, what="settling on the last target")
        obs = robot.get_observation()
        measured = np.array([obs[k] for k in robot.joint_keys])
        sent = np.array(sent)
        assert np.abs(np.diff(np.vstack([x0, sent]), axis=0)).max() <= 0.05 + 1e-9
        assert np.all(sent <= robot.limits.upper + 1e-12) and np.all(sent >= robot.limits.lower - 1e-12)
        assert sent[-1][0] == pytest.approx(0.79) and sent[-1][4] == pytest.approx(0.79)  # held 0.01 rad inside
        assert np.abs(measured - sent[-1]).max() < 1e-6 and obs["jaw.pos"] == -1.0
        assert robot.backend.fault is None  # the simulated drives never refused a set point
    finally:
        robot.disconnect()


def test_watchdog_stops_the_continuum_arm():
    robot = FeagineA03(FeagineA03Config(watchdog_timeout_s=0.2, max_joint_step_rad=0.5))
    robot.connect()
    try:
        x0 = robot.backend.read().x
        robot.send_action({**dict(zip(robot.joint_keys, x0 - 0.4)), "jaw.pos": 1.0})
        # no action for 0.2 s: the watchdog trips and leaves servo mode
        wait_until(lambda: robot.streamer.watchdog_trips == 1 and not robot.backend.streaming, what="the watchdog")
        held = robot.backend.read().x
        time.sleep(0.2)
        assert robot.streamer.watchdog_trips == 1 and np.array_equal(robot.backend.read().x, held)
        assert 1e-3 < np.abs(held - x0).max() < 0.4 - 1e-3  # stopped part way
    finally:
        robot.disconnect()


def test_vendor_sdk_adapter_point(monkeypatch):
    with pytest.raises(ImportError, match="manufacturer's Python SDK.*feagine_sdk.*--robot.backend=sim"):
        FeagineA03(FeagineA03Config(backend="sdk")).connect()
    adapter = types.ModuleType("my_feagine_adapter")
    adapter.make_backend = lambda config: object()
    monkeypatch.setitem(sys.modules, "my_feagine_adapter", adapter)
    with pytest.raises(TypeError, match="not an ArmBackend"):
        FeagineA03(FeagineA03Config(backend="sdk", sdk_module="my_feagine_adapter")).connect()
    assert issubclass(type(FeagineA03(FeagineA03Config())._make_backend()), ArmBackend)
    with pytest.raises(ValueError, match="needs cameras named external and wrist"):
        FeagineA03Config(interface="skeleton")

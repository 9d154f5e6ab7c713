"""Helpers of the robot tests: the simulated JAKA controller as a separate process, LeRobot CLI runs,
and waiting for a condition instead of sampling at a fixed moment (so a loaded machine only takes longer)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

BIN = Path(sys.executable).parent


@contextmanager
def sim_jaka_process(camera_fps: float = 10.0, *args: str):
    """``skelwam-sim-jaka`` on free loopback ports, with cameras (and ``args``); yields its ports."""
    proc = subprocess.Popen([str(BIN / "skelwam-sim-jaka"), "--command-port", "0", "--state-port", "0", "--camera-port", "0",
                             "--camera-fps", str(camera_fps), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"simulated controller did not start: {proc.stderr.read()[-3000:]}")
        yield json.loads(line)
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def zmq_cameras(port: int, width: int = 640, height: int = 480, fps: int = 10) -> str:
    """``--robot.cameras`` for the simulated cell's ZMQ camera streams."""
    cams = [f"{n}: {{type: zmq, server_address: 127.0.0.1, port: {port}, camera_name: {n}, width: {width}, "
            f"height: {height}, fps: {fps}}}" for n in ("external", "wrist")]
    return "{" + ", ".join(cams) + "}"


def run_cli(name: str, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run([str(BIN / name), *args], capture_output=True, text=True, env=env, timeout=timeout)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-6000:]
    assert "Could not import third-party plugin" not in result.stdout + result.stderr
    return result


def wait_until(condition, timeout_s: float = 10.0, poll_s: float = 0.01, what: str = "the condition"):
    """Poll ``condition()`` until it returns something truthy (returned), for at most ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not hold within {timeout_s} s")
        time.sleep(poll_s)

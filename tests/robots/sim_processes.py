"""Helpers of the robot tests: the simulated JAKA controller as a separate process, LeRobot CLI runs
(lerobot-rollout of a checkpoint through the skeleton interface), and waiting for a condition instead
of sampling at a fixed moment (so a loaded machine only takes longer)."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

BIN = Path(sys.executable).parent
TASK = "put the block in the bowl"  # the language instruction of the CLI runs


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


def free_port() -> int:
    """A loopback TCP port free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def robot_summary(log: str) -> dict[str, int]:
    """The counters the robot logs when it disconnects (``actions=.., decode_reached=..``)."""
    line = [ln for ln in log.splitlines() if "actions=" in ln][-1]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


def rollout_cli(checkpoint, *robot_args: str, duration: int) -> dict[str, int]:
    """``lerobot-rollout`` of ``checkpoint`` for ``duration`` s on the robot that ``robot_args`` configure,
    through its skeleton interface; returns the robot's counters (``robot_summary``)."""
    result = run_cli(
        "lerobot-rollout", "--strategy.type=base", f"--policy.path={checkpoint}", "--policy.device=cpu",
        "--robot.interface=skeleton", "--robot.canonical_image_size=64", "--robot.watchdog_timeout_s=3",
        "--robot.camera_max_age_ms=3000",
        *robot_args, f"--task={TASK}", f"--duration={duration}", "--fps=10", "--return_to_initial_position=false",
    )
    return robot_summary(result.stdout + result.stderr)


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

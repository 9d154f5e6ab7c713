"""Control-loop timing against the simulated JAKA controller on loopback (the real controller's
format: ~4 kB state frames every 30 ms, start-up stages that take their time), and the skeleton
deployment step's cost per control tick.

    python benchmarks/bench_hardware.py [--seconds 3] [--ticks 20]

- reply latency: ``servo_j`` command to its reply (the protocol round trip);
- command -> state: a ``servo_j`` step to the first streamed state that reports it (the reply,
  one servo cycle and up to one 30 ms state-stream period: ~8-38 ms);
- servo cycle: period of the set points the robot streams (goal 8 ms, jitter = its spread) while
  actions arrive at 30 Hz;
- skeleton deployment per tick (JAKA mini2 / Feagine A03, 640x480 cell frames, 224 px views, one
  OpenCV and one torch thread): canonical observation (FK + physical views) and canonical action ->
  native target (decoder); goal >= 30 ticks/s.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
import torch

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.robots import JakaMini2, JakaMini2Config
from lerobot_skelwam.robots.jaka_mini2.jaka_client import JakaClient
from lerobot_skelwam.robots.jaka_mini2.jaka_protocol import SERVO_CYCLE_S
from lerobot_skelwam.robots.jaka_mini2.sim_controller import JakaSimController
from lerobot_skelwam.robots.skeleton_deployment import SKELETON_KEYS, SkeletonDeployment
from lerobot_skelwam.vision import load_calibration
from lerobot_skelwam.vision.synthetic_cell import SyntheticCell


GOAL_TICKS_PER_S = 30  # the policy's action rate on the physical arms


def _stats(ms: np.ndarray) -> str:
    return f"mean {ms.mean():6.2f}  std {ms.std():5.2f}  p99 {np.percentile(ms, 99):6.2f}  max {ms.max():6.2f} ms"


def protocol_timing(sim: JakaSimController, n: int = 100) -> None:
    client = JakaClient("127.0.0.1", **sim.ports)
    client.connect()
    client.power_on_and_enable()
    client.servo_mode(True)
    x = np.array(client.state().joints)
    reply, round_trip = [], []
    for i in range(n):
        x = x + (0.002 if i % 2 == 0 else -0.002)
        t = time.perf_counter()
        client.servo_j(x)
        reply.append(time.perf_counter() - t)
        client.wait_state(lambda s, x=x: abs(s.joints[0] - x[0]) < 1e-9, 1.0, "the step")
        round_trip.append(time.perf_counter() - t)
        time.sleep(SERVO_CYCLE_S)
    client.servo_mode(False)
    client.close()
    print(f"servo_j reply          {_stats(1e3 * np.array(reply))}")
    print(f"command -> state       {_stats(1e3 * np.array(round_trip))}")


def servo_cycle_timing(sim: JakaSimController, seconds: float) -> None:
    ports = sim.ports
    robot = JakaMini2(JakaMini2Config(host="127.0.0.1", command_port=ports["command_port"], state_port=ports["state_port"]))
    robot.connect()
    x0 = np.array([robot.get_observation()[k] for k in robot.joint_keys])
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        t = time.perf_counter() - start
        robot.send_action({**dict(zip(robot.joint_keys, x0 + 0.1 * np.sin(t))), "jaw.pos": 1.0})
        time.sleep(1 / 30)
    period = 1e3 * np.diff(np.array(list(robot.streamer.cycle_times)[1:]))
    robot.disconnect()
    print(f"servo cycle (8 ms)     {_stats(period)}  ({period.size} cycles, jitter {period.std():.2f} ms)")
    print(f"  ratio mean/goal      {period.mean() / (1e3 * SERVO_CYCLE_S):.3f}")


def deployment_timing(robot: str, ticks: int) -> None:
    embodiment, cell_calibration = load_embodiment(robot), load_calibration(robot)
    cell = SyntheticCell(embodiment, cell_calibration)
    x = embodiment.home.numpy()
    cell.set_configuration(x, 1.0)
    frames = {"external": cell.external(), "wrist": cell.wrist()}
    deployment = SkeletonDeployment(embodiment, cell_calibration, control_dt=0.1)
    deployment.reset(x)
    observe, command = [], []

    def apply(x_target, _jaw) -> None:  # the arm follows exactly
        nonlocal x
        x = x_target.numpy()

    for _ in range(ticks):
        t = time.perf_counter()
        obs = deployment.observe(x, 1.0, frames)
        observe.append(time.perf_counter() - t)
        t = time.perf_counter()
        deployment.command({k: obs[k] for k in SKELETON_KEYS}, lambda: x, apply)
        command.append(time.perf_counter() - t)
    cell.close()
    o, c = 1e3 * np.array(observe[1:]), 1e3 * np.array(command[1:])
    print(f"{robot:12s} observe  {_stats(o)}")
    rate = 1e3 / (o.mean() + c.mean())
    print(f"{robot:12s} command  {_stats(c)}   tick total {o.mean() + c.mean():.1f} ms "
          f"({rate:.1f} ticks/s; goal >= {GOAL_TICKS_PER_S} on one core: {rate / GOAL_TICKS_PER_S:.2f}x)")


def main() -> None:
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=3.0, help="streaming time for the servo-cycle statistics")
    parser.add_argument("--ticks", type=int, default=20, help="control ticks per robot for the deployment step")
    args = parser.parse_args()
    with JakaSimController(command_port=0, state_port=0) as sim:
        protocol_timing(sim)
        servo_cycle_timing(sim, args.seconds)
    for robot in ("jaka_mini2", "feagine_a03"):
        deployment_timing(robot, args.ticks)


if __name__ == "__main__":
    main()

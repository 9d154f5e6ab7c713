"""Converter speed: frames converted per second per core, for both converters.

    python benchmarks/bench_convert.py [--frames 40] [--image-size 224]

LIBERO: one scripted Franka demonstration of cross_spatial_0 (generated here), converted with
its native sibling in the ``libero`` and the default ``fast`` render profile: per frame four MuJoCo
renders (canonical external and wrist, native external and wrist; software GL on this machine), FK,
and video encoding. Teleoperation: a synthetic JAKA
mini2 recording at the nominal 640x480 calibration (rendered here, with a clean background frame)
through the physical pipeline. One OpenCV and one torch thread; generation time is not counted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from lerobot_skelwam.dataset_converters import convert_libero, convert_teleop
from lerobot_skelwam.dataset_converters.libero_hdf5 import read_demo
from lerobot_skelwam.dataset_converters.scripted_expert import generate
from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.vision import SyntheticCell, load_calibration


def bench_libero(folder: Path, image_size: int) -> None:
    record = generate(select_tasks("cross_spatial_0")[0], 1, folder / "demos", progress=False)
    frames = len(read_demo(record["file"], "demo_0"))
    rates = {}
    for profile in ("libero", "fast"):
        t = time.perf_counter()
        convert_libero.convert([Path(record["file"])], folder / f"libero_{profile}", image_size=image_size, progress=False, profile=profile)
        seconds = time.perf_counter() - t
        rates[profile] = frames / seconds
        print(f"LIBERO ({profile:6s}) {frames:4d} frames  {seconds:6.1f} s  {rates[profile]:5.2f} frames/s/core (with the native sibling)")
    print(f"  fast / libero = {rates['fast'] / rates['libero']:.1f}x; goal >= 8 frames/s: {rates['fast'] / 8:.2f} of it")


def bench_teleop(folder: Path, frames: int, image_size: int) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    e, calibration = load_embodiment("jaka_mini2"), load_calibration("jaka_mini2")
    cell = SyntheticCell(e, calibration)
    video = {"dtype": "video", "shape": (480, 640, 3), "names": ["height", "width", "channels"]}
    state = {"dtype": "float32", "shape": (e.dof + 1,), "names": [*e.joint_names, "jaw"]}
    features = {"observation.state": state, "action": state, "observation.images.external": video, "observation.images.wrist": video}
    ds = LeRobotDataset.create("local/bench_teleop", fps=10, features=features, root=folder / "recording", use_videos=True)
    for t in range(frames):
        x = e.home.numpy() + 0.2 * np.sin(2 * np.pi * t / frames + np.arange(e.dof))
        cell.set_configuration(x, 1.0)
        s = np.concatenate([x, [1.0]]).astype(np.float32)
        ds.add_frame({"observation.state": s, "action": s, "observation.images.external": cell.external(),
                      "observation.images.wrist": cell.wrist(), "task": "bench"})
    ds.save_episode()
    ds.finalize()
    cell.set_configuration(e.home, 1.0)
    cv2.imwrite(str(folder / "clean.png"), cv2.cvtColor(cell.external(hide_robot=True), cv2.COLOR_RGB2BGR))
    cell.close()
    t = time.perf_counter()
    convert_teleop.convert("local/bench_teleop", folder / "recording", "jaka_mini2", folder / "teleop", background=folder / "clean.png",
                           image_size=image_size, val_fraction=0.0, progress=False)
    seconds = time.perf_counter() - t
    print(f"teleoperation {frames:4d} frames  {seconds:6.1f} s  {frames / seconds:5.2f} frames/s/core (640x480 in, decoding included)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=40, help="frames of the synthetic teleoperation recording")
    parser.add_argument("--image-size", type=int, default=224)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="skelwam_bench_convert_") as tmp:
        bench_libero(Path(tmp), args.image_size)
        bench_teleop(Path(tmp), args.frames, args.image_size)


if __name__ == "__main__":
    main()

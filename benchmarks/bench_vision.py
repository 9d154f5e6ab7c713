"""Canonical vision speed: simulation renderer against plain native renders, and the physical
OpenCV pipeline per frame.

    python benchmarks/bench_vision.py [--frames 30] [--gl-compare]

Simulation (LIBERO-Cross10 scene, UR5e, cross_spatial_0, 224x224, this machine's GL), in the
``libero`` and the default ``fast`` render profile: ms per canonical frame pair (external + wrist,
robot hidden, skeleton drawn) against ms per native pair (the same two cameras rendered plainly);
the ratio is the figure (goal <= 1.5x), and libero / fast the profile's gain. The robot mask is a
third render, reported apart (the views do not need it). ``--gl-compare`` reruns these figures
under MUJOCO_GL=egl and osmesa when a GPU is present.

Physical (synthetic JAKA mini2 cell, one OpenCV and one torch thread): ms per external frame
(registration, projected mask, refinement, filling from a clean background, relock, drawing)
at 224x224 and 640x480 (goal >= 30 frames/s at 640x480 on one core), without a background
frame (inpainting), and ms per wrist frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import cv2
import numpy as np
import torch

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.envs.libero_cross10 import AGENT_VIEW, WRIST_VIEW, LiberoCross10Env
from lerobot_skelwam.vision.calibration import CellCalibration, load_calibration
from lerobot_skelwam.vision.physical import PhysicalViews
from lerobot_skelwam.vision.synthetic_cell import SyntheticCell


def _ms(fn, n: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e3 * (time.perf_counter() - t) / n


def sim_figures(n: int) -> dict[str, float]:
    """ms per native pair, canonical pair and robot mask of the UR5e scene at 224x224, per render profile."""
    figures = {}
    for profile in ("libero", "fast"):
        env = LiberoCross10Env("ur5e", select_tasks("cross_spatial_0")[0], action_type="native", observation_mode="both",
                               hard_reset=False, render_profile=profile)
        env.reset()
        views, data = env._ensure_views(), env.sim.data._data
        centerline = env.centerline_world()
        p, R = env.tcp_pose_world()
        T_world_tcp = np.eye(4)
        T_world_tcp[:3, :3], T_world_tcp[:3, 3] = R, p
        figures[f"{profile} native pair ms"] = _ms(lambda: (views.render(data, AGENT_VIEW), views.render(data, WRIST_VIEW)), n)
        figures[f"{profile} canonical pair ms"] = _ms(lambda: views.views(data, centerline, T_world_tcp, 1.0), n)
        figures[f"{profile} robot mask ms"] = _ms(lambda: views.robot_mask(data, AGENT_VIEW), n)
        env.close()
    return figures


def bench_sim(n: int) -> None:
    figures = sim_figures(n)
    print("simulation, 224x224, UR5e in cross_spatial_0")
    for profile in ("libero", "fast"):
        native, canonical = figures[f"{profile} native pair ms"], figures[f"{profile} canonical pair ms"]
        print(f"  {profile:6s} native pair {native:7.1f} ms   canonical pair {canonical:7.1f} ms   ratio {canonical / native:.2f}x "
              f"(goal <= 1.5x)   robot mask {figures[f'{profile} robot mask ms']:6.1f} ms (not needed by the views)")
    print(f"  canonical pair: libero / fast = {figures['libero canonical pair ms'] / figures['fast canonical pair ms']:.1f}x")


def _scaled(calibration: CellCalibration, width: int, height: int) -> CellCalibration:
    cameras = {}
    for name, cam in calibration.cameras.items():
        s = height / cam.camera.height
        K = cam.camera.K.copy()
        K[:2] *= s
        K[0, 2], K[1, 2] = (width - 1) / 2, (height - 1) / 2
        cameras[name] = dataclasses.replace(cam, camera=dataclasses.replace(cam.camera, K=K, width=width, height=height))
    return dataclasses.replace(calibration, cameras=cameras)


def bench_physical(n: int) -> None:
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    e = load_embodiment("jaka_mini2")
    print("physical pipeline, synthetic JAKA mini2 cell, one core")
    for width, height in ((224, 224), (640, 480)):
        calibration = _scaled(load_calibration("jaka_mini2"), width, height)
        cell = SyntheticCell(e, calibration)
        cell.set_configuration(e.home, 1.0)
        background = cell.external(hide_robot=True)
        frames, wrists = [], []
        for t in range(n):
            x = e.home.numpy() + 0.25 * np.sin(2 * np.pi * t / 24 + np.arange(e.dof))
            cell.set_configuration(x, 1.0)
            frames.append((cell.external(), x))
            wrists.append((cell.wrist(), x))
        cell.close()
        for label, bg in (("clean background", background), ("inpainting", None)):
            views = PhysicalViews(e, calibration, external_background=bg)
            views.external_view(*frames[0], 1.0)  # builds the registration reference
            t0 = time.perf_counter()
            for frame, x in frames:
                views.external_view(frame, x, 1.0)
            ms = 1e3 * (time.perf_counter() - t0) / n
            print(f"  external {width}x{height} {label:17s} {ms:6.1f} ms  {1e3 / ms:6.1f} frames/s")
        t0 = time.perf_counter()
        for frame, x in wrists:
            views.wrist_view(frame, x, 1.0)
        ms = 1e3 * (time.perf_counter() - t0) / n
        print(f"  wrist    {width}x{height} {'inpainting':17s} {ms:6.1f} ms  {1e3 / ms:6.1f} frames/s")
    print("  goal: >= 30 frames/s for the external view at 640x480")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--gl-compare", action="store_true", help="EGL against OSMesa for the simulation figures (GPU only)")
    parser.add_argument("--json", action="store_true", help="print only the simulation figures, as JSON (used by --gl-compare)")
    args = parser.parse_args()
    if args.json:
        print(json.dumps(sim_figures(args.frames)))
        return
    bench_sim(args.frames)
    if args.gl_compare:
        from gl_backends import print_backend_comparison

        print_backend_comparison(__file__, ["--frames", str(args.frames)])
    bench_physical(args.frames)


if __name__ == "__main__":
    main()

"""Helpers for the benchmarks that compare MuJoCo's GL backends: EGL (GPU) against OSMesa (CPU).

MUJOCO_GL is read once per process, so each backend's figures come from the same benchmark run in
a child process with ``--json``, which prints its figures as one JSON object on its last line.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys


def gpu_present() -> bool:
    """An NVIDIA GPU answers ``nvidia-smi`` (the only kind EGL rendering was checked on)."""
    smi = shutil.which("nvidia-smi")
    return smi is not None and subprocess.run([smi], capture_output=True).returncode == 0


def figures_under(backend: str, script: str, args: list[str]) -> dict[str, float]:
    """The figures ``script --json <args>`` prints with ``MUJOCO_GL=backend``."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    out = subprocess.run([sys.executable, script, "--json", *args], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_backend_comparison(script: str, args: list[str]) -> None:
    """EGL against OSMesa for every figure of ``script`` (ms: lower is better), when a GPU is present."""
    if not gpu_present():
        print("EGL vs OSMesa: no GPU here (nvidia-smi); skipped")
        return
    egl, osmesa = figures_under("egl", script, args), figures_under("osmesa", script, args)
    print(f"{'figure':40s} {'EGL':>10s} {'OSMesa':>10s} {'OSMesa/EGL':>11s}")
    for name, value in egl.items():
        print(f"{name:40s} {value:10.2f} {osmesa[name]:10.2f} {osmesa[name] / value:10.1f}x")

"""Pinhole camera in the OpenCV convention: x right, y down, z forward (metres, pixels)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# MuJoCo cameras look along -z with y up; OpenCV's look along +z with y down.
_R_MUJOCO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass
class PinholeCamera:
    K: np.ndarray  # (3, 3) intrinsics, pixels
    T_world_cam: np.ndarray  # (4, 4) camera pose in the world, OpenCV axes
    width: int
    height: int

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int) -> PinholeCamera:
        """Intrinsics from the camera's vertical field of view, extrinsics from ``data`` (after mj_forward)."""
        cam = model.camera(camera)
        f = 0.5 * height / math.tan(math.radians(float(cam.fovy[0])) / 2)
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = data.cam(camera).xmat.reshape(3, 3) @ _R_MUJOCO_OPENCV
        T[:3, 3] = data.cam(camera).xpos
        return cls(K, T, width, height)

    def project(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) -> pixel coordinates (N, 2) (u right, v down) and depths (N,) in metres."""
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        p_cam = (np.asarray(p_world, dtype=np.float64) - t) @ R
        depth = p_cam[:, 2]
        uv = (p_cam @ self.K.T)[:, :2] / depth[:, None]
        return uv, depth

"""The 25-D canonical skeleton state z (paper, eq. 1) and its inverse.

    z = [(p_0 - p_5)/L, ..., (p_4 - p_5)/L,  nu_F(p_5),  rho(R_task_tcp),  g]
         body B: 15                          TCP P: 3    rotation R: 6      jaw G: 1

p_i are the six arc-length samples of the centerline (world frame, metres), p_5 the TCP,
L the sum of their five chord lengths. Body offsets are expressed along the task-frame axes.
g = +1 open, -1 closed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .centerline import NUM_CENTERLINE_SAMPLES, centerline_length
from .rotation import matrix_to_rot6d, rot6d_to_matrix
from .task_frame import TaskFrame

STATE_DIM = 25
GEOMETRIC_DIM = 24
BODY = slice(0, 15)
TCP_POSITION = slice(15, 18)
ROTATION = slice(18, 24)
JAW = 24
JAW_OPEN, JAW_CLOSED = 1.0, -1.0
#: z in words, for dataset and model cards
SKELETON_DEFINITION = (
    "the 25-D canonical state z: five centerline offsets to the TCP divided by the centerline length L "
    "(15, task-frame axes), the TCP position in the task frame (3), the TCP rotation in the task frame as a "
    "6-D rotation (6, its first two columns) and the jaw command (1: +1 open, -1 closed).")


def jaw_state(command: float, current: float) -> float:
    """The jaw state (+1 open, -1 closed) after a jaw command in the canonical sense: its sign
    (positive opens, negative closes), 0 holds ``current``."""
    command = float(command)
    if not math.isfinite(command):
        raise ValueError(f"jaw command must be finite (positive opens, negative closes, 0 holds), got {command}")
    return current if command == 0 else (JAW_OPEN if command > 0 else JAW_CLOSED)
#: Feature names of z, in order (datasets and robots label their 25 values with them).
STATE_NAMES = (
    *(f"body{i}_{axis}" for i in range(NUM_CENTERLINE_SAMPLES - 1) for axis in "xyz"),
    "tcp_x", "tcp_y", "tcp_z", *(f"rot6d_{i}" for i in range(6)), "jaw",
)


@dataclass
class CanonicalTarget:
    """A canonical state decoded at a target's scale (world frame, metres)."""

    points_world: torch.Tensor  # (..., 6, 3) reference centerline samples p_hat_0..p_hat_5
    p_world_tcp: torch.Tensor  # (..., 3)
    R_world_tcp: torch.Tensor  # (..., 3, 3)
    jaw: torch.Tensor  # (...)


def encode_canonical_state(
    points_world: torch.Tensor, R_world_tcp: torch.Tensor, jaw: torch.Tensor, task_frame: TaskFrame
) -> torch.Tensor:
    """Six centerline samples (..., 6, 3), TCP orientation (..., 3, 3) and jaw (...) -> z (..., 25)."""
    if points_world.shape[-2:] != (NUM_CENTERLINE_SAMPLES, 3):
        raise ValueError(f"points_world must be (..., 6, 3), got {tuple(points_world.shape)}")
    if R_world_tcp.shape[-2:] != (3, 3):
        raise ValueError(f"R_world_tcp must be (..., 3, 3), got {tuple(R_world_tcp.shape)}")
    p_tcp = points_world[..., -1, :]
    length = centerline_length(points_world)[..., None, None]
    body = task_frame.vectors_to_task((points_world[..., :-1, :] - p_tcp[..., None, :]) / length)
    jaw = torch.as_tensor(jaw, dtype=points_world.dtype, device=points_world.device).expand(p_tcp.shape[:-1])
    return torch.cat(
        [
            body.flatten(-2),
            task_frame.normalize_position(p_tcp),
            matrix_to_rot6d(task_frame.rotation_to_task(R_world_tcp)),
            jaw[..., None],
        ],
        dim=-1,
    )


def decode_canonical_state(z: torch.Tensor, target_length: float | torch.Tensor, task_frame: TaskFrame) -> CanonicalTarget:
    """z (..., 25) and a target's centerline length L_target (metres) -> reference geometry.

    p_hat_5 = nu_F^{-1}(z_P), p_hat_i = p_hat_5 + L_target * offset_i, R from the 6-D rotation.
    """
    if z.shape[-1] != STATE_DIM:
        raise ValueError(f"canonical state must have {STATE_DIM} coordinates, got {z.shape[-1]}")
    p_tcp = task_frame.denormalize_position(z[..., TCP_POSITION])
    offsets = task_frame.vectors_to_world(z[..., BODY].unflatten(-1, (NUM_CENTERLINE_SAMPLES - 1, 3)))
    length = torch.as_tensor(target_length, dtype=z.dtype, device=z.device)[..., None, None]
    points = torch.cat([p_tcp[..., None, :] + length * offsets, p_tcp[..., None, :]], dim=-2)
    R = task_frame.rotation_to_world(rot6d_to_matrix(z[..., ROTATION]))
    return CanonicalTarget(points, p_tcp, R, z[..., JAW])

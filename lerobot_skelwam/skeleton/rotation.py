"""Continuous 6-D rotation representation (Zhou et al., CVPR 2019) and small SO(3) helpers.

rho(R) is the first two columns of R, flattened column by column: [R[:, 0], R[:, 1]] in R^6.
The inverse re-orthonormalises by Gram-Schmidt. The torch functions are batched over leading dims
and differentiable; ``angle_between`` and ``rotate_towards`` are their NumPy twins for one pair of
3x3 matrices, for the decoders' per-iteration checks.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.spatial.transform import Rotation


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotation matrices -> (..., 6) = first column then second column."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def rot6d_to_matrix(r6: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt; the third column is the cross product."""
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = a1 / a1.norm(dim=-1, keepdim=True).clamp_min(eps)
    a2_orth = a2 - (b1 * a2).sum(dim=-1, keepdim=True) * b1
    b2 = a2_orth / a2_orth.norm(dim=-1, keepdim=True).clamp_min(eps)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def skew(w: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) skew-symmetric matrix [w]x."""
    zero = torch.zeros_like(w[..., 0])
    wx, wy, wz = w.unbind(-1)
    return torch.stack(
        [
            torch.stack([zero, -wz, wy], dim=-1),
            torch.stack([wz, zero, -wx], dim=-1),
            torch.stack([-wy, wx, zero], dim=-1),
        ],
        dim=-2,
    )


def rotation_angle_between(R_a: torch.Tensor, R_b: torch.Tensor) -> torch.Tensor:
    """Geodesic angle (radians) between two batches of rotation matrices."""
    R_rel = R_a.transpose(-1, -2) @ R_b
    cos = ((R_rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0) / 2.0).clamp(-1.0, 1.0)
    # acos loses precision near 0; use atan2 of the skew part's norm instead.
    skew_part = torch.stack(
        [R_rel[..., 2, 1] - R_rel[..., 1, 2], R_rel[..., 0, 2] - R_rel[..., 2, 0], R_rel[..., 1, 0] - R_rel[..., 0, 1]],
        dim=-1,
    )
    sin = skew_part.norm(dim=-1) / 2.0
    return torch.atan2(sin, cos)


def _angle_and_axis_sine(R_rel: np.ndarray) -> tuple[float, np.ndarray]:
    """The rotation angle theta (radians) of ``R_rel`` and 2 sin(theta) times its axis (the skew part)."""
    w = np.array([R_rel[2, 1] - R_rel[1, 2], R_rel[0, 2] - R_rel[2, 0], R_rel[1, 0] - R_rel[0, 1]])
    return math.atan2(float(np.linalg.norm(w)) / 2.0, (np.trace(R_rel) - 1.0) / 2.0), w


def angle_between(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle (radians) between two (3, 3) rotation matrices, as ``rotation_angle_between``:
    about 5 us a pair, where torch or SciPy take about 90 us."""
    return _angle_and_axis_sine(R_a.T @ R_b)[0]


def rotate_towards(R_from: np.ndarray, R_to: np.ndarray, max_angle: float) -> np.ndarray:
    """``R_from`` turned along the geodesic towards ``R_to`` by at most ``max_angle`` radians ((3, 3);
    a half turn's axis is the one SciPy's rotation vector picks)."""
    R_rel = R_from.T @ R_to
    angle, w = _angle_and_axis_sine(R_rel)
    if angle <= max_angle:
        return R_to.copy()
    sine = float(np.linalg.norm(w))
    # the axis from the skew part (SciPy's matrix conversion, ~150 us, only near a half turn, where it vanishes)
    axis = w / sine if sine > 1e-6 else Rotation.from_matrix(R_rel).as_rotvec()
    x, y, z = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return R_from @ (np.eye(3) + math.sin(max_angle) * K + (1.0 - math.cos(max_angle)) * K @ K)  # Rodrigues

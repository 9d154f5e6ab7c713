"""Desired geometry for a decoder, expressed in the target robot's base frame."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..exceptions import SkelWAMError
from ..skeleton.canonical_state import STATE_DIM, decode_canonical_state
from ..skeleton.task_frame import TaskFrame

ORTHONORMAL_TOLERANCE = 1e-4


class DecoderInputError(SkelWAMError, ValueError):
    """A desired state or pose that cannot be decoded: wrong size, NaN, or a non-rotation."""


@dataclass
class SkeletonTarget:
    """p_base_tcp (3,), R_base_tcp (3, 3), reference samples (6, 3) or None (EEF only), jaw."""

    p_base_tcp: torch.Tensor
    R_base_tcp: torch.Tensor
    points_base: torch.Tensor | None
    jaw: float


class TargetMapper:
    """Turns canonical states (or world-frame TCP poses) into base-frame targets.

    Body offsets are rescaled with ``target_length``, the target's centerline length L measured
    when the decoder is set up (paper, Sec. III-E), and placed at the task-frame TCP position.
    """

    def __init__(self, task_frame: TaskFrame, T_world_base: torch.Tensor, target_length: float):
        self.task_frame = task_frame
        self.T_world_base = T_world_base.double()
        self.target_length = target_length
        self._R_base_world = self.T_world_base[:3, :3].T
        self._t = self.T_world_base[:3, 3]

    def _points_to_base(self, p_world: torch.Tensor) -> torch.Tensor:
        return (p_world - self._t) @ self._R_base_world.T

    def from_state(self, z) -> SkeletonTarget:
        z = torch.as_tensor(z, dtype=torch.float64)
        if z.shape != (STATE_DIM,):
            raise DecoderInputError(f"a canonical state has shape ({STATE_DIM},), got {tuple(z.shape)}")
        if not torch.isfinite(z).all():
            raise DecoderInputError("canonical state contains NaN or inf")
        if min(z[18:21].norm(), z[21:24].norm()) < 1e-6 or torch.linalg.cross(z[18:21], z[21:24]).norm() < 1e-6:
            raise DecoderInputError("the 6-D rotation of the canonical state is degenerate (zero or parallel columns)")
        target = decode_canonical_state(z, self.target_length, self.task_frame)
        return SkeletonTarget(
            self._points_to_base(target.p_world_tcp),
            self._R_base_world @ target.R_world_tcp,
            self._points_to_base(target.points_world),
            float(target.jaw),
        )

    def from_pose(self, p_world_tcp, R_world_tcp, jaw: float = 1.0) -> SkeletonTarget:
        """A world-frame TCP pose (EEF-only decoding, e.g. Cartesian actions of other policies)."""
        p = torch.as_tensor(p_world_tcp, dtype=torch.float64)
        R = torch.as_tensor(R_world_tcp, dtype=torch.float64)
        if p.shape != (3,) or R.shape != (3, 3):
            raise DecoderInputError(f"a TCP pose is a (3,) position and a (3, 3) rotation, got {tuple(p.shape)} and {tuple(R.shape)}")
        if not (torch.isfinite(p).all() and torch.isfinite(R).all()):
            raise DecoderInputError("TCP pose contains NaN or inf")
        err = (R.T @ R - torch.eye(3, dtype=R.dtype)).abs().max()
        if err > ORTHONORMAL_TOLERANCE or torch.linalg.det(R) < 0:
            raise DecoderInputError(f"TCP rotation is not a proper orthonormal matrix (|R^T R - I| = {float(err):.2e})")
        return SkeletonTarget(self._points_to_base(p), self._R_base_world @ R, None, float(jaw))

"""What a decoder returns for one desired canonical state."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import torch


class DecodeStatus(str, enum.Enum):
    REACHED = "reached"  # TCP within the reach tolerances
    CLIPPED = "clipped"  # not reached because a joint position or velocity limit is active
    UNREACHABLE = "unreachable"  # not reached within the limits; the closest feasible pose is returned


@dataclass
class DecodeResult:
    """Native joint targets for one state and how well they realise it (base frame, metres, radians)."""

    x: torch.Tensor  # (dof,) joint targets, within the position limits
    tcp_position_error: float  # metres
    tcp_orientation_error: float  # radians
    centerline_residual: float | None  # metres, RMS distance of the interior samples p_1..p_4 to their references (None: no references)
    iterations: int
    status: DecodeStatus
    velocity_limited: bool = False  # a joint ended on its per-state velocity bound

    @property
    def reached(self) -> bool:
        return self.status is DecodeStatus.REACHED

"""The task frame F and its position normalisation nu_F.

F is a rigid frame in the world (for LIBERO scenes: the table frame, origin on the table top,
z up). nu_F maps a world point to normalised task coordinates:

    nu_F(p_world) = (R_world_task^T (p_world - t_world_task) - offset) / scale

with ``offset`` (metres) and ``scale`` (metres per unit) per task axis, so that the workspace
maps to roughly [-1, 1]. Orientations are expressed in F without normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch


def _as_tensor(x, shape: tuple[int, ...]) -> torch.Tensor:
    t = torch.as_tensor(x, dtype=torch.float64)
    if tuple(t.shape) != shape:
        raise ValueError(f"expected shape {shape}, got {tuple(t.shape)}")
    return t


@dataclass
class TaskFrame:
    """Task frame pose in the world and the normalisation nu_F of task-frame positions."""

    T_world_task: torch.Tensor = field(default_factory=lambda: torch.eye(4, dtype=torch.float64))
    offset: torch.Tensor = field(default_factory=lambda: torch.zeros(3, dtype=torch.float64))
    scale: torch.Tensor = field(default_factory=lambda: torch.ones(3, dtype=torch.float64))

    def __post_init__(self):
        self.T_world_task = _as_tensor(self.T_world_task, (4, 4))
        self.offset = _as_tensor(self.offset, (3,))
        self.scale = _as_tensor(self.scale, (3,))
        R = self.T_world_task[:3, :3]
        if not torch.allclose(R.T @ R, torch.eye(3, dtype=R.dtype), atol=1e-6):
            raise ValueError("TaskFrame.T_world_task: rotation block is not orthonormal")
        if (self.scale <= 0).any():
            raise ValueError(f"TaskFrame.scale must be positive, got {self.scale.tolist()}")

    @classmethod
    def from_position(cls, t_world_task, offset=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)) -> TaskFrame:
        """An axis-aligned task frame at ``t_world_task`` (metres)."""
        T = torch.eye(4, dtype=torch.float64)
        T[:3, 3] = torch.as_tensor(t_world_task, dtype=torch.float64)
        return cls(T, torch.tensor(offset, dtype=torch.float64), torch.tensor(scale, dtype=torch.float64))

    def _parts(self, like: torch.Tensor):
        kw = dict(dtype=like.dtype, device=like.device)
        return (
            self.T_world_task[:3, :3].to(**kw),
            self.T_world_task[:3, 3].to(**kw),
            self.offset.to(**kw),
            self.scale.to(**kw),
        )

    def vectors_to_task(self, v_world: torch.Tensor) -> torch.Tensor:
        """Free vectors (..., 3) from world axes to task axes (rotation only)."""
        R, _, _, _ = self._parts(v_world)
        return v_world @ R

    def vectors_to_world(self, v_task: torch.Tensor) -> torch.Tensor:
        R, _, _, _ = self._parts(v_task)
        return v_task @ R.T

    def rotation_to_task(self, R_world_x: torch.Tensor) -> torch.Tensor:
        """(..., 3, 3) orientation in the world -> orientation in F."""
        R, _, _, _ = self._parts(R_world_x)
        return R.T @ R_world_x

    def rotation_to_world(self, R_task_x: torch.Tensor) -> torch.Tensor:
        R, _, _, _ = self._parts(R_task_x)
        return R @ R_task_x

    def normalize_position(self, p_world: torch.Tensor) -> torch.Tensor:
        """nu_F: world points (..., 3), metres -> normalised task coordinates."""
        _, t, offset, scale = self._parts(p_world)
        return (self.vectors_to_task(p_world - t) - offset) / scale

    def denormalize_position(self, nu: torch.Tensor) -> torch.Tensor:
        """nu_F^{-1}: normalised task coordinates (..., 3) -> world points, metres."""
        _, t, offset, scale = self._parts(nu)
        return self.vectors_to_world(nu * scale + offset) + t

    def to_dict(self) -> dict[str, list]:
        return {"T_world_task": self.T_world_task.tolist(), "offset": self.offset.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> TaskFrame:
        return cls(*(torch.tensor(d[k], dtype=torch.float64) for k in ("T_world_task", "offset", "scale")))

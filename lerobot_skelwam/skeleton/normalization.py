"""Per-coordinate normalisation of canonical states, fitted on source data and frozen after.

    z_norm = (z - mean) / std      (jaw coordinate passed through: it is already +-1)

Saved as safetensors (tensors ``mean``, ``std``; metadata: format version, number of fitted
states) so a checkpoint carries the exact statistics it was trained with.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from .canonical_state import JAW, STATE_DIM

FORMAT_VERSION = "1"
MIN_STD = 1e-3  # floor for coordinates that barely vary on the source (units of each coordinate)


@dataclass
class SkeletonNormalizer:
    mean: torch.Tensor  # (25,)
    std: torch.Tensor  # (25,)
    num_states: int = 0

    def __post_init__(self):
        for name in ("mean", "std"):
            t = getattr(self, name)
            if tuple(t.shape) != (STATE_DIM,):
                raise ValueError(f"SkeletonNormalizer.{name} must have shape ({STATE_DIM},), got {tuple(t.shape)}")
        if (self.std <= 0).any():
            raise ValueError("SkeletonNormalizer.std must be positive")

    @classmethod
    def fit(cls, states: torch.Tensor, min_std: float = MIN_STD) -> SkeletonNormalizer:
        """Fit on source states (..., 25)."""
        flat = states.reshape(-1, STATE_DIM).double()
        if flat.shape[0] < 2 or not torch.isfinite(flat).all():
            raise ValueError("fitting needs at least two finite canonical states")
        return cls.from_stats(flat.mean(0), flat.std(0), flat.shape[0], min_std)

    @classmethod
    def from_stats(cls, mean, std, num_states: int = 0, min_std: float = MIN_STD) -> SkeletonNormalizer:
        """From per-coordinate statistics (LeRobot dataset stats of a canonical state feature)."""
        mean = torch.as_tensor(mean, dtype=torch.float32).reshape(-1).clone()
        std = torch.as_tensor(std, dtype=torch.float32).reshape(-1).clone()
        if mean.shape != (STATE_DIM,) or std.shape != (STATE_DIM,):
            raise ValueError(
                f"canonical-state statistics must have {STATE_DIM} coordinates, got {tuple(mean.shape)} and {tuple(std.shape)}"
            )
        if not (torch.isfinite(mean).all() and torch.isfinite(std).all()):
            raise ValueError("canonical-state statistics must be finite")
        std = std.clamp_min(min_std)
        mean[JAW], std[JAW] = 0.0, 1.0
        return cls(mean, std, int(num_states))

    @classmethod
    def identity(cls) -> SkeletonNormalizer:
        return cls(torch.zeros(STATE_DIM), torch.ones(STATE_DIM), 0)

    def normalize(self, z: torch.Tensor) -> torch.Tensor:
        return (z - self.mean.to(z)) / self.std.to(z)

    def unnormalize(self, z_norm: torch.Tensor) -> torch.Tensor:
        return z_norm * self.std.to(z_norm) + self.mean.to(z_norm)

    def save(self, path: str | Path) -> None:
        """Write atomically (temporary file in the same folder, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        os.close(fd)
        try:
            save_file(
                {"mean": self.mean.contiguous(), "std": self.std.contiguous()},
                tmp,
                metadata={"format_version": FORMAT_VERSION, "num_states": str(self.num_states), "state_dim": str(STATE_DIM)},
            )
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)

    @classmethod
    def load(cls, path: str | Path) -> SkeletonNormalizer:
        from safetensors import safe_open

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no skeleton normalisation file at {path}")
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
        if meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"{path}: unsupported skeleton normalisation format {meta.get('format_version')!r}")
        tensors = load_file(str(path))
        return cls(tensors["mean"], tensors["std"], int(meta.get("num_states", 0)))

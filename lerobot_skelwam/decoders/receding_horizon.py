"""Receding-horizon execution: apply the first k states of a chunk, then ask for a new chunk."""

from __future__ import annotations

from collections import deque

import torch

from ..skeleton.canonical_state import STATE_DIM

DEFAULT_CHUNK_SIZE = 32
DEFAULT_EXECUTE_STEPS = 10


class RecedingHorizon:
    """Queue of the states still to execute from the latest chunk (T, 25)."""

    def __init__(self, execute_steps: int = DEFAULT_EXECUTE_STEPS, chunk_size: int = DEFAULT_CHUNK_SIZE):
        if not 1 <= execute_steps <= chunk_size:
            raise ValueError(f"execute_steps must be in [1, chunk_size={chunk_size}], got {execute_steps}")
        self.execute_steps, self.chunk_size = execute_steps, chunk_size
        self._queue: deque[torch.Tensor] = deque()
        self.last_executed: torch.Tensor | None = None  # the intent fed back to the policy

    def needs_chunk(self) -> bool:
        return not self._queue

    def push_chunk(self, chunk: torch.Tensor) -> None:
        chunk = torch.as_tensor(chunk)
        if chunk.shape != (self.chunk_size, STATE_DIM):
            raise ValueError(f"expected a chunk of shape ({self.chunk_size}, {STATE_DIM}), got {tuple(chunk.shape)}")
        self._queue = deque(chunk[: self.execute_steps])

    def pop(self) -> torch.Tensor:
        """The next state to execute; raises if a new chunk is needed."""
        if not self._queue:
            raise RuntimeError("the executed prefix is used up: push a new chunk first")
        self.last_executed = self._queue.popleft()
        return self.last_executed

    def reset(self) -> None:
        self._queue.clear()
        self.last_executed = None

"""Factorised jaw events of a chunk: does the jaw switch, and at which step first.

The jaw coordinate of a canonical state is +1 (open) or -1 (closed); a chunk's jaw track is rebuilt
from the current jaw and at most one switch, later switches are left to replanning.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ...skeleton import JAW_CLOSED, JAW_OPEN


def jaw_sign(jaw: Tensor) -> Tensor:
    """Binary jaw state (+1 open, -1 closed) of jaw commands; 0 counts as open."""
    return torch.where(jaw >= 0, JAW_OPEN, JAW_CLOSED).to(jaw.dtype)


def first_switch(current_jaw: Tensor, chunk_jaw: Tensor, is_pad: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """current (B,) and chunk (B, T) jaw -> (presence (B,) bool, index (B,) long of the first switch; 0 if none).

    Padded steps (``is_pad`` True) never count as a switch.
    """
    switched = jaw_sign(chunk_jaw) != jaw_sign(current_jaw)[:, None]
    if is_pad is not None:
        switched = switched & ~is_pad
    presence = switched.any(dim=1)
    index = torch.where(presence, switched.float().argmax(dim=1), torch.zeros_like(presence, dtype=torch.long))
    return presence, index.long()


def rebuild_jaw_track(current_jaw: Tensor, presence: Tensor, index: Tensor, horizon: int) -> Tensor:
    """Jaw track (B, T) of +-1: the current jaw until step ``index``, the other state from there if ``presence``."""
    current = jaw_sign(current_jaw)
    steps = torch.arange(horizon, device=current.device)[None, :]
    flipped = presence[:, None] & (steps >= index[:, None])
    return torch.where(flipped, -current[:, None], current[:, None])


class JawEventHead(nn.Module):
    """Action-expert tokens (B, T, D) -> presence logit (B,) from the pooled tokens, timing logits (B, T) per token."""

    def __init__(self, hidden_dim: int, eps: float = 1e-6):
        super().__init__()
        self.norm = nn.LayerNorm(hidden_dim, eps=eps)
        self.presence = nn.Linear(hidden_dim, 1)
        self.timing = nn.Linear(hidden_dim, 1)

    def forward(self, tokens: Tensor) -> tuple[Tensor, Tensor]:
        x = self.norm(tokens.float())
        return self.presence(x.mean(dim=1)).squeeze(-1), self.timing(x).squeeze(-1)

    @staticmethod
    def loss(presence_logit: Tensor, timing_logits: Tensor, presence: Tensor, index: Tensor) -> tuple[Tensor, Tensor]:
        """L_presence (binary cross-entropy) and L_timing (cross-entropy over steps, chunks with a switch only)."""
        l_presence = nn.functional.binary_cross_entropy_with_logits(presence_logit, presence.float())
        if presence.any():
            l_timing = nn.functional.cross_entropy(timing_logits[presence], index[presence])
        else:
            l_timing = timing_logits.sum() * 0.0
        return l_presence, l_timing

    @staticmethod
    def decide(presence_logit: Tensor, timing_logits: Tensor) -> tuple[Tensor, Tensor]:
        """Most likely event: (presence (B,) bool, index (B,) long)."""
        return presence_logit > 0, timing_logits.argmax(dim=1)

"""Arc-length sampling of a centerline made of pieces of constant length.

A centerline gamma(u), u in [0, 1], is a chain of pieces (straight segments of a rigid arm,
or PCC arcs and rigid segments of a continuum arm) whose lengths do not depend on the
configuration. Sample i sits at arc length u_i * S (S the total length); which piece it falls
on, and at which local fraction, is therefore fixed once and computed here. Nothing here
knows about robots or simulators.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

NUM_CENTERLINE_SAMPLES = 6  # p_0 .. p_5, p_5 at the TCP
ZERO_LENGTH = 1e-9  # metres; pieces shorter than this are dropped


@dataclass(frozen=True)
class ArcLengthPlan:
    """Where each sample u_i = i / (n - 1) lies: ``piece[i]`` and local fraction ``fraction[i]``."""

    piece: tuple[int, ...]
    fraction: tuple[float, ...]
    total_length: float

    @classmethod
    def from_piece_lengths(cls, lengths: list[float], num_samples: int = NUM_CENTERLINE_SAMPLES) -> ArcLengthPlan:
        """Plan for pieces of the given lengths (metres). Zero-length pieces are never chosen."""
        if len(lengths) == 0 or sum(lengths) <= ZERO_LENGTH:
            raise ValueError("a centerline needs at least one piece of non-zero length")
        total = float(sum(lengths))
        starts = [0.0]
        for ell in lengths[:-1]:
            starts.append(starts[-1] + ell)
        pieces, fractions = [], []
        for i in range(num_samples):
            s = total * i / (num_samples - 1)
            # last non-degenerate piece whose start is <= s
            k = max(j for j, (s0, ell) in enumerate(zip(starts, lengths)) if ell > ZERO_LENGTH and s0 <= s + 1e-12)
            frac = min(max((s - starts[k]) / lengths[k], 0.0), 1.0)
            pieces.append(k)
            fractions.append(frac)
        return cls(tuple(pieces), tuple(fractions), total)


def drop_coincident_anchors(anchors: torch.Tensor) -> list[int]:
    """Indices of polyline anchors (N, 3) to keep so that no segment has zero length."""
    keep = [0]
    for j in range(1, anchors.shape[0]):
        if (anchors[j] - anchors[keep[-1]]).norm() > ZERO_LENGTH:
            keep.append(j)
    return keep


def polyline_samples(anchors: torch.Tensor, plan: ArcLengthPlan) -> torch.Tensor:
    """(..., N, 3) polyline anchors -> (..., 6, 3) arc-length samples (piece k joins anchors k, k+1)."""
    idx = torch.tensor(plan.piece, device=anchors.device)
    frac = torch.tensor(plan.fraction, dtype=anchors.dtype, device=anchors.device)[:, None]
    a, b = anchors[..., idx, :], anchors[..., idx + 1, :]
    return a + frac * (b - a)


def centerline_length(points: torch.Tensor) -> torch.Tensor:
    """L_r = sum of the chord lengths between consecutive samples: (..., 6, 3) -> (...)."""
    return (points[..., 1:, :] - points[..., :-1, :]).norm(dim=-1).sum(-1)

"""The feedback rule (paper, end of Sec. III-E): the next policy state from canonical intent and
measured interaction geometry. Decoders themselves always start from the measured native
configuration; this only decides what the policy is told."""

from __future__ import annotations

import torch

from ..skeleton.canonical_state import JAW, ROTATION, STATE_DIM, TCP_POSITION


def next_policy_state(measured: torch.Tensor, intent: torch.Tensor | None, continuum: bool) -> torch.Tensor:
    """z_bar (25,) for the next chunk.

    Args:
        measured: the canonical state of the measured configuration and jaw (25,).
        intent: the last canonical state the robot was asked to realise, or None before the first chunk.
        continuum: rigid targets keep the body intent and take measured TCP position, orientation and
            jaw; the continuum target keeps body and orientation intent and takes measured TCP
            position and jaw. Without intent the measured state is used as is.
    """
    measured = torch.as_tensor(measured)
    if measured.shape[-1] != STATE_DIM:
        raise ValueError(f"measured state must have {STATE_DIM} coordinates, got {tuple(measured.shape)}")
    if intent is None:
        return measured.clone()
    out = torch.as_tensor(intent, dtype=measured.dtype).clone()
    out[..., TCP_POSITION] = measured[..., TCP_POSITION]
    out[..., JAW] = measured[..., JAW]
    if not continuum:
        out[..., ROTATION] = measured[..., ROTATION]
    return out

"""Piecewise-constant-curvature (PCC) arc kinematics (Webster & Jones 2010), pure torch.

A section of arc length ``l`` (metres) bends by the singularity-free two-angle form
``bend = (theta_x, theta_y) = theta * (cos phi, sin phi)`` (radians), where ``theta = kappa * l``
is the total bend angle and ``phi`` the bending-plane angle about the section's z axis.
In the section base frame (z along the undeformed section):

    p(l) = l * [theta_x * f(theta), theta_y * f(theta), g(theta)],   f = (1 - cos t) / t^2,  g = sin t / t
    R    = exp([w]x),  w = (-theta_y, theta_x, 0)   ( = Rz(phi) Ry(theta) Rz(-phi) )

Both f and g, and hence p and R, are evaluated with Taylor series near theta = 0, so the map is
smooth and exact at zero curvature (a straight line of length l, R = I).
"""

from __future__ import annotations

import torch

from .rotation import skew

_SERIES_BELOW = 1e-3  # radians; below this the 6th-order series is exact to float64 precision


def arc_shape_functions(theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """f = (1 - cos t)/t^2 and g = sin t / t, with series near zero."""
    small = theta.abs() < _SERIES_BELOW
    t_safe = torch.where(small, torch.ones_like(theta), theta)
    t2 = theta * theta
    f = torch.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - torch.cos(t_safe)) / (t_safe * t_safe))
    g = torch.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, torch.sin(t_safe) / t_safe)
    return f, g


def bend_angle(bend: torch.Tensor) -> torch.Tensor:
    """Total bend angle |(theta_x, theta_y)|, with a gradient that stays finite at zero."""
    sq = (bend * bend).sum(-1)
    small = sq < _SERIES_BELOW**2
    return torch.where(small, torch.zeros_like(sq), torch.sqrt(torch.where(small, torch.ones_like(sq), sq)))


def pcc_arc_transform(bend: torch.Tensor, length: float | torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Tip pose of a PCC section in its base frame.

    Args:
        bend: (..., 2) bending angles (theta_x, theta_y), radians.
        length: arc length of the section, metres (scalar or broadcastable to ``bend[..., 0]``).
    Returns:
        R_base_tip (..., 3, 3) and p_base_tip (..., 3), metres.
    """
    theta = bend_angle(bend)
    f, g = arc_shape_functions(theta)
    tx, ty = bend[..., 0], bend[..., 1]
    length = torch.as_tensor(length, dtype=bend.dtype, device=bend.device)
    p = torch.stack([tx * f, ty * f, g], dim=-1) * length[..., None]
    w = torch.stack([-ty, tx, torch.zeros_like(tx)], dim=-1)
    W = skew(w)
    eye = torch.eye(3, dtype=bend.dtype, device=bend.device).expand(W.shape)
    R = eye + g[..., None, None] * W + f[..., None, None] * (W @ W)
    return R, p

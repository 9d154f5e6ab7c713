"""Common decoder logic: targets, chunks, limits and the reached / clipped / unreachable status."""

from __future__ import annotations

import abc

import torch

from ..embodiments import Embodiment
from ..skeleton.task_frame import TaskFrame
from .config import DecoderConfig
from .result import DecodeResult, DecodeStatus
from .target import SkeletonTarget, TargetMapper

LIMIT_ACTIVE = 1e-6  # radians; a coordinate this close to a bound counts as on it


class Decoder(abc.ABC):
    """Maps desired canonical states to native joint targets of one embodiment.

    Args:
        embodiment: the target robot.
        task_frame: the task frame F of the canonical states (default: the base frame, identity normalisation).
        T_world_base: (4, 4) pose of the robot base in the world (default identity).
        config: weights, iteration and tolerance settings.
        use_body: False gives the EEF-only decoder (no centerline objective; the paper's "w/o D").
        x_init: configuration at which the target's centerline length L is measured (default home).
    """

    def __init__(
        self,
        embodiment: Embodiment,
        task_frame: TaskFrame | None = None,
        T_world_base=None,
        config: DecoderConfig | None = None,
        use_body: bool = True,
        x_init=None,
    ):
        self.embodiment = embodiment
        self.config = config or DecoderConfig()
        self.use_body = use_body
        T = torch.eye(4, dtype=torch.float64) if T_world_base is None else torch.as_tensor(T_world_base, dtype=torch.float64)
        x_init = embodiment.home if x_init is None else embodiment.check_configuration(torch.as_tensor(x_init, dtype=torch.float64))
        self.targets = TargetMapper(task_frame or TaskFrame(), T, float(embodiment.centerline_length(x_init)))
        self._limits = embodiment.position_limits

    # ---- public API ---------------------------------------------------------------------------
    def decode_state(self, z, x_current, x_prev=None) -> DecodeResult:
        """One canonical state z (25,) from the measured configuration ``x_current``.
        ``x_prev`` (default ``x_current``) is the previous command the continuity term refers to."""
        return self.decode_target(self.targets.from_state(z), x_current, x_prev)

    def decode_pose(self, p_world_tcp, R_world_tcp, x_current, x_prev=None) -> DecodeResult:
        """A world-frame TCP pose alone (EEF-IK)."""
        return self.decode_target(self.targets.from_pose(p_world_tcp, R_world_tcp), x_current, x_prev)

    def decode_chunk(self, states, x_measured) -> list[DecodeResult]:
        """A chunk (T, 25) decoded in order, each state warm-started from the previous result."""
        states = torch.as_tensor(states, dtype=torch.float64)
        if states.ndim != 2:
            raise ValueError(f"a chunk has shape (T, 25), got {tuple(states.shape)}")
        targets = [self.targets.from_state(z) for z in states]  # validate the whole chunk first
        results, x = [], torch.as_tensor(x_measured, dtype=torch.float64)
        for target in targets:
            result = self.decode_target(target, x, x)
            results.append(result)
            x = result.x
        return results

    def decode_target(self, target: SkeletonTarget, x_current, x_prev=None) -> DecodeResult:
        e = self.embodiment
        x_current = e.clip_to_limits(e.check_configuration(torch.as_tensor(x_current, dtype=torch.float64)))
        x_prev = x_current if x_prev is None else e.check_configuration(torch.as_tensor(x_prev, dtype=torch.float64))
        x, iterations = self._solve(target, x_current, x_prev, self.use_body and target.points_base is not None)
        x = torch.nan_to_num(x, nan=0.0).to(torch.float64)
        if not torch.isfinite(x).all():
            x = x_current.clone()
        x = e.clip_to_limits(x)
        step_clipped = False
        if self.config.control_dt is not None:
            bounded = e.clip_step(x, x_prev, self.config.control_dt)
            step_clipped = bool((bounded - x).abs().max() > LIMIT_ACTIVE)
            x = bounded
        pos_err, ori_err, residual = self._errors(target, x)
        c = self.config
        if pos_err <= c.reach_position and ori_err <= c.reach_orientation:
            status = DecodeStatus.REACHED
        elif step_clipped or bool(((x - self._limits[:, 0]) < LIMIT_ACTIVE).any() or ((self._limits[:, 1] - x) < LIMIT_ACTIVE).any()):
            status = DecodeStatus.CLIPPED
        else:
            status = DecodeStatus.UNREACHABLE
        return DecodeResult(x, pos_err, ori_err, residual, iterations, status)

    # ---- to implement -------------------------------------------------------------------------
    @abc.abstractmethod
    def _solve(self, target: SkeletonTarget, x_start: torch.Tensor, x_prev: torch.Tensor, use_body: bool) -> tuple[torch.Tensor, int]:
        """Joint solution and the number of iterations used; ``use_body``: pull the interior samples to the references."""

    @abc.abstractmethod
    def _errors(self, target: SkeletonTarget, x: torch.Tensor) -> tuple[float, float, float | None]:
        """TCP position error (m), orientation error (rad), centerline residual (m; None without references) at ``x``."""

"""Continuum-arm decoder: damped least squares on the PCC coordinates (paper eq. 4).

Unknowns: the two bending angles of every section and the tool roll, kept inside their limits.
Residual (square-root weights): TCP position and orientation (priority, weight 1), the interior
centerline samples against their references (sqrt(w_i)), and continuity to the previous command
(sqrt(lambda_q)). Kinematics come from the differentiable closed-form PCC model, traced once with
TorchScript; the Jacobian is taken by one batched forward-difference evaluation per iteration.
A solve that ends more than three quarters of a turn from the goal orientation (where the vee term's
gradient vanishes) is solved again with the chordal orientation term and kept if that one reaches.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from ..embodiments import ContinuumEmbodiment
from ..embodiments.pcc_model import closed_form_kinematics
from ..skeleton.rotation import angle_between
from .base import Decoder
from .target import SkeletonTarget

_FD_STEP = 1e-7  # radians
_MAX_COORDINATE_STEP = 0.1  # radians per iteration
_STAGNATION = 1e-3  # stop when an iteration lowers the cost by less than this fraction
_POLISH = 1e-4
_INTERIOR = slice(1, 5)
_HALF_TURN = 0.75 * np.pi  # radians: a solve ending this far from the goal orientation is stuck near a half turn


class PCCDecoder(Decoder):
    """Decoder for ``ContinuumEmbodiment``; ``use_body=False`` drops the centerline objective."""

    def __init__(self, embodiment: ContinuumEmbodiment, *args, **kwargs):
        super().__init__(embodiment, *args, **kwargs)
        geometry = embodiment.geometry
        self._dof = embodiment.dof

        def kinematics(x: torch.Tensor) -> torch.Tensor:
            frames, points = closed_form_kinematics(geometry, x)
            R, p = frames[-1]
            return torch.cat([p, R.flatten(-2), points[..., _INTERIOR, :].flatten(-2)], dim=-1)

        example = torch.zeros(self._dof + 1, self._dof, dtype=torch.float64)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._kinematics = torch.jit.trace(kinematics, (example,))
        self._perturbation = np.vstack([np.zeros(self._dof), _FD_STEP * np.eye(self._dof)])

    def _evaluate(self, x: np.ndarray) -> np.ndarray:
        """(dof + 1, 24) kinematics at x and at x + h e_j (p 3, R 9, interior samples 12)."""
        return self._kinematics(torch.from_numpy(x[None] + self._perturbation)).numpy()

    def _residuals(self, K: np.ndarray, X: np.ndarray, goal, x_prev: np.ndarray, use_body: bool, soft: float,
                   chordal: bool) -> np.ndarray:
        """Residual rows (n, m) for kinematics rows K (n, 24) at coordinates X (n, dof); ``soft`` scales
        the posture and continuity terms. The orientation term is vee(R_goal^T R) (norm sin(theta)), or
        with ``chordal`` (R - R_goal) / sqrt(2) (norm 2 sin(theta / 2), which does not vanish at a half turn)."""
        p_goal, R_goal, points_goal = goal
        c = self.config
        if chordal:
            orientation = (K[:, 3:12] - R_goal.reshape(1, 9)) / np.sqrt(2.0)
        else:
            E = np.einsum("ji,njk->nik", R_goal, K[:, 3:12].reshape(-1, 3, 3))  # R_goal^T R
            orientation = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], axis=1)
        parts = [K[:, 0:3] - p_goal, c.orientation_weight * orientation]
        if use_body:
            parts.append(np.sqrt(soft * np.repeat(np.asarray(c.body_weights), 3)) * (K[:, 12:24] - points_goal))
        parts.append(np.sqrt(soft * c.continuity_weight) * (X - x_prev))
        return np.concatenate(parts, axis=1)

    def _solve(self, target: SkeletonTarget, x_start, x_prev, use_body: bool, bounds):
        goal = (
            target.p_base_tcp.numpy(),
            target.R_base_tcp.numpy(),
            target.points_base[_INTERIOR].numpy().reshape(-1) if use_body else None,
        )
        lo, hi = bounds[:, 0].numpy(), bounds[:, 1].numpy()
        x0, x_prev_np = np.clip(x_start.numpy(), lo, hi), x_prev.numpy()
        x, k, iterations = self._least_squares(x0, goal, x_prev_np, use_body, lo, hi, chordal=False)
        if angle_between(goal[1], k[3:12].reshape(3, 3)) > _HALF_TURN:
            # vee's gradient vanishes at a half turn: solve again from the start with the chordal term,
            # whose does not, and keep that if it reaches the target
            x_chordal, _, more = self._least_squares(x0, goal, x_prev_np, use_body, lo, hi, chordal=True)
            if self._reaches(self._errors(target, torch.from_numpy(x_chordal))):
                x = x_chordal
            iterations += more
        return torch.from_numpy(x), iterations

    def _least_squares(self, x: np.ndarray, goal, x_prev_np: np.ndarray, use_body: bool, lo, hi, chordal: bool):
        """Damped least squares from ``x`` within [lo, hi]: the lowest-cost point, its kinematics row, the iterations."""
        c = self.config
        damping, best = 1e-3, None  # best: (cost, x, r, J, kinematics row) of the lowest-cost point so far
        # Two phases: the weighted problem, then (if the TCP is not yet there) a polish with the soft
        # terms scaled down by POLISH, so the TCP keeps its priority over posture and continuity.
        soft = 1.0
        iterations = 0
        for iterations in range(1, c.max_iterations + 1):
            # one batched evaluation gives the residual at x and the forward-difference Jacobian
            X = x[None] + self._perturbation
            K = self._kinematics(torch.from_numpy(X)).numpy()
            rows = self._residuals(K, X, goal, x_prev_np, use_body, soft, chordal)
            r = rows[0]
            cost = float(r @ r)
            if best is not None and cost > best[0]:  # the step made things worse: back, more damping
                damping *= 10.0
                _, x, r, J, _ = best
            else:
                J = (rows[1:] - r).T / _FD_STEP
                damping = max(damping / 3.0, 1e-7)
                previous_cost = best[0] if best is not None else np.inf
                best = (cost, x, r, J, K[0])
                if previous_cost - cost < _STAGNATION * cost:  # the weighted optimum (or a limit) is reached
                    tcp_there = (
                        np.linalg.norm(K[0, 0:3] - goal[0]) < c.converge_position
                        and angle_between(goal[1], K[0, 3:12].reshape(3, 3)) < c.converge_orientation
                    )
                    if tcp_there or soft < 1.0:
                        break
                    soft, best, damping = _POLISH, None, 1e-3
            if damping > 1e8:
                break
            H = J.T @ J
            dx = -np.linalg.solve(H + damping * (np.diag(np.diag(H)) + 1e-9 * np.eye(self._dof)), J.T @ r)
            dx *= min(1.0, _MAX_COORDINATE_STEP / max(np.abs(dx).max(), 1e-12))
            x = np.clip(x + dx, lo, hi)
        x, k = (best[1], best[4]) if best is not None else (x, self._evaluate(x)[0])
        return x, k, iterations

    def _tcp_rotation(self, x):
        return self._evaluate(x.numpy())[0, 3:12].reshape(3, 3)

    def _errors(self, target: SkeletonTarget, x):
        k = self._evaluate(x.numpy())[0]
        pos = float(np.linalg.norm(k[0:3] - target.p_base_tcp.numpy()))
        ori = angle_between(target.R_base_tcp.numpy(), k[3:12].reshape(3, 3))
        residual = None
        if target.points_base is not None:
            d = k[12:24].reshape(4, 3) - target.points_base[_INTERIOR].numpy()
            residual = float(np.sqrt(np.mean(np.sum(d * d, axis=1))))
        return pos, ori, residual

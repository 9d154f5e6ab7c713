"""The skeleton action interface of one arm, shared by the LIBERO-Cross10 env and the robots: a
canonical state (25,) in, joint targets out, one per control period, and the state the policy is
told next (the feedback rule).

Time scaling: a state the arm cannot reach within one control period at its velocity limits is
realised over n periods (n <= ``max_slowdown``) through states interpolated along the canonical
path from the previous state, so the TCP follows the same path more slowly instead of cutting the
corner. Only when even ``max_slowdown`` periods are too short does the velocity bound hold a step
back (``InterfaceStep.velocity_limited``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from ..embodiments import ContinuumEmbodiment, Embodiment
from ..skeleton.canonical_state import JAW, JAW_OPEN, ROTATION, STATE_DIM, decode_canonical_state, jaw_state
from ..skeleton.rotation import matrix_to_rot6d, rot6d_to_matrix
from ..skeleton.task_frame import TaskFrame
from .base import Decoder
from .config import DecoderConfig
from .factory import make_decoder
from .feedback import next_policy_state
from .result import DecodeResult, DecodeStatus
from .target import DecoderInputError

DEFAULT_MAX_SLOWDOWN = 4  # a state takes at most this many control periods


@dataclass
class InterfaceStep:
    """How one canonical state was realised: a decode per control period, the last one aiming at the state itself."""

    results: list[DecodeResult]
    jaw: float  # +1 open, -1 closed, in effect from the first period

    @property
    def slowdown(self) -> int:
        """Control periods the state took (1: on time)."""
        return len(self.results)

    @property
    def status(self) -> DecodeStatus:
        """The decode status of the state itself (the last period's)."""
        return self.results[-1].status

    @property
    def velocity_limited(self) -> bool:
        """A velocity bound still held a period back after time scaling."""
        return any(r.velocity_limited for r in self.results)


def interpolate_states(z0: torch.Tensor, z1: torch.Tensor, n: int) -> list[torch.Tensor]:
    """n canonical states from z0 (excluded) to z1 (included): body offsets, TCP position and jaw
    linearly, the TCP rotation along the geodesic (slerp) between the two rotations."""
    from scipy.spatial.transform import Rotation, Slerp

    ends = Rotation.from_matrix(rot6d_to_matrix(torch.stack([z0[ROTATION], z1[ROTATION]])).numpy())
    s = torch.arange(1, n + 1, dtype=torch.float64) / n
    states = z0 + s[:, None] * (z1 - z0)
    states[:, ROTATION] = matrix_to_rot6d(torch.from_numpy(Slerp([0.0, 1.0], ends)(s.numpy()).as_matrix()))
    states[-1] = z1
    return list(states)


class SkeletonInterface:
    """Canonical states -> joint targets for one arm (paper, Sec. III-E).

    Args:
        embodiment: the arm.
        task_frame: the task frame F of the canonical states.
        control_dt: seconds per control period: the decoder bounds a period's joint step by the
            velocity limits times this.
        T_world_base: (4, 4) base pose in the world (default identity: F given in the base frame).
        decoder: ``full`` (TCP + centerline posture) or ``eef`` (TCP only).
        x_init: configuration at which the decoder measures the centerline length (default home).
        max_slowdown: most control periods one state may take (1: no time scaling).
        config: the decoder's settings (its ``control_dt`` is replaced by ``control_dt``).
    """

    def __init__(self, embodiment: Embodiment, task_frame: TaskFrame, control_dt: float, T_world_base=None,
                 decoder: str = "full", x_init=None, max_slowdown: int = DEFAULT_MAX_SLOWDOWN,
                 config: DecoderConfig | None = None):
        if control_dt <= 0 or max_slowdown < 1:
            raise ValueError(f"control_dt must be positive and max_slowdown >= 1, got {control_dt} and {max_slowdown}")
        config = dataclasses.replace(config or DecoderConfig(), control_dt=control_dt)
        self.embodiment, self.task_frame, self.max_slowdown = embodiment, task_frame, int(max_slowdown)
        self.T_world_base = None if T_world_base is None else torch.as_tensor(T_world_base, dtype=torch.float64)
        self.decoder: Decoder = make_decoder(embodiment, decoder, task_frame=task_frame, T_world_base=self.T_world_base,
                                             config=config, x_init=x_init)
        self.continuum = isinstance(embodiment, ContinuumEmbodiment)
        self._step = embodiment.velocity_limits.double() * control_dt
        self.reset(embodiment.home)

    def reset(self, x_measured, jaw: float = JAW_OPEN) -> None:
        """Start of a rollout at the measured configuration ``x_measured`` with jaw state ``jaw``."""
        self.x_command = torch.as_tensor(x_measured, dtype=torch.float64).clone()
        self.jaw, self.intent, self.last_step = float(jaw), None, None

    def measured_state(self, x_measured, jaw: float | None = None) -> torch.Tensor:
        """The canonical state (25,) of a measured configuration (jaw default: the commanded one)."""
        return self.embodiment.canonical_state(torch.as_tensor(x_measured, dtype=torch.float64),
                                               self.jaw if jaw is None else jaw, self.task_frame, self.T_world_base)

    def policy_state(self, x_measured, jaw: float | None = None) -> torch.Tensor:
        """The state the policy is told (25,): the feedback rule over the measured state and the intent."""
        return next_policy_state(self.measured_state(x_measured, jaw), self.intent, self.continuum)

    def policy_centerline(self, x_measured, jaw: float | None = None) -> torch.Tensor:
        """The six centerline samples (6, 3; metres, the frame ``T_world_base`` maps to) of the policy
        state, which the canonical views draw (paper, Sec. III-C: the views depict z_bar): before the
        first command the measured centerline; after it z_bar's body offsets (the intent's, by the
        feedback rule) at this arm's centerline length L, placed at the measured TCP."""
        if self.intent is None:
            points = self.embodiment.centerline(torch.as_tensor(x_measured, dtype=torch.float64))
            if self.T_world_base is None:
                return points
            return points @ self.T_world_base[:3, :3].T + self.T_world_base[:3, 3]
        z_bar = self.policy_state(x_measured, jaw)
        return decode_canonical_state(z_bar, self.decoder.targets.target_length, self.task_frame).points_world

    def _decode(self, z, x_measured, bound_velocity: bool = True) -> DecodeResult:
        return self.decoder.decode_state(z, torch.as_tensor(x_measured, dtype=torch.float64), self.x_command,
                                         bound_velocity=bound_velocity)

    def _path(self, z: torch.Tensor, x_measured) -> list[torch.Tensor]:
        """The states, one per control period, along the canonical path from the previous state (the
        intent, or the measured state at a rollout's start) to ``z``: as many as the unbounded
        decode's joint step needs at the velocity limits, at most ``max_slowdown``."""
        free = self._decode(z, x_measured, bound_velocity=False)
        n = min(self.max_slowdown, max(1, math.ceil(float(((free.x - self.x_command).abs() / self._step).max()) - 1e-9)))
        start = (self.intent if self.intent is not None else self.measured_state(x_measured)).clone()
        start[JAW] = z[JAW]
        return interpolate_states(start, z, n)

    def command(self, z, measure, apply) -> InterfaceStep:
        """Realise one canonical state ``z`` (25,): ``measure()`` gives the arm coordinates now,
        ``apply(x, jaw)`` runs one control period towards joint targets ``x`` with jaw state ``jaw``
        (+1 open). The jaw follows ``jaw_state`` of z's jaw value (0 holds)."""
        z = torch.as_tensor(z, dtype=torch.float64)
        if z.shape != (STATE_DIM,):
            raise DecoderInputError(f"a canonical state has shape ({STATE_DIM},), got {tuple(z.shape)}")
        self.jaw = jaw_state(float(z[JAW]), self.jaw)
        x = measure()
        result = self._decode(z, x)
        path = self._path(z, x) if result.velocity_limited and self.max_slowdown > 1 else [z]
        results = []
        for i, z_period in enumerate(path):
            if len(path) > 1:
                result = self._decode(z_period, x if i == 0 else measure())
            self.x_command = result.x
            apply(result.x, self.jaw)
            results.append(result)
        self.intent = z
        self.last_step = InterfaceStep(results, self.jaw)
        return self.last_step

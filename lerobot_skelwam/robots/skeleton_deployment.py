"""Skeleton deployment: the robot-side processing step that lets a SkelWAM policy drive a physical
arm. Observations go native -> canonical (the 25-D state by FK in the cell's task frame, fed back
by the paper's rule; the canonical external and wrist views from the physical vision pipeline);
actions go canonical -> native through the ``SkeletonInterface`` the LIBERO-Cross10 env uses too (the
embodiment's decoder, Placo for rigid arms and PCC for the continuum arm, from the measured
configuration, velocity-bounded and time-scaled). The arm's safety layer then applies as to any
native command."""

from __future__ import annotations

import numpy as np
import torch

from ..decoders.skeleton_interface import DEFAULT_MAX_SLOWDOWN, InterfaceStep, SkeletonInterface
from ..embodiments import Embodiment
from ..skeleton.canonical_state import JAW_OPEN, STATE_DIM, STATE_NAMES
from ..vision import PhysicalViews
from ..vision.calibration import CellCalibration

SKELETON_KEYS = tuple(f"{name}.pos" for name in STATE_NAMES)  # LeRobot robot-feature names of z
CANONICAL_CAMERAS = ("external", "wrist")


def skeleton_observation_features(image_size: int) -> dict:
    """LeRobot observation features of the skeleton interface: z and the square canonical views."""
    return {**{k: float for k in SKELETON_KEYS}, **{c: (image_size, image_size, 3) for c in CANONICAL_CAMERAS}}


class SkeletonDeployment:
    """Canonical interface of one calibrated arm: the shared ``SkeletonInterface`` (decoder, intent and
    feedback, time scaling, jaw rule) plus the physical canonical views. ``image_size`` is the side of
    the square canonical views; ``decoder`` "full" (TCP + centerline posture) or "eef" (TCP only);
    ``control_dt`` (s) bounds one action period's joint step by the velocity limits times it;
    ``max_slowdown`` the most periods one canonical action may take."""

    def __init__(self, embodiment: Embodiment, cell: CellCalibration, control_dt: float, image_size: int = 224,
                 decoder: str = "full", max_slowdown: int = DEFAULT_MAX_SLOWDOWN):
        missing = [c for c in CANONICAL_CAMERAS if c not in cell.cameras]
        if missing:
            raise ValueError(f"skeleton deployment needs calibrated cameras {CANONICAL_CAMERAS}; {cell.robot}'s cell lacks {missing}")
        self.embodiment, self.cell, self.image_size = embodiment, cell, image_size
        self.decoder_kind, self.control_dt, self.max_slowdown = decoder, control_dt, max_slowdown
        self.views = PhysicalViews(embodiment, cell, output_size=image_size)
        self.interface: SkeletonInterface | None = None

    def reset(self, x_measured: np.ndarray, jaw: float = JAW_OPEN) -> None:
        """Start of a rollout at the measured configuration (the decoder's centerline length is measured
        at the first one)."""
        x = torch.as_tensor(x_measured, dtype=torch.float64)
        if self.interface is None:
            self.interface = SkeletonInterface(self.embodiment, self.cell.task_frame, self.control_dt, decoder=self.decoder_kind,
                                               x_init=x, max_slowdown=self.max_slowdown)
        self.interface.reset(x, jaw)
        self.views.reset()

    def observe(self, x: np.ndarray, jaw: float, frames: dict[str, np.ndarray]) -> dict:
        """The canonical observation: z_bar (the feedback rule's state) under ``SKELETON_KEYS`` and the
        canonical views, which draw z_bar's centerline."""
        if self.interface is None:
            self.reset(x, jaw)
        z = self.interface.policy_state(x, jaw).numpy()
        drawn = self.interface.policy_centerline(x, jaw).numpy()  # the views depict z_bar
        views = self.views.views(frames["external"], frames["wrist"], x, jaw, centerline=drawn)
        return {**{k: float(v) for k, v in zip(SKELETON_KEYS, z)}, **views}

    def command(self, action: dict, measure, apply) -> InterfaceStep:
        """Realise the canonical action ``action`` (``SKELETON_KEYS``): ``measure()`` gives the arm's
        configuration now, ``apply(x, jaw)`` sends one control period's joint targets and jaw (+1 / -1)."""
        missing = [k for k in SKELETON_KEYS if k not in action]
        if missing:
            raise KeyError(f"skeleton action lacks {missing[:3]}{'...' if len(missing) > 3 else ''} ({STATE_DIM} values expected)")
        if self.interface is None:
            self.reset(measure())
        return self.interface.command([float(action[k]) for k in SKELETON_KEYS], measure, apply)

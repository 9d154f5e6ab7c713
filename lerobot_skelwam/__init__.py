"""lerobot-skelwam: cross-embodiment manipulation in a canonical whole-body skeleton space."""

from .embodiments import Embodiment, embodiment_names, load_embodiment
from .envs import LiberoCross10EnvConfig  # registers env type `libero_cross10`
from .policies.skelwam import SkelWAMConfig  # registers policy type `skelwam` with LeRobot

__all__ = ["Embodiment", "load_embodiment", "embodiment_names", "SkelWAMConfig", "LiberoCross10EnvConfig"]

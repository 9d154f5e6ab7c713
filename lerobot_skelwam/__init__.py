"""lerobot-skelwam: cross-embodiment manipulation in a canonical whole-body skeleton space."""

from .embodiments import Embodiment, load_embodiment, embodiment_names

__all__ = ["Embodiment", "load_embodiment", "embodiment_names"]

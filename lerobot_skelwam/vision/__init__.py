"""Cameras and the one skeleton drawing style shared by simulated and physical canonical views."""

from .camera import PinholeCamera
from .drawing import draw_centerline

__all__ = ["PinholeCamera", "draw_centerline"]

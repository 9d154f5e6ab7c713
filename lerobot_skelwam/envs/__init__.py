"""LIBERO-Cross10: registry embodiments in ten LIBERO tasks, as LeRobot env ``libero_cross10``."""

from .config_libero_cross10 import LiberoCross10EnvConfig  # registers env type `libero_cross10`
from .cross10_tasks import SUITE_GROUPS, Cross10Task, all_tasks, select_tasks

__all__ = ["LiberoCross10EnvConfig", "Cross10Task", "SUITE_GROUPS", "all_tasks", "select_tasks"]

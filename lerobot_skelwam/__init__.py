"""lerobot-skelwam: cross-embodiment manipulation in a canonical whole-body skeleton space.

Importing the package is light: the names below load on first use. Registering the policy type
``skelwam``, the env type ``libero_cross10``, the robot types ``jaka_mini2`` / ``feagine_a03`` and
the teleoperator type ``jaka_mini2_drag`` with LeRobot is ``register()``, which LeRobot's CLIs run
through the plugin module ``lerobot_policy_skelwam``; importing a config class also registers it.
"""

import importlib

_LAZY = {
    "Embodiment": ".embodiments",
    "embodiment_names": ".embodiments",
    "load_embodiment": ".embodiments",
    "SkelWAMConfig": ".policies.skelwam",
    "LiberoCross10EnvConfig": ".envs",
    "JakaMini2Config": ".robots",
    "FeagineA03Config": ".robots",
    "JakaMini2DragConfig": ".teleoperators",
}

__all__ = [*_LAZY, "register"]


def register() -> None:
    """Register every LeRobot config type of lerobot-skelwam (policy, env, robots, teleoperator)."""
    for module in sorted(set(_LAZY.values())):
        importlib.import_module(module, __name__)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

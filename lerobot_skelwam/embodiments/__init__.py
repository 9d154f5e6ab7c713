"""The embodiment registry: one description per robot under ``robot_configs/``.

    >>> from lerobot_skelwam.embodiments import embodiment_names, load_embodiment
    >>> ur5e = load_embodiment("ur5e")
    >>> z = ur5e.canonical_state(ur5e.home, jaw=1.0)   # (25,)
"""

from __future__ import annotations

import functools

from .._assets import robot_configs_dir
from ..exceptions import UnknownEmbodimentError
from .config import EmbodimentConfig, load_config, load_gripper_params
from .embodiment import ContinuumEmbodiment, Embodiment, RigidEmbodiment, SkeletonPose

SOURCE_EMBODIMENT = "panda"


@functools.cache
def _configs() -> dict[str, EmbodimentConfig]:
    configs = {}
    for path in sorted(robot_configs_dir().glob("*.yaml")):
        cfg = load_config(path)
        configs[cfg.name] = cfg
    return configs


def embodiment_names(group: str | None = None) -> list[str]:
    """Registered embodiment names (optionally only one morphological group), source first."""
    names = [n for n, c in _configs().items() if group is None or c.group == group]
    return sorted(names, key=lambda n: (n != SOURCE_EMBODIMENT, n))


def target_embodiment_names() -> list[str]:
    """Every registered embodiment except the source."""
    return [n for n in embodiment_names() if n != SOURCE_EMBODIMENT]


@functools.cache
def load_embodiment(name: str) -> Embodiment:
    """Load an embodiment by name; unknown names raise ``UnknownEmbodimentError`` listing the known ones."""
    configs = _configs()
    if name not in configs:
        raise UnknownEmbodimentError(name, embodiment_names())
    cfg = configs[name]
    gripper = load_gripper_params(robot_configs_dir())
    cls = ContinuumEmbodiment if cfg.model["source"] == "pcc" else RigidEmbodiment
    return cls(cfg, gripper)


__all__ = [
    "Embodiment",
    "RigidEmbodiment",
    "ContinuumEmbodiment",
    "SkeletonPose",
    "EmbodimentConfig",
    "embodiment_names",
    "target_embodiment_names",
    "load_embodiment",
]

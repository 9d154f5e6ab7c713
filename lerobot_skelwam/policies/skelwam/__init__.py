"""The ``skelwam`` policy type. Importing this package registers its config with LeRobot; the policy
and processors load from ``modeling_skelwam`` / ``processor_skelwam`` (LeRobot's naming convention)."""

from .configuration_skelwam import SkelWAMConfig

__all__ = ["SkelWAMConfig", "SkelWAMPolicy", "make_skelwam_pre_post_processors"]


def __getattr__(name: str):
    if name == "SkelWAMPolicy":
        from .modeling_skelwam import SkelWAMPolicy

        return SkelWAMPolicy
    if name == "make_skelwam_pre_post_processors":
        from .processor_skelwam import make_skelwam_pre_post_processors

        return make_skelwam_pre_post_processors
    raise AttributeError(name)

"""LeRobot feature keys shared by the policy, the envs, the robots and the dataset converters."""

from lerobot.utils.constants import OBS_IMAGES

# The 25-D canonical state is LeRobot's `observation.state`; future canonical states are `action`.

#: Canonical views: robot masked out, background filled, skeleton drawn (224x224 RGB).
CANONICAL_EXTERNAL_VIEW = f"{OBS_IMAGES}.external"
CANONICAL_WRIST_VIEW = f"{OBS_IMAGES}.wrist"
#: The same cameras without canonicalisation (the w/o-V ablation reads these), under LeRobot's LIBERO
#: names (agent view ``image``, eye-in-hand ``image2``), so LIBERO-trained policies find them.
NATIVE_EXTERNAL_VIEW = f"{OBS_IMAGES}.image"
NATIVE_WRIST_VIEW = f"{OBS_IMAGES}.image2"


def view_keys(skeleton_views: bool, wrist: bool) -> list[str]:
    """Camera keys a SkelWAM policy reads, external first (the order they are concatenated in)."""
    external, wrist_key = (
        (CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW) if skeleton_views else (NATIVE_EXTERNAL_VIEW, NATIVE_WRIST_VIEW)
    )
    return [external, wrist_key] if wrist else [external]

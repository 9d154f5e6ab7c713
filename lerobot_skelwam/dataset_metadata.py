"""lerobot-skelwam's own metadata of a LeRobotDataset: ``meta/skelwam.json`` beside LeRobot's files.

LeRobot's ``meta/info.json`` keeps only the fields it knows (it drops others when it loads and
rewrites the file), so what the project records about a dataset, such as the render profile of its
images, lives in this file, which LeRobot neither reads nor rewrites and which travels with the
dataset to the Hub.
"""

from __future__ import annotations

import json
from pathlib import Path

METADATA_FILE = Path("meta") / "skelwam.json"
RENDER_PROFILE_KEY = "render_profile"  # the render profile of the dataset's images (also a SkelWAM config field)
# per episode, in episode order: the LIBERO-Cross10 paired trial it was recorded in,
# {"init_state_index": j, "scene_seed": s} (LiberoCross10Env trial j, reset(seed=s))
PAIRED_TRIALS_KEY = "paired_trials"


def read_dataset_metadata(dataset_root: str | Path) -> dict:
    """The dataset's ``meta/skelwam.json`` ({} when it has none, e.g. a dataset from elsewhere)."""
    path = Path(dataset_root) / METADATA_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def write_dataset_metadata(dataset_root: str | Path, metadata: dict) -> None:
    """Write ``metadata`` as the dataset's ``meta/skelwam.json``."""
    path = Path(dataset_root) / METADATA_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metadata, indent=2, sort_keys=True) + "\n")

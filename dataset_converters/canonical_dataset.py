"""Writing converted episodes as LeRobotDataset v3, the part every converter shares.

- features: the canonical views (video), ``observation.state`` (25-D canonical state z) and
  ``action`` (the next state: SkelWAM reads 32 future states through its delta indices);
- writing goes to ``<root>.partial``, one finished one-episode dataset per source episode, joined
  and moved to ``<root>`` only when every episode is in: an interrupted conversion, even one killed
  by SIGKILL, leaves no dataset and loses no finished episode; ``resume=True`` continues it;
- splits: training episodes first, validation episodes last (``meta/info.json`` ``splits``);
- the dataset card (``README.md``) names the source robot, the converter version, the skeleton
  definition and the normalisation, ``preview.png`` shows the first episode's views; ``push``
  uploads through LeRobot's ``push_to_hub``.
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import threading
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from lerobot_skelwam.dataset_metadata import write_dataset_metadata
from lerobot_skelwam.exceptions import SkelWAMError
from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.skeleton.canonical_state import SKELETON_DEFINITION, STATE_DIM, STATE_NAMES

CONVERTER_VERSION = "0.1.0"
EPISODES_DIR = "episodes"  # <root>.partial/episodes/<n>: one finished one-episode dataset each
SOURCE_FILE = "source.json"  # in each: the key of the source episode it holds


class ConversionError(SkelWAMError, ValueError):
    """Input a converter cannot turn into a dataset (the message says what is wrong)."""


def image_feature(size: int) -> dict:
    return {"dtype": "video", "shape": (size, size, 3), "names": ["height", "width", "channels"]}


def canonical_features(image_size: int) -> dict:
    vector = {"dtype": "float32", "shape": (STATE_DIM,), "names": list(STATE_NAMES)}
    return {
        CANONICAL_EXTERNAL_VIEW: image_feature(image_size),
        CANONICAL_WRIST_VIEW: image_feature(image_size),
        "observation.state": vector,
        "action": dict(vector),
    }


def next_state_actions(states: np.ndarray) -> np.ndarray:
    """``action[t] = z[t + 1]``; the last frame holds its own state."""
    return np.concatenate([states[1:], states[-1:]]).astype(np.float32)


VALIDATION_FRACTION = 20 / 467  # the paper's validation share of the LIBERO demos (20 of 467)


def validation_order(keys_by_group: dict[str, list[str]], fraction: float) -> tuple[list[str], int]:
    """All keys, training first then validation, and the number of training keys. Validation takes
    the last ceil(``fraction`` x n) keys of each group of n >= 2 (at most n - 1): the episodes
    ``lerobot-train --dataset.eval_split=fraction`` holds out of each task."""
    if not 0 <= fraction < 1:
        raise ConversionError(f"the validation fraction must be in [0, 1), got {fraction}")
    train, val = [], []
    for keys in keys_by_group.values():
        n_val = 0 if fraction <= 0 or len(keys) < 2 else min(len(keys) - 1, math.ceil(fraction * len(keys)))
        train += keys[: len(keys) - n_val]
        val += keys[len(keys) - n_val :]
    return train + val, len(train)


def dataset_card_text(source_robot: str, converter: str, views: str, extra: str = "") -> str:
    return "\n".join([
        f"Canonical-skeleton dataset made by lerobot-skelwam's `{converter}` converter (version {CONVERTER_VERSION}).",
        "",
        f"- **Source robot:** {source_robot}",
        f"- **Views:** {views}",
        f"- **Skeleton definition:** `observation.state` is {SKELETON_DEFINITION} `action[t]` is z[t+1].",
        "- **Normalisation:** body offsets are scale-free (divided by L); positions are task-frame "
        "coordinates nu_F(p) = (p - offset) / scale with the task frame's offset and scale (metres); "
        "rotations and the jaw are not normalised. LeRobot's mean/std statistics are in meta/stats.json.",
        *([extra] if extra else []),
    ])


def write_preview(path: Path, frames: list[dict], keys: list[str]) -> None:
    """A PNG grid: one row per camera feature, columns at the first, middle and last frame."""
    picks = [frames[0], frames[len(frames) // 2], frames[-1]]
    rows = [np.concatenate([np.asarray(f[k], dtype=np.uint8) for f in picks], 1) for k in keys]
    cv2.imwrite(str(path), cv2.cvtColor(np.concatenate(rows, 0), cv2.COLOR_RGB2BGR))


def quiet_video_encoding() -> None:
    """Keep the encoders' own chatter off the console while episodes are written: SVT-AV1's banner and
    per-video notes (``SVT_LOG`` errors only, unless set), FFmpeg's muxer info lines (``[mp4 @ ...]``,
    libav level errors only) and the datasets library's per-episode ``Map`` bars; the converters'
    progress bars and every error stay visible."""
    import os

    import av.logging
    from datasets.utils.logging import disable_progress_bar

    os.environ.setdefault("SVT_LOG", "1")
    av.logging.set_libav_level(av.logging.ERROR)
    disable_progress_bar()


class AtomicDatasetWriter:
    """Writes episodes into ``<root>.partial`` and moves the dataset to ``root`` in :meth:`finish`.

    Each episode is a one-episode LeRobotDataset of its own, written in a temporary folder, finalised
    and only then renamed to ``<root>.partial/episodes/<n>`` (with its source key in ``source.json``):
    a conversion killed at any moment, even by SIGKILL (the OOM killer), leaves whole episodes and at
    most one unfinished temporary folder, which ``resume=True`` drops before it continues. ``finish``
    joins the episodes with LeRobot's ``aggregate_datasets``."""

    def __init__(self, repo_id: str, root: str | Path, fps: int, features: dict, resume: bool = False):
        quiet_video_encoding()
        self.repo_id, self.root, self.fps, self.features = repo_id, Path(root), fps, features
        self.partial = self.root.with_name(self.root.name + ".partial")
        if self.root.exists():
            raise ConversionError(f"{self.root} already exists; remove it or choose another --output-dir")
        try:
            self.root.parent.mkdir(parents=True, exist_ok=True)
            probe = self.root.parent / f".{self.root.name}.write-test"
            probe.touch()
            probe.unlink()
        except OSError as err:
            raise ConversionError(f"cannot write into {self.root.parent} ({err.strerror}); choose a writable --output-dir") from err
        if not resume and self.partial.exists():
            shutil.rmtree(self.partial)  # an interrupted run without --resume starts over
        self.episodes = self.partial / EPISODES_DIR
        for unfinished in self.episodes.glob(".tmp-*"):  # an episode a kill cut short
            shutil.rmtree(unfinished)
        self.episodes.mkdir(parents=True, exist_ok=True)
        finished = sorted(p for p in self.episodes.iterdir() if (p / SOURCE_FILE).is_file())
        self.done: list[str] = [json.loads((p / SOURCE_FILE).read_text())["key"] for p in finished]

    def add_episode(self, key: str, frames: list[dict]) -> None:
        """Append one episode (frame dicts with every feature and ``task``), recorded under ``key``;
        the first one also gives ``preview.png`` (its camera features at the start, middle and end)."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if not self.done:
            write_preview(self.partial / "preview.png", frames, [k for k, f in self.features.items() if f["dtype"] == "video"])
        name = f"{len(self.done):06d}"
        tmp = self.episodes / f".tmp-{name}"
        shutil.rmtree(tmp, ignore_errors=True)
        _StopSignals.writing = True
        try:
            dataset = LeRobotDataset.create(f"{self.repo_id}_episode_{name}", fps=self.fps, features=self.features, root=tmp,
                                            use_videos=True)
            for frame in frames:
                dataset.add_frame(frame)
            dataset.save_episode()
            dataset.finalize()
            (tmp / SOURCE_FILE).write_text(json.dumps({"key": key}))
            tmp.rename(self.episodes / name)  # whole, or not there
            self.done.append(key)
        finally:
            _StopSignals.writing = False
        _StopSignals.raise_pending()

    def finish(self, n_train: int, card_text: str, tags: list[str], metadata: dict | None = None) -> Path:
        """Join the episodes, record the splits in ``meta/info.json``, ``metadata`` (e.g. the render
        profile) in ``meta/skelwam.json`` and the card, and move the dataset to ``root``."""
        from lerobot.datasets.aggregate import aggregate_datasets
        from lerobot.datasets.utils import create_lerobot_dataset_card

        parts = sorted(p for p in self.episodes.iterdir() if (p / SOURCE_FILE).is_file())
        joined = self.partial / "dataset"
        shutil.rmtree(joined, ignore_errors=True)  # a join a kill cut short
        aggregate_datasets([f"{self.repo_id}_episode_{p.name}" for p in parts], self.repo_id, roots=parts, aggr_root=joined)
        info_path = joined / "meta" / "info.json"
        info = json.loads(info_path.read_text())
        total = info["total_episodes"]
        info["splits"] = {"train": f"0:{n_train}"} | ({"validation": f"{n_train}:{total}"} if n_train < total else {})
        info_path.write_text(json.dumps(info, indent=4))
        if metadata:
            write_dataset_metadata(joined, metadata)
        card = create_lerobot_dataset_card(tags=tags, dataset_info=None, license="apache-2.0", repo_id=self.repo_id,
                                           dataset_description=card_text)
        card.save(str(joined / "README.md"))
        if (self.partial / "preview.png").is_file():
            (self.partial / "preview.png").rename(joined / "preview.png")
        joined.rename(self.root)
        shutil.rmtree(self.partial)
        return self.root


class _StopSignals:
    """Ctrl-C and SIGTERM during a conversion: raised at once between episodes, and after the episode
    being written is whole when one arrives during :meth:`AtomicDatasetWriter.add_episode`."""

    writing = False
    pending: int | None = None

    @classmethod
    def handle(cls, signum, frame):
        if cls.writing:
            cls.pending = signum
        else:
            raise KeyboardInterrupt(f"stopped by signal {signum}")

    @classmethod
    def raise_pending(cls) -> None:
        signum, cls.pending = cls.pending, None
        if signum is not None:
            raise KeyboardInterrupt(f"stopped by signal {signum} (after the episode being written)")


@contextmanager
def stop_between_episodes():
    """The writing of a conversion: Ctrl-C or SIGTERM (``kill``, a job scheduler's stop) inside the
    block never cuts an episode's write in two (see ``_StopSignals``): it stops the conversion after
    the episode being written, and ``resume=True`` continues it. Main thread only."""
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, _StopSignals.handle) for s in stops} \
        if threading.current_thread() is threading.main_thread() else {}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        _StopSignals.pending = None


def push(repo_id: str, root: Path, card_text: str, tags: list[str]) -> None:
    """Upload a finished dataset to ``repo_id`` on the Hub with LeRobot's ``push_to_hub`` and the card text."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    LeRobotDataset(repo_id, root=root).push_to_hub(tags=tags, dataset_description=card_text)

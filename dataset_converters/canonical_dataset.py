"""Writing converted episodes as LeRobotDataset v3, the part every converter shares.

- features: the canonical views (video), ``observation.state`` (25-D canonical state z) and
  ``action`` (the next state: SkelWAM reads 32 future states through its delta indices);
- writing goes to ``<root>.partial`` (with ``progress.json`` listing the finished source
  episodes) and is moved to ``<root>`` only when every episode is in: an interrupted conversion
  leaves no dataset (``suspend_on_interrupt`` closes the partial one's files on an error, Ctrl-C or
  SIGTERM), ``resume=True`` continues it;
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
from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.skeleton.canonical_state import STATE_DIM, STATE_NAMES

CONVERTER_VERSION = "0.1.0"
PROGRESS_FILE = "progress.json"


class ConversionError(ValueError):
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
    train, val = [], []
    for keys in keys_by_group.values():
        n_val = 0 if fraction <= 0 or len(keys) < 2 else min(len(keys) - 1, math.ceil(fraction * len(keys)))
        train += keys[: len(keys) - n_val]
        val += keys[len(keys) - n_val :]
    return train + val, len(train)


SKELETON_DEFINITION = (
    "the 25-D canonical state z: five centerline offsets to the TCP divided by the centerline length L "
    "(15, task-frame axes), the TCP position in the task frame (3), the TCP rotation in the task frame as a "
    "6-D rotation (6, its first two columns) and the jaw command (1: +1 open, -1 closed).")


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
    """Writes episodes into ``<root>.partial`` and moves it to ``root`` in :meth:`finish`."""

    def __init__(self, repo_id: str, root: str | Path, fps: int, features: dict, resume: bool = False):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        quiet_video_encoding()
        self.repo_id, self.root = repo_id, Path(root)
        self.partial = self.root.with_name(self.root.name + ".partial")
        if self.root.exists():
            raise ConversionError(f"{self.root} already exists; remove it or choose another --output-dir")
        progress = self.partial / PROGRESS_FILE
        if resume and progress.is_file():
            self.done: list[str] = json.loads(progress.read_text())["episodes"]
            self.dataset = LeRobotDataset.resume(repo_id, root=self.partial)
        else:
            if self.partial.exists():
                shutil.rmtree(self.partial)  # an interrupted run without --resume starts over
            self.done = []
            self.dataset = LeRobotDataset.create(repo_id, fps=fps, features=features, root=self.partial, use_videos=True)
            progress.write_text(json.dumps({"episodes": []}))

    def add_episode(self, key: str, frames: list[dict]) -> None:
        """Append one episode (frame dicts with every feature and ``task``), recorded under ``key``;
        the first one also gives ``preview.png`` (its camera features at the start, middle and end)."""
        if not self.done:
            write_preview(self.partial / "preview.png", frames, [k for k, f in self.dataset.features.items() if f["dtype"] == "video"])
        _StopSignals.writing = True
        try:
            for frame in frames:
                self.dataset.add_frame(frame)
            self.dataset.save_episode()
            self.done.append(key)
            (self.partial / PROGRESS_FILE).write_text(json.dumps({"episodes": self.done}))
        finally:
            _StopSignals.writing = False
        _StopSignals.raise_pending()

    def suspend(self) -> None:
        """Close the partial dataset's files cleanly (after an error or an interrupt) so that
        ``resume=True`` can continue it."""
        self.dataset.finalize()

    def finish(self, n_train: int, card_text: str, tags: list[str], metadata: dict | None = None) -> Path:
        """Finalise, record the splits in ``meta/info.json``, ``metadata`` (e.g. the render profile) in
        ``meta/skelwam.json`` and the card, and move the dataset to ``root``."""
        from lerobot.datasets.utils import create_lerobot_dataset_card

        self.dataset.finalize()
        info_path = self.partial / "meta" / "info.json"
        info = json.loads(info_path.read_text())
        total = info["total_episodes"]
        info["splits"] = {"train": f"0:{n_train}"} | ({"validation": f"{n_train}:{total}"} if n_train < total else {})
        info_path.write_text(json.dumps(info, indent=4))
        if metadata:
            write_dataset_metadata(self.partial, metadata)
        card = create_lerobot_dataset_card(tags=tags, dataset_info=None, license="apache-2.0", repo_id=self.repo_id,
                                           dataset_description=card_text)
        card.save(str(self.partial / "README.md"))
        (self.partial / PROGRESS_FILE).unlink()
        images = self.partial / "images"  # LeRobot's frame buffer, empty once the videos are encoded
        if images.is_dir() and not any(p.is_file() for p in images.rglob("*")):
            shutil.rmtree(images)
        self.partial.rename(self.root)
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
def suspend_on_interrupt(*writers: AtomicDatasetWriter):
    """The writing of a conversion: an error, Ctrl-C or SIGTERM (``kill``, a job scheduler's stop)
    inside the block suspends every writer's partial dataset cleanly, so ``resume=True`` continues
    it; a signal never cuts an episode's write in two (see ``_StopSignals``). Main thread only."""
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, _StopSignals.handle) for s in stops} \
        if threading.current_thread() is threading.main_thread() else {}
    try:
        yield
    except BaseException:
        for writer in writers:
            writer.suspend()
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        _StopSignals.pending = None


def push(repo_id: str, root: Path, card_text: str, tags: list[str]) -> None:
    """Upload a finished dataset to ``repo_id`` on the Hub with LeRobot's ``push_to_hub`` and the card text."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    LeRobotDataset(repo_id, root=root).push_to_hub(tags=tags, dataset_description=card_text)

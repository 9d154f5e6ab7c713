"""Dataset frames decoded per second by LeRobot's two video backends, torchcodec (its default, which
needs FFmpeg's shared libraries) and pyav (its fallback), and their ratio.

    python benchmarks/bench_video_decode.py [--video DATASET/videos/.../file-000.mp4] [--frames 400] [--size 224]

Without ``--video`` a video is encoded here the way the converters write them (LeRobot's default
AV1 encoder, 20 fps, ``--size`` pixels square, canonical-view-like content: a grey table, lines
moving over it). Each backend decodes ``--batches`` batches of 2 frames at random timestamps
through LeRobot's ``decode_video_frames`` (what a training data loader asks for: an observation
and its future), then the whole video in order. One torch thread.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch


def synthetic_video(folder: Path, frames: int, size: int, fps: int) -> Path:
    """An AV1 video of ``frames`` frames: skeleton-like lines moving over a grey table."""
    from lerobot.datasets.video_utils import encode_video_frames

    from lerobot_skelwam.dataset_converters.canonical_dataset import quiet_video_encoding

    quiet_video_encoding()
    images = folder / "frames"
    images.mkdir()
    for t in range(frames):
        image = np.full((size, size, 3), 120, np.uint8)
        phase = 2 * np.pi * t / frames
        points = [(int(size * (0.5 + 0.3 * np.cos(phase + k))), int(size * (0.5 + 0.3 * np.sin(2 * phase + k)))) for k in range(4)]
        for a, b in zip(points, points[1:]):
            cv2.line(image, a, b, (255, 255, 255), max(1, size // 64))
        cv2.imwrite(str(images / f"frame-{t:06d}.png"), image)
    video = folder / "video.mp4"
    encode_video_frames(images, video, fps)
    return video


def rate(backend: str, video: Path, stamps: list[list[float]], tolerance_s: float) -> float:
    """Frames per second decoding each list of ``stamps`` (s) with ``backend``."""
    from lerobot.datasets.video_utils import decode_video_frames

    decode_video_frames(video, stamps[0], tolerance_s, backend=backend)  # open and warm up
    start = time.perf_counter()
    n = sum(decode_video_frames(video, s, tolerance_s, backend=backend).shape[0] for s in stamps)
    return n / (time.perf_counter() - start)


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--video", type=Path, default=None, help="a dataset's video file (default: one encoded here)")
    parser.add_argument("--frames", type=int, default=400, help="frames of the encoded video")
    parser.add_argument("--size", type=int, default=224, help="side of the encoded video's frames (pixels)")
    parser.add_argument("--fps", type=int, default=20)
    parser.add_argument("--batches", type=int, default=100, help="random-access batches of 2 frames")
    args = parser.parse_args()
    from lerobot.datasets.video_utils import get_video_info
    from lerobot.utils.import_utils import get_safe_default_video_backend

    if get_safe_default_video_backend() != "torchcodec":
        raise SystemExit("torchcodec does not load (LeRobot falls back to pyav): install FFmpeg's shared libraries "
                         "(Debian/Ubuntu: apt install ffmpeg; `make install` does)")
    with tempfile.TemporaryDirectory() as tmp:
        video = args.video or synthetic_video(Path(tmp), args.frames, args.size, args.fps)
        info = get_video_info(video)
        fps, n = info["video.fps"], args.frames if args.video is None else None
        if n is None:
            import av

            with av.open(str(video)) as container:
                n = container.streams.video[0].frames
        rng = np.random.default_rng(0)
        starts = rng.integers(0, n - 1, args.batches)
        random = [[i / fps, (i + 1) / fps] for i in starts.tolist()]
        ordered = [[i / fps for i in range(k, min(k + 32, n))] for k in range(0, n, 32)]
        print(f"video: {video.name}, {n} frames, {info['video.width']}x{info['video.height']}, {info['video.codec']}")
        for name, stamps in (("random pairs", random), ("in order", ordered)):
            fast, slow = (rate(b, video, stamps, 0.5 / fps) for b in ("torchcodec", "pyav"))
            print(f"{name:13s} torchcodec {fast:7.1f} frames/s   pyav {slow:7.1f} frames/s   ratio {fast / slow:.2f}x")


if __name__ == "__main__":
    main()

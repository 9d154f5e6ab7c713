"""A teleoperation recording of a physical arm (LeRobotDataset, as ``lerobot-record`` writes it)
-> a canonical-skeleton LeRobotDataset, through the arm's FK and the physical vision pipeline.

    skelwam-convert-teleop --repo-id local/jaka_teleop --root recordings/jaka --robot jaka_mini2 \\
        --output-dir data/jaka_canonical [--calibration cell.yaml] [--background clean.png] [--resume]

The recording holds ``observation.state`` whose names include the arm's joint names (radians)
and ``jaw`` (+1 open, -1 closed), bare or as ``<name>.pos`` (``lerobot-record --robot.type=jaka_mini2``), and the camera streams ``observation.images.external`` and
``observation.images.wrist`` at the calibrated resolutions. Per frame: z from the joints by FK in
the calibration's task frame (the robot base is the cell's world), the canonical views from
``PhysicalViews`` (registration, masking, filling, drawing; its tracking restarts each episode).
Written like the LIBERO converter: ``observation.images.external`` / ``wrist``,
``observation.state`` (z), ``action`` (the next z), the recording's task strings.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.exceptions import SkelWAMError
from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW
from lerobot_skelwam.vision import PhysicalViews, load_calibration
from lerobot_skelwam.vision.calibration import CalibrationError

from .canonical_dataset import (
    AtomicDatasetWriter,
    ConversionError,
    canonical_features,
    dataset_card_text,
    next_state_actions,
    push,
    stop_between_episodes,
    validation_order,
)

RECORDED_EXTERNAL, RECORDED_WRIST = "observation.images.external", "observation.images.wrist"
TAGS = ["skelwam", "canonical-skeleton", "teleoperation"]


def _uint8(image: torch.Tensor) -> np.ndarray:
    """LeRobot's decoded frame (3, H, W) in [0, 1] -> (H, W, 3) uint8."""
    return np.ascontiguousarray((image.permute(1, 2, 0).numpy() * 255.0 + 0.5).clip(0, 255).astype(np.uint8))


def check_recording(dataset, embodiment, calibration) -> tuple[list[int], int]:
    """Indices of the joint values and the jaw in ``observation.state``; raises ConversionError."""
    features = dataset.meta.features
    for key in ("observation.state", RECORDED_EXTERNAL, RECORDED_WRIST):
        if key not in features:
            raise ConversionError(f"recording {dataset.repo_id} has no {key!r} (it has {sorted(features)})")
    # joint names as is, or in LeRobot robots' convention ``<joint>.pos`` (what lerobot-record writes)
    names = [n.removesuffix(".pos") for n in features["observation.state"]["names"] or []]
    missing = [n for n in (*embodiment.joint_names, "jaw") if n not in names]
    if missing:
        raise ConversionError(f"recording {dataset.repo_id}: observation.state names {names} lack {missing}")
    for key, camera in ((RECORDED_EXTERNAL, "external"), (RECORDED_WRIST, "wrist")):
        cam = calibration.camera(camera).camera
        shape = tuple(features[key]["shape"])
        if shape[:2] != (cam.height, cam.width):
            raise ConversionError(f"{key} is {shape[:2]}, the calibrated {camera} camera {(cam.height, cam.width)}")
    return [names.index(n) for n in embodiment.joint_names], names.index("jaw")


def convert(repo_id: str, root: Path, robot: str, output_dir: Path, out_repo_id: str | None = None,
            calibration: str | Path | None = None, background: Path | None = None, image_size: int = 224,
            val_fraction: float = 28 / 277, resume: bool = False, progress: bool = True) -> Path:
    """Convert the recording (see the module docstring); returns the dataset folder."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    embodiment = load_embodiment(robot)
    if not (Path(root) / "meta" / "info.json").is_file():
        raise ConversionError(f"no LeRobot recording at {root} (no meta/info.json): --root is the folder lerobot-record "
                              "wrote (its --dataset.root); the converter reads no Hub dataset")
    try:
        cell = load_calibration(calibration or robot)
    except CalibrationError as err:
        raise ConversionError(str(err)) from err
    try:
        source = LeRobotDataset(repo_id, root=root)
    except Exception as err:  # LeRobot raises several types for a missing or malformed dataset
        raise ConversionError(f"cannot open the recording {repo_id} at {root}: {err}") from err
    joints, jaw_index = check_recording(source, embodiment, cell)
    clean = None
    if background is not None:
        clean = cv2.imread(str(background), cv2.IMREAD_COLOR)
        if clean is None:
            raise ConversionError(f"cannot read the background frame {background}")
        clean = cv2.cvtColor(clean, cv2.COLOR_BGR2RGB)
    views = PhysicalViews(embodiment, cell, external_background=clean, output_size=image_size)
    episodes = {str(i): (int(e["dataset_from_index"]), int(e["dataset_to_index"])) for i, e in enumerate(source.meta.episodes)}
    order, n_train = validation_order({"all": list(episodes)}, val_fraction)
    writer = AtomicDatasetWriter(out_repo_id or f"{repo_id}_canonical", output_dir, source.fps, canonical_features(image_size), resume)
    with stop_between_episodes():
        for key in tqdm([k for k in order if k not in writer.done], desc="converting teleoperation", unit="episode", disable=not progress):
            writer.add_episode(key, _episode_frames(source, episodes[key], embodiment, cell, views, joints, jaw_index))
    return writer.finish(n_train, card_text(embodiment.display_name), TAGS)


def _episode_frames(source, span: tuple[int, int], embodiment, cell, views: PhysicalViews, joints: list[int], jaw_index: int) -> list[dict]:
    """Canonical frames of the recording's frames ``span`` (start, end)."""
    start, end = span
    items = [source[i] for i in range(start, end)]
    state = torch.stack([item["observation.state"] for item in items]).to(torch.float64)
    x, jaw = state[:, joints], torch.where(state[:, jaw_index] >= 0, 1.0, -1.0).to(torch.float64)
    z = embodiment.canonical_state(x, jaw, cell.task_frame).numpy().astype(np.float32)
    actions = next_state_actions(z)
    views.reset()
    frames = []
    for t, item in enumerate(items):
        images = views.views(_uint8(item[RECORDED_EXTERNAL]), _uint8(item[RECORDED_WRIST]), x[t], float(jaw[t]))
        frames.append({CANONICAL_EXTERNAL_VIEW: images["external"], CANONICAL_WRIST_VIEW: images["wrist"],
                       "observation.state": z[t], "action": actions[t], "task": item["task"]})
    return frames


def card_text(display_name: str) -> str:
    views = ("canonical external and wrist views from the physical pipeline (projected robot geometry registered "
             "to the static scene, refined, filled; skeleton drawn)")
    return dataset_card_text(f"{display_name} (teleoperation)", "teleop", views)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repo-id", required=True, help="the recording's repo id")
    parser.add_argument("--root", type=Path, required=True, help="the recording's local folder")
    parser.add_argument("--robot", required=True, help="registry name of the recorded arm")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--out-repo-id", help="repo id of the converted dataset (default: <repo-id>_canonical)")
    parser.add_argument("--calibration", help="calibration file (default: the robot's shipped one)")
    parser.add_argument("--background", type=Path, help="a clean frame of the external camera without the robot")
    parser.add_argument("--image-size", type=int, default=224)
    parser.add_argument("--val-fraction", type=float, default=28 / 277)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--push-to-hub", action="store_true", help="upload the converted dataset under --out-repo-id")
    args = parser.parse_args(argv)
    try:
        out = convert(args.repo_id, args.root, args.robot, args.output_dir, args.out_repo_id, args.calibration,
                      args.background, args.image_size, args.val_fraction, args.resume)
    except SkelWAMError as err:  # bad input, an unknown robot, a missing calibration
        parser.exit(2, f"skelwam-convert-teleop: {err}\n")
    if args.push_to_hub:
        push(args.out_repo_id or f"{args.repo_id}_canonical", out, card_text(load_embodiment(args.robot).display_name), TAGS)
    print(f"canonical: {out}")

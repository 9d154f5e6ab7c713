"""Franka LIBERO demonstrations -> a canonical-skeleton LeRobotDataset, and its native sibling.

    skelwam-convert-libero demos/*.hdf5 --output-dir data/libero [--repo-id local/skelwam_libero]
        [--image-size 224] [--val-fraction 0.043] [--render-profile fast] [--resume] [--push-to-hub]

Each file's task is found from its language instruction (a LIBERO-Cross10 task; others are
rejected). Each demo's MuJoCo states are replayed in that LIBERO scene (LIBERO's Panda; the demo's
paired trial, ``init_state_index``, else trial 0, fixtures placed with its ``scene_seed``) to render the canonical external
and wrist views, and z comes from the recorded joints by FK, with the jaw command then in effect
(LIBERO's gripper action: +1 close). Written, with the same episodes and split:

- ``<output-dir>/canonical`` (``repo_id``): ``observation.images.external`` / ``wrist``,
  ``observation.state`` (z), ``action`` (the next z), ``task``;
- ``<output-dir>/native`` (``repo_id`` + ``_native``): LeRobot's LIBERO format: ``observation.images.image`` /
  ``image2`` (agent view, eye-in-hand; LeRobot's LIBERO layout), ``observation.state`` (LIBERO's 8-D:
  grip-site position, axis-angle of LIBERO's own quaternion, finger joints), ``action`` (LIBERO's 7-D),
  for baselines trained on the same demos.

Every input is checked before anything is written; validation takes the last ceil(``val_fraction``
x n) of each task's n >= 2 demos (the paper: 20 of 467), which ``lerobot-train
--dataset.eval_split=<val_fraction>`` holds out. Both datasets record the render profile of their images
(``meta/skelwam.json`` ``render_profile``; evaluation must render with the same one) and each
episode's paired trial (``paired_trials``: the init state and fixture seed it was recorded in).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from lerobot_skelwam.embodiments import SOURCE_EMBODIMENT, load_embodiment
from lerobot_skelwam.envs.cross10_tasks import Cross10Task, all_tasks, task_files
from lerobot_skelwam.envs.libero_conventions import held_jaw
from lerobot_skelwam.envs.libero_cross10 import AGENT_VIEW, WRIST_VIEW, LiberoCross10Env, libero_policy_image
from lerobot_skelwam.exceptions import SkelWAMError
from lerobot_skelwam.features import CANONICAL_EXTERNAL_VIEW, CANONICAL_WRIST_VIEW, NATIVE_EXTERNAL_VIEW, NATIVE_WRIST_VIEW
from lerobot_skelwam.dataset_metadata import PAIRED_TRIALS_KEY, RENDER_PROFILE_KEY
from lerobot_skelwam.vision.render_profile import DEFAULT_RENDER_PROFILE, RENDER_PROFILES, render_profile

from .canonical_dataset import (
    VALIDATION_FRACTION,
    AtomicDatasetWriter,
    ConversionError,
    canonical_features,
    dataset_card_text,
    image_feature,
    next_state_actions,
    push,
    stop_between_episodes,
    validation_order,
)
from .libero_hdf5 import DemoFileError, open_demo_file, read_demo

LIBERO_FPS = 20  # LIBERO's control rate: every recorded step is a frame
NATIVE_STATE_NAMES = ["x", "y", "z", "axis_angle_x", "axis_angle_y", "axis_angle_z", "finger_left", "finger_right"]
NATIVE_ACTION_NAMES = ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"]
TAGS = ["skelwam", "canonical-skeleton", "libero", "franka"]
LIMIT_TOLERANCE_RAD = 0.02  # recorded joints may overshoot the model's limits this much (MuJoCo's soft limits)
STATE_TOLERANCE_RAD = 1e-3  # joint_states against the joints in the same step's MuJoCo state


@dataclass(frozen=True)
class SourceDemo:
    key: str  # "<file name>:<demo group>"
    path: Path
    name: str
    task: Cross10Task
    paired_trial: dict  # init_state_index and scene_seed of the demo's scene (PAIRED_TRIALS_KEY)


def task_for_language(language: str, path: Path) -> Cross10Task:
    known = {task_files(t).language: t for t in all_tasks()}
    if language not in known:
        raise ConversionError(f"{path}: task {language!r} is not a LIBERO-Cross10 task; known: {sorted(known)}")
    return known[language]


def _native_views(image_size: int) -> dict:
    return {NATIVE_EXTERNAL_VIEW: image_feature(image_size), NATIVE_WRIST_VIEW: image_feature(image_size)}


def native_features(image_size: int) -> dict:
    return {
        **_native_views(image_size),
        "observation.state": {"dtype": "float32", "shape": (8,), "names": NATIVE_STATE_NAMES},
        "action": {"dtype": "float32", "shape": (7,), "names": NATIVE_ACTION_NAMES},
    }


def check_values(where: str, demo, n_state: int) -> None:
    """Refuse a demo whose values cannot be right, naming ``where`` (file:demo) and the first bad step:
    non-finite values, a state width other than the task scene's, the Panda's joints beyond their
    limits or other than the joints in its MuJoCo states."""
    joints = demo.obs["joint_states"]
    if joints.shape[1] != 7:
        raise ConversionError(f"{where}: joint_states has {joints.shape[1]} columns, the Panda 7")
    if demo.states.shape[1] != n_state:
        raise ConversionError(f"{where}: states have {demo.states.shape[1]} values per step, this task's scene {n_state}")
    for field, values in (("actions", demo.actions), ("states", demo.states), ("obs/joint_states", joints)):
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            raise ConversionError(f"{where}: {field} is not finite at step {bad[0][0]} (column {bad[0][1]}: {values[tuple(bad[0])]})")
    lower, upper = (v.numpy() for v in load_embodiment(SOURCE_EMBODIMENT).position_limits.unbind(-1))
    out = np.argwhere((joints < lower - LIMIT_TOLERANCE_RAD) | (joints > upper + LIMIT_TOLERANCE_RAD))
    if out.size:
        t, j = out[0]
        raise ConversionError(f"{where}: step {t}: joint {j + 1} at {joints[t, j]:.3f} rad is beyond the Panda's limits "
                              f"[{lower[j]:.3f}, {upper[j]:.3f}]")
    gap = np.abs(demo.states[:, 1:8] - joints)  # MuJoCo's flattened state: time, then qpos (the Panda's joints first)
    t = int(np.argmax(gap.max(1)))
    if gap[t].max() > STATE_TOLERANCE_RAD:
        raise ConversionError(f"{where}: step {t}: joint_states differ from the Panda's joints in states by {gap[t].max():.4f} rad")


def collect(paths: list[Path]) -> list[SourceDemo]:
    """Every demo of every file, checked (layout, lengths, task, values) before anything is converted."""
    demos = []
    for path in paths:
        try:
            info = open_demo_file(path)
            task = task_for_language(info.language, path)
            n_state = np.asarray(task_files(task).init_states).shape[1]  # LIBERO's init states are the scene's flat states
            for name in info.demos:
                demo = read_demo(path, name)
                check_values(f"{path}:{name}", demo, n_state)
                # a sampled scene has no init state (None): its demo is replayed from its own states
                trial = {"init_state_index": demo.init_state_index, "scene_seed": demo.scene_seed}
                demos.append(SourceDemo(f"{path.name}:{name}", path, name, task, trial))
        except DemoFileError as err:
            raise ConversionError(str(err)) from err
    if not demos:
        raise ConversionError("no demonstrations given")
    names = [p.name for p in paths]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:  # a demo's key (file name and group) names its episode, also when a conversion resumes
        raise ConversionError(f"demo files must have distinct names; given more than one {repeated}: rename all but one")
    return demos


def jaw_commands(actions: np.ndarray) -> np.ndarray:
    """Jaw state in effect at each frame (+1 open): open at the start, then as LIBERO's gripper commands
    leave it (-1 opens, +1 closes, 0 holds)."""
    jaw = np.ones(len(actions))
    for t in range(1, len(actions)):
        jaw[t] = held_jaw(float(actions[t - 1, 6]), jaw[t - 1])
    return jaw


def replay(env: LiberoCross10Env, source: SourceDemo) -> tuple[list[dict], list[dict]]:
    """Canonical and native frames of one demo, replayed in ``env`` (LIBERO's Panda in its task)."""
    demo = read_demo(source.path, source.name)
    # the fixture layout the demo was recorded in
    env.reset(seed=demo.scene_seed, options={"trial": demo.init_state_index or 0})
    jaw = jaw_commands(demo.actions)
    joints = torch.as_tensor(demo.obs["joint_states"], dtype=torch.float64)
    z = env.embodiment.canonical_state(joints, torch.as_tensor(jaw), env.task_frame, env.T_world_base).numpy().astype(np.float32)
    actions = next_state_actions(z)
    canonical, native = [], []
    for t in range(len(demo)):
        env.set_sim_state(demo.states[t], jaw[t])
        images = env.images()
        task = env.task_description
        canonical.append({CANONICAL_EXTERNAL_VIEW: images["external"], CANONICAL_WRIST_VIEW: images["wrist"],
                          "observation.state": z[t], "action": actions[t], "task": task})
        native.append({NATIVE_EXTERNAL_VIEW: libero_policy_image(images[env.camera_name_mapping[f"{AGENT_VIEW}_image"]]),
                       NATIVE_WRIST_VIEW: libero_policy_image(images[env.camera_name_mapping[f"{WRIST_VIEW}_image"]]),
                       "observation.state": env.libero_state().astype(np.float32), "action": demo.actions[t].astype(np.float32), "task": task})
    return canonical, native


def convert(paths: list[Path], output_dir: Path, repo_id: str = "local/skelwam_libero", image_size: int = 224,
            val_fraction: float = VALIDATION_FRACTION, resume: bool = False, progress: bool = True,
            native_views: bool = False, profile: str = DEFAULT_RENDER_PROFILE) -> dict[str, Path]:
    """Convert ``paths`` (see the module docstring); returns the canonical and native dataset folders.
    ``native_views`` also writes the native views into the canonical dataset (what the w/o-V ablation,
    ``--policy.skeleton_views=false``, trains on: native RGB in, the same z states and actions);
    ``profile`` is the render profile of every image."""
    render_profile(profile)  # an unknown name fails before anything is written
    demos = collect([Path(p) for p in paths])
    by_task: dict[str, list[str]] = {}
    for d in demos:
        by_task.setdefault(d.task.key, []).append(d.key)
    order, n_train = validation_order(by_task, val_fraction)
    sources = {d.key: d for d in demos}
    writers = {
        "canonical": AtomicDatasetWriter(repo_id, output_dir / "canonical", LIBERO_FPS,
                                         canonical_features(image_size) | (_native_views(image_size) if native_views else {}), resume),
        "native": AtomicDatasetWriter(f"{repo_id}_native", output_dir / "native", LIBERO_FPS, native_features(image_size), resume),
    }
    envs: dict[str, LiberoCross10Env] = {}
    try:
        with stop_between_episodes():
            todo = [k for k in order if any(k not in w.done for w in writers.values())]
            for key in tqdm(todo, desc="converting LIBERO demos", unit="demo", disable=not progress):
                task = sources[key].task
                if task.key not in envs:
                    envs[task.key] = LiberoCross10Env(SOURCE_EMBODIMENT, task, action_type="eef", observation_mode="both",
                                                      observation_height=image_size, observation_width=image_size, hard_reset=False,
                                                      render_profile=profile)
                canonical, native = replay(envs[task.key], sources[key])
                if native_views:
                    for c, n in zip(canonical, native):
                        c.update({k: n[k] for k in (NATIVE_EXTERNAL_VIEW, NATIVE_WRIST_VIEW)})
                for name, frames in (("canonical", canonical), ("native", native)):
                    if key not in writers[name].done:  # an interrupt may fall between the two
                        writers[name].add_episode(key, frames)
    finally:
        for env in envs.values():
            env.close()
    text = card_texts(profile)
    metadata = {RENDER_PROFILE_KEY: profile, PAIRED_TRIALS_KEY: [sources[k].paired_trial for k in order]}
    return {name: writer.finish(n_train, text[name], TAGS, metadata) for name, writer in writers.items()}


def card_texts(profile: str = DEFAULT_RENDER_PROFILE) -> dict[str, str]:
    rendered = f"rendered by replaying each demo's MuJoCo states with lerobot-skelwam's `{profile}` render profile"
    views = ("canonical external and wrist views (robot masked out by segmentation, background from the "
             f"robot-hidden render, skeleton drawn), {rendered}")
    native = "The native sibling dataset holds LIBERO's own views, 8-D state and 7-D actions of the same episodes."
    return {
        "canonical": dataset_card_text("Franka Emika Panda (LIBERO)", "libero", views, native),
        "native": dataset_card_text("Franka Emika Panda (LIBERO)", "libero", f"native LIBERO agent-view and eye-in-hand images, {rendered}",
                                    "This is the native sibling: `observation.state` is LIBERO's 8-D state and `action` its 7-D "
                                    "delta-EEF action; the canonical dataset holds z of the same episodes."),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("demos", nargs="+", type=Path, help="LIBERO demonstration files (HDF5)")
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--repo-id", default="local/skelwam_libero", help="dataset repo id (the Hub repo with --push-to-hub)")
    parser.add_argument("--image-size", type=int, default=224)
    parser.add_argument("--val-fraction", type=float, default=VALIDATION_FRACTION)
    parser.add_argument("--render-profile", default=DEFAULT_RENDER_PROFILE, choices=sorted(RENDER_PROFILES),
                        help="how images are rendered: fast (default) or libero (exactly as LIBERO renders)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted conversion")
    parser.add_argument("--native-views", action="store_true", help="also store the native views in the canonical dataset (w/o-V)")
    parser.add_argument("--push-to-hub", action="store_true", help="upload both datasets to the Hub under --repo-id")
    args = parser.parse_args(argv)
    try:
        out = convert(args.demos, args.output_dir, args.repo_id, args.image_size, args.val_fraction, args.resume,
                      native_views=args.native_views, profile=args.render_profile)
    except SkelWAMError as err:
        parser.exit(2, f"skelwam-convert-libero: {err}\n")
    if args.push_to_hub:
        text = card_texts(args.render_profile)
        push(args.repo_id, out["canonical"], text["canonical"], TAGS)
        push(f"{args.repo_id}_native", out["native"], text["native"], TAGS)
    for name, path in out.items():
        print(f"{name}: {path}")

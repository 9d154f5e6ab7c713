"""LIBERO's demonstration files (robomimic-style HDF5), read and written.

    data                      attrs: problem_info (JSON: language_instruction, problem_name),
                                     bddl_file_name, env_args (JSON), total
    data/demo_<i>             attrs: num_samples, init_state_index (LIBERO-Cross10 paired trial,
                                     optional), scene_seed (its fixture seed, optional; LIBERO's
                                     own model_file attribute is not read)
    data/demo_<i>/actions     (T, 7)  LIBERO delta-EEF actions (gripper -1 open, +1 close)
    data/demo_<i>/states      (T, S)  flattened MuJoCo states (time, qpos, qvel) before each action
    data/demo_<i>/obs/joint_states   (T, 7)  Panda joints, radians
    data/demo_<i>/obs/gripper_states (T, 2)  finger joints, metres
    data/demo_<i>/obs/ee_pos, ee_ori (T, 3)  TCP position (m) and axis-angle (rad), world
    data/demo_<i>/obs/agentview_rgb, eye_in_hand_rgb (T, H, W, 3) uint8 (optional)
    data/demo_<i>/rewards, dones (T,)
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from lerobot_skelwam.exceptions import SkelWAMError

REQUIRED = ("actions", "states", "obs/joint_states")


class DemoFileError(SkelWAMError, ValueError):
    """A demonstration file that is not in LIBERO's layout."""


@dataclass
class Demo:
    actions: np.ndarray  # (T, 7)
    states: np.ndarray  # (T, S)
    obs: dict[str, np.ndarray]  # joint_states (T, 7) and whatever else was recorded
    init_state_index: int | None = None
    scene_seed: int | None = None  # the reset seed of its fixture layout (LiberoCross10Env.reset(seed=...))

    def __len__(self) -> int:
        return len(self.actions)


@dataclass
class DemoFile:
    path: Path
    language: str
    problem_name: str
    bddl_file_name: str
    demos: list[str]  # group names, in order


def _problem_info(path: Path, data) -> dict:
    if "problem_info" not in data.attrs:
        raise DemoFileError(f"{path}: data has no 'problem_info' attribute (LIBERO stores the task's language there)")
    try:
        info = json.loads(data.attrs["problem_info"])
    except (TypeError, json.JSONDecodeError) as err:
        raise DemoFileError(f"{path}: data.attrs['problem_info'] is not JSON: {err}") from err
    if "language_instruction" not in info:
        raise DemoFileError(f"{path}: problem_info has no 'language_instruction'")
    return info


def open_demo_file(path: str | Path) -> DemoFile:
    """The task description and demo names of ``path``; raises DemoFileError naming what is missing."""

    path = Path(path)
    if not path.is_file():
        raise DemoFileError(f"{path}: no such demonstration file")
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise DemoFileError(f"{path}: not an HDF5 file ({err})") from err
    with f:
        if "data" not in f:
            raise DemoFileError(f"{path}: no 'data' group")
        data = f["data"]
        info = _problem_info(path, data)
        demos = sorted((k for k in data.keys() if k.startswith("demo_")), key=lambda k: int(k.split("_")[1]))
        if not demos:
            raise DemoFileError(f"{path}: 'data' holds no demo_<i> groups")
        return DemoFile(path, str(info["language_instruction"]).strip(), str(info.get("problem_name", "")),
                        str(data.attrs.get("bddl_file_name", "")), demos)


def read_demo(path: str | Path, name: str) -> Demo:
    """One demo's actions, states and low-dimensional observations (recorded images are checked for
    length but not loaded: converters render their own)."""
    with h5py.File(path, "r") as f:
        if f"data/{name}" not in f:
            raise DemoFileError(f"{path}: no demo {name!r}")
        g = f[f"data/{name}"]
        missing = [k for k in REQUIRED if k not in g]
        if missing:
            raise DemoFileError(f"{path}:{name}: missing {missing} (LIBERO demos hold {list(REQUIRED)})")
        lengths = {k: g[k].shape[0] for k in ("actions", "states")} | {f"obs/{k}": v.shape[0] for k, v in g["obs"].items()}
        obs = {k: np.asarray(v) for k, v in g["obs"].items() if v.ndim <= 2}
        demo = Demo(np.asarray(g["actions"], dtype=np.float64), np.asarray(g["states"], dtype=np.float64), obs,
                    int(g.attrs["init_state_index"]) if "init_state_index" in g.attrs else None,
                    int(g.attrs["scene_seed"]) if "scene_seed" in g.attrs else None)
    T = len(demo.actions)
    if T == 0:
        raise DemoFileError(f"{path}:{name}: the demo has no steps (0 actions)")
    if len(set(lengths.values())) != 1:
        raise DemoFileError(f"{path}:{name}: mismatched lengths {lengths}")
    if demo.actions.shape[1] != 7:
        raise DemoFileError(f"{path}:{name}: actions are {demo.actions.shape[1]}-D, LIBERO's are 7-D")
    return demo


def write_demo_file(path: str | Path, language: str, problem_name: str, bddl_file_name: str, demos: list[Demo],
                    env_args: dict | None = None) -> Path:
    """Write ``demos`` to ``path`` in LIBERO's layout, atomically (a temporary file, then a rename)."""

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".hdf5.tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            data.attrs["problem_info"] = json.dumps({"language_instruction": language, "problem_name": problem_name})
            data.attrs["bddl_file_name"] = bddl_file_name
            data.attrs["env_args"] = json.dumps(env_args or {})
            data.attrs["total"] = sum(len(d) for d in demos)
            for i, demo in enumerate(demos):
                g = data.create_group(f"demo_{i}")
                g.attrs["num_samples"] = len(demo)
                for attr in ("init_state_index", "scene_seed"):
                    if getattr(demo, attr) is not None:
                        g.attrs[attr] = getattr(demo, attr)
                g.create_dataset("actions", data=demo.actions)
                g.create_dataset("states", data=demo.states)
                rewards = np.zeros(len(demo))
                rewards[-1] = 1.0
                g.create_dataset("rewards", data=rewards)
                g.create_dataset("dones", data=rewards.astype(np.uint8))
                for key, value in demo.obs.items():
                    g.create_dataset(f"obs/{key}", data=value, **({"compression": "gzip"} if value.dtype == np.uint8 else {}))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path

"""Typed view of one robot description (``robot_configs/<name>.yaml``).

Units: metres, radians, rad/s. Poses are ``{body, pos, quat}`` relative to a body of the model,
quaternions (w, x, y, z). The TCP frame has z along the approach direction and y along the
direction the fingers travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..exceptions import EmbodimentConfigError

GROUPS = ("source", "industrial", "redundant", "lightweight", "continuum")
MODEL_SOURCES = ("menagerie", "dh", "pcc")


@dataclass(frozen=True)
class BodyPose:
    """A frame fixed in ``body``: position (metres) and quaternion (w, x, y, z)."""

    body: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class GripperConfig:
    """``native``: the model's own jaw joints and TCP; ``shared``: the project's parallel jaw on the flange."""

    type: str
    stroke: float | None = None
    joints: tuple[str, ...] = ()
    tcp: BodyPose | None = None
    # which end of the native gripper actuator's control range opens the jaw ("upper" or "lower")
    open_ctrl: str = "upper"
    # metres (actuator units) past the closing end of the native gripper actuator's control range that
    # the closing command targets, so a jaw blocked near its closed limit still squeezes (position servo)
    close_overshoot: float = 0.0
    # metres added to the inner face of the native gripper's finger pads (collision boxes facing the
    # jaw's centre plane), as grip pads fitted to bare fingers would (simulation only)
    pad_thickness: float = 0.0


@dataclass(frozen=True)
class EmbodimentConfig:
    name: str
    display_name: str
    group: str
    model: dict[str, Any]
    arm_joints: tuple[str, ...]
    velocity_limits: tuple[float, ...]
    home: tuple[float, ...]
    flange: BodyPose
    gripper: GripperConfig
    position_limits: tuple[tuple[float, float], ...] | None = None
    unlimited_joint_range: tuple[float, float] | None = None
    # simulation-only settings (LIBERO-Cross10): torque_limit (N m, for models without arm
    # actuators) and mount (pose of the base relative to where LIBERO mounts the Panda)
    simulation: dict[str, Any] = field(default_factory=dict)
    path: Path | None = field(default=None, compare=False)

    @property
    def dof(self) -> int:
        return len(self.arm_joints)


def _pose(d: dict, where: str) -> BodyPose:
    """The pose with its quaternion normalised (MuJoCo normalises body quaternions when it compiles;
    poses composed outside MuJoCo from a non-unit one would be scaled)."""
    try:
        body, pos, quat = str(d["body"]), tuple(map(float, d.get("pos", (0, 0, 0)))), tuple(map(float, d.get("quat", (1, 0, 0, 0))))
    except (KeyError, TypeError) as err:
        raise EmbodimentConfigError(f"{where}: expected {{body, pos, quat}}, got {d!r}") from err
    norm = math.sqrt(sum(q * q for q in quat))
    if len(pos) != 3 or len(quat) != 4 or norm < 1e-9:
        raise EmbodimentConfigError(f"{where}: expected pos (3 numbers) and a non-zero quat (w, x, y, z), got {d!r}")
    return BodyPose(body, pos, tuple(q / norm for q in quat))


def load_config(path: Path) -> EmbodimentConfig:
    """Parse and validate one robot description."""
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise EmbodimentConfigError(f"{path}: not valid YAML: {err}") from err
    where = str(path)
    required = ("name", "display_name", "group", "model", "arm_joints", "velocity_limits", "home", "flange", "gripper")
    missing = [k for k in required if k not in (raw or {})]
    if missing:
        raise EmbodimentConfigError(f"{where}: missing keys {missing}")
    if raw["group"] not in GROUPS:
        raise EmbodimentConfigError(f"{where}: group {raw['group']!r} is not one of {GROUPS}")
    if raw["model"].get("source") not in MODEL_SOURCES:
        raise EmbodimentConfigError(f"{where}: model.source must be one of {MODEL_SOURCES}")
    dof = len(raw["arm_joints"])
    for key in ("velocity_limits", "home") + (("position_limits",) if "position_limits" in raw else ()):
        if len(raw[key]) != dof:
            raise EmbodimentConfigError(f"{where}: {key} has {len(raw[key])} entries for {dof} arm joints")
    g = raw["gripper"]
    if g.get("type") not in ("native", "shared"):
        raise EmbodimentConfigError(f"{where}: gripper.type must be 'native' or 'shared'")
    if g["type"] == "native" and not {"joints", "stroke", "tcp"} <= g.keys():
        raise EmbodimentConfigError(f"{where}: a native gripper needs joints, stroke and tcp")
    if g.get("open_ctrl", "upper") not in ("upper", "lower"):
        raise EmbodimentConfigError(f"{where}: gripper.open_ctrl must be 'upper' or 'lower'")
    if "close_overshoot" in g and (g["type"] != "native" or not float(g["close_overshoot"]) >= 0.0):
        raise EmbodimentConfigError(f"{where}: gripper.close_overshoot must be >= 0, and only a native gripper has it")
    if "pad_thickness" in g and (g["type"] != "native" or not float(g["pad_thickness"]) >= 0.0):
        raise EmbodimentConfigError(f"{where}: gripper.pad_thickness must be >= 0, and only a native gripper has it")
    gripper = GripperConfig(
        type=g["type"],
        open_ctrl=g.get("open_ctrl", "upper"),
        close_overshoot=float(g.get("close_overshoot", 0.0)),
        pad_thickness=float(g.get("pad_thickness", 0.0)),
        stroke=float(g["stroke"]) if "stroke" in g else None,
        joints=tuple(g.get("joints", ())),
        tcp=_pose(g["tcp"], f"{where}: gripper.tcp") if "tcp" in g else None,
    )
    return EmbodimentConfig(
        name=raw["name"],
        display_name=raw["display_name"],
        group=raw["group"],
        model=dict(raw["model"]),
        arm_joints=tuple(raw["arm_joints"]),
        velocity_limits=tuple(map(float, raw["velocity_limits"])),
        home=tuple(map(float, raw["home"])),
        flange=_pose(raw["flange"], f"{where}: flange"),
        gripper=gripper,
        position_limits=tuple(tuple(map(float, lim)) for lim in raw["position_limits"]) if "position_limits" in raw else None,
        unlimited_joint_range=tuple(map(float, raw["unlimited_joint_range"])) if "unlimited_joint_range" in raw else None,
        simulation=dict(raw.get("simulation") or {}),
        path=path,
    )


def load_gripper_params(configs_dir: Path) -> dict[str, Any]:
    """Parameters of the shared parallel-jaw gripper (``robot_configs/grippers/parallel_jaw.yaml``)."""
    return yaml.safe_load((configs_dir / "grippers" / "parallel_jaw.yaml").read_text())

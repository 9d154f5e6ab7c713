"""Register registry embodiments as robosuite robots that LIBERO's scenes accept.

LIBERO's problem classes rewrite ``robots=["X"]`` to ``MountedX`` (table, kitchen and study
scenes) or ``OnTheGroundX`` (floor and living-room scenes). ``register_libero_robot(name)``
creates both robot classes (placed like LIBERO's Panda: same arena offsets and pedestal, then the
embodiment's ``simulation.mount`` transform; an arm moved off the Panda's spot keeps the pedestal
without its collisions), their gripper class, and the initial arm
configuration: IK to the Panda's initial TCP pose, the solution nearest the embodiment's home.
``start_configuration`` moves it to where a paired trial's init state puts the Panda's TCP.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch

from ..decoders import DecoderConfig, make_decoder
from ..embodiments import SOURCE_EMBODIMENT, Embodiment, load_embodiment
from .robosuite_models import Pose, RobosuiteParts, mount_transform, robosuite_parts

ROBOT_PREFIX = "Skelwam"


def robot_key(name: str) -> str:
    """robosuite/LIBERO robot name of an embodiment (``ur5e`` -> ``SkelwamUr5e``)."""
    return ROBOT_PREFIX + "".join(part.capitalize() for part in name.split("_"))


# the start poses keep initialize's random seeds only: with the nearest-pose seeds the ViperX starts
# on a wrist-flipped branch that drifts 2.1 mm/s when an eef action holds (docs/ceilings.md)
START_NEAREST_SEEDS = 0
RETHINK_MOUNT = "RethinkMount"  # the pedestal LIBERO's MountedPanda stands on
JAW_FLIP_GAIN = 1e-3  # metres of TCP error a jaw flipped by pi must save to be chosen at the start


@functools.cache
def _model_dir() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="skelwam_robosuite_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def panda_initial_joints() -> np.ndarray:
    """LIBERO's Panda arm joints (7,) before an init state is loaded (``MountedPanda.init_qpos``, rad)."""
    from libero.libero.envs.robots import MountedPanda

    return np.asarray(MountedPanda.init_qpos.fget(None), dtype=np.float64)


def panda_tcp(q_panda: np.ndarray) -> Pose:
    """TCP pose (LIBERO's grip site) of the Panda at arm joints ``q_panda`` (rad), Panda base frame."""
    p, R = load_embodiment(SOURCE_EMBODIMENT).tcp_pose(torch.as_tensor(q_panda, dtype=torch.float64))
    return Pose.of(p.numpy(), R.numpy())


def panda_initial_tcp() -> Pose:
    """TCP pose of LIBERO's Panda at its initial joints, in the Panda's base frame."""
    return panda_tcp(panda_initial_joints())


@functools.cache
def initial_configuration(name: str) -> torch.Tensor:
    """Arm coordinates (dof,) whose TCP is at the Panda's initial TCP pose (as far as reachable),
    nearest the embodiment's home; base frame of the embodiment as mounted in LIBERO. The jaw is
    not flipped about its approach axis (every arm starts with the Panda's canonical state) unless
    the flipped jaw gets the TCP more than ``JAW_FLIP_GAIN`` closer (the continuum arm)."""
    embodiment = load_embodiment(name)
    T_base_tcp = mount_transform(embodiment).inverse() * panda_initial_tcp()
    goal = torch.from_numpy(T_base_tcp.pos)
    solutions = []
    for symmetric in (False, True):
        decoder = make_decoder(embodiment, "eef", config=DecoderConfig(symmetric_jaw=symmetric))
        x = decoder.initialize_target(decoder.targets.from_pose(goal, torch.from_numpy(T_base_tcp.matrix()[:3, :3])),
                                      nearest_seeds=START_NEAREST_SEEDS).x
        solutions.append((x, float((embodiment.tcp_pose(x)[0] - goal).norm())))
    (exact, exact_error), (flipped, flipped_error) = solutions
    return exact if exact_error <= flipped_error + JAW_FLIP_GAIN else flipped


@functools.cache
def _start_decoder(name: str):
    # the goal already carries the initial configuration's jaw turn: no second flip by pi
    return make_decoder(load_embodiment(name), "eef", config=DecoderConfig(symmetric_jaw=False))


def start_configuration(name: str, q_panda: np.ndarray) -> torch.Tensor:
    """Arm coordinates (dof,) of embodiment ``name`` at the start of a trial whose Panda starts at arm
    joints ``q_panda``: the TCP moves from ``initial_configuration`` as the Panda's TCP moves from its
    initial joints to ``q_panda`` (so a start the arm reached exactly is the Panda's TCP pose, and a
    start it could not reach keeps its offset in the TCP frame). Base frame of the mounted arm."""
    embodiment = load_embodiment(name)
    x0 = initial_configuration(name)
    mount = mount_transform(embodiment)
    p0, R0 = embodiment.tcp_pose(x0)
    T_panda_start = mount * Pose.of(p0.numpy(), R0.numpy())  # the arm's initial TCP, Panda base frame
    T_goal = mount.inverse() * panda_tcp(q_panda) * panda_initial_tcp().inverse() * T_panda_start
    decoder = _start_decoder(name)
    target = decoder.targets.from_pose(torch.from_numpy(T_goal.pos), torch.from_numpy(T_goal.matrix()[:3, :3]))
    result = decoder.decode_target(target, x0, x0, bound_velocity=False)
    if not result.reached:  # other seeds, but only a start that reaches the goal replaces the nearest one
        alternative = decoder.initialize_target(target, x0, nearest_seeds=START_NEAREST_SEEDS)
        result = alternative if alternative.reached else result
    return result.x


def _panda_offsets() -> dict:
    from libero.libero.envs.robots import MountedPanda, OnTheGroundPanda

    return {**MountedPanda.base_xpos_offset.fget(None), **OnTheGroundPanda.base_xpos_offset.fget(None)}


def _shifted(offsets: dict, shift: np.ndarray) -> dict:
    out = {}
    for arena, value in offsets.items():
        if callable(value):
            out[arena] = lambda length, f=value: tuple(np.asarray(f(length)) + shift)
        else:
            out[arena] = tuple(np.asarray(value) + shift)
    return out


def _gripper_class(key: str, parts: RobosuiteParts, xml: Path):
    from robosuite.models.grippers import GRIPPER_MAPPING, GripperModel

    sign = -1.0 if parts.open_ctrl == "upper" else 1.0  # LIBERO: -1 opens, +1 closes

    class SkelwamGripper(GripperModel):
        """Parallel jaw of a registry embodiment; one action in [-1, 1] (-1 open, +1 closed)."""

        def __init__(self, idn=0):
            super().__init__(str(xml), idn=idn)

        def format_action(self, action):
            self.current_action = np.clip(sign * np.asarray(action, dtype=float), -1.0, 1.0).repeat(len(self._actuators))
            return self.current_action

        @property
        def init_qpos(self):
            return parts.gripper_init_qpos.copy()

        @property
        def speed(self):
            return 1.0

        @property
        def dof(self):
            return 1

    SkelwamGripper.__name__ = SkelwamGripper.__qualname__ = f"{key}Gripper"
    GRIPPER_MAPPING[SkelwamGripper.__name__] = SkelwamGripper
    return SkelwamGripper


@functools.cache
def _visual_pedestal() -> str:
    """Register LIBERO's Panda pedestal (robosuite's RethinkMount) with its collisions off; its name."""
    from robosuite.models.mounts import MOUNT_MAPPING, RethinkMount

    class SkelwamVisualPedestal(RethinkMount):
        """RethinkMount that collides with nothing: the base of an arm on an unmodelled riser."""

        def __init__(self, idn=0):
            super().__init__(idn=idn)
            for geom in self.worldbody.iter("geom"):
                geom.set("contype", "0")
                geom.set("conaffinity", "0")

    MOUNT_MAPPING[SkelwamVisualPedestal.__name__] = SkelwamVisualPedestal
    return SkelwamVisualPedestal.__name__


def _robot_class(key: str, placement: str, embodiment: Embodiment, parts: RobosuiteParts, xml: Path, gripper: str):
    from robosuite.models.robots.manipulators.manipulator_model import ManipulatorModel

    mount = mount_transform(embodiment)
    init_qpos = embodiment.kinematic_joint_positions(initial_configuration(embodiment.name)).numpy()
    offsets = _shifted(_panda_offsets(), mount.pos)
    rotated = np.abs(mount.quat - [1, 0, 0, 0]).max() > 1e-9
    # an arm installed where the Panda is stands on the Panda's pedestal; moved off that spot (towards
    # the table, back from it or raised) the pedestal could reach into the scene (the stove's knob
    # touched it at 0.25 m), so it keeps the pedestal's offsets and looks but not its collision geometry
    pedestal = (RETHINK_MOUNT if np.abs(mount.pos).max() < 1e-9 else _visual_pedestal()) if placement == "Mounted" else None

    def __init__(self, idn=0):
        ManipulatorModel.__init__(self, str(xml), idn=idn)
        if rotated:  # what robosuite's set_base_ori writes (its euler helpers fail under NumPy 2)
            self._elements["root_body"].set("quat", " ".join(map(str, mount.quat)))

    attrs = {
        "__init__": __init__,
        "__doc__": f"{embodiment.display_name} for LIBERO scenes ({placement}), generated from the embodiment registry.",
        "default_mount": property(lambda self: pedestal),
        "default_gripper": property(lambda self: gripper),
        "default_controller_config": property(lambda self: "default_panda"),
        "init_qpos": property(lambda self: init_qpos.copy()),
        "base_xpos_offset": property(lambda self: offsets),
        "top_offset": property(lambda self: np.array((0, 0, 1.0))),
        "_horizontal_radius": property(lambda self: 0.5),
        "arm_type": property(lambda self: "single"),
    }
    return type(f"{placement}{key}", (ManipulatorModel,), attrs)  # robosuite's metaclass registers it


@functools.cache
def register_libero_robot(name: str) -> str:
    """Make embodiment ``name`` available to LIBERO as ``robots=[register_libero_robot(name)]``."""
    import libero.libero.envs.robots  # noqa: F401  (LIBERO's own robot classes first)
    from robosuite.robots import ROBOT_CLASS_MAPPING
    from robosuite.robots.single_arm import SingleArm

    embodiment = load_embodiment(name)
    key = robot_key(name)
    parts = robosuite_parts(embodiment)
    folder = _model_dir() / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.xml").write_text(parts.robot_xml)
    (folder / "gripper.xml").write_text(parts.gripper_xml)
    gripper = _gripper_class(key, parts, folder / "gripper.xml")
    for placement in ("Mounted", "OnTheGround"):
        cls = _robot_class(key, placement, embodiment, parts, folder / "robot.xml", gripper.__name__)
        ROBOT_CLASS_MAPPING[cls.__name__] = SingleArm
    return key

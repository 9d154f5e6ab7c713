"""What LIBERO's 7-D action and 8-D state mean, written once so that every arm means the same.

- The action: robosuite's ``OSC_POSE`` with LIBERO's configuration. Each step's goal is the current
  grip-site pose plus the delta (input clipped to [-1, 1], scaled to 0.05 m and 0.5 rad per unit;
  the rotation is a world-frame axis-angle applied before the current orientation); the gripper
  command is -1 open, +1 close, and 0 holds.
- The state (LeRobot's ``robot_state``): ``eef.pos`` the grip site (world, m), ``eef.quat`` robosuite's
  ``right_hand`` body quaternion as MuJoCo gives it (x, y, z, w; no sign fixing), ``eef.mat`` the grip
  site's rotation, the two finger joints, arm joint positions and velocities.

For the Panda these come from LIBERO itself. A target arm's TCP is the registry TCP, which is where
the Panda's grip site is; its ``eef`` frames are the Panda's, carried by that TCP (``PandaFrames``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from lerobot.utils.constants import OBS_IMAGES

from ..embodiments.model import kinematic_spec
from ..features import NATIVE_EXTERNAL_VIEW, NATIVE_WRIST_VIEW
from ..skeleton.canonical_state import jaw_state

# LeRobot's LIBERO camera names (lerobot.envs.libero.LiberoEnv): observation.images.image / image2
LEROBOT_CAMERA_MAPPING = {"agentview_image": NATIVE_EXTERNAL_VIEW.removeprefix(f"{OBS_IMAGES}."),
                          "robot0_eye_in_hand_image": NATIVE_WRIST_VIEW.removeprefix(f"{OBS_IMAGES}.")}
GRIPPER_OPEN, GRIPPER_CLOSE = -1.0, 1.0  # LIBERO's gripper command


@functools.cache
def osc_pose_config() -> dict:
    """robosuite's ``OSC_POSE`` controller configuration, the one LIBERO (and LeRobot's env) runs."""
    import robosuite

    return robosuite.load_controller_config(default_controller="OSC_POSE")


def osc_scale() -> tuple[float, float]:
    """Metres and radians per unit of LIBERO's delta action."""
    cfg = osc_pose_config()
    return float(cfg["output_max"][0]), float(cfg["output_max"][3])


def axis_angle_matrix(v: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of an axis-angle vector (rad)."""
    q, R = np.zeros(4), np.zeros(9)
    angle = float(np.linalg.norm(v))
    mujoco.mju_axisAngle2Quat(q, v / angle if angle > 1e-12 else np.array([1.0, 0, 0]), angle)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


def osc_goal(p_world_tcp: np.ndarray, R_world_tcp: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OSC_POSE's goal for one step: the current TCP pose (world; m, rotation matrix) plus the
    action's delta, as robosuite's ``set_goal`` computes it (no goal is carried between steps)."""
    dpos, drot = osc_scale()
    a = np.clip(np.asarray(action[:6], dtype=np.float64), -1.0, 1.0)
    return p_world_tcp + dpos * a[:3], axis_angle_matrix(drot * a[3:6]) @ R_world_tcp


def held_jaw(gripper_command: float, jaw: float) -> float:
    """The jaw state (+1 open, -1 closed) after LIBERO's gripper command (-1 open, +1 close, 0 holds)."""
    return jaw_state(-gripper_command, jaw)


def libero_axis_angle(quat_xyzw: np.ndarray) -> np.ndarray:
    """Axis-angle (3,) of a LIBERO quaternion exactly as LeRobot's LIBERO processor computes it."""
    from lerobot.processor.env_processor import LiberoProcessorStep

    q = torch.as_tensor(np.asarray(quat_xyzw, dtype=np.float64)).reshape(1, 4)
    return LiberoProcessorStep()._quat2axisangle(q)[0].double().numpy()


def matrix_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (MuJoCo's choice of sign)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=np.float64).reshape(9))
    return q


def nearest_sign(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``q`` or ``-q``, whichever is nearer ``reference``: the same rotation, continuous in time."""
    return -q if float(np.dot(q, reference)) < 0 else q


@dataclass(frozen=True)
class PandaFrames:
    """LIBERO's Panda frames relative to the registry TCP: ``R_tcp_site`` (the grip site, ``eef.mat``)
    and ``R_tcp_hand`` (robosuite's ``right_hand``, ``eef.quat``), and the Panda model to give
    ``right_hand``'s quaternion with MuJoCo's sign at given arm joints."""

    R_tcp_site: np.ndarray
    R_tcp_hand: np.ndarray
    model: mujoco.MjModel
    qpos_adr: np.ndarray

    def hand_quat_wxyz(self, q_panda: np.ndarray) -> np.ndarray:
        """``right_hand``'s quaternion (w, x, y, z) in the Panda base frame at arm joints ``q_panda`` (7,)."""
        data = mujoco.MjData(self.model)
        data.qpos[self.qpos_adr] = q_panda
        mujoco.mj_kinematics(self.model, data)
        return data.body("robot0_right_hand").xquat.copy()


@functools.cache
def panda_frames() -> PandaFrames:
    """robosuite's Panda with its gripper (LIBERO's), its kinematic tree compiled alone, against the registry Panda."""
    from robosuite.models.grippers import PandaGripper
    from robosuite.models.robots import Panda

    from ..embodiments import SOURCE_EMBODIMENT, load_embodiment

    robot = Panda()
    robot.add_gripper(PandaGripper())
    # frames only (no mesh read): the full model held 45 MB of meshes for the process's lifetime
    model = kinematic_spec(mujoco.MjSpec.from_string(robot.get_xml()), set(robot.joints)).compile()
    data = mujoco.MjData(model)
    adr = np.array([model.joint(name).qposadr[0] for name in robot.joints])
    data.qpos[adr] = robot.init_qpos
    mujoco.mj_kinematics(model, data)
    _, R_tcp = load_embodiment(SOURCE_EMBODIMENT).tcp_pose(torch.as_tensor(robot.init_qpos, dtype=torch.float64))
    R_base = data.body("robot0_base").xmat.reshape(3, 3)
    R_base_tcp = R_tcp.numpy()
    site = R_base.T @ data.site("gripper0_grip_site").xmat.reshape(3, 3)
    hand = R_base.T @ data.body("robot0_right_hand").xmat.reshape(3, 3)
    return PandaFrames(R_base_tcp.T @ site, R_base_tcp.T @ hand, model, adr)


FRICTION_BAND = 1e-3  # rad of joint error over which the friction compensation turns on (tanh)


def compensate_joint_dynamics(controller) -> None:
    """Make a robosuite ``JointPositionController`` cancel the arm's own joint damping, springs
    (``qfrc_passive``) and dry friction (``frictionloss``, towards the goal) besides gravity and
    Coriolis (``qfrc_bias``, robosuite's own compensation), so that its mass-scaled PD law alone sets
    the closed-loop response, as OSC's does on LIBERO's Panda (whose joint damping and friction are
    small next to its inertia). Applied to the controller a reset has just built."""
    from robosuite.controllers.joint_pos import JointPositionController

    if type(controller) is not JointPositionController:
        raise TypeError(f"expected robosuite's JointPositionController, got {type(controller).__name__}")
    controller.__class__ = _compensated_class()


@functools.cache
def _compensated_class():
    from robosuite.controllers.joint_pos import JointPositionController

    class CompensatedJointPositionController(JointPositionController):
        @property
        def torque_compensation(self):
            data, model, dofs = self.sim.data, self.sim.model, self.qvel_index
            friction = model.dof_frictionloss[dofs] * np.tanh((self.goal_qpos - self.joint_pos) / FRICTION_BAND)
            return data.qfrc_bias[dofs] - data.qfrc_passive[dofs] + friction

    return CompensatedJointPositionController

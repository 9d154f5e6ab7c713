"""LIBERO scene state for any arm: a paired trial's init state and its fixture layout.

LIBERO's init states are recorded with the Panda: (time, qpos, qvel) of the Panda's scene, whose
robot block (7 arm + 2 finger coordinates, contiguous) another arm's scene replaces with its own.
Fixtures (cabinets, stoves) are not state but body poses that LIBERO samples on every reset from
NumPy's global generator, seeded by ``env.seed`` (LeRobot's env: the reset seed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PANDA_ARM_DOF, PANDA_BLOCK = 7, 9  # arm joints, arm + finger coordinates of LIBERO's Panda


@dataclass(frozen=True)
class RobotBlock:
    """Where a scene's robot (arm and gripper joints) sits in its qpos and qvel."""

    q0: int
    nq: int
    v0: int
    nv: int

    @staticmethod
    def of(model, robot) -> RobotBlock:
        """The block of robosuite ``robot`` (``env.robots[0]``) in ``model`` (raw ``mujoco.MjModel``)."""
        joints = [model.joint(j).id for j in [*robot.robot_joints, *robot.gripper_joints]]
        qadr = sorted(int(model.jnt_qposadr[j]) for j in joints)
        vadr = sorted(int(model.jnt_dofadr[j]) for j in joints)
        if qadr != list(range(qadr[0], qadr[0] + len(qadr))) or vadr != list(range(vadr[0], vadr[0] + len(vadr))):
            raise RuntimeError("the robot's joints are not one contiguous block of the scene's state")
        return RobotBlock(qadr[0], len(qadr), vadr[0], len(vadr))


def _split_panda_state(init_state: np.ndarray, model, block: RobotBlock) -> tuple[np.ndarray, np.ndarray]:
    panda_nq, panda_nv = model.nq - block.nq + PANDA_BLOCK, model.nv - block.nv + PANDA_BLOCK
    if init_state.shape[0] != 1 + panda_nq + panda_nv:
        raise RuntimeError(f"init state has {init_state.shape[0]} values, expected {1 + panda_nq + panda_nv} for this scene")
    return init_state[1 : 1 + panda_nq], init_state[1 + panda_nq :]


def panda_arm_joints(init_state: np.ndarray, model, block: RobotBlock) -> np.ndarray:
    """The Panda's 7 arm joint positions (rad) recorded in a LIBERO init state."""
    qpos, _ = _split_panda_state(init_state, model, block)
    return qpos[block.q0 : block.q0 + PANDA_ARM_DOF].copy()


def state_with_robot(init_state: np.ndarray, model, block: RobotBlock, robot_qpos: np.ndarray) -> np.ndarray:
    """A full sim state (time, qpos, qvel) of this scene: every non-robot joint from the Panda-recorded
    ``init_state``, the robot block at ``robot_qpos`` (block.nq,) and at rest."""
    p_qpos, p_qvel = _split_panda_state(init_state, model, block)
    q0, v0 = block.q0, block.v0
    qpos = np.concatenate([p_qpos[:q0], robot_qpos, p_qpos[q0 + PANDA_BLOCK :]])
    qvel = np.concatenate([p_qvel[:v0], np.zeros(block.nv), p_qvel[v0 + PANDA_BLOCK :]])
    return np.concatenate([[init_state[0]], qpos, qvel])


def place_fixtures(problem_env, seed: int) -> None:
    """Fixture poses of LIBERO's Panda scene reset with ``env.seed(seed)``, in any arm's scene.

    LIBERO's reset draws, in order: the robot's initialisation noise (one normal per Panda arm joint),
    the articulated objects' samplers, then the placements of objects and fixtures. The same draws
    are replayed here, so the layout does not depend on how many joints this scene's arm has."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        np.random.randn(PANDA_ARM_DOF)
        for sampler in problem_env.object_property_initializers:
            sampler.sample()
        placements = problem_env.placement_initializer.sample()
        placements = problem_env.conditional_placement_initializer.sample(problem_env.sim, placements)
        placements = problem_env.conditional_placement_on_objects_initializer.sample(placements)
    finally:
        np.random.set_state(state)
    for pos, quat, obj in placements.values():
        if obj.name in problem_env.fixtures_dict:
            body = problem_env.sim.model.body_name2id(obj.root_body)
            problem_env.sim.model.body_pos[body], problem_env.sim.model.body_quat[body] = pos, quat

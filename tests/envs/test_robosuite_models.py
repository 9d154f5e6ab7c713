"""The robosuite models of LIBERO-Cross10 are cut from the registry model: same kinematics, the
same gripper bodies in the same place, one motor per joint."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest
import torch

from lerobot_skelwam._assets import robot_configs_dir
from lerobot_skelwam.embodiments import RigidEmbodiment, load_embodiment, target_embodiment_names
from lerobot_skelwam.embodiments.config import load_gripper_params
from lerobot_skelwam.embodiments.model import SITE_TCP
from lerobot_skelwam.envs.libero_robots import initial_configuration, panda_initial_tcp, register_libero_robot
from lerobot_skelwam.envs.robosuite_models import mount_transform, robosuite_parts


def _robosuite_model(name: str):
    from robosuite.models.grippers import GRIPPER_MAPPING
    from robosuite.models.robots.robot_model import REGISTERED_ROBOTS

    key = register_libero_robot(name)
    robot = REGISTERED_ROBOTS[f"Mounted{key}"]()
    gripper = GRIPPER_MAPPING[robot.default_gripper]()
    robot.add_gripper(gripper)
    return robot, gripper, robot.get_model(mode="mujoco")


@pytest.mark.parametrize("name", target_embodiment_names())
def test_grip_site_is_the_registry_tcp(name):
    e = load_embodiment(name)
    robot, gripper, model = _robosuite_model(name)
    data = mujoco.MjData(model)
    own = e.mujoco_model()  # the registry's own model: where its gripper bodies sit relative to the TCP
    own_data = mujoco.MjData(own)
    jaw = [n[len("gripper0_"):] for n in (model.body(b).name for b in range(model.nbody))
           if n.startswith("gripper0_") and mujoco.mj_name2id(own, mujoco.mjtObj.mjOBJ_BODY, n[len("gripper0_"):]) >= 0]
    assert len(jaw) >= 3, jaw  # the flange carrier and at least two finger bodies
    parts = robosuite_parts(e)
    assert model.nu == len(parts.sim_joints) + len(gripper.actuators)
    meshes = lambda m: set(m.geom_dataid[m.geom_type == mujoco.mjtGeom.mjGEOM_MESH])  # noqa: E731
    assert meshes(model) == set(range(model.nmesh)), "a mesh no geom uses is compiled into every scene"
    assert model.nmesh == len(meshes(own)), "the robot and the gripper together carry each of the arm's meshes once"
    assert [model.actuator(f"robot0_torq_{j}").trnid[0] for j in parts.sim_joints] == [model.joint(f"robot0_{j}").id for j in parts.sim_joints]
    for x in e.random_configurations(5, torch.Generator().manual_seed(1)):
        for j, v in zip(e.kinematic_joint_names, e.kinematic_joint_positions(x).numpy()):
            data.qpos[model.jnt_qposadr[model.joint(f"robot0_{j}").id]] = v
        mujoco.mj_kinematics(model, data)
        p, R = e.tcp_pose(x)
        base = data.body("robot0_skelwam_base")
        R_wb = base.xmat.reshape(3, 3)
        p_sim = R_wb.T @ (data.site(gripper.important_sites["grip_site"]).xpos - base.xpos)
        R_sim = R_wb.T @ data.site(gripper.important_sites["grip_site"]).xmat.reshape(3, 3)
        assert np.abs(p_sim - p.numpy()).max() < 1e-6
        assert np.abs(R_sim - R.numpy()).max() < 1e-6
        for j, v in zip(e.kinematic_joint_names, e.kinematic_joint_positions(x).numpy()):
            own_data.qpos[own.jnt_qposadr[own.joint(j).id]] = v
        mujoco.mj_kinematics(own, own_data)
        grip, tcp = data.site(gripper.important_sites["grip_site"]), own_data.site(SITE_TCP)
        for body in jaw:  # body positions in the TCP frame, open jaw in both (qpos0)
            in_scene = grip.xmat.reshape(3, 3).T @ (data.body(f"gripper0_{body}").xpos - grip.xpos)
            in_own = tcp.xmat.reshape(3, 3).T @ (own_data.body(body).xpos - tcp.xpos)
            assert np.abs(in_scene - in_own).max() < 1e-6, (body, in_scene, in_own)


@pytest.mark.parametrize("name", target_embodiment_names())
def test_initial_configuration_reaches_the_panda_start(name):
    e = load_embodiment(name)
    x = initial_configuration(name)
    assert bool(e.within_limits(x))
    goal = mount_transform(e).inverse() * panda_initial_tcp()
    p, _ = e.tcp_pose(x)
    # the continuum arm's installation trades 2.2 mm at the start for reaching the table (feagine_a03.yaml)
    tolerance = 5e-3 if name == "feagine_a03" else 1e-3
    assert float((p - torch.from_numpy(goal.pos)).norm()) < tolerance


@pytest.mark.parametrize("name, gap, own_force", [("arx_l5", 2e-3, 0.1), ("viperx_300s", 6e-3, 2.0)])
def test_a_jaw_blocked_near_closed_still_squeezes(name, gap, own_force):
    """robosuite maps the closing action to the closing end of the gripper actuator's range, which
    ``close_overshoot`` puts past the closed limit, so a jaw a bowl's rim blocks ``gap`` metres from
    closed squeezes with at least 2 N. With their models' own target (the closed limit) the ARX L5's
    servo gave 0.08 N there and the ViperX's 1.8 N, and the bowl slid out as it rose (ARX
    `cross_spatial_0` 0/10, the padded ViperX 1/10)."""
    e = load_embodiment(name)
    gripper = mujoco.MjModel.from_xml_string(robosuite_parts(e).gripper_xml)
    data = mujoco.MjData(gripper)
    (act,) = range(gripper.nu)
    joint = gripper.actuator_trnid[act, 0]
    closed = gripper.jnt_range[joint, 0]  # the range's upper end opens (open_ctrl: upper)
    assert e.config.gripper.open_ctrl == "upper"
    assert gripper.actuator_ctrlrange[act, 0] == pytest.approx(closed - e.config.gripper.close_overshoot, abs=1e-9)
    data.qpos[gripper.jnt_qposadr[joint]] = closed + gap
    forces = []
    for target in (gripper.actuator_ctrlrange[act, 0], closed):
        data.ctrl[act] = target
        mujoco.mj_forward(gripper, data)
        forces.append(abs(float(data.actuator_force[act])))
    assert forces[0] >= 2.0 and forces[1] < own_force, forces


def _pad_gap(parts, qpos: dict[str, float] | None = None) -> float:
    """Least distance (m) between the two fingers' collision boxes, the jaw open or at ``qpos``."""
    model = mujoco.MjModel.from_xml_string(parts.gripper_xml)
    data = mujoco.MjData(model)
    data.qpos[:] = parts.gripper_init_qpos
    for joint, value in (qpos or {}).items():
        data.qpos[model.joint(joint).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    tcp = data.body("eef")
    side = {g: float((data.geom_xpos[g] - tcp.xpos) @ tcp.xmat.reshape(3, 3)[:, 1]) for g in range(model.ngeom)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and (model.geom_contype[g] or model.geom_conaffinity[g])}
    fromto = np.zeros(6)
    return min(mujoco.mj_geomDistance(model, data, a, b, 0.5, fromto)
               for a in side if side[a] > 1e-3 for b in side if side[b] < -1e-3)


@pytest.mark.parametrize("name", [n for n in target_embodiment_names() if load_embodiment(n).config.gripper.pad_thickness])
def test_grip_pads_narrow_the_jaw_by_twice_their_thickness(name):
    """``pad_thickness`` grows each finger's pads towards the jaw's centre plane. The ViperX's bare
    fingers stop 15 mm apart at their closed limit, so a bowl's rim passed between them; padded, 1 mm."""
    e = load_embodiment(name)
    bare = RigidEmbodiment(replace(e.config, gripper=replace(e.config.gripper, pad_thickness=0.0)), load_gripper_params(robot_configs_dir()))
    padded, unpadded = robosuite_parts(e), robosuite_parts(bare)
    assert np.allclose(padded.gripper_init_qpos, unpadded.gripper_init_qpos, atol=1e-6)  # the jaw opens as far
    t = e.config.gripper.pad_thickness
    assert _pad_gap(unpadded) - _pad_gap(padded) == pytest.approx(2 * t, abs=1e-4)
    if name == "viperx_300s":
        closed = {"left_finger": 0.021, "right_finger": -0.021}
        assert _pad_gap(unpadded, closed) == pytest.approx(0.015, abs=5e-4)
        assert _pad_gap(padded, closed) == pytest.approx(0.001, abs=5e-4)


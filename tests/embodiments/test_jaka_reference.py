"""The generated JAKA mini2 model against JAKA's reference URDF (used only here, never shipped)."""

import xml.etree.ElementTree as ET

import pytorch_kinematics as pk
import torch

from lerobot_skelwam.embodiments import load_embodiment


def _urdf(reference_assets):
    path = reference_assets / "jaka_minicobo" / "urdf" / "jaka_minicobo.urdf"
    assert path.is_file(), f"reference URDF missing at {path}"
    return path.read_text()


def test_flange_position_matches_reference_urdf(reference_assets, generator):
    jaka = load_embodiment("jaka_mini2")
    chain = pk.build_serial_chain_from_urdf(_urdf(reference_assets).encode(), "Link_6").to(dtype=torch.float64)
    assert chain.get_joint_parameter_names() == list(jaka.joint_names)
    x = jaka.random_configurations(200, generator)
    p_urdf = chain.forward_kinematics(x).get_matrix()[:, :3, 3]
    ours = jaka.pk_chain(torch.float64).forward_kinematics(x, frame_indices=jaka.pk_chain(torch.float64).get_frame_indices("skelwam_flange"))
    p_ours = ours["skelwam_flange"].get_matrix()[:, :3, 3]
    assert (p_ours - p_urdf).abs().max() < 1e-5


def test_limits_equal_reference_urdf(reference_assets):
    jaka = load_embodiment("jaka_mini2")
    root = ET.fromstring(_urdf(reference_assets))
    limits, velocities = {}, {}
    for joint in root.iter("joint"):
        lim = joint.find("limit")
        if joint.get("type") == "revolute" and lim is not None:
            limits[joint.get("name")] = [float(lim.get("lower")), float(lim.get("upper"))]
            velocities[joint.get("name")] = float(lim.get("velocity"))
    assert list(limits) == list(jaka.joint_names)
    assert jaka.position_limits.tolist() == [limits[j] for j in jaka.joint_names]
    assert jaka.velocity_limits.tolist() == [velocities[j] for j in jaka.joint_names]
    model = jaka.mujoco_model()
    assert [list(model.jnt_range[model.joint(j).id]) for j in jaka.joint_names] == [limits[j] for j in jaka.joint_names]

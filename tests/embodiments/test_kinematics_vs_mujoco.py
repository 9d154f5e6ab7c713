"""The project's FK (pytorch-kinematics / closed-form PCC) against MuJoCo's own kinematics of the same model."""

import mujoco
import numpy as np
import torch

from lerobot_skelwam.embodiments.model import SITE_TCP, sample_site
from lerobot_skelwam.skeleton import rotation_angle_between

N_CONFIGS = 100


def _arc_length_samples(anchors: np.ndarray, n: int = 6) -> np.ndarray:
    """Independent arc-length sampling of a polyline (numpy interpolation)."""
    seg = np.linalg.norm(np.diff(anchors, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 1e-9])
    s, anchors = s[keep], anchors[keep]
    u = np.linspace(0, s[-1], n)
    return np.stack([np.interp(u, s, anchors[:, k]) for k in range(3)], axis=1)


def _mujoco_skeleton(e, model, data, x):
    e.set_mujoco_configuration(model, data, x)
    mujoco.mj_kinematics(model, data)
    p_tcp = data.site(SITE_TCP).xpos.copy()
    R_tcp = data.site(SITE_TCP).xmat.reshape(3, 3).copy()
    if e.group == "continuum":
        points = np.stack([data.site(sample_site(i)).xpos for i in range(6)])
    else:
        anchors = [data.body(e.base_body).xpos] + [data.xanchor[model.joint(j).id] for j in e.joint_names] + [p_tcp]
        points = _arc_length_samples(np.array(anchors))
    return points, p_tcp, R_tcp


def test_tcp_and_centerline_samples_equal_mujoco(embodiment, generator):
    e = embodiment
    model = e.mujoco_model()
    data = mujoco.MjData(model)
    x = e.random_configurations(N_CONFIGS, generator)
    pose = e.forward(x)
    ref = [_mujoco_skeleton(e, model, data, xi) for xi in x]
    points_ref = torch.from_numpy(np.stack([r[0] for r in ref]))
    p_ref = torch.from_numpy(np.stack([r[1] for r in ref]))
    R_ref = torch.from_numpy(np.stack([r[2] for r in ref]))
    assert (pose.p_base_tcp - p_ref).abs().max() < 1e-5
    assert rotation_angle_between(pose.R_base_tcp, R_ref).max() < 1e-4
    assert (pose.points - points_ref).abs().max() < 1e-5
    assert (pose.points[:, 5] - pose.p_base_tcp).abs().max() < 1e-12


def test_base_body_is_the_root_of_the_model(embodiment):
    model = embodiment.mujoco_model()
    assert model.body(embodiment.base_body).parentid == 0


def test_rigid_centerline_curve_has_constant_length(rigid_embodiment, generator):
    e = rigid_embodiment
    model = e.mujoco_model()
    data = mujoco.MjData(model)
    x = e.random_configurations(20, generator)
    for xi in x:
        e.set_mujoco_configuration(model, data, xi)
        mujoco.mj_kinematics(model, data)
        anchors = np.array(
            [data.body(e.base_body).xpos] + [data.xanchor[model.joint(j).id] for j in e.joint_names] + [data.site(SITE_TCP).xpos]
        )
        assert abs(np.linalg.norm(np.diff(anchors, axis=0), axis=1).sum() - e.arc_length) < 1e-6
    # L_r, the sum of the five chords between samples, never exceeds the curve's length
    L = e.centerline_length(x)
    assert (L <= e.arc_length + 1e-9).all() and (L > 0.5 * e.arc_length).all()


def test_fk_is_differentiable(embodiment, generator):
    e = embodiment
    x = e.random_configurations(8, generator).requires_grad_(True)
    z = e.canonical_state(x, 1.0)
    (grad,) = torch.autograd.grad(z[:, :24].sum(), x)
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0


def test_float32_and_float64_agree(embodiment, generator):
    e = embodiment
    x = e.random_configurations(16, generator)
    p64, _ = e.tcp_pose(x)
    p32, _ = e.tcp_pose(x.float())
    assert p32.dtype == torch.float32
    assert (p64 - p32.double()).abs().max() < 1e-5

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from lerobot_skelwam.skeleton import pcc_arc_transform


def _discretised_arc(bend, length, steps=20000):
    """March along the arc in tiny steps: position by the midpoint rule, rotation by small rotations."""
    w = np.array([-bend[1], bend[0], 0.0])  # total rotation vector of the section
    step_rot = Rotation.from_rotvec(w / steps)
    half_rot = Rotation.from_rotvec(w / (2 * steps))
    R, p, ds = Rotation.identity(), np.zeros(3), length / steps
    for _ in range(steps):
        p = p + (R * half_rot).apply([0, 0, ds])
        R = R * step_rot
    return R.as_matrix(), p


def test_zero_curvature_is_a_straight_line_of_the_section_length():
    R, p = pcc_arc_transform(torch.zeros(2, dtype=torch.float64), 0.137)
    assert torch.allclose(p, torch.tensor([0, 0, 0.137], dtype=torch.float64), atol=1e-15)
    assert torch.allclose(R, torch.eye(3, dtype=torch.float64), atol=1e-15)
    for f in (0.25, 0.5, 0.75):
        _, p_f = pcc_arc_transform(torch.zeros(2, dtype=torch.float64), 0.137 * f)
        assert torch.allclose(p_f, torch.tensor([0, 0, 0.137 * f], dtype=torch.float64), atol=1e-15)


@pytest.mark.parametrize("bend", [(0.3, 0.0), (0.0, -0.7), (0.55, 0.55), (1e-5, -2e-5), (2.5, 1.0)])
def test_closed_form_matches_a_finely_discretised_arc(bend):
    length = 0.14
    R_ref, p_ref = _discretised_arc(bend, length)
    R, p = pcc_arc_transform(torch.tensor(bend, dtype=torch.float64), length)
    assert np.abs(p.numpy() - p_ref).max() < 1e-4
    assert np.abs(R.numpy() - R_ref).max() < 1e-6


@pytest.mark.parametrize("bend", [(0.0, 0.0), (0.4, -0.2), (0.8, 0.8), (3.0, 0.0)])
def test_arc_length_is_preserved_under_any_curvature(bend):
    length, n = 0.12, 4000
    bend_t = torch.tensor(bend, dtype=torch.float64)
    fractions = torch.linspace(0, 1, n + 1, dtype=torch.float64)
    _, points = pcc_arc_transform(bend_t * fractions[:, None], length * fractions)
    polyline_length = (points[1:] - points[:-1]).norm(dim=-1).sum()
    assert abs(float(polyline_length) - length) < 1e-4


def test_two_angle_form_equals_rz_ry_rz_and_is_smooth_through_zero():
    theta, phi = 0.6, 1.1
    bend = torch.tensor([theta * math.cos(phi), theta * math.sin(phi)], dtype=torch.float64)
    R, p = pcc_arc_transform(bend, 0.1)
    R_ref = Rotation.from_euler("ZYZ", [phi, theta, -phi]).as_matrix()
    k = theta / 0.1
    p_ref = [math.cos(phi) * (1 - math.cos(theta)) / k, math.sin(phi) * (1 - math.cos(theta)) / k, math.sin(theta) / k]
    assert np.abs(R.numpy() - R_ref).max() < 1e-12
    assert np.abs(p.numpy() - p_ref).max() < 1e-12
    # gradient exists and is finite at exactly zero bend
    b0 = torch.zeros(2, dtype=torch.float64, requires_grad=True)
    _, p0 = pcc_arc_transform(b0, 0.1)
    (g,) = torch.autograd.grad(p0[0], b0)
    assert torch.isfinite(g).all() and abs(float(g[0]) - 0.05) < 1e-12  # d p_x / d theta_x = l / 2

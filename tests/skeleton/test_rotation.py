import torch
from scipy.spatial.transform import Rotation

from lerobot_skelwam.skeleton import matrix_to_rot6d, rot6d_to_matrix, rotation_angle_between


def test_rot6d_round_trip_is_exact_to_1e6():
    R = torch.from_numpy(Rotation.random(1000, random_state=0).as_matrix())
    R_back = rot6d_to_matrix(matrix_to_rot6d(R))
    assert (R_back - R).abs().max() < 1e-6


def test_rot6d_inverse_orthonormalises_a_perturbed_representation():
    R = torch.from_numpy(Rotation.random(100, random_state=1).as_matrix())
    r6 = matrix_to_rot6d(R) + 0.01 * torch.randn(100, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    M = rot6d_to_matrix(r6)
    eye = torch.eye(3, dtype=torch.float64).expand(100, 3, 3)
    assert (M.transpose(-1, -2) @ M - eye).abs().max() < 1e-12
    assert (torch.linalg.det(M) - 1).abs().max() < 1e-12
    assert rotation_angle_between(M, R).max() < 0.05


def test_rotation_angle_between_matches_scipy():
    a = Rotation.random(50, random_state=2)
    b = Rotation.random(50, random_state=3)
    expected = (a.inv() * b).magnitude()
    got = rotation_angle_between(torch.from_numpy(a.as_matrix()), torch.from_numpy(b.as_matrix()))
    assert torch.allclose(got, torch.from_numpy(expected), atol=1e-9)

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from lerobot_skelwam.skeleton import angle_between, matrix_to_rot6d, rot6d_to_matrix, rotate_towards, rotation_angle_between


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


def test_the_numpy_twins_agree_with_scipy_near_identity_and_at_a_half_turn():
    """``angle_between`` is ``rotation_angle_between`` on one pair; ``rotate_towards`` turns along the
    geodesic by exactly the bound (the rest of the way is left), a half turn included."""
    a, b = Rotation.random(50, random_state=4), Rotation.random(50, random_state=5)
    pairs = [(a[i], b[i]) for i in range(50)] + [(a[0], a[0] * Rotation.from_rotvec([1e-7, 0, 0])),
                                                (a[1], a[1] * Rotation.from_rotvec([0, np.pi, 0]))]
    for ra, rb in pairs:
        Ra, Rb = ra.as_matrix(), rb.as_matrix()
        total = (ra.inv() * rb).magnitude()
        assert abs(angle_between(Ra, Rb) - total) < 1e-9
        step = rotate_towards(Ra, Rb, 0.1)
        if total <= 0.1:
            assert np.array_equal(step, Rb)
        else:
            assert abs(angle_between(Ra, step) - 0.1) < 1e-9 and abs(angle_between(step, Rb) - (total - 0.1)) < 1e-9

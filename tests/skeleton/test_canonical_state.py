import pytest
import torch
from scipy.spatial.transform import Rotation

from lerobot_skelwam.embodiments import load_embodiment
from lerobot_skelwam.skeleton import (
    BODY,
    JAW,
    STATE_DIM,
    TCP_POSITION,
    SkeletonNormalizer,
    TaskFrame,
    centerline_length,
    decode_canonical_state,
    encode_canonical_state,
)


def _random_task_frame(seed=0):
    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = torch.from_numpy(Rotation.random(random_state=seed).as_matrix())
    T[:3, 3] = torch.tensor([0.4, -0.2, 0.9])
    return TaskFrame(T, offset=torch.tensor([0.1, 0.0, 0.2]), scale=torch.tensor([0.5, 0.4, 0.3]))


@pytest.fixture
def arm_points():
    """Centerline samples and TCP rotations of real FK, in a world frame."""
    e = load_embodiment("kuka_iiwa14")
    x = e.random_configurations(64, torch.Generator().manual_seed(3))
    pose = e.forward(x)
    return pose.points, pose.R_base_tcp


def test_layout_is_15_body_3_tcp_6_rotation_1_jaw(arm_points):
    points, R = arm_points
    z = encode_canonical_state(points, R, torch.ones(points.shape[0]), TaskFrame())
    assert z.shape == (64, STATE_DIM)
    assert torch.allclose(z[:, TCP_POSITION], points[:, 5])
    assert torch.all(z[:, JAW] == 1)
    # the five offsets, scaled back by L, reproduce p_i - p_5
    L = centerline_length(points)[:, None, None]
    assert torch.allclose(z[:, BODY].reshape(-1, 5, 3) * L, points[:, :5] - points[:, 5:6], atol=1e-12)


@pytest.mark.parametrize("scale", [0.3, 1.0, 2.7])
def test_body_offsets_unchanged_by_uniform_scaling_and_translation(arm_points, scale):
    points, R = arm_points
    frame = _random_task_frame()
    z = encode_canonical_state(points, R, 1.0, frame)
    shift = torch.tensor([1.5, -0.3, 0.8], dtype=torch.float64)
    z_moved = encode_canonical_state(scale * points + shift, R, 1.0, frame)
    assert (z_moved[:, BODY] - z[:, BODY]).abs().max() < 1e-12
    assert (z_moved[:, TCP_POSITION] - z[:, TCP_POSITION]).abs().max() > 1e-3  # position is not invariant


def test_encode_then_decode_at_the_same_scale_recovers_points_and_tcp_pose(arm_points):
    points, R = arm_points
    frame = _random_task_frame(seed=5)
    jaw = torch.where(torch.arange(64) % 2 == 0, 1.0, -1.0).double()
    z = encode_canonical_state(points, R, jaw, frame)
    target = decode_canonical_state(z, centerline_length(points), frame)
    assert (target.points_world - points).abs().max() < 1e-12
    assert (target.p_world_tcp - points[:, 5]).abs().max() < 1e-12
    assert (target.R_world_tcp - R).abs().max() < 1e-9
    assert torch.equal(target.jaw, jaw)


def test_decode_at_another_scale_scales_the_body_about_the_tcp(arm_points):
    points, R = arm_points
    z = encode_canonical_state(points, R, 1.0, TaskFrame())
    L = centerline_length(points)
    target = decode_canonical_state(z, 0.5 * L, TaskFrame())
    expected = points[:, 5:6] + 0.5 * (points - points[:, 5:6])
    assert (target.points_world - expected).abs().max() < 1e-12


def test_task_frame_normalisation_round_trip_and_values():
    frame = _random_task_frame(seed=7)
    p = torch.randn(20, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    nu = frame.normalize_position(p)
    assert (frame.denormalize_position(nu) - p).abs().max() < 1e-12
    # the task-frame origin plus offset maps to zero
    origin = frame.denormalize_position(torch.zeros(3, dtype=torch.float64))
    assert torch.allclose(frame.normalize_position(origin), torch.zeros(3, dtype=torch.float64), atol=1e-12)
    assert TaskFrame.from_dict(frame.to_dict()).to_dict() == frame.to_dict()


def test_bad_inputs_give_clear_errors(arm_points):
    points, R = arm_points
    with pytest.raises(ValueError, match=r"\(\.\.\., 6, 3\)"):
        encode_canonical_state(points[:, :5], R, 1.0, TaskFrame())
    with pytest.raises(ValueError, match="25 coordinates"):
        decode_canonical_state(torch.zeros(24), 1.0, TaskFrame())
    T = torch.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(ValueError, match="not orthonormal"):
        TaskFrame(T)
    with pytest.raises(ValueError, match="positive"):
        TaskFrame(scale=torch.tensor([1.0, 0.0, 1.0]))


def test_normalizer_fits_saves_and_loads_as_safetensors(arm_points, tmp_path):
    points, R = arm_points
    jaw = torch.where(torch.arange(64) % 3 == 0, 1.0, -1.0).double()
    z = encode_canonical_state(points, R, jaw, TaskFrame())
    norm = SkeletonNormalizer.fit(z)
    zn = norm.normalize(z.float())
    geometric = zn[:, :24]
    assert geometric.mean(0).abs().max() < 1e-4
    varying = z[:, :24].std(0) > 1e-3
    assert ((geometric.std(0)[varying] - 1).abs() < 1e-3).all()
    assert torch.equal(zn[:, JAW], z[:, JAW].float())  # jaw passes through
    path = tmp_path / "sub" / "skeleton_normalization.safetensors"
    norm.save(path)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left behind
    loaded = SkeletonNormalizer.load(path)
    assert torch.equal(loaded.mean, norm.mean) and torch.equal(loaded.std, norm.std) and loaded.num_states == 64
    assert (loaded.unnormalize(zn) - z.float()).abs().max() < 1e-5
    with pytest.raises(FileNotFoundError):
        SkeletonNormalizer.load(tmp_path / "missing.safetensors")

import math

import pytest
import torch

from lerobot_skelwam.decoders import DecoderInputError, DecodeStatus, make_decoder
from lerobot_skelwam.embodiments import load_embodiment


@pytest.fixture(params=["ur5e", "feagine_a03"])
def setup(request):
    e = load_embodiment(request.param)
    return e, make_decoder(e), e.canonical_state(e.home, 1.0)


def test_malformed_states_raise_clear_errors(setup):
    e, decoder, z = setup
    with pytest.raises(DecoderInputError, match=r"shape \(25,\)"):
        decoder.decode_state(z[:24], e.home)
    bad = z.clone()
    bad[3] = float("nan")
    with pytest.raises(DecoderInputError, match="NaN"):
        decoder.decode_state(bad, e.home)
    degenerate = z.clone()
    degenerate[21:24] = degenerate[18:21]
    with pytest.raises(DecoderInputError, match="degenerate"):
        decoder.decode_state(degenerate, e.home)
    with pytest.raises(DecoderInputError, match="orthonormal"):
        decoder.decode_pose(torch.zeros(3), 2 * torch.eye(3), e.home)
    with pytest.raises(DecoderInputError, match="NaN"):
        decoder.decode_pose(torch.tensor([0.1, float("nan"), 0.2]), torch.eye(3), e.home)
    chunk = z.repeat(5, 1)
    chunk[2, 0] = float("inf")
    with pytest.raises(DecoderInputError):  # the whole chunk is validated before anything moves
        decoder.decode_chunk(chunk, e.home)


def test_unreachable_pose_returns_closest_feasible_pose(setup):
    e, decoder, _ = setup
    p_home, R_home = e.tcp_pose(e.home)
    far = p_home + torch.tensor([3.0, 0.0, 0.0], dtype=torch.float64)
    result = decoder.decode_pose(far, R_home, e.home)
    assert result.status in (DecodeStatus.UNREACHABLE, DecodeStatus.CLIPPED)
    assert torch.isfinite(result.x).all() and e.within_limits(result.x)
    # closest feasible: the TCP moved towards the goal
    p_end, _ = e.tcp_pose(result.x)
    assert (far - p_end).norm() < (far - p_home).norm() - 0.01
    assert math.isfinite(result.tcp_position_error) and result.tcp_position_error > 0.5


def test_unreachable_state_inside_a_chunk_does_not_stop_it(setup):
    e, decoder, z = setup
    far = e.canonical_state(e.home, 1.0).clone()
    far[15] += 3.0  # TCP three metres away (identity task frame)
    chunk = torch.stack([z, z, far, z, z])
    results = decoder.decode_chunk(chunk, e.home)
    assert [r.reached for r in results] == [True, True, False, True, True]
    assert all(torch.isfinite(r.x).all() and e.within_limits(r.x) for r in results)


def test_velocity_bound_clips_large_steps():
    from lerobot_skelwam.decoders import DecoderConfig

    e = load_embodiment("kuka_iiwa14")
    decoder = make_decoder(e, config=DecoderConfig(control_dt=0.01))
    x_goal = e.home + 0.3
    result = decoder.decode_state(e.canonical_state(x_goal, 1.0), e.home)
    assert result.status is DecodeStatus.CLIPPED
    assert ((result.x - e.home).abs() <= e.velocity_limits * 0.01 + 1e-12).all()

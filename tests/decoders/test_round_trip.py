"""decode(encode(x)) from a warm start near x, on every embodiment."""

import math

import torch

from lerobot_skelwam.decoders import make_decoder
from lerobot_skelwam.embodiments import load_embodiment

N = 200
WARM_START_NOISE = 0.05  # radians, standard deviation per coordinate


def test_round_trip_reaches_the_tcp_and_respects_limits(embodiment, generator):
    e = embodiment
    decoder = make_decoder(e)
    x = e.random_configurations(N, generator)
    z = e.canonical_state(x, 1.0)
    starts = e.clip_to_limits(x + WARM_START_NOISE * torch.randn(x.shape, generator=generator, dtype=torch.float64))
    results = [decoder.decode_state(z[i], starts[i]) for i in range(N)]
    xs = torch.stack([r.x for r in results])
    assert torch.isfinite(xs).all()
    assert e.within_limits(xs).all()
    # independent check of the reached ones with the embodiment's own FK
    p, R = e.tcp_pose(xs)
    p_ref, R_ref = e.tcp_pose(x)
    pos_err = (p - p_ref).norm(dim=-1)
    cos = ((R_ref.transpose(-1, -2) @ R).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    flipped = ((R_ref @ torch.diag(torch.tensor([-1.0, -1.0, 1.0], dtype=torch.float64))).transpose(-1, -2) @ R).diagonal(dim1=-2, dim2=-1).sum(-1)
    ang_err = torch.minimum(torch.acos(cos.clamp(-1, 1)), torch.acos(((flipped - 1) / 2).clamp(-1, 1)))
    ok = (pos_err <= 1e-3) & (ang_err <= math.radians(0.5))
    assert ok.float().mean() >= 0.95, f"{e.name}: reached {ok.float().mean():.3f}"
    assert torch.equal(ok, torch.tensor([r.reached for r in results])), "status disagrees with independent FK"


def test_pcc_decodes_check_their_result_for_a_half_turn():
    """Far PCC decodes aimed at a jaw turned by pi about its approach axis: the solver alone sometimes
    stops with the TCP turned by a half turn (a stationary point of its orientation residual); the
    decoder's checks on the result (escape, the other grasp) end there less often and reach more."""
    e = load_embodiment("feagine_a03")
    decoder = make_decoder(e, "eef")
    flip = torch.diag(torch.tensor([-1.0, -1.0, 1.0], dtype=torch.float64))
    xs = e.random_configurations(80, torch.Generator().manual_seed(3))
    counts = {"solver": [0, 0], "decoder": [0, 0]}  # half-turn endings, reached
    for x_goal, x0 in zip(xs[0::2], xs[1::2]):
        p, R = e.tcp_pose(x_goal)
        target = decoder.targets.from_pose(p, R @ flip)
        start_target = decoder._nearest_jaw_flip(target, x0)
        x, _ = decoder._solve(start_target, x0.clone(), x0.clone(), False, decoder._limits.clone())
        position, orientation, _ = decoder._errors(start_target, x)
        result = decoder.decode_target(target, x0, x0, bound_velocity=False)
        for key, (pos, ori) in {"solver": (position, orientation), "decoder": (result.tcp_position_error, result.tcp_orientation_error)}.items():
            counts[key][0] += ori > math.radians(170)
            counts[key][1] += pos <= 1e-3 and ori <= math.radians(0.5)
    assert counts["decoder"][0] < counts["solver"][0] and counts["decoder"][1] > counts["solver"][1], counts

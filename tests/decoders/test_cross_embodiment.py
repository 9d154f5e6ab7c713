"""A smooth Franka Panda trajectory, as canonical states, decoded on every other arm."""

import math

import numpy as np
import pytest
import torch

from lerobot_skelwam.decoders import DecoderConfig, DecodeStatus, make_decoder, summarize
from lerobot_skelwam.embodiments import load_embodiment, target_embodiment_names

CONTROL_DT = 0.05  # seconds between states (LIBERO's 20 Hz)
BRANCH_GAP = 0.5  # radians
R_DOWN = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64))
WAYPOINTS = [(0.36, 0.0, 0.18), (0.42, 0.12, 0.10), (0.30, -0.12, 0.14), (0.36, 0.0, 0.18)]  # Panda base frame, metres


@pytest.fixture(scope="module")
def panda_trajectory():
    """60 canonical states of a Panda joint-space path through four top-down grasp poses."""
    panda = load_embodiment("panda")
    ik = make_decoder(panda, "eef")
    q, knots = panda.home, []
    for w in WAYPOINTS:
        r = ik.decode_pose(torch.tensor(w, dtype=torch.float64), R_DOWN, q)
        assert r.reached
        q = r.x
        knots.append(q)
    s = (1 - torch.cos(torch.linspace(0, math.pi, 21, dtype=torch.float64)[:-1])) / 2
    path = torch.cat([a + s[:, None] * (b - a) for a, b in zip(knots[:-1], knots[1:])])
    return panda.canonical_state(path, 1.0), panda.tcp_pose(path)[0]


def _placement(name, p_start):
    """Base pose in the Panda's base frame: rigid arms share the Panda's mount; the continuum arm hangs
    overhead pointing down (a standing continuum arm cannot point its tool at the table near its base)."""
    T = torch.eye(4, dtype=torch.float64)
    if name == "feagine_a03":
        T[:3, :3] = R_DOWN
        T[:3, 3] = p_start + torch.tensor([0.0, 0.0, 0.52], dtype=torch.float64)
    return T


@pytest.mark.slow
@pytest.mark.parametrize("name", target_embodiment_names())
def test_panda_trajectory_decodes_on_target(name, panda_trajectory):
    z, p_panda = panda_trajectory
    e = load_embodiment(name)
    T = _placement(name, p_panda[0])
    decoder = make_decoder(e, "full", T_world_base=T, config=DecoderConfig(control_dt=CONTROL_DT))
    first = decoder.initialize(z[0])
    results = decoder.decode_chunk(z, first.x)
    report = summarize(results)
    xs = torch.stack([r.x for r in results])

    # limits always hold, and no branch flips: every step within the velocity bound
    assert e.within_limits(xs).all()
    steps = torch.cat([(xs[:1] - first.x).abs(), (xs[1:] - xs[:-1]).abs()])
    assert (steps <= e.velocity_limits * CONTROL_DT + 1e-9).all()

    # the reached states really are reached (independent FK, world frame)
    p_base, R_base = e.tcp_pose(xs)
    p_world = p_base @ T[:3, :3].T + T[:3, 3]
    reached = torch.tensor([r.reached for r in results])
    assert ((p_world - p_panda).norm(dim=-1)[reached] <= 1e-3).all()

    # the report names exactly the states that were not reached
    not_reached = set(report["unreachable"]) | set(report["clipped"])
    assert not_reached == {i for i, r in enumerate(results) if r.status is not DecodeStatus.REACHED}

    # wherever the TCP is reachable without a branch flip or a faster joint motion than the
    # velocity limits allow, it was reached: for the other states a multi-start search finds no
    # solution near the decoder's answer (one on another branch, more than BRANCH_GAP away in
    # some joint, would need a flip)
    missed = []
    for i in sorted(i for i in not_reached if not results[i].velocity_limited):
        oracle = decoder.initialize(z[i], x_preferred=results[i].x, num_seeds=8)
        if oracle.reached and float((oracle.x - results[i].x).abs().max()) < BRANCH_GAP:
            missed.append(i)
    assert len(missed) <= 3, f"{name}: reachable on the same branch but missed {missed}"
    print(f"{name}: reached {report['reached_fraction']:.2f}, not reached {sorted(not_reached)}, max step {report['max_joint_step']:.3f} rad")


def test_body_objective_lowers_the_centerline_residual(panda_trajectory):
    """On 7-DoF arms the posture term pulls the body towards the Panda's, at the same TCP accuracy."""
    z, _ = panda_trajectory
    for name in ("kinova_gen3", "flexiv_rizon4"):
        e = load_embodiment(name)
        full, eef = make_decoder(e, "full"), make_decoder(e, "eef")
        x0 = full.initialize(z[0]).x
        r_full, r_eef = full.decode_chunk(z, x0), eef.decode_chunk(z, x0)
        assert all(r.reached for r in r_full) and all(r.reached for r in r_eef)
        res_full = np.mean([r.centerline_residual for r in r_full])
        res_eef = np.mean([r.centerline_residual for r in r_eef])
        assert res_full < 0.97 * res_eef, f"{name}: full {res_full:.4f} vs EEF-only {res_eef:.4f}"
        assert max(r.tcp_position_error for r in r_full) <= 1e-3 and max(r.tcp_position_error for r in r_eef) <= 1e-3

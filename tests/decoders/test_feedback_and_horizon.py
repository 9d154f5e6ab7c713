import pytest
import torch

from lerobot_skelwam.decoders import RecedingHorizon, next_policy_state
from lerobot_skelwam.skeleton import BODY, JAW, ROTATION, TCP_POSITION


def _states():
    g = torch.Generator().manual_seed(0)
    return torch.randn(25, generator=g), torch.randn(25, generator=g)


def test_rigid_feedback_keeps_body_intent_and_takes_measured_interaction():
    measured, intent = _states()
    z = next_policy_state(measured, intent, continuum=False)
    assert torch.equal(z[BODY], intent[BODY])
    assert torch.equal(z[TCP_POSITION], measured[TCP_POSITION])
    assert torch.equal(z[ROTATION], measured[ROTATION])
    assert z[JAW] == measured[JAW]


def test_continuum_feedback_also_keeps_orientation_intent():
    measured, intent = _states()
    z = next_policy_state(measured, intent, continuum=True)
    assert torch.equal(z[BODY], intent[BODY]) and torch.equal(z[ROTATION], intent[ROTATION])
    assert torch.equal(z[TCP_POSITION], measured[TCP_POSITION]) and z[JAW] == measured[JAW]


def test_without_intent_the_measured_state_is_used():
    measured, _ = _states()
    assert torch.equal(next_policy_state(measured, None, continuum=True), measured)
    with pytest.raises(ValueError, match="25"):
        next_policy_state(measured[:24], None, continuum=False)


def test_receding_horizon_executes_the_prefix_then_asks_again():
    horizon = RecedingHorizon(execute_steps=10, chunk_size=32)
    assert horizon.needs_chunk()
    chunk = torch.arange(32.0)[:, None].repeat(1, 25)
    horizon.push_chunk(chunk)
    executed = [horizon.pop()[0].item() for _ in range(10)]
    assert executed == list(range(10)) and horizon.needs_chunk()
    assert horizon.last_executed[0] == 9
    with pytest.raises(RuntimeError, match="push a new chunk"):
        horizon.pop()
    with pytest.raises(ValueError, match=r"\(32, 25\)"):
        horizon.push_chunk(chunk[:31])
    with pytest.raises(ValueError):
        RecedingHorizon(execute_steps=40, chunk_size=32)

import pytest
import torch

from lerobot_skelwam.decoders import next_policy_state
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


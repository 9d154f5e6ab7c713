"""Issue 18's first rung as a test: the small SkelWAM recipe trained on one scripted Franka demo, run
closed loop on the Franka from that demo's own sampled scene (``experiments/learning_ladder.py``),
succeeds. Any break between what training reads and what execution gives (features, normalisation,
views, the decoder, the jaw) makes it fail."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_skelwam.pipeline import main

LADDER = Path(__file__).resolve().parents[1] / "experiments" / "learning_ladder.py"
# the small preset (experts, lr 2e-3, schedule) at 2,000 steps, with a 300-step view autoencoder
# (seeds 0, 1 and 2 succeed at steps 162, 154 and 123; the demo has 151 frames; docs/transfer_experiment.md, rung 1)
RECIPE = ["--preset", "skelwam_small_stage_b", "--steps", "2000", "--lr", "2e-3", "--set", "fitted_autoencoder_steps=300"]


@pytest.mark.slow
def test_a_policy_trained_on_one_demo_replays_it_closed_loop(tmp_path):
    main(["--output-dir", str(tmp_path / "mem1"), "--demos", "1", "--stages", "demos,dataset"])
    out = tmp_path / "ladder"
    cmd = [sys.executable, str(LADDER), "--dataset", str(tmp_path / "mem1" / "dataset" / "canonical"), "--output-dir", str(out), *RECIPE]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=1800,
                         env={**os.environ, "HF_HUB_OFFLINE": "1", "SKELWAM_CACHE_DIR": str(tmp_path / "cache")})
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-5000:]
    result = json.loads((out / "result.json").read_text())
    first, last = result["losses"][:100], result["losses"][-100:]
    flow = [sum(step["loss_flow"] for step in part) / len(part) for part in (first, last)]
    assert flow[1] < 0.15 * flow[0], flow
    assert result["chunk_error"] < 0.25, result["chunk_error"]  # normalised units, on the training frames
    assert result["jaw_agreement"] > 0.95, result["jaw_agreement"]  # the jaw-event head: presence and timing of each switch
    rollout = result["rollout"]
    assert rollout["success"], rollout
    assert rollout["steps"] < 1.3 * result["frames"], rollout  # at the demo's pace, not found by drifting
    assert rollout["lowest_tcp_z"] < 0.08, rollout  # it went down to the bowl (z in the task frame, metres)
    assert Path(rollout["videos"][0]).is_file()

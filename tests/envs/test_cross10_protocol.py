"""The protocol command: cells through lerobot-eval, results appended per cell, resumable without
double counting; bad method names, another checkpoint's records and a killed runner."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lerobot_skelwam.envs import cross10_protocol
from lerobot_skelwam.envs.cross10_report import read_results

from .test_libero_cross10_lerobot_eval import TRIVIAL_POLICY

EVAL_ARGS = [*TRIVIAL_POLICY, "--env.action_type=eef", "--env.episode_length=4", "--env.observation_height=64", "--env.observation_width=64"]


@pytest.mark.slow
def test_protocol_runs_cells_resumes_and_reports(tmp_path, monkeypatch):
    out = tmp_path / "cross10"
    results = cross10_protocol.run_protocol("trivial", out, ["ur5e"], "cross_goal_8", 2, EVAL_ARGS)
    records = read_results(results)
    assert sorted((r["robot"], r["task"], r["trial"]) for r in records) == [("ur5e", "cross_goal_8", 0), ("ur5e", "cross_goal_8", 1)]
    assert not (out / "runs" / "trivial" / "ur5e-cross_goal_8" / "videos").exists()  # videos only on request
    # the env's episode log gives each record its slow-down: 4 eef steps, one control period each
    assert [r["slowdown"] for r in records] == [1.0, 1.0]

    def no_eval(*args, **kwargs):
        raise AssertionError("a finished cell was evaluated again")

    monkeypatch.setattr(subprocess, "Popen", no_eval)
    cross10_protocol.run_protocol("trivial", out, ["ur5e"], "cross_goal_8", 2, EVAL_ARGS)  # nothing left to do
    monkeypatch.undo()

    # a run that crashed after writing one record of the cell: the cell runs again, nothing counts twice;
    # with a second arm, two cells at once
    lines = results.read_text().splitlines()
    results.write_text(lines[0] + "\n")
    cross10_protocol.run_protocol("trivial", out, ["ur5e", "kinova_gen3"], "cross_goal_8", 2, EVAL_ARGS, jobs=2)
    assert len(results.read_text().splitlines()) == 5
    assert sorted((r["robot"], r["trial"]) for r in read_results(results)) == [
        ("kinova_gen3", 0), ("kinova_gen3", 1), ("ur5e", 0), ("ur5e", 1)]

    cross10_protocol.main(["report", "--output-dir", str(out)])
    assert (out / "report" / "report.md").is_file() and (out / "report" / "heatmap_trivial.png").is_file()
    assert "## Slow-down per target" in (out / "report" / "report.md").read_text()


def test_bad_method_names_and_another_checkpoints_records_are_refused_before_any_cell(tmp_path):
    out = tmp_path / "cross10"
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    for name in ("../../victim", "a/b", "", ".."):
        with pytest.raises(ValueError, match="method name"):
            cross10_protocol.run_protocol(name, out, ["ur5e"], "cross_goal_8", 1, EVAL_ARGS)
    assert victim.read_text() == "keep me" and not (out / "runs").exists()
    checkpoint = tmp_path / "policy"
    checkpoint.mkdir()
    (checkpoint / "config.json").write_text("{}")
    (checkpoint / "model.safetensors").write_bytes(b"weights")
    identity = cross10_protocol.checkpoint_identity([f"--policy.path={checkpoint}"])
    assert len(identity) == 16
    out.mkdir()
    (out / "results.jsonl").write_text(json.dumps({"method": "m", "robot": "ur5e", "task": "cross_goal_8", "trial": 0,
                                                    "success": True, "checkpoint": "0123456789abcdef"}) + "\n")
    with pytest.raises(ValueError, match=f"another checkpoint \\(0123456789abcdef\\); this run evaluates {identity}"):
        cross10_protocol.run_protocol("m", out, ["ur5e"], "cross_goal_8", 1, [f"--policy.path={checkpoint}"])
    # the device does not change what is evaluated; an execution override does
    assert cross10_protocol.checkpoint_identity([f"--policy.path={checkpoint}", "--policy.device=cuda"]) == identity
    assert cross10_protocol.checkpoint_identity([f"--policy.path={checkpoint}", "--policy.n_action_steps=20"]) != identity
    assert cross10_protocol.checkpoint_identity(["--policy.path=user/policy", "--policy.n_action_steps=20"]).startswith("hub:user/policy:")
    (checkpoint / "model.safetensors").write_bytes(b"other weights")
    assert cross10_protocol.checkpoint_identity([f"--policy.path={checkpoint}"]) != identity


def _evals_of(out: Path) -> list[int]:
    """Pids of the running lerobot-eval processes that write into ``out``."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            cmdline = (proc / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError):
            continue
        if proc.name.isdigit() and any(a.endswith(b"lerobot-eval") for a in cmdline[:2]) and str(out).encode() in b" ".join(cmdline):
            pids.append(int(proc.name))
    return pids


@pytest.mark.slow
def test_a_terminated_runner_takes_its_lerobot_eval_cells_with_it(tmp_path):
    out = tmp_path / "cross10"
    runner = subprocess.Popen([str(Path(sys.executable).with_name("skelwam-cross10")), "run", "--method", "t", "--output-dir",
                               str(out), "--robots", "ur5e", "--tasks", "cross_goal_8", "--trials", "1", "--", *EVAL_ARGS],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    deadline = time.monotonic() + 60
    while not _evals_of(out):
        assert runner.poll() is None and time.monotonic() < deadline, "no lerobot-eval cell started"
        time.sleep(0.1)
    runner.send_signal(signal.SIGTERM)
    assert runner.wait(timeout=30) == 128 + signal.SIGTERM
    deadline = time.monotonic() + 10
    while _evals_of(out):
        assert time.monotonic() < deadline, "the lerobot-eval cell outlived its runner"
        time.sleep(0.1)

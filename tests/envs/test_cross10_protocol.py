"""The protocol command: cells through lerobot-eval, results appended per cell, resumable without double counting."""

import subprocess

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

    monkeypatch.setattr(subprocess, "run", no_eval)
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

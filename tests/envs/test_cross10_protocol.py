"""The protocol command: units through lerobot-eval, results appended per unit, resumable without
double counting; shards, trial ranges and merged folders; bad method names, another checkpoint's
records and a killed runner."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lerobot_skelwam.envs import cross10_protocol
from lerobot_skelwam.envs.cross10_ray import RayOptions
from lerobot_skelwam.envs.cross10_report import read_results
from lerobot_skelwam.envs.cross10_tasks import select_tasks
from lerobot_skelwam.jobs import WORKER_ENV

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
    popen, envs = subprocess.Popen, []
    monkeypatch.setattr(subprocess, "Popen", lambda *args, **kwargs: envs.append(kwargs["env"]) or popen(*args, **kwargs))
    cross10_protocol.run_protocol("trivial", out, ["ur5e", "kinova_gen3"], "cross_goal_8", 2, EVAL_ARGS, jobs=2)
    monkeypatch.undo()
    # each lerobot-eval worker gets one intra-op thread and the worker environment (a user's own values kept)
    assert len(envs) == 2 and all(e["OMP_NUM_THREADS"] == os.environ.get("OMP_NUM_THREADS", "1") for e in envs)
    assert all(e[k] == os.environ.get(k, v) for e in envs for k, v in WORKER_ENV.items())
    assert len(results.read_text().splitlines()) == 5
    assert sorted((r["robot"], r["trial"]) for r in read_results(results)) == [
        ("kinova_gen3", 0), ("kinova_gen3", 1), ("ur5e", 0), ("ur5e", 1)]

    # the same two cells on a real local Ray instance, by one worker that builds its policy once and serves both:
    # the same records, and the same episodes (their actions' digests) in the env's own logs
    import ray

    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20)
    try:
        on_ray = cross10_protocol.run_protocol("trivial", tmp_path / "ray", ["ur5e", "kinova_gen3"], "cross_goal_8", 2, EVAL_ARGS,
                                               ray=RayOptions(workers=1))
        # a unit that fails on its worker (here its run folder cannot be made: a file stands in the
        # way) is tried again on the pool, then named in the error; nothing of it is recorded
        blocked = tmp_path / "blocked"
        (blocked / "runs").mkdir(parents=True)
        (blocked / "runs" / "trivial").write_text("in the way")
        with pytest.raises(RuntimeError, match="ur5e-cross_goal_8 failed 2 times on Ray"):
            cross10_protocol.run_protocol("trivial", blocked, ["ur5e"], "cross_goal_8", 2, EVAL_ARGS, ray=RayOptions(workers=1, retries=1))
        assert not list(blocked.glob("units/trivial/*.jsonl"))
        assert not (blocked / "results.jsonl").is_file() or (blocked / "results.jsonl").read_text() == ""
    finally:
        ray.shutdown()
    assert sorted(map(json.dumps, read_results(on_ray))) == sorted(map(json.dumps, read_results(results)))
    for cell in ("ur5e-cross_goal_8", "kinova_gen3-cross_goal_8"):
        logs = [(folder / "runs" / "trivial" / cell / "episodes.jsonl").read_text() for folder in (out, tmp_path / "ray")]
        assert logs[0] == logs[1] and len(logs[0].splitlines()) == 2
        assert (tmp_path / "ray" / "units" / "trivial" / f"{cell}.jsonl").is_file()

    cross10_protocol.main(["report", "--output-dir", str(out)])
    assert (out / "report" / "report.md").is_file() and (out / "report" / "heatmap_trivial.png").is_file()
    assert "## Slow-down per target" in (out / "report" / "report.md").read_text()

    # shard 1 of 4 of the UR5e cell, in a folder of its own: trial 1 alone, with the scene seed the whole
    # cell gave it (lerobot-eval's base seed 1000 + trial); merged with the first folder it counts once
    shard = tmp_path / "shard1"
    cross10_protocol.main(["run", "--method", "trivial", "--output-dir", str(shard), "--robots", "ur5e", "--tasks",
                           "cross_goal_8", "--trials", "2", "--shard", "1/4", "--", *EVAL_ARGS])
    assert [(r["robot"], r["trial"]) for r in read_results(shard / "results.jsonl")] == [("ur5e", 1)]
    log = shard / "runs" / "trivial" / "ur5e-cross_goal_8-trials1-1" / "episodes.jsonl"
    assert [(e["trial"], e["seed"]) for e in map(json.loads, log.read_text().splitlines())] == [(1, 1001)]
    cross10_protocol.main(["merge", "--output-dir", str(tmp_path / "merged"), str(out), str(shard)])
    assert sorted(map(json.dumps, read_results(tmp_path / "merged" / "results.jsonl"))) == sorted(map(json.dumps, read_results(results)))


def test_shards_cover_every_trial_once_and_merging_refuses_contradictions(tmp_path):
    tasks = select_tasks("cross_goal_8,cross_spatial_0")
    whole = {(u.robot, u.task.key, n) for u in cross10_protocol.protocol_units(["ur5e", "panda"], tasks, 10) for n in u.trials}
    assert len(whole) == 40
    for count in (1, 3, 4, 7, 40, 64):  # fewer shards than cells, more, more than trials
        shards = [cross10_protocol.protocol_units(["ur5e", "panda"], tasks, 10, (i, count)) for i in range(count)]
        trials = [(u.robot, u.task.key, n) for units in shards for u in units for n in u.trials]
        assert sorted(trials) == sorted(whole), count
        assert sum(1 for units in shards if units) == min(count, 40)
    units = cross10_protocol.protocol_units(["ur5e"], tasks[:1], 10, (2, 4))
    assert [(u.name, u.first, u.count) for u in units] == [("ur5e-cross_goal_8-trials6-8", 6, 3)]
    for bad in ("4/4", "-1/2", "1", "a/b"):
        with pytest.raises(ValueError, match="--shard must be I/N"):
            cross10_protocol.parse_shard(bad)

    def folder(name, *records):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.jsonl").write_text("".join(json.dumps(
            {"method": "m", "robot": "ur5e", "task": "cross_goal_8", **r}) + "\n" for r in records))
        return tmp_path / name

    a = folder("a", {"trial": 0, "success": True, "checkpoint": "c1"}, {"trial": 1, "success": False, "checkpoint": "c1"})
    b = folder("b", {"trial": 1, "success": False, "checkpoint": "c1"}, {"trial": 2, "success": True, "checkpoint": "c1"})
    assert sorted(r["trial"] for r in cross10_protocol.merged_results([a, b])) == [0, 1, 2]
    cross10_protocol.main(["report", "--output-dir", str(tmp_path / "both"), str(a), str(b)])
    ur5e = json.loads((tmp_path / "both" / "report" / "report.json").read_text())["m"]["targets"]["ur5e"]
    assert (ur5e["episodes"], ur5e["successes"]) == (3, 2)
    other = folder("other", {"trial": 3, "success": True, "checkpoint": "c2"})
    with pytest.raises(ValueError, match="from checkpoint c1 in .*a/results.jsonl and c2 in .*other/results.jsonl"):
        cross10_protocol.merged_results([a, other])
    contradicting = folder("contradicting", {"trial": 1, "success": True, "checkpoint": "c1"})
    with pytest.raises(ValueError, match="succeeded in one folder and failed in the other"):
        cross10_protocol.merge_folders([a, contradicting], tmp_path / "merged")
    assert not (tmp_path / "merged").exists()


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

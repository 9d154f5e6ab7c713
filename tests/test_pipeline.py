"""The main job end to end at a small size: scripted demos -> canonical dataset -> lerobot-train Stage A
then B -> lerobot-eval with paired trials -> report -> staged Hub uploads; every artefact is checked
against the others, and a rerun skips every finished stage. On the same demos, the learning ladder's
first rung: a policy trained on one of them replays it closed loop."""

import hashlib
import json
import math
import os
import runpy
import shutil
from pathlib import Path

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file

from lerobot_skelwam.hub import EVAL_REPORT, repo_ids
from lerobot_skelwam.policies.skelwam.modeling_skelwam import SkelWAMPolicy
from lerobot_skelwam.pipeline import CHECKPOINT, main, steps_done
from lerobot_skelwam.training_curves import read_training_log

ARGS = ["--demos", "2", "--steps-a", "4", "--steps-b", "4", "--batch-size", "2", "--robots", "ur5e", "--trials", "1",
        "--episode-length", "6", "--videos", "1", "--methods", "skelwam,skelwam_wo_v,diffusion", "--train-jobs", "2",
        "--num-workers", "0", "--checkpoints", "2", "--eval-samples", "2", "--hub-prefix", "tester/skelwam_demo", "--hub-dry-run"]
METHODS = ("diffusion", "skelwam", "skelwam_wo_v")
RANK_PROBE = Path(__file__).parent / "rank_probe"  # sitecustomize.py: each accelerate rank's parameter digests
LADDER = Path(__file__).resolve().parents[1] / "experiments" / "learning_ladder.py"
# the small preset's experts at batch 32 for 1,200 steps (lr 3e-3), with a 300-step view autoencoder, seed 0: on the
# first of these demos (151 frames) it passes 5 of seeds 0-7 on an AMD EPYC CPU, with the renders before and after
# the 23rd session's mesh files; the preset's own 2,000 steps at batch 16 passed 5 of 8 before and 2 of 7 after, at
# the same cost (docs/transfer_experiment.md, rung 1). Training is deterministic per CPU and per image, so a seed
# is a draw on another CPU
RECIPE = ["--preset", "skelwam_small_stage_b", "--steps", "1200", "--batch-size", "32", "--lr", "3e-3", "--seed", "0",
          "--set", "fitted_autoencoder_steps=300"]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """The pipeline's first two stages at the test size, run once for both tests: two scripted demos of
    ``cross_spatial_0`` in sampled scenes, and their canonical and native datasets (``<folder>/dataset``)."""
    out = tmp_path_factory.mktemp("pipeline") / "demo"
    main(["--output-dir", str(out), *ARGS, "--stages", "demos,dataset"])
    return out


class RecordingHub:
    """Stands in for huggingface.co, which this machine cannot reach: the Hub client's repo, upload and
    tag calls land in ``root/<repo id>`` (upload patterns applied as the client applies them)."""

    def __init__(self, root, monkeypatch):
        import huggingface_hub.repocard
        from huggingface_hub import HfApi, RepoCard

        self.root, self.tags = root, {}
        monkeypatch.setattr(HfApi, "create_repo", lambda api, repo_id, **_: self._url(repo_id))
        monkeypatch.setattr(HfApi, "upload_folder", lambda api, **kw: self._folder(**kw))
        monkeypatch.setattr(HfApi, "upload_file", lambda api, **kw: self._file(**kw))
        monkeypatch.setattr(huggingface_hub.repocard, "upload_file", lambda **kw: self._file(**kw))
        monkeypatch.setattr(HfApi, "create_tag", lambda api, repo_id, tag, **_: self.tags.setdefault(repo_id, []).append(tag))
        monkeypatch.setattr(HfApi, "delete_tag", lambda api, repo_id, tag, **_: None)
        monkeypatch.setattr(RepoCard, "validate", lambda card, repo_type=None: None)  # a POST to the Hub's YAML checker

    def _url(self, repo_id):
        from huggingface_hub.hf_api import RepoUrl

        return RepoUrl(f"https://huggingface.co/{repo_id}")

    def _folder(self, repo_id, folder_path, path_in_repo=None, allow_patterns=None, ignore_patterns=None, **_):
        import shutil
        from pathlib import Path

        from huggingface_hub.utils import filter_repo_objects

        folder = Path(folder_path)
        files = [p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()]
        for name in filter_repo_objects(files, allow_patterns=allow_patterns, ignore_patterns=ignore_patterns):
            target = self.root / repo_id / (path_in_repo or "") / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(folder / name, target)
        return type("CommitInfo", (), {"repo_url": self._url(repo_id)})()

    def _file(self, path_or_fileobj, path_in_repo, repo_id, **_):
        from pathlib import Path

        target = self.root / repo_id / path_in_repo
        target.parent.mkdir(parents=True, exist_ok=True)
        data = path_or_fileobj if isinstance(path_or_fileobj, bytes) else Path(path_or_fileobj).read_bytes()
        target.write_bytes(data)


@pytest.mark.slow
def test_pipeline_end_to_end_then_rerun_skips(demos, tmp_path, capsys, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = demos
    main(["--output-dir", str(out), *ARGS])
    printed = capsys.readouterr().out
    assert f"pipeline output: {out.resolve()}" in printed

    # demos -> dataset: one episode per successful scripted demo, canonical 25-D states
    record = json.loads((out / "demos" / "success_report.json").read_text())[0]
    assert record["task"] == "cross_spatial_0" and record["attempts"] == 2 and record["successes"] >= 1
    dataset = LeRobotDataset("local/skelwam_pipeline", root=out / "dataset" / "canonical")
    assert dataset.num_episodes == record["successes"]
    assert dataset.meta.features["observation.state"]["shape"] == (25,)
    assert dataset.meta.features["observation.images.external"]["shape"][:2] == (64, 64)
    assert "observation.images.image" in dataset.meta.features  # what w/o-V reads (LeRobot's LIBERO name), with the same z
    native = LeRobotDataset("local/skelwam_pipeline_native", root=out / "dataset" / "native")
    assert native.num_episodes == dataset.num_episodes and native.meta.features["action"]["shape"] == (7,)

    # Stage A -> Stage B through lerobot-train: B starts from A, its frozen video expert is A's bit for bit
    stage_a, stage_b = (out / "train" / "skelwam" / f"stage_{s}" / CHECKPOINT for s in "ab")
    assert json.loads((stage_b / "config.json").read_text())["stage"] == "B"
    assert "Could not import third-party plugin" not in (out / "logs" / "train_skelwam_stage_a.log").read_text()
    with safe_open(str(stage_a / "model.safetensors"), "pt") as fa, safe_open(str(stage_b / "model.safetensors"), "pt") as fb:
        video = [k for k in fa.keys() if ".video." in k]
        assert video and all(torch.equal(fa.get_tensor(k), fb.get_tensor(k)) for k in video)
        assert not all(torch.equal(fa.get_tensor(k), fb.get_tensor(k)) for k in fa.keys() if ".action." in k)

    # the comparisons: w/o-V reads the native views, the diffusion baseline LIBERO's native state and EEF actions
    assert json.loads((out / "train" / "skelwam_wo_v" / "stage_b" / CHECKPOINT / "config.json").read_text())["skeleton_views"] is False
    diffusion = json.loads((out / "train" / "diffusion" / CHECKPOINT / "config.json").read_text())
    assert diffusion["type"] == "diffusion" and diffusion["output_features"]["action"]["shape"] == [7]

    # eval: one record per method and paired trial; the report's numbers recomputed from lerobot-eval's own JSON
    results = [json.loads(line) for line in (out / "eval" / "results.jsonl").read_text().splitlines()]
    assert sorted((r["method"], r["robot"], r["task"], r["trial"]) for r in results) == [
        (m, "ur5e", "cross_spatial_0", 0) for m in METHODS]
    report = json.loads((out / "report" / "report.json").read_text())
    assert sorted(report) == list(METHODS)
    for method in METHODS:
        info = json.loads((out / "eval" / "runs" / method / "ur5e-cross_spatial_0" / "eval_info.json").read_text())
        successes = info["per_task"][0]["metrics"]["successes"]
        assert len(successes) == 1 and info["overall"]["n_episodes"] == 1
        target = report[method]["targets"]["ur5e"]
        assert target["episodes"] == 1 and target["success"] == pytest.approx(100.0 * sum(successes) / len(successes))
        assert report[method]["groups"]["industrial"] == target["success"]
    for name in ("report.md", "suites.png", "heatmap_skelwam.png", "heatmap_diffusion.png", "videos/skelwam-ur5e-cross_spatial_0.mp4"):
        assert (out / "report" / name).stat().st_size > 0
    # the converter's validation episode is held out of training (LeRobot's own eval_split)
    assert "Train/eval split: 1 train, 1 eval" in (out / "logs" / "train_skelwam_stage_a.log").read_text()
    # ... and its loss is logged beside the training loss, every step of these 4-step runs, and drawn
    for name in ("skelwam_stage_a", "skelwam_stage_b", "skelwam_wo_v_stage_b", "diffusion"):
        curves = read_training_log(out / "logs" / f"train_{name}.log", log_freq=1)
        steps = 8 if name == "diffusion" else 4
        assert [s for s, _ in curves["train"]] == [s for s, _ in curves["eval"]] == list(range(1, steps + 1)), name
        assert all(math.isfinite(v) and v > 0 for _, v in curves["train"] + curves["eval"]), name
    assert (out / "report" / "training_curves.png").stat().st_size > 0 and "training_curves.png" in (out / "report" / "report.md").read_text()
    # the demos come from sampled scenes, and the report says so beside what was evaluated
    data = (out / "report" / "report.md").read_text().split("## Data")[1]
    assert "placement samplers drew" in data and "no evaluated trial is a training scene" in data and "paired trials 0-0" in data

    # the Hub: pushed through LeRobot's push_to_hub / push_model_to_hub (to a stand-in Hub), and a dry run
    # writes the same files: the dataset as converted, the checkpoint with LeRobot's model card and SkelWAM's section
    dataset_repo, policy_repo = repo_ids("tester/skelwam_demo")
    hub = RecordingHub(tmp_path / "hub", monkeypatch)
    main(["--output-dir", str(out), *(a for a in ARGS if a != "--hub-dry-run"), "--stages", "hub"])
    pushed_dataset, pushed_policy = hub.root / dataset_repo, hub.root / policy_repo
    assert hub.tags == {dataset_repo: ["v3.0"]}
    for dataset, policy in ((pushed_dataset, pushed_policy), (out / "hub" / "dataset", out / "hub" / "policy")):
        assert (dataset / "meta" / "info.json").read_text() == (out / "dataset" / "canonical" / "meta" / "info.json").read_text()
        assert "Skeleton definition" in (dataset / "README.md").read_text()
        assert (policy / "model.safetensors").read_bytes() == (stage_b / "model.safetensors").read_bytes()
        assert {"config.json", "train_config.json", "policy_preprocessor.json", "policy_postprocessor.json", EVAL_REPORT} <= {
            p.name for p in policy.iterdir()}
        card = (policy / "README.md").read_text()
        for text in ("library_name: lerobot", f"datasets: {dataset_repo}", "# Model Card for skelwam", "## SkelWAM",
                     "25-D canonical state", "Source robot:** Franka", "Stage A:** 4 steps", "Stage B:** 4 steps",
                     "### Zero-shot success per target", "| skelwam |", "| Training steps | 4 |"):
            assert text in card, text
        assert "No evaluation results have been provided" not in card
    assert {p.name for p in (out / "hub" / "policy").iterdir()} == {p.name for p in pushed_policy.iterdir()}

    # a rerun finds every stage done (the staged uploads are cheap and staged again)
    before = (stage_b / "model.safetensors").stat().st_mtime_ns
    main(["--output-dir", str(out), *ARGS])
    printed = capsys.readouterr().out
    for stage in ("demos", "dataset", "train", "eval", "report"):
        assert f"[{stage}] done already, skipped" in printed
    assert (stage_b / "model.safetensors").stat().st_mtime_ns == before

    # a cell evaluated again (its record dropped) makes the report stale: it is rebuilt, not skipped
    results_file = out / "eval" / "results.jsonl"
    results_file.write_text("".join(line for line in results_file.read_text().splitlines(keepends=True) if '"diffusion"' not in line))
    report_before = (out / "report" / "report.json").stat().st_mtime_ns
    main(["--output-dir", str(out), *ARGS])
    printed = capsys.readouterr().out
    assert "[train] done already, skipped" in printed and "[eval] running" in printed and "[report] running" in printed
    assert (out / "report" / "report.json").stat().st_mtime_ns > report_before
    assert json.loads((out / "report" / "report.json").read_text())["diffusion"]["targets"]["ur5e"]["episodes"] == 1
    with pytest.raises(ValueError, match="user/name"):
        repo_ids("no-slash")

    # a run interrupted after its step-2 checkpoint (the step-4 one never written) resumes from step 2
    run = out / "train" / "skelwam_wo_v" / "stage_b" / "checkpoints"
    shutil.rmtree(run / "000004")
    (run / "last").unlink()
    (run / "last").symlink_to("000002")
    kept = (run / "000002" / "pretrained_model" / "model.safetensors").stat().st_mtime_ns
    main(["--output-dir", str(out), *ARGS, "--stages", "train"])
    assert "skelwam_wo_v_stage_b: resuming from step 2" in capsys.readouterr().out
    resumed = read_training_log(out / "logs" / "train_skelwam_wo_v_stage_b.log", log_freq=1)  # steps 3-4 logged again
    assert [s for s, _ in resumed["train"]] == [s for s, _ in resumed["eval"]] == [1, 2, 3, 4]
    assert json.loads((run / "last" / "training_state" / "training_step.json").read_text())["step"] == 4
    assert (run / "000004" / "pretrained_model" / "model.safetensors").is_file()
    assert (run / "000002" / "pretrained_model" / "model.safetensors").stat().st_mtime_ns == kept  # not started afresh

    # two ranks through `accelerate launch` (DDP; gloo on CPU): Stage B again from the same Stage A, in a folder of its
    # own. Each rank trains on its own half of every batch; their parameters stay identical and are the checkpoint's
    ddp = tmp_path / "ddp"
    ddp.mkdir()
    for part in ("demos", "dataset"):
        (ddp / part).symlink_to(out / part)
    shutil.copytree(out / "train" / "skelwam" / "stage_a", ddp / "train" / "skelwam" / "stage_a", symlinks=True)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(RANK_PROBE), os.environ.get("PYTHONPATH")])))
    monkeypatch.setenv("SKELWAM_RANK_PROBE", str(tmp_path / "ranks"))
    main(["--output-dir", str(ddp), *ARGS, "--methods", "skelwam", "--stages", "train", "--launcher", "accelerate", "--num-processes", "2"])
    ranks = [json.loads((tmp_path / "ranks" / f"rank{i}.json").read_text()) for i in range(2)]
    assert ranks[0]["ranks"] == 2 and ranks[0]["params"] == ranks[1]["params"]
    assert "Effective batch size: 2 x 2 = 4" in (ddp / "logs" / "train_skelwam_stage_b.log").read_text()
    saved = load_file(ddp / "train" / "skelwam" / "stage_b" / CHECKPOINT / "model.safetensors")
    action = [k for k in saved if ".action." in k]
    assert action and all(hashlib.sha256(saved[k].contiguous().numpy().tobytes()).hexdigest() == ranks[0]["params"][k] for k in action)
    loaded = SkelWAMPolicy.from_pretrained(ddp / "train" / "skelwam" / "stage_b" / CHECKPOINT).state_dict()
    assert all(torch.equal(loaded[k], saved[k]) for k in action)
    with safe_open(str(stage_a / "model.safetensors"), "pt") as fa:
        assert not all(torch.equal(fa.get_tensor(k), saved[k]) for k in action)  # trained from Stage A


@pytest.mark.slow
def test_a_policy_trained_on_one_demo_replays_it_closed_loop(demos, tmp_path):
    """Issue 18's first rung (``experiments/learning_ladder.py``): the small SkelWAM recipe trained on the
    first demo, run closed loop on the Franka from that demo's own sampled scene, succeeds. Any break
    between what training reads and what execution gives (features, normalisation, views, the decoder,
    the jaw) makes it fail."""
    out = tmp_path / "ladder"
    runpy.run_path(str(LADDER))["main"]([
        "--dataset", str(demos / "dataset" / "canonical"), "--episode", "0", "--output-dir", str(out), *RECIPE,
        "--set", f"cache_dir={json.dumps(str(tmp_path / 'cache'))}"])  # its own fit of the view autoencoder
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


def test_pipeline_config_rejects_more_demos_than_initial_states(tmp_path):
    """Demos from the init states are at most one per init state; sampled scenes have no such bound."""
    from lerobot_skelwam.pipeline import PipelineConfig

    with pytest.raises(ValueError, match=r"demos must be in \[1, 50\]"):
        PipelineConfig(output_dir=tmp_path, demos=51, scenes="init_state")
    assert PipelineConfig(output_dir=tmp_path, demos=51).scenes == "sampled"
    with pytest.raises(ValueError, match="at least 1"):
        PipelineConfig(output_dir=tmp_path, demos=0)


def test_an_execution_horizon_reaches_the_skelwam_evaluations_only(tmp_path):
    """``--n-action-steps`` overrides how many states of each chunk the SkelWAM variants execute; the
    diffusion baseline keeps its own (8 of 16), and 0 keeps each checkpoint's."""
    from lerobot_skelwam.pipeline import Pipeline, PipelineConfig

    pipeline = Pipeline(PipelineConfig(output_dir=tmp_path, n_action_steps=20))
    for method in ("skelwam", "skelwam_wo_v"):
        assert "--policy.n_action_steps=20" in pipeline.eval_args(method, tmp_path / method)
    assert not any("n_action_steps" in a for a in pipeline.eval_args("diffusion", tmp_path / "diffusion"))
    assert not any("n_action_steps" in a for a in Pipeline(PipelineConfig(output_dir=tmp_path)).eval_args("skelwam", tmp_path))
    with pytest.raises(ValueError, match="n_action_steps must be at least 0"):
        PipelineConfig(output_dir=tmp_path, n_action_steps=-1)


def test_training_goes_through_accelerate_launch_when_asked(tmp_path):
    """``--launcher accelerate --num-processes N`` runs lerobot-train as ``accelerate launch`` with N ranks
    (the multi-process launcher from 2 on); the default launches lerobot-train itself."""
    from lerobot_skelwam.pipeline import Pipeline, PipelineConfig

    args = ["--steps=4"]
    plain = Pipeline(PipelineConfig(output_dir=tmp_path)).train_command(args)
    assert Path(plain[0]).name == "lerobot-train" and plain[1:] == args
    ddp = Pipeline(PipelineConfig(output_dir=tmp_path, launcher="accelerate", num_processes=8)).train_command(args)
    assert Path(ddp[0]).name == "accelerate" and ddp[1] == "launch" and "--num_processes=8" in ddp and "--multi_gpu" in ddp
    assert Path(ddp[-2]).name == "lerobot-train" and ddp[-1] == "--steps=4"
    one = Pipeline(PipelineConfig(output_dir=tmp_path, launcher="accelerate")).train_command(args)
    assert "--num_processes=1" in one and "--multi_gpu" not in one
    with pytest.raises(ValueError, match="above 1 only with launcher='accelerate'"):
        PipelineConfig(output_dir=tmp_path, num_processes=2)
    with pytest.raises(ValueError, match="unknown launcher"):
        PipelineConfig(output_dir=tmp_path, launcher="slurm")


def test_data_loader_workers_are_sized_to_the_cores(tmp_path, monkeypatch):
    """lerobot-train gets the cores per training job less one (at most 4): 1 on a 2-core machine, where
    LeRobot's default of 4 oversubscribes the CPU."""
    import os

    from lerobot_skelwam.pipeline import PipelineConfig

    for cores, jobs, workers in ((2, 1, 1), (1, 1, 0), (16, 1, 4), (16, 2, 4), (4, 2, 1)):
        monkeypatch.setattr(os, "sched_getaffinity", lambda _pid, n=cores: set(range(n)))
        assert PipelineConfig(output_dir=tmp_path, train_jobs=jobs).num_workers == workers, (cores, jobs)
    assert PipelineConfig(output_dir=tmp_path, num_workers=0).num_workers == 0
    with pytest.raises(ValueError, match="num_workers must be at least 0"):
        PipelineConfig(output_dir=tmp_path, num_workers=-1)


def test_training_progress_is_read_from_lerobot_trains_bar_and_log_lines():
    assert steps_done("Training:  62%|██████▏   | 1850/3000 [17:19<12:29,  1.53step/s]INFO 2026-12-15 06:12:20 ot_train.py:641 "
                      "step:2K smpl:7K ep:55 epch:1.08 loss:0.218") == 1850
    assert steps_done("INFO 2026-12-15 05:49:42 ot_train.py:641 step:640 smpl:3K ep:20 loss:0.808") == 640
    assert steps_done("INFO ot_train.py:641 step:2K smpl:6K") is None  # rounded: not a step count
    assert steps_done("Training:   6%|▋         | 84/1334 [00:35<06:56,  3.00step/s]", resumed=666) == 750
    assert steps_done("fitting the view autoencoder:  31%|███▏      | 469/1500 [00:33<01:12, 14.23step/s]") is None
    assert steps_done("Svt[info]: SVT [config]: preset / tune") is None

"""The main job, end to end on one embedded default: scripted Franka demonstrations of a LIBERO-Cross10
task -> a canonical LeRobotDataset -> a tiny SkelWAM trained with ``lerobot-train`` (Stage A, then
Stage B from it) -> zero-shot ``lerobot-eval`` on the Franka source and target arms with paired
trials -> the LIBERO-Cross10 report (Table 2 layout, per-suite figure, heatmap, rollout videos).

    skelwam-pipeline --output-dir outputs/demo                      # the embedded default (make demo)
    skelwam-pipeline --output-dir outputs/small --demos 48 --preset skelwam_small --steps-a 2000 --steps-b 12000 \\
        --batch-size 16 --robots all --trials 20 --episode-length 0 --methods skelwam,skelwam_wo_v,diffusion
    skelwam-pipeline --output-dir outputs/big --tasks cross_spatial --demos 50 --preset skelwam \\
        --steps-a 20000 --steps-b 20000 --robots all --trials 10 --episode-length 0
    skelwam-pipeline --output-dir outputs/demo --hub-prefix you/skelwam_demo [--hub-dry-run]

Every stage writes into ``--output-dir`` and is skipped when its artefact is already there, so a
rerun continues where a run stopped; ``--stages`` runs some of them alone. Stages: demos (HDF5 and
success report per task), dataset (``dataset/canonical`` and its native sibling), train
(``train/<method>/stage_a|b/checkpoints/last/pretrained_model``), eval (``eval/results.jsonl`` and
each cell's ``eval_info.json``), report (``report/``), hub (the dataset and the SkelWAM checkpoint pushed
with LeRobot's ``push_to_hub`` and ``push_model_to_hub``; ``--hub-dry-run`` writes the same files, cards
included, to ``hub/dataset`` and ``hub/policy`` instead: ``lerobot_skelwam.hub``).

LeRobot's CLIs run with ``HF_HUB_OFFLINE=1`` unless it is set (the paper-size preset downloads its
frozen components: set ``HF_HUB_OFFLINE=0``).

``--methods`` adds the paper's comparisons on the same demos and trials: ``skelwam_wo_v`` (w/o-V:
the same SkelWAM reading the native RGB views; the canonical dataset then also stores them) and
``diffusion`` (LeRobot's diffusion policy trained on the native sibling, LIBERO's 8-D state and
7-D EEF actions, evaluated through the ``eef`` interface's EEF-IK on every arm).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from tqdm import tqdm

from ._assets import policy_config_path
from .embodiments import SOURCE_EMBODIMENT, load_embodiment, target_embodiment_names
from .jobs import child_process, in_parallel, shared_core_env, stop_children_on_signals

STAGES = ("demos", "dataset", "train", "eval", "report", "hub")
METHODS = ("skelwam", "skelwam_wo_v", "diffusion")
LAUNCHERS = ("none", "accelerate")  # how lerobot-train starts: one process, or `accelerate launch` (LeRobot's DDP path)
# lerobot-train flags of the native baseline beyond steps and batch: a CPU-sized diffusion policy
# without downloaded backbone weights (horizon 16, 8 executed steps, as LeRobot's PushT recipe)
DIFFUSION_ARGS = ["--policy.type=diffusion", "--policy.push_to_hub=false", "--policy.pretrained_backbone_weights=null",
                  "--policy.use_group_norm=true", "--policy.horizon=16", "--policy.n_action_steps=8",
                  "--policy.drop_n_last_frames=7", "--policy.down_dims=[64,128,256]", "--policy.num_inference_steps=10"]
# one arm of each target group besides the source: industrial, redundant, continuum
DEFAULT_ROBOTS = f"{SOURCE_EMBODIMENT},ur5e,kinova_gen3,feagine_a03"
CHECKPOINT = Path("checkpoints") / "last" / "pretrained_model"
LAST_STEP = Path("checkpoints") / "last" / "training_state" / "training_step.json"  # LeRobot's record of the step


def _newer(path: Path, than: Path) -> bool:
    """``path`` exists and was written after ``than`` (or ``than`` is missing)."""
    return path.is_file() and (not than.is_file() or path.stat().st_mtime_ns >= than.stat().st_mtime_ns)


def steps_done(line: str, resumed: int = 0) -> int | None:
    """Steps done so far from a line of ``lerobot-train``'s output: its ``Training:`` tqdm bar
    (``| 1850/3000 [``, counted from ``resumed`` in a resumed run) or a log line's ``step:`` (exact
    below 1000 only: LeRobot writes ``step:2K`` above)."""
    if match := re.search(r"Training:[^|]*\|[^|]*\|\s*(\d+)/\d+\s*\[", line):
        return resumed + int(match.group(1))
    match = re.search(r"\bstep:(\d+)\b", line)
    return int(match.group(1)) if match else None


def default_num_workers(train_jobs: int = 1) -> int:
    """Data-loader workers per ``lerobot-train`` run: the cores this process may use, shared by
    ``train_jobs`` runs, less one for the training process itself; at most 4 (LeRobot's default).
    1 on a 2-core machine, 0 on one core (loading in the training process)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(0, min(4, cores // max(train_jobs, 1) - 1))


@dataclass
class PipelineConfig:
    """Sizes of one run (the defaults are the embedded ``make demo`` run, sized for 2 CPU cores)."""

    output_dir: Path
    tasks: str = "cross_spatial_0"
    demos: int = 8  # scripted attempts per task (the expert succeeds on almost all)
    scenes: str = "sampled"  # demos in scenes LIBERO's samplers draw (none an evaluated trial), or init_state
    image_size: int = 64  # canonical view side (pixels); the tiny preset reads 64x64 views
    preset: str = "skelwam_tiny"  # policy_configs/<preset>_stage_a|b.json
    steps_a: int = 800
    steps_b: int = 800
    batch_size: int = 4
    # lerobot-train's data-loader workers; None: sized to the machine (``default_num_workers``)
    num_workers: int | None = None
    robots: str = DEFAULT_ROBOTS  # registry names, or "all" (source + ten targets)
    trials: int = 2  # paired trials per (robot, task)
    episode_length: int = 150  # control steps per episode; 0: LIBERO's per-suite length
    n_action_steps: int = 0  # states of each chunk a SkelWAM variant executes before replanning; 0: its checkpoint's
    train_jobs: int = 1  # methods trained at once (up to one per core)
    launcher: str = "none"  # "accelerate": each lerobot-train through `accelerate launch` (DDP, gloo on CPU)
    num_processes: int = 1  # processes of an accelerate run (one per GPU); batch_size is per process
    checkpoints: int = 3  # checkpoints per training run: an interrupted run resumes from its last one
    eval_samples: int = 0  # held-out frames per validation-loss pass (lerobot-train's max_eval_samples); 0: all
    eval_jobs: int = 1  # lerobot-eval cells at once (up to one per core)
    videos: int = 4  # rollout videos copied into the report
    device: str = "cpu"
    repo_id: str = "local/skelwam_pipeline"
    methods: tuple[str, ...] = ("skelwam",)  # and skelwam_wo_v, diffusion (the paper's comparisons)
    hub_prefix: str | None = None
    hub_dry_run: bool = False
    stages: tuple[str, ...] = field(default=STAGES)

    def __post_init__(self):
        from .envs.cross10_tasks import INIT_STATES_PER_TASK

        if self.scenes == "init_state" and not 1 <= self.demos <= INIT_STATES_PER_TASK:
            raise ValueError(f"demos must be in [1, {INIT_STATES_PER_TASK}] with scenes=init_state: attempt k uses the task's "
                             "initial state k")
        if self.demos < 1:
            raise ValueError(f"demos must be at least 1, got {self.demos}")
        if self.num_workers is None:
            self.num_workers = default_num_workers(self.train_jobs)
        elif self.num_workers < 0:
            raise ValueError(f"num_workers must be at least 0, got {self.num_workers}")
        if self.checkpoints < 1:
            raise ValueError(f"checkpoints must be at least 1 (the final one), got {self.checkpoints}")
        if self.n_action_steps < 0:  # the policy's config bounds it by its chunk (lerobot-eval says so)
            raise ValueError(f"n_action_steps must be at least 0 (0: the checkpoint's own), got {self.n_action_steps}")
        if self.launcher not in LAUNCHERS:
            raise ValueError(f"unknown launcher {self.launcher!r}; choose one of {LAUNCHERS}")
        if self.num_processes < 1 or (self.num_processes > 1 and self.launcher != "accelerate"):
            raise ValueError(f"num_processes must be at least 1, and above 1 only with launcher='accelerate' (got "
                             f"{self.num_processes} with {self.launcher!r})")

    def robot_list(self) -> list[str]:
        if self.robots == "all":
            return [SOURCE_EMBODIMENT, *target_embodiment_names()]
        names = [r.strip() for r in self.robots.split(",") if r.strip()]
        for name in names:
            load_embodiment(name)  # unknown names fail here, listing the known ones
        return names


class Pipeline:
    def __init__(self, config: PipelineConfig):
        self.c = config
        self.out = Path(config.output_dir)
        self.paths = {
            "demos": self.out / "demos",
            "dataset": self.out / "dataset" / "canonical",
            "native": self.out / "dataset" / "native",
            "train": self.out / "train",
            "eval": self.out / "eval",
            "report": self.out / "report",
            "hub": self.out / "hub",
            "logs": self.out / "logs",
        }
        self.summary_path = self.out / "pipeline.json"
        self.summary = json.loads(self.summary_path.read_text()) if self.summary_path.is_file() else {"stages": {}}

    # ---- bookkeeping --------------------------------------------------------------------------
    def _done(self, stage: str) -> bool:
        from .envs.cross10_protocol import RESULTS_FILE

        p = self.paths
        return {
            "demos": lambda: (p["demos"] / "success_report.json").is_file(),
            "dataset": lambda: (p["dataset"] / "meta" / "info.json").is_file(),
            "train": lambda: all(self._trained(run) for run in self.training_runs()),
            "eval": lambda: self._eval_complete(),
            "report": lambda: _newer(p["report"] / "report.json", p["eval"] / RESULTS_FILE),
            "hub": lambda: False,  # always staged again (cheap), uploaded unless a dry run
        }[stage]()

    def run(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        self.paths["logs"].mkdir(exist_ok=True)
        stages = [s for s in STAGES if s in self.c.stages and (s != "hub" or self.c.hub_prefix)]
        ran = False  # once a stage runs, the later ones are stale: they read what it wrote
        with stop_children_on_signals():  # a killed pipeline takes its lerobot-train / lerobot-eval runs with it
            for stage in stages:
                ran = self._run_stage(stage, ran)
        return self.out

    def _run_stage(self, stage: str, ran: bool) -> bool:
        """Run ``stage`` unless it is done and nothing before it ran; returns whether a stage has run."""
        if not ran and self._done(stage):
            print(f"[{stage}] done already, skipped", flush=True)
            return False
        print(f"[{stage}] running", flush=True)
        start = time.perf_counter()
        getattr(self, f"stage_{stage}")()
        seconds = time.perf_counter() - start
        self.summary["stages"][stage] = {"seconds": round(seconds, 1), "finished": time.strftime("%Y-%m-%d %H:%M:%S")}
        self.summary["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(self.c).items()}
        self.summary_path.write_text(json.dumps(self.summary, indent=2))
        print(f"[{stage}] finished in {seconds:.0f} s", flush=True)
        return True

    def _subprocess(self, name: str, cmd: list[str], total_steps: int | None = None, position: int = 0,
                    threads: bool = False, resumed: int = 0) -> None:
        """Run a LeRobot CLI with its output in ``logs/<name>.log``; a tqdm bar (at ``position``) follows
        its progress lines. ``threads``: it shares the cores with others (one intra-op thread). ``resumed``:
        the step a training run goes on from; its log is appended to, after a ``RESUME_MARK`` line."""
        from .training_curves import RESUME_MARK

        log = self.paths["logs"] / f"{name}.log"
        env = {**os.environ, "HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1")}
        env = shared_core_env(env) if threads else env
        bar = tqdm(total=total_steps, desc=name, unit="step", position=position, initial=resumed) if total_steps else None
        with log.open("a" if resumed else "w", buffering=1) as f, child_process(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env) as proc:
            if resumed:
                f.write(f"\n{RESUME_MARK} {resumed}\n")
            for line in proc.stdout:
                f.write(line)
                done = steps_done(line, resumed)
                if bar is not None and done is not None:
                    bar.update(done - bar.n)
            code = proc.wait()
        if bar is not None:
            bar.close()
        if code != 0:
            tail = "".join(log.read_text().splitlines(keepends=True)[-40:])
            raise RuntimeError(f"{cmd[0]} failed (exit {code}); full log: {log}\n{tail}")

    # ---- stages -------------------------------------------------------------------------------
    def stage_demos(self) -> None:
        from .dataset_converters.scripted_expert import generate
        from .envs.cross10_tasks import select_tasks

        out = self.paths["demos"]
        out.mkdir(parents=True, exist_ok=True)
        records = [generate(task, self.c.demos, out, scene=self.c.scenes) for task in select_tasks(self.c.tasks)]
        if not any(r.get("file") for r in records):
            raise RuntimeError(f"the scripted expert succeeded on none of {self.c.demos} attempts for {self.c.tasks}")
        (out / "success_report.json").write_text(json.dumps(records, indent=2))

    def demo_files(self) -> list[Path]:
        records = json.loads((self.paths["demos"] / "success_report.json").read_text())
        return [Path(r["file"]) for r in records if r.get("file")]

    def stage_dataset(self) -> None:
        from .dataset_converters.convert_libero import convert

        convert(self.demo_files(), self.paths["dataset"].parent, self.c.repo_id, self.c.image_size, resume=True,
                native_views="skelwam_wo_v" in self.c.methods)

    def checkpoint(self, method: str, stage: str = "b") -> Path:
        """The policy folder of ``method`` (SkelWAM variants: after ``stage`` a or b)."""
        run = "" if method == "diffusion" else f"stage_{stage}"
        return self.paths["train"] / method / run / CHECKPOINT

    def training_runs(self) -> list[tuple[str, str]]:
        """(method, stage) in training order: Stage A before Stage B of each SkelWAM variant."""
        return [(m, s) for m in self.c.methods for s in (("",) if m == "diffusion" else ("a", "b"))]

    @staticmethod
    def _run_name(method: str, stage: str) -> str:
        """A training run's name: its log is ``logs/<name>.log``."""
        return f"train_{method}" + (f"_stage_{stage}" if stage else "")

    def _run_dir(self, method: str, stage: str) -> Path:
        return self.paths["train"] / method / (f"stage_{stage}" if stage else "")

    def _steps(self, method: str, stage: str) -> int:
        if method == "diffusion":
            return self.c.steps_a + self.c.steps_b  # the baseline gets both stages' budget
        return self.c.steps_a if stage == "a" else self.c.steps_b

    def _last_step(self, run: tuple[str, str]) -> int:
        """The step of the run's last saved checkpoint (0: none)."""
        path = self._run_dir(*run) / LAST_STEP
        return int(json.loads(path.read_text())["step"]) if path.is_file() and (self.checkpoint(*run) / "model.safetensors").is_file() else 0

    def _trained(self, run: tuple[str, str]) -> bool:
        return self._last_step(run) >= self._steps(*run)

    def _held_out(self, root: Path, steps: int) -> list[str]:
        """``lerobot-train``'s split for the converter's: its validation episodes are not trained on, and
        their loss is logged (``eval_loss``) ten times a run."""
        from .dataset_converters.canonical_dataset import VALIDATION_FRACTION

        splits = json.loads((root / "meta" / "info.json").read_text()).get("splits", {})
        if "validation" not in splits:
            return []
        return [f"--dataset.eval_split={VALIDATION_FRACTION}", f"--eval_steps={max(1, steps // 10)}",
                f"--max_eval_samples={self.c.eval_samples}"]

    @staticmethod
    def _log_freq(steps: int) -> int:
        return max(1, min(10, steps // 5))

    def _train_args(self, method: str, stage: str, out: Path) -> tuple[list[str], int]:
        """``lerobot-train``'s arguments for a (method, stage) run into ``out``, and its steps."""
        steps = self._steps(method, stage)
        if method == "diffusion":
            data = [f"--dataset.repo_id={self.c.repo_id}_native", f"--dataset.root={self.paths['native']}", *DIFFUSION_ARGS,
                    *self._held_out(self.paths["native"], steps)]
        else:
            data = [f"--config_path={policy_config_path(f'{self.c.preset}_stage_{stage}')}", f"--dataset.repo_id={self.c.repo_id}",
                    f"--dataset.root={self.paths['dataset']}", f"--policy.view_size=[{self.c.image_size},{self.c.image_size}]",
                    *self._held_out(self.paths["dataset"], steps)]
            if method == "skelwam_wo_v":
                data.append("--policy.skeleton_views=false")
            if stage == "b":
                data.append(f"--policy.pretrained_path={self.checkpoint(method, 'a')}")
        return [*data, f"--output_dir={out}", f"--steps={steps}", f"--batch_size={self.c.batch_size}",
                f"--num_workers={self.c.num_workers}",
                f"--save_freq={max(1, steps // self.c.checkpoints)}", f"--log_freq={self._log_freq(steps)}", f"--policy.device={self.c.device}",
                "--wandb.enable=false"], steps

    def train_command(self, args: list[str]) -> list[str]:
        """``lerobot-train args``, or, with the accelerate launcher, the same through ``accelerate launch``:
        ``num_processes`` ranks on one machine (torch.distributed; each rank a GPU, or gloo on CPU), each
        loading ``batch_size`` samples a step (the effective batch is ``batch_size x num_processes``)."""
        cli = str(Path(sys.executable).with_name("lerobot-train"))
        if self.c.launcher == "none":
            return [cli, *args]
        launch = [str(Path(sys.executable).with_name("accelerate")), "launch", f"--num_processes={self.c.num_processes}",
                  "--num_machines=1", "--mixed_precision=no", "--dynamo_backend=no"]
        if self.c.num_processes > 1:  # accelerate's torch.distributed launcher, which also runs CPU ranks
            launch.append("--multi_gpu")
        return [*launch, cli, *args]

    def stage_train(self) -> None:
        """Each method's runs in order (Stage B after A), ``train_jobs`` methods at a time."""
        chains: dict[str, list[str]] = {}
        for method, stage in self.training_runs():
            chains.setdefault(method, []).append(stage)

        def train(position: int, method: str, stages: list[str]) -> None:
            for stage in stages:
                name = self._run_name(method, stage)
                if self._trained((method, stage)):
                    print(f"[train] {name}: done already, skipped", flush=True)
                    continue
                out = self._run_dir(method, stage)
                args, steps = self._train_args(method, stage, out)
                done = self._last_step((method, stage))
                if done:  # an interrupted run goes on from its last checkpoint, with the settings it was started with
                    print(f"[train] {name}: resuming from step {done}", flush=True)
                    args = [f"--config_path={out / CHECKPOINT / 'train_config.json'}", "--resume=true"]
                else:
                    shutil.rmtree(out, ignore_errors=True)  # lerobot-train refuses a used folder
                self._subprocess(name, self.train_command(args), steps, position, threads=self.c.train_jobs > 1, resumed=done)

        for _ in in_parallel(train, [(i, m, s) for i, (m, s) in enumerate(chains.items())], self.c.train_jobs):
            pass

    def _eval_complete(self) -> bool:
        from .envs.cross10_protocol import RESULTS_FILE
        from .envs.cross10_report import read_results
        from .envs.cross10_tasks import select_tasks

        results = self.paths["eval"] / RESULTS_FILE
        if not results.is_file():
            return False
        done = {(r["method"], r["robot"], r["task"], r["trial"]) for r in read_results(results)}
        cells = [(m, r, t.key, n) for m in self.c.methods for r in self.c.robot_list() for t in select_tasks(self.c.tasks)
                 for n in range(self.c.trials)]
        return all(cell in done for cell in cells)

    def eval_args(self, method: str, policy: Path) -> list[str]:
        """``lerobot-eval``'s arguments for ``method``'s saved ``policy`` through its interface (SkelWAM
        variants: skeleton chunks; the baseline: end-effector actions on native views)."""
        interface = {"skelwam": ["--env.action_type=skeleton"],
                     "skelwam_wo_v": ["--env.action_type=skeleton", "--env.observation_mode=native"],
                     "diffusion": ["--env.action_type=eef", "--env.observation_mode=native"]}
        args = [f"--policy.path={policy}", f"--policy.device={self.c.device}", *interface[method],
                f"--env.observation_height={self.c.image_size}", f"--env.observation_width={self.c.image_size}"]
        if self.c.n_action_steps and method != "diffusion":
            args.append(f"--policy.n_action_steps={self.c.n_action_steps}")
        return args + ([f"--env.episode_length={self.c.episode_length}"] if self.c.episode_length else [])

    def stage_eval(self) -> None:
        from .envs.cross10_protocol import run_protocol

        for method in self.c.methods:
            run_protocol(method, self.paths["eval"], self.c.robot_list(), self.c.tasks, self.c.trials,
                         self.eval_args(method, self.checkpoint(method)), videos=self.c.videos > 0, jobs=self.c.eval_jobs)

    def stage_report(self) -> None:
        from .envs.cross10_protocol import RESULTS_FILE
        from .envs.cross10_report import write_report

        report_dir = self.paths["report"]
        write_report(self.paths["eval"] / RESULTS_FILE, report_dir)
        with (report_dir / "report.md").open("a") as f:
            f.write("\n" + self.data_statement() + "\n")
            if self.write_training_curves(report_dir / "training_curves.png"):
                f.write("\n## Training\n\nTraining and held-out validation loss per run: ![](training_curves.png)\n")
        videos = [v for m in self.c.methods for v in sorted((self.paths["eval"] / "runs" / m).glob("*/videos/*/eval_episode_0.mp4"))]
        (report_dir / "videos").mkdir(exist_ok=True)
        for video in videos[: self.c.videos]:  # runs/<method>/<robot>-<task>/videos/<group>/eval_episode_0.mp4
            shutil.copy2(video, report_dir / "videos" / f"{video.parents[3].name}-{video.parents[2].name}.mp4")

    def write_training_curves(self, path: Path) -> Path | None:
        """Each training run's loss and held-out validation loss, one panel a run (None: no logs yet)."""
        from .training_curves import plot_training_curves, read_training_log

        runs = {}
        for method, stage in self.training_runs():
            name = self._run_name(method, stage)
            log = self.paths["logs"] / f"{name}.log"
            if log.is_file():
                runs[name.removeprefix("train_")] = read_training_log(log, self._log_freq(self._steps(method, stage)))
        return plot_training_curves(runs, path) if runs else None

    def data_statement(self) -> str:
        """What the policies were trained on and what they were evaluated on (the report's last section)."""
        from .dataset_converters.scripted_expert import SAMPLED_SCENE_SEED

        records = json.loads((self.paths["demos"] / "success_report.json").read_text())
        demos = ", ".join(f"{r['task']} {r['successes']}/{r['attempts']}" for r in records)
        if self.c.scenes == "sampled":
            trained = (f"scripted Franka demos in scenes LIBERO's placement samplers drew for seeds {SAMPLED_SCENE_SEED}-"
                       f"{SAMPLED_SCENE_SEED + self.c.demos - 1} ({demos} succeeded), so no evaluated trial is a training scene")
        else:
            trained = (f"scripted Franka demos from LIBERO's init states 0-{self.c.demos - 1} ({demos} succeeded): "
                       f"evaluated trials 0-{min(self.c.trials, self.c.demos) - 1} were training scenes")
        return (f"## Data\n\n- Trained on: {trained}.\n- Evaluated on: LIBERO's fixed init states, paired trials 0-{self.c.trials - 1} "
                f"of each task, on {self.c.robots}.\n")

    def stage_hub(self) -> None:
        from .hub import HubRelease

        release = HubRelease(self.c.hub_prefix, self.paths["dataset"], self.checkpoint("skelwam"), self.checkpoint("skelwam", "a"),
                             self.paths["report"], self.c.tasks)
        if self.c.hub_dry_run:
            release.stage(self.paths["hub"])
            print(f"[hub] dry run: what would be uploaded is staged in {self.paths['hub']}")
            return
        release.push()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="skelwam-pipeline", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    d = PipelineConfig(output_dir=Path("outputs/demo"))
    p.add_argument("--output-dir", type=Path, default=d.output_dir)
    p.add_argument("--tasks", default=d.tasks, help="LIBERO-Cross10 tasks (keys, groups, 'all'; comma-separated)")
    p.add_argument("--demos", type=int, default=d.demos, help="scripted attempts per task")
    p.add_argument("--scenes", choices=("sampled", "init_state"), default=d.scenes,
                   help="where the demos are recorded: sampled scenes (default; held out from evaluation) or the init states")
    p.add_argument("--image-size", type=int, default=d.image_size)
    p.add_argument("--preset", default=d.preset, help="policy_configs preset: skelwam_tiny (tests, make demo), skelwam_small "
                   "(the CPU recipe: fitted view autoencoder, experts of width 128, cosine schedule; its own steps are "
                   "--steps-a 2000 --steps-b 12000 --batch-size 16) or skelwam (paper size)")
    p.add_argument("--steps-a", type=int, default=d.steps_a)
    p.add_argument("--steps-b", type=int, default=d.steps_b)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--num-workers", type=int, default=None,
                   help="lerobot-train's data-loader workers (default: the cores per training job less one, at most 4; "
                        f"{d.num_workers} here)")
    p.add_argument("--robots", default=d.robots, help="evaluated arms, comma-separated, or 'all'")
    p.add_argument("--trials", type=int, default=d.trials, help="paired trials per (robot, task)")
    p.add_argument("--episode-length", type=int, default=d.episode_length, help="0: LIBERO's per-suite length")
    p.add_argument("--n-action-steps", type=int, default=d.n_action_steps,
                   help="states of each chunk SkelWAM executes before replanning at evaluation (0: the checkpoint's)")
    p.add_argument("--train-jobs", type=int, default=d.train_jobs, help="methods trained at once (up to one per core)")
    p.add_argument("--launcher", choices=LAUNCHERS, default=d.launcher,
                   help="accelerate: each lerobot-train through `accelerate launch` (multi-GPU DDP; gloo ranks on CPU)")
    p.add_argument("--num-processes", type=int, default=d.num_processes,
                   help="ranks of an accelerate run, one per GPU; --batch-size is per rank (effective: batch x ranks)")
    p.add_argument("--checkpoints", type=int, default=d.checkpoints,
                   help="checkpoints per training run (an interrupted run resumes from its last one)")
    p.add_argument("--eval-samples", type=int, default=d.eval_samples,
                   help="held-out frames in each validation-loss pass (0: all of the held-out episodes)")
    p.add_argument("--eval-jobs", type=int, default=d.eval_jobs, help="lerobot-eval cells at once (up to one per core)")
    p.add_argument("--videos", type=int, default=d.videos)
    p.add_argument("--device", default=d.device)
    p.add_argument("--repo-id", default=d.repo_id, help="the dataset's repo id (local unless pushed)")
    p.add_argument("--methods", default=",".join(d.methods), help=f"comma-separated subset of {','.join(METHODS)}")
    p.add_argument("--hub-prefix", help="push the dataset (<prefix>-dataset) and SkelWAM checkpoint (<prefix>-policy)")
    p.add_argument("--hub-dry-run", action="store_true", help="stage the Hub uploads without uploading")
    p.add_argument("--stages", default=",".join(STAGES), help=f"comma-separated subset of {','.join(STAGES)}")
    return p


def main(argv: list[str] | None = None) -> None:
    args = _parser().parse_args(argv)
    lists = {}
    for name, known in (("stages", STAGES), ("methods", METHODS)):
        lists[name] = tuple(s.strip() for s in getattr(args, name).split(",") if s.strip())
        unknown = [s for s in lists[name] if s not in known]
        if unknown:
            raise SystemExit(f"skelwam-pipeline: unknown {name} {unknown}; choose from {known}")
    if "skelwam" not in lists["methods"] and args.hub_prefix:
        raise SystemExit("skelwam-pipeline: --hub-prefix pushes the SkelWAM checkpoint: keep skelwam in --methods")
    fields = {k: v for k, v in vars(args).items() if k not in lists}
    out = Pipeline(PipelineConfig(**fields, **lists)).run()
    print(f"pipeline output: {out.resolve()}")


if __name__ == "__main__":
    main()

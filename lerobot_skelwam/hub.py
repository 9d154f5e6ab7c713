"""What ``skelwam-pipeline --hub-prefix <user/name>`` puts on the Hub, through LeRobot's own functions:

- ``<name>-dataset``: the canonical LeRobotDataset, by ``LeRobotDataset.push_to_hub`` (LeRobot's
  dataset card with the converter's text);
- ``<name>-policy``: the Stage B checkpoint, by ``PreTrainedPolicy.push_model_to_hub`` (weights, config,
  train config, LeRobot's model card with SkelWAM's section, the source and the evaluation table), its
  processors by their ``push_to_hub``, and the report's ``eval_report.json``.

A dry run writes the same files under ``hub/dataset`` and ``hub/policy`` with the same savers and cards.
"""

from __future__ import annotations

import json
import re
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

from .dataset_metadata import RENDER_PROFILE_KEY, read_dataset_metadata
from .embodiments import SOURCE_EMBODIMENT, load_embodiment

EVAL_REPORT = "eval_report.json"


def repo_ids(prefix: str) -> tuple[str, str]:
    """(dataset repo, policy repo) of a Hub prefix ``user/name``."""
    if prefix.count("/") != 1 or not all(prefix.split("/")):
        raise ValueError(f"--hub-prefix must look like user/name, got {prefix!r}")
    return f"{prefix}-dataset", f"{prefix}-policy"


def _train_summary(checkpoint: Path) -> str:
    config = json.loads((checkpoint / "train_config.json").read_text())
    return f"  - **Stage {config['policy']['stage']}:** {config['steps']} steps, batch {config['batch_size']}"


def _nested(markdown: str) -> str:
    """``markdown`` with every heading one level deeper (the report under the card's own heading)."""
    return re.sub(r"^(#+) ", r"#\1 ", markdown, flags=re.MULTILINE)


@contextmanager
def _offline_card_validation():
    """LeRobot's ``generate_model_card`` ends with ``card.validate()``, a POST to huggingface.co's YAML
    checker; a dry run writes the same card without it."""
    from huggingface_hub import ModelCard

    with mock.patch.object(ModelCard, "validate", lambda self, repo_type=None: None):
        yield


@dataclass
class HubRelease:
    """The pipeline's dataset and SkelWAM checkpoint, with the report that goes on the policy's card."""

    prefix: str
    dataset_root: Path
    checkpoint: Path  # Stage B's pretrained_model folder
    stage_a_checkpoint: Path
    report_dir: Path  # report.md and report.json
    tasks: str

    def __post_init__(self):
        self.dataset_repo, self.policy_repo = repo_ids(self.prefix)

    def _dataset_card_text(self) -> tuple[str, list[str]]:
        from .dataset_converters.convert_libero import TAGS, card_texts

        profile = read_dataset_metadata(self.dataset_root).get(RENDER_PROFILE_KEY)
        return (card_texts(profile) if profile else card_texts())["canonical"], TAGS

    def _policy(self):
        """(policy, its train config, its processors, the dataset's metadata), ready to push to ``policy_repo``."""
        from lerobot.configs.train import TrainPipelineConfig
        from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        from lerobot.utils.import_utils import register_third_party_plugins

        register_third_party_plugins()  # the policy type in train_config.json, as lerobot-train finds it
        cfg = TrainPipelineConfig.from_pretrained(self.checkpoint)
        cfg.dataset.repo_id = self.dataset_repo
        policy = get_policy_class(cfg.policy.type).from_pretrained(self.checkpoint)
        policy.config.repo_id = self.policy_repo
        source = load_embodiment(SOURCE_EMBODIMENT).display_name
        policy.card_sections = [
            f"- **Source robot:** {source}, LIBERO-Cross10 tasks `{self.tasks}`, dataset "
            f"[{self.dataset_repo}](https://huggingface.co/datasets/{self.dataset_repo}); only its demonstrations were trained on.",
            "- **Training stages:**", _train_summary(self.stage_a_checkpoint), _train_summary(self.checkpoint), "",
            "## Evaluation (LIBERO-Cross10, zero-shot, paired trials)", "",
            _nested((self.report_dir / "report.md").read_text().strip()),
        ]
        processors = make_pre_post_processors(policy.config, pretrained_path=str(self.checkpoint))
        meta = LeRobotDatasetMetadata(self.dataset_repo, root=self.dataset_root)
        return policy, cfg, processors, meta

    def push(self) -> None:
        """Upload the dataset and the policy (repos created as needed)."""
        from huggingface_hub import HfApi

        from .dataset_converters.canonical_dataset import push

        text, tags = self._dataset_card_text()
        push(self.dataset_repo, self.dataset_root, text, tags)
        print(f"[hub] dataset pushed to https://huggingface.co/datasets/{self.dataset_repo}")
        policy, cfg, processors, meta = self._policy()
        policy.push_model_to_hub(cfg, dataset_meta=meta)
        for processor in processors:
            processor.push_to_hub(self.policy_repo)
        HfApi().upload_file(path_or_fileobj=self.report_dir / "report.json", path_in_repo=EVAL_REPORT, repo_id=self.policy_repo)
        print(f"[hub] policy pushed to https://huggingface.co/{self.policy_repo}")

    def stage(self, hub_dir: Path) -> tuple[Path, Path]:
        """Write what ``push`` uploads into ``hub_dir/dataset`` and ``hub_dir/policy``, offline."""
        from lerobot.datasets.utils import create_lerobot_dataset_card

        shutil.rmtree(hub_dir, ignore_errors=True)
        dataset_dir, policy_dir = hub_dir / "dataset", hub_dir / "policy"
        shutil.copytree(self.dataset_root, dataset_dir, ignore=shutil.ignore_patterns("images"))
        policy, cfg, processors, meta = self._policy()
        text, tags = self._dataset_card_text()
        create_lerobot_dataset_card(tags=tags, dataset_info=meta.info, license="apache-2.0", repo_id=self.dataset_repo,
                                    dataset_description=text).save(str(dataset_dir / "README.md"))
        policy.save_pretrained(policy_dir)
        with _offline_card_validation():
            card = policy.generate_model_card(self.dataset_repo, policy.config.type, policy.config.license, policy.config.tags,
                                              cfg=cfg, dataset_meta=meta)
        card.save(str(policy_dir / "README.md"))
        cfg.save_pretrained(policy_dir)
        for processor in processors:
            processor.save_pretrained(policy_dir)
        shutil.copy2(self.report_dir / "report.json", policy_dir / EVAL_REPORT)
        return dataset_dir, policy_dir

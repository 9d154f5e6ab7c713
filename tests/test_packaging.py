"""The plugin is visible to LeRobot's CLIs, and a plain (non-editable) wheel carries its data."""

import importlib.metadata
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def test_distribution_name_is_one_lerobot_discovers():
    dist = importlib.metadata.distribution("lerobot_policy_skelwam")
    assert dist.metadata["Name"] == "lerobot_policy_skelwam"  # imported by LeRobot as a module of this name


def test_lerobot_eval_starts_with_the_plugin_imported():
    """lerobot-eval is the one CLI that configures logging before it discovers plugins, so it names the
    plugin it imported. (lerobot-train, lerobot-eval, lerobot-record and lerobot-rollout run with the
    plugin's types in test_pipeline.py and tests/robots/, which check that no plugin failed to import there too.)"""
    out = subprocess.run([str(BIN / "lerobot-eval"), "--help"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Could not import third-party plugin" not in out.stdout + out.stderr
    assert "Imported third-party plugin: lerobot_policy_skelwam" in out.stdout + out.stderr


@pytest.mark.slow
def test_plain_wheel_ships_robot_and_policy_configs_and_works_outside_the_source_tree(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path / "dist"), str(REPO)],
        check=True, capture_output=True,
    )
    (wheel,) = (tmp_path / "dist").glob("lerobot_policy_skelwam-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    yamls = sorted(Path(n).name for n in names if n.startswith("lerobot_skelwam/robot_configs/") and n.endswith(".yaml"))
    assert len(yamls) == 14 and "parallel_jaw.yaml" in yamls
    calibrations = sorted(Path(n).stem for n in names if n.startswith("lerobot_skelwam/robot_configs/calibration/") and n.endswith(".yaml"))
    assert calibrations == ["feagine_a03", "jaka_mini2"]
    assert "lerobot_policy_skelwam.py" in names
    assert {"lerobot_skelwam/dataset_converters/convert_libero.py", "lerobot_skelwam/dataset_converters/convert_teleop.py",
            "lerobot_skelwam/dataset_converters/scripted_expert.py", "lerobot_skelwam/robots/jaka_mini2/jaka_mini2.py",
            "lerobot_skelwam/robots/feagine_a03/feagine_a03.py",
            "lerobot_skelwam/teleoperators/jaka_mini2_drag/jaka_mini2_drag.py"} <= set(names)
    presets = sorted(Path(n).stem for n in names if n.startswith("lerobot_skelwam/policy_configs/") and n.endswith(".json"))
    assert presets == ["skelwam_small_stage_a", "skelwam_small_stage_b", "skelwam_stage_a", "skelwam_stage_b", "skelwam_tiny_stage_a",
                       "skelwam_tiny_stage_b"]
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)], check=True, capture_output=True)
    code = (
        "import lerobot_skelwam as s; print(s.__file__); "
        "print(len(s.embodiment_names())); print(s.load_embodiment('jaka_mini2').canonical_state(s.load_embodiment('jaka_mini2').home, 1.0).shape); "
        "print(s.SkelWAMConfig.from_preset('skelwam_tiny_stage_b').stage); "
        "from lerobot_skelwam.vision import load_calibration; print(load_calibration('jaka_mini2').camera('external').camera.width)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env={**__import__("os").environ, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, check=True)
    file, count, shape, stage, width = out.stdout.strip().splitlines()[-5:]
    assert file.startswith(str(site)) and count == "11" and shape == "torch.Size([25])" and stage == "B" and width == "640"


def test_importing_the_package_loads_no_policy_or_lerobot_stack_and_plugin_discovery_registers_every_type():
    light = "import sys, lerobot_skelwam; print(sorted(m for m in ('torch', 'diffusers', 'lerobot', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", light], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout  # names load on first use (benchmarks/bench_import.py times it)
    # LeRobot's own plugin discovery (what its CLIs run) imports the package and registers every type
    full = (
        "import sys; from lerobot.utils.import_utils import register_third_party_plugins; register_third_party_plugins(); "
        "print('lerobot_skelwam' in sys.modules); "
        "from lerobot.configs.policies import PreTrainedConfig; from lerobot.envs.configs import EnvConfig; "
        "from lerobot.robots.config import RobotConfig; from lerobot.teleoperators.config import TeleoperatorConfig; "
        "print(PreTrainedConfig.get_choice_class('skelwam').__name__, EnvConfig.get_choice_class('libero_cross10').__name__, "
        "RobotConfig.get_choice_class('jaka_mini2').__name__, RobotConfig.get_choice_class('feagine_a03').__name__, "
        "TeleoperatorConfig.get_choice_class('jaka_mini2_drag').__name__)"
    )
    out = subprocess.run([sys.executable, "-c", full], capture_output=True, text=True, check=True)
    assert "Could not import third-party plugin" not in out.stdout + out.stderr
    discovered, types = out.stdout.strip().splitlines()[-2:]
    assert discovered == "True", out.stderr
    assert types.split() == ["SkelWAMConfig", "LiberoCross10EnvConfig", "JakaMini2Config", "FeagineA03Config", "JakaMini2DragConfig"]

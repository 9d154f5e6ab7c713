"""The JAKA mini2 through LeRobot's own CLIs against its simulated controller: drag-teach recording with
lerobot-record (then lerobot-replay, and the teleoperation converter), and a tiny SkelWAM checkpoint
deployed with lerobot-rollout through the skeleton interface."""

import time

import pytest
import torch

from lerobot_skelwam.dataset_converters.convert_teleop import convert
from lerobot_skelwam.policies.skelwam import SkelWAMConfig
from lerobot_skelwam.robots.jaka_mini2.jaka_client import JakaClient
from lerobot_skelwam.robots.jaka_mini2.jaka_protocol import SERVO_CYCLE_S

from .sim_processes import TASK, rollout_cli, run_cli, sim_jaka_process, zmq_cameras


def _settled_joints(client: JakaClient, timeout_s: float = 10.0) -> tuple[float, ...]:
    """The arm's joints once it has stopped: a state unchanged (1e-9 rad) over ten controller cycles."""
    deadline = time.monotonic() + timeout_s
    previous = client.state().joints
    while time.monotonic() < deadline:
        time.sleep(10 * SERVO_CYCLE_S)
        current = client.state().joints
        if max(abs(a - b) for a, b in zip(current, previous)) < 1e-9:
            return current
        previous = current
    raise AssertionError(f"the arm did not settle within {timeout_s} s")


@pytest.mark.slow
def test_lerobot_record_drag_teach_then_teleop_converter(tmp_path):
    root = tmp_path / "recording"
    with sim_jaka_process(5, "--free-drive") as ports:  # the operator holds free drive through the recording
        run_cli(
            "lerobot-record", "--robot.type=jaka_mini2", "--robot.host=127.0.0.1",
            f"--robot.command_port={ports['command_port']}", f"--robot.state_port={ports['state_port']}",
            "--robot.drag_teach=true", f"--robot.cameras={zmq_cameras(ports['camera_port'], fps=5)}",
            "--robot.camera_max_age_ms=3000",  # software-rendered cameras lag on a loaded 2-core machine
            "--teleop.type=jaka_mini2_drag", "--teleop.host=127.0.0.1", f"--teleop.state_port={ports['state_port']}",
            "--dataset.repo_id=local/jaka_drag", f"--dataset.root={root}", "--dataset.num_episodes=2",
            "--dataset.episode_time_s=2", "--dataset.reset_time_s=0", "--dataset.fps=10", f"--dataset.single_task={TASK}",
            "--dataset.push_to_hub=false", "--play_sounds=false", "--display_data=false",
        )
        # lerobot-replay streams episode 1's recorded joints back to the (no longer guided) arm
        run_cli("lerobot-replay", "--robot.type=jaka_mini2", "--robot.host=127.0.0.1",
                f"--robot.command_port={ports['command_port']}", f"--robot.state_port={ports['state_port']}",
                "--robot.max_joint_step_rad=0.3", "--dataset.repo_id=local/jaka_drag", f"--dataset.root={root}",
                "--dataset.episode=1", "--play_sounds=false")
        client = JakaClient("127.0.0.1", state_port=ports["state_port"], command=False)
        client.connect()
        replayed = torch.tensor(_settled_joints(client))
        client.close()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    recording = LeRobotDataset("local/jaka_drag", root=root)
    assert recording.num_episodes == 2 and recording.num_frames >= 30
    names = recording.meta.features["observation.state"]["names"]
    assert names == [f"joint_{i}.pos" for i in range(1, 7)] + ["jaw.pos"]
    states = torch.stack([recording[i]["observation.state"] for i in range(recording.num_frames)])
    actions = torch.stack([recording[i]["action"] for i in range(recording.num_frames)])
    # drag teaching: the actions are the measured joints, read by the teleoperator after observation t and
    # before observation t + 1 (however long the loop's step took): each lies between the two states
    episode = torch.tensor([recording[i]["episode_index"] for i in range(recording.num_frames)])
    inner = torch.nonzero(episode[1:] == episode[:-1]).reshape(-1)
    low, high = torch.minimum(states[inner], states[inner + 1]), torch.maximum(states[inner], states[inner + 1])
    outside = torch.clamp(low - actions[inner], min=0) + torch.clamp(actions[inner] - high, min=0)
    assert float(outside[:, :6].max()) < 0.015  # two clients: a few stream periods apart
    # the jaw, read by the other client, can flip a few stream periods before this one sees it: it is one of the
    # states t, t + 1 or t + 2 (within the episode)
    after = torch.where(episode[torch.clamp(inner + 2, max=len(episode) - 1)] == episode[inner],
                        torch.clamp(inner + 2, max=len(episode) - 1), inner + 1)
    jaw_seen = torch.stack([states[inner, 6], states[inner + 1, 6], states[after, 6]])
    assert bool((jaw_seen == actions[inner, 6]).any(dim=0).all())
    assert float(states[:, :6].std(dim=0).max()) > 0.02 and set(states[:, 6].tolist()) == {-1.0, 1.0}  # guided, jaw used
    last = recording.meta.episodes["dataset_to_index"][1] - 1
    assert float((replayed - actions[last, :6]).abs().max()) < 0.02  # the replay ended where the demo ended

    out = convert("local/jaka_drag", root, "jaka_mini2", tmp_path / "canonical", image_size=64, progress=False)
    canonical = LeRobotDataset("local/jaka_drag_canonical", root=out)
    assert canonical.num_episodes == 2 and canonical.num_frames == recording.num_frames
    assert canonical[0]["observation.state"].shape == (25,)


@pytest.mark.slow
def test_lerobot_rollout_skelwam_on_simulated_jaka_mini2(tiny_checkpoint):
    with sim_jaka_process(camera_fps=5) as ports:
        stats = rollout_cli(tiny_checkpoint, "--robot.type=jaka_mini2", "--robot.host=127.0.0.1",
                            f"--robot.command_port={ports['command_port']}", f"--robot.state_port={ports['state_port']}",
                            f"--robot.cameras={zmq_cameras(ports['camera_port'], fps=5)}", duration=8)
    assert stats["actions"] > SkelWAMConfig().n_action_steps  # it ran past the first chunk: replanned
    assert sum(v for k, v in stats.items() if k.startswith("decode_")) == stats["actions"]  # every one decoded by Placo

"""The Feagine A03 through LeRobot's own CLI: a tiny SkelWAM checkpoint deployed with lerobot-rollout on
the simulated continuum arm, through the skeleton interface and the PCC decoder."""

import pytest

from lerobot_skelwam.policies.skelwam import SkelWAMConfig

from .sim_processes import free_port, rollout_cli, zmq_cameras


@pytest.mark.slow
def test_lerobot_rollout_skelwam_on_simulated_feagine_a03(tiny_checkpoint):
    port = free_port()
    stats = rollout_cli(tiny_checkpoint, "--robot.type=feagine_a03", f"--robot.sim_camera_port={port}",
                        "--robot.sim_camera_fps=2", f"--robot.cameras={zmq_cameras(port, fps=2)}", duration=14)
    assert stats["actions"] > SkelWAMConfig().n_action_steps  # it ran past the first chunk: replanned (however fast the machine)
    assert sum(v for k, v in stats.items() if k.startswith("decode_")) == stats["actions"]  # every one decoded by PCC

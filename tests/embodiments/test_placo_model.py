"""Placo loads the same kinematic description and agrees with the project's FK."""

import numpy as np

from lerobot_skelwam.embodiments.model import SITE_TCP


def test_placo_tcp_equals_fk(embodiment, generator):
    e = embodiment
    robot = e.placo_robot()
    x = e.random_configurations(10, generator)
    p, R = e.tcp_pose(x)
    for i in range(10):
        for name, value in zip(e.kinematic_joint_names, e.kinematic_joint_positions(x[i]).tolist()):
            robot.set_joint(name, value)
        robot.update_kinematics()
        T = robot.get_T_world_frame(SITE_TCP)
        assert np.abs(T[:3, 3] - p[i].numpy()).max() < 1e-6
        assert np.abs(T[:3, :3] - R[i].numpy()).max() < 1e-6

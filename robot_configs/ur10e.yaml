name: ur10e
display_name: Universal Robots UR10e
group: industrial
model:
  source: menagerie
  robot: universal_robots_ur10e
  entry: ur10e
  base_body: base
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
# UR10e datasheet: base and shoulder 120 deg/s, elbow and wrists 180 deg/s.
velocity_limits: [2.0944, 2.0944, 3.1416, 3.1416, 3.1416, 3.1416]
home: [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
flange: {body: wrist_3_link, pos: [0, 0.1, 0], quat: [-1, 1, 0, 0]}
gripper: {type: shared}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-17, experiments/mount_search.py): of the
# searched mounts this one reaches the Panda's start TCP pose and the scripted demos' TCP poses of every task
# within the joint limits; worst-task 5th-percentile limit margin 0.56 rad, slow-down
# 1.00. A riser is not modelled as a body.
simulation:
  mount: {pos: [0.00, 0.0, 0.00]}

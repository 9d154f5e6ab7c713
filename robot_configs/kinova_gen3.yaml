name: kinova_gen3
display_name: Kinova Gen3 (7-DoF)
group: redundant
model:
  source: menagerie
  robot: kinova_gen3
  entry: gen3
  base_body: base_link
arm_joints: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
# Joints 1, 3, 5, 7 are continuous in the model; the registry bounds them to one turn each way.
unlimited_joint_range: [-6.2832, 6.2832]
# Kinova Gen3 user guide: large actuators 79.6 deg/s, small actuators 69.9 deg/s.
velocity_limits: [1.3963, 1.3963, 1.3963, 1.3963, 1.2218, 1.2218, 1.2218]
home: [0.0, 0.26179939, 3.14159265, -2.26892803, 0.0, 0.95993109, 1.57079633]
# The Menagerie model's interface site (pinch_site) is the tool flange.
flange: {body: bracelet_link, pos: [0, 0, -0.061525], quat: [0, 1, 0, 0]}
gripper: {type: shared}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-17, experiments/mount_search.py): of the
# searched mounts this one reaches the Panda's start TCP pose and the scripted demos' TCP poses of every task
# within the joint limits; worst-task 5th-percentile limit margin 0.29 rad, slow-down
# 1.26. A riser is not modelled as a body.
simulation:
  mount: {pos: [0.10, 0.0, 0.00]}

name: flexiv_rizon4
display_name: Flexiv Rizon 4
group: redundant
model:
  source: menagerie
  robot: flexiv_rizon4
  entry: flexiv_rizon4
  base_body: base
arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
# Flexiv Rizon 4 published joint speeds, rad/s.
velocity_limits: [2.0944, 2.0944, 2.4435, 2.4435, 4.8869, 4.8869, 4.8869]
home: [0.0, -0.6981, 0.0, 1.5708, 0.0, 0.6981, 0.0]
# ASSUMPTION: the Menagerie model has no flange site; Flexiv's description puts the flange
# 0.081 m along link7's z axis.
flange: {body: link7, pos: [0, 0, 0.081], quat: [1, 0, 0, 0]}
gripper: {type: shared}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-17, experiments/mount_search.py): of the
# searched mounts this one reaches the Panda's start TCP pose and the scripted demos' TCP poses of every task
# within the joint limits; worst-task 5th-percentile limit margin 0.20 rad, slow-down
# 1.00. A riser is not modelled as a body.
simulation:
  mount: {pos: [0.00, 0.0, 0.20]}

name: viperx_300s
display_name: Trossen ViperX 300 6DOF
group: lightweight
model:
  source: menagerie
  robot: trossen_vx300s
  entry: vx300s
  base_body: base_link
arm_joints: [waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate]
# Interbotix description: 3.14 rad/s on every joint.
velocity_limits: [3.1416, 3.1416, 3.1416, 3.1416, 3.1416, 3.1416]
home: [0.0, -0.96, 1.16, 0.0, -0.3, 0.0]
flange: {body: gripper_link, pos: [0, 0, 0], quat: [1, 0, 0, 0]}
gripper:
  type: native
  joints: [left_finger, right_finger]
  stroke: 0.072
  # ASSUMPTION (2026-12-23): grip pads 7 mm thick on each finger's face. The model's bare fingers stop
  # 15 mm apart at their closed limit (0.021 m each), so a bowl's rim passed between them; with the pads
  # the closed gap is 1 mm (the Panda's fingers close to touching).
  pad_thickness: 0.007
  # ASSUMPTION (2026-12-23): the closing command targets 0.01 m past the closed limit. A rim stops the
  # padded fingers 6 mm from closed, where the model's servo (300 N/m, target the closed limit) squeezed
  # with 1.8 N and the bowl slid out as it rose; with the overshoot 4.7 N (cross_spatial_0 demo 0).
  close_overshoot: 0.01
  # Between the fingers 9.2 mm inside the fingertips (as LIBERO's Panda's TCP is), 0.1272 m along
  # gripper_link's x (approach; the model's pinch site is at 0.1 m); fingers travel along y. TCP z = link x,
  # TCP x = link z (so that the Panda's start orientation puts wrist_rotate mid-range: with TCP x =
  # -link z it sat on its -pi limit).
  tcp: {body: gripper_link, pos: [0.1272, 0, 0], quat: [0, 0.7071068, 0, 0.7071068]}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-17, experiments/mount_search.py): of the
# searched mounts this one reaches the Panda's start TCP pose and the scripted demos' TCP poses of every task
# within the joint limits; worst-task 5th-percentile limit margin 0.43 rad, slow-down
# 1.00. A riser is not modelled as a body.
simulation:
  mount: {pos: [0.30, 0.0, 0.10]}

name: xarm7
display_name: UFACTORY xArm7
group: redundant
model:
  source: menagerie
  robot: ufactory_xarm7
  entry: xarm7
  base_body: link_base
arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
# xArm7 datasheet: 180 deg/s on every joint.
velocity_limits: [3.1416, 3.1416, 3.1416, 3.1416, 3.1416, 3.1416, 3.1416]
home: [0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0]
flange: {body: link7, pos: [0, 0, 0], quat: [1, 0, 0, 0]}
gripper:
  type: native
  joints: [left_driver_joint, right_driver_joint]
  stroke: 0.085
  open_ctrl: lower         # the tendon actuator closes the jaw towards 255
  # ASSUMPTION (2026-12-23): grip pads 4 mm thick on the finger pads' faces. With the bare pads the
  # linkage fingers, which sweep along the approach as they close, met a bowl's rim with one fingertip's
  # edge and the other finger 23 mm higher, and the bowl slipped out as it rose (cross_spatial_0 demo 0,
  # contacts per step); with the pads the fingers meet it earlier in their sweep and hold it.
  pad_thickness: 0.004
  # Fingers travel along y. The TCP lies 9.2 mm inside the fingertips, as LIBERO's Panda's does (its
  # collision geoms reach 9.2 mm past its TCP along the approach), so the skeleton's TCP means the same
  # contact geometry on every gripper; the model's link_tcp site (0.172 m) is 1.2 mm inside them.
  tcp: {body: xarm_gripper_base_link, pos: [0, 0, 0.164], quat: [1, 0, 0, 0]}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-17, experiments/mount_search.py): of the
# searched mounts this one reaches the Panda's start TCP pose and the scripted demos' TCP poses of every task
# within the joint limits; worst-task 5th-percentile limit margin 0.51 rad, slow-down
# 1.00. A riser is not modelled as a body.
simulation:
  mount: {pos: [0.10, 0.0, 0.00]}

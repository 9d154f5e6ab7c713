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
  # The model's pinch site, 0.1 m along gripper_link's x (approach); fingers travel along y. TCP z = link x.
  tcp: {body: gripper_link, pos: [0.1, 0, 0], quat: [0.7071068, 0, 0.7071068, 0]}
# LIBERO-Cross10 installation. ASSUMPTION: from the Panda's mount the ViperX reaches the Panda's
# initial TCP but cannot move 8 cm from it in every direction; 0.10 m closer on a 0.05 m riser it
# can, 0.76 rad from every joint limit.
simulation:
  mount: {pos: [0.10, 0.0, 0.05]}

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
  # The model's link_tcp site (between the finger pads); fingers travel along y.
  tcp: {body: xarm_gripper_base_link, pos: [0, 0, 0.172], quat: [1, 0, 0, 0]}

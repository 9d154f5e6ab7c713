# Franka Emika Panda: the source embodiment (LIBERO records with it).
name: panda
display_name: Franka Emika Panda
group: source
model:
  source: menagerie
  robot: franka_emika_panda
  entry: panda
  base_body: link0
arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
# Franka datasheet, rad/s.
velocity_limits: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
flange: {body: link7, pos: [0, 0, 0.107], quat: [1, 0, 0, 0]}
gripper:
  type: native
  joints: [finger_joint1, finger_joint2]
  stroke: 0.08            # metres, fully open minus fully closed
  # TCP = LIBERO's PandaGripper grip_site: 0.1065 + 0.097 = 0.2035 m along link7 z, axes of the hand
  # (fingers travel along y).
  tcp: {body: link7, pos: [0, 0, 0.2035], quat: [0.9238795, 0, 0, -0.3826834]}

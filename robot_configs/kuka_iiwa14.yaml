name: kuka_iiwa14
display_name: KUKA LBR iiwa 14 R820
group: redundant
model:
  source: menagerie
  robot: kuka_iiwa_14
  entry: iiwa14
  base_body: base
arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
# KUKA LBR iiwa 14 R820 datasheet: 85, 85, 100, 75, 130, 135, 135 deg/s.
velocity_limits: [1.4835, 1.4835, 1.7453, 1.309, 2.2689, 2.3562, 2.3562]
home: [0.0, 0.785398, 0.0, -1.5708, 0.0, 0.785398, 0.0]
flange: {body: link7, pos: [0, 0, 0.045], quat: [1, 0, 0, 0]}
gripper: {type: shared}

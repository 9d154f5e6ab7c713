name: ur5e
display_name: Universal Robots UR5e
group: industrial
model:
  source: menagerie
  robot: universal_robots_ur5e
  entry: ur5e
  base_body: base
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
# UR5e datasheet: 180 deg/s on every joint.
velocity_limits: [3.1416, 3.1416, 3.1416, 3.1416, 3.1416, 3.1416]
home: [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
flange: {body: wrist_3_link, pos: [0, 0.1, 0], quat: [-1, 1, 0, 0]}
gripper: {type: shared}

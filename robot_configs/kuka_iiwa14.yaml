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
# The shared gripper is mounted turned by pi about the flange axis, so that the Panda's start
# orientation puts joint7 mid-range (unturned it sat 0.33 rad from its limit).
flange: {body: link7, pos: [0, 0, 0.045], quat: [0, 0, 0, 1]}
gripper: {type: shared}
# LIBERO-Cross10 installation. ASSUMPTION (2026-12-24, experiments/mount_search.py): of the
# searched mounts this one reaches no more than 81.2% of the scripted demos' TCP poses of its worst task
# within the joint limits; worst-task 5th-percentile limit margin 0.00 rad, slow-down
# 2.08. A riser is not modelled as a body.
simulation:
  mount: {pos: [-0.050, 0.000, 0.000]}

name: arx_l5
display_name: ARX L5
group: lightweight
model:
  source: menagerie
  robot: arx_l5
  entry: arx_l5
  base_body: base_link
arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6]
# ASSUMPTION: no public datasheet figure; 3.0 rad/s on every joint.
velocity_limits: [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
home: [0.0, 0.251, 0.314, 0.0, 0.0, 0.0]
flange: {body: link6, pos: [0, 0, 0], quat: [1, 0, 0, 0]}
gripper:
  type: native
  joints: [joint7, joint8]
  stroke: 0.088
  # ASSUMPTION: TCP between the finger pads, 0.137 m along link6's x (the approach axis);
  # fingers travel along y. TCP z = link6 x.
  tcp: {body: link6, pos: [0.137, 0, 0], quat: [0.7071068, 0, 0.7071068, 0]}
# LIBERO-Cross10 installation. ASSUMPTION: from the Panda's mount the ARX L5 misses the Panda's
# initial TCP by 50 mm; on a 0.15 m riser 0.20 m closer to the table it reaches it exactly,
# 0.39 rad from every joint limit.
simulation:
  mount: {pos: [0.20, 0.0, 0.15]}

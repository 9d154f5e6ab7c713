# Feagine A03 continuum arm. No public model gives its dimensions: every number below marked
# ASSUMPTION is ours. The public integration we know of drives it with two bending angles per
# section (three sections), a jaw command and a gripper roll, bend angles within about +-0.8 rad.
name: feagine_a03
display_name: Feagine A03 (continuum)
group: continuum
model:
  source: pcc
  base_length: 0.06                    # ASSUMPTION: metres, rigid mount below the first section
  section_lengths: [0.14, 0.14, 0.12]  # ASSUMPTION: metres, arc length of each section
  tool_length: 0.03                    # ASSUMPTION: metres, rigid roll stage between section 3 and the flange
  radius: 0.025                        # ASSUMPTION: metres, drawn/collision radius of the backbone
  sim_links_per_section: 4             # MuJoCo discretisation (exact at the nodes, see embodiments/continuum.py)
# Coordinates: [theta_x, theta_y] per section (radians, singularity-free two-angle form), then roll.
arm_joints: [s1_bend_x, s1_bend_y, s2_bend_x, s2_bend_y, s3_bend_x, s3_bend_y, roll]
position_limits: [[-0.8, 0.8], [-0.8, 0.8], [-0.8, 0.8], [-0.8, 0.8], [-0.8, 0.8], [-0.8, 0.8], [-3.1416, 3.1416]]
velocity_limits: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 3.0]   # ASSUMPTION: rad/s
home: [0.6, 0.0, 0.7, 0.0, 0.7, 0.0, 0.0]
flange: {body: tool, pos: [0, 0, 0], quat: [1, 0, 0, 0]}
gripper: {type: shared}
# LIBERO-Cross10 installation. ASSUMPTION: pointing up from the Panda's mount the arm cannot point
# its TCP down at the table (bends are limited to +-0.8 rad per section), and hanging base-down it
# cannot reach both the Panda's initial TCP (0.26 m above the base) and the table top. On the
# Panda's mount, 0.25 m up and tilted 2.0 rad forward-down (about y), it reaches the table and
# comes within 2.2 mm of the Panda's start (0.15 m up reaches it exactly but rests on the study
# scene's desk caddy).
simulation:
  mount: {pos: [0.0, 0.0, 0.25], rpy: [0.0, 2.0, 0.0]}

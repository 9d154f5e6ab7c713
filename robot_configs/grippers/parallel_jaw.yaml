# The shared parallel-jaw gripper, mounted on the flange of arms whose model has none.
# Primitive geometry; the TCP is the centre between the finger pads, z along the approach,
# fingers travel along y.
name: parallel_jaw
stroke: 0.08          # metres, total opening (each finger 0 .. stroke/2)
palm: {half_size: [0.03, 0.045, 0.025]}             # metres, box centred 0.025 m past the flange
finger: {half_size: [0.008, 0.006, 0.03], z: 0.08}  # metres; finger box centre along the approach
tcp_z: 0.10           # metres from the flange to the TCP
density: 800         # kg/m^3 of the primitive geometry (simulation only)

# Task of the 2-DOF planar master (arm.urdf).  It works in air: no hydrodynamic links.
medium: air
task:
  frame: handle
  axes: [x, z]
  q0: [0.4, -1.4]
links: {}

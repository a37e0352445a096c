# Task of the PHANToM-like 3-DOF master (arm.urdf).  It works in air: no hydrodynamic links.
medium: air
task:
  frame: handle
  axes: [x, y, z]
  q0: [0.0, -0.6, 1.6]          # rad: handle in front of the base, elbow bent
links: {}

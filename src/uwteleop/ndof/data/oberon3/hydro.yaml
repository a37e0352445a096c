# Hydrodynamics and task of the Oberon7-like 3-DOF arm (arm.urdf).
# Volumes: the 0.015564 m^3 of the whole Oberon7 (uuvsimulator/uuv_manipulators,
# oberon7_description/urdf/serial_arm.xacro and neighbours) less ~0.0005 m^3 for the base, split over
# the three links as cylinders: 0.0040 + 0.0065 + 0.0049 m^3 (rho V = 4.1 + 6.7 + 5.1 kg against link
# masses of 12, 14 and 13 kg: negatively buoyant).
# Cylinder formulas: UUV Simulator's HydrodynamicModel.cc (Schjolberg 1994) with its two bugs corrected
# (MODEL.md).  Ours: radii from the volumes, drag coefficients, linear drag, the posture.
medium: water
fluid_density: 1025.0
task:
  frame: tool
  axes: [x, y, z]
  q0: [0.0, -0.6, 1.8]         # rad: elbow well bent, away from the straight-arm singularity
links:
  link1:
    type: cylinder
    radius: 0.08
    length: 0.20
    axis: z
    center_of_buoyancy: [0.0, 0.0, 0.10]
    drag_coefficient: 1.0
    axial_drag_coefficient: 0.8
    linear_drag: [5.0, 5.0, 5.0, 0.5, 0.5, 0.5]
  link2:
    type: cylinder
    radius: 0.061
    length: 0.556
    axis: x
    center_of_buoyancy: [0.278, 0.0, 0.0]
    drag_coefficient: 1.0
    axial_drag_coefficient: 0.2
    linear_drag: [5.0, 5.0, 5.0, 0.5, 0.5, 0.5]
  link3:
    type: cylinder
    radius: 0.056
    length: 0.50
    axis: x
    center_of_buoyancy: [0.25, 0.0, 0.0]
    drag_coefficient: 1.0
    axial_drag_coefficient: 0.2
    linear_drag: [5.0, 5.0, 5.0, 0.5, 0.5, 0.5]

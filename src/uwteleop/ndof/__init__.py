"""n-DOF underwater manipulator teleoperation (issue 4): hydrodynamic arm, haptic master, task-space
ASMC, per-axis DOB.  See ``docs/ndof.md``."""

from __future__ import annotations

from .arm import Arm, Fluid, load_arm

__all__ = ["Arm", "Fluid", "load_arm"]

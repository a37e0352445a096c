"""n-DOF underwater manipulator teleoperation (issue 4): hydrodynamic arm, haptic master, task-space
ASMC, per-axis DOB.  See ``docs/ndof.md``.

    >>> from uwteleop import ndof
    >>> traj = ndof.simulate("oberon3-contact", **{"asmc.K_d": 2000.0})
    >>> traj.metrics["rms_pos_error"]

``FAMILY`` is the object the command line uses: ``FAMILY.scenarios`` (name -> description),
``FAMILY.resolve(name, config_file, overrides)``, ``FAMILY.simulate_config(cfg, name)``,
``FAMILY.figures(traj)``.
"""

from __future__ import annotations

from .arm import Arm, Fluid, load_arm
from .config import NdofConfig
from .scenarios import FAMILY, SCENARIOS, figures, resolve, simulate, simulate_config

__all__ = [
    "Arm",
    "Fluid",
    "load_arm",
    "NdofConfig",
    "FAMILY",
    "SCENARIOS",
    "figures",
    "resolve",
    "simulate",
    "simulate_config",
]

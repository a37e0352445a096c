"""The controllers for a user's own real-time loop: the deployable site controllers of
:mod:`uwteleop.deploy`, re-exported here.

    master = uwteleop.realtime.MasterController(cfg).activate()     # the operator's computer
    slave = uwteleop.realtime.SlaveController(cfg).activate()       # the vehicle's computer
    u_m, to_slave = master.update(t, x_m, v_m, f_h, from_slave, a_m=a_m)
    tau_s, to_master = slave.update(t, x_s, v_s, f_s, to_slave)

Each site checks every input, limits every command and has a fault state that names its cause, a
watchdog and a bumpless reset (docs/deployment.md); n-DOF arms: :class:`NdofMasterController`,
:class:`NdofSlaveController`.

``TeleopController`` (both controllers in one object over the ideal channel, with none of those
checks) was removed in the third wave (issue 21): NaN poisoned it for good, ``f_s = -1e9`` commanded
1e9 N and a wrong-length state crashed the process.  Importing it raises an ImportError that says
which controllers to use instead.
"""

from __future__ import annotations

from .deploy import (
    MasterController,
    NdofMasterController,
    NdofSlaveController,
    SiteLimits,
    SlaveController,
)

__all__ = ["MasterController", "SlaveController", "NdofMasterController", "NdofSlaveController",
           "SiteLimits"]

REMOVED = {"TeleopController": (
    "uwteleop.realtime.TeleopController was removed (it had no input checks, limits or fault state); "
    "use the site controllers: MasterController(cfg).activate() and SlaveController(cfg).activate(), "
    "one update() per sample each (uwteleop.deploy, docs/deployment.md)")}


def __getattr__(name: str):
    if name in REMOVED:
        raise ImportError(REMOVED[name], name=name)
    raise AttributeError(f"module 'uwteleop.realtime' has no attribute {name!r}")

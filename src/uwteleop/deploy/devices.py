"""The device side of a site: what the bridge reads sensors from and writes commands to.

A user who deploys on hardware implements :class:`MasterDevice` for the haptic device (its driver's
read and write) or :class:`SlavePlant` for the arm; the simulated ones are the first implementations:
:class:`SimMasterDevice` (operator + master as one body, Sec. 6) and :class:`SimSlavePlant` (slave and
environment, Sec. 6), integrated one control period per ``write`` by the simulator's own compiled
functions (:func:`uwteleop.blocks.master.master_body`, :func:`uwteleop.blocks.slave.slave_body`,
:func:`uwteleop.engine.step.rk4_period`) over the scenario's time-only signals.  Sensing follows the
simulator: ``read`` at t_k sees the state at t_k with the command of the last period still held.

n DOF: the same interface with arrays.  :class:`NdofMasterDevice` and :class:`NdofSlavePlant` (``n``
joints) read float64 arrays of shape (n,) -- joint positions [rad] and velocities [rad/s], the
task-space force of the handle's or the tool's force sensor [N] (and the master's joint accelerations
[rad/s^2]) -- and write the joint torques, shape (n,) [N m].  Their simulated implementations
:class:`SimNdofMasterDevice` and :class:`SimNdofSlavePlant` integrate the n-DOF simulator's compiled
plants (:func:`uwteleop.ndof.plant.master_period`, :func:`uwteleop.ndof.plant.slave_period`: RK4
substeps with the command held, as :mod:`uwteleop.ndof.engine` does).

Protocol, once per control period: ``read()`` -> controller -> ``write(command)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..blocks.master import master_body
from ..blocks.slave import slave_body
from ..engine import signals as S
from ..engine.step import G_H, rk4_period, signals_at
from ..errors import UwteleopError
from ..system import Config

__all__ = ["MasterDevice", "SlavePlant", "SimMasterDevice", "SimSlavePlant", "NdofMasterDevice",
           "NdofSlavePlant", "SimNdofMasterDevice", "SimNdofSlavePlant", "DEVICES", "PLANTS",
           "NDOF_DEVICES", "NDOF_PLANTS"]


class MasterDevice(ABC):
    """A master (haptic) device: position, velocity, acceleration and handle force in; force out."""

    def start(self) -> None:
        """Called once before the first read (power the actuator, zero the encoders ...)."""
        return None

    @abstractmethod
    def read(self) -> tuple[float, float, float, float]:
        """Sensors now: (x_m [m], v_m [m/s], f_h [N], a_m [m/s^2]); a_m may be 0.0 if not measured
        (then configure ``asmc.a_m_source = "filtered"``)."""

    @abstractmethod
    def write(self, u_m: float) -> None:
        """Apply the actuator force u_m [N] until the next write."""

    def stop(self) -> None:
        """Called once at the end: leave the actuator without force."""
        self.write(0.0)


class SlavePlant(ABC):
    """A slave arm (one joint): position, velocity and contact force in; torque out."""

    def start(self) -> None:
        """Called once before the first read."""
        return None

    @abstractmethod
    def read(self) -> tuple[float, float, float]:
        """Sensors now: (x_s [m], v_s [m/s], f_s [N])."""

    @abstractmethod
    def write(self, tau_s: float) -> None:
        """Apply the actuator effort tau_s [N] until the next write."""

    def stop(self) -> None:
        """Called once at the end: leave the actuator without effort."""
        self.write(0.0)


class _SimBody:
    """Shared by the two simulated devices: the scenario's signals and parameters, the sample count."""

    def __init__(self, cfg: Config, n_samples: int):
        from ..system import pack

        self.cfg = cfg
        self.n_samples = int(n_samples)
        pk = pack(cfg)
        self._po, self._pm, self._ps, self._pe = pk.po, pk.pm, pk.ps, pk.pe
        self._h = float(pk.grid[G_H])
        self._sig = S.signal_table(cfg, self.n_samples)
        self._substeps = cfg.sim.substeps
        self.k = 0                         # sample index: the device is at t = k T
        self._held = 0.0

    def _row(self) -> int:
        if self.k > self.n_samples:
            raise UwteleopError(f"simulated device: beyond its {self.n_samples} samples")
        return 2 * self._substeps * self.k


class SimMasterDevice(_SimBody, MasterDevice):
    """Operator hand + master device of the scenario, simulated (MODEL.md, Sec. 6).

    Parameters
    ----------
    cfg : Config
        The scenario's configuration (operator, master, sim sections).
    n_samples : int
        Periods it can run (its signal table is computed for them).
    """

    def __init__(self, cfg: Config, n_samples: int):
        super().__init__(cfg, n_samples)
        self.x_m, self.v_m = cfg.master.x0, cfg.master.v0

    def read(self):
        f_op, _, _, _, tau_dist, _ = signals_at(self._sig, self._row(), self._po, self._pm, self._ps)
        a_m, f_h = master_body(self.x_m, self.v_m, self._held, f_op, tau_dist, self._po, self._pm)
        return self.x_m, self.v_m, f_h, a_m

    def write(self, u_m):
        j = self._row()
        self._held = u_m
        # the slave of rk4_period is not used here (at rest, no input): the two bodies are uncoupled
        self.x_m, self.v_m, _, _ = rk4_period(self.x_m, self.v_m, 0.0, 0.0, u_m, 0.0, self._sig, j,
                                              self._substeps, self._h, self._po, self._pm, self._ps,
                                              self._pe)
        self.k += 1


class SimSlavePlant(_SimBody, SlavePlant):
    """Slave and environment of the scenario, simulated (eqs. 1-2 in 1-DOF form, Sec. 6).

    Parameters
    ----------
    cfg : Config
        The scenario's configuration (slave, environment, sim sections).
    n_samples : int
        Periods it can run.
    """

    def __init__(self, cfg: Config, n_samples: int):
        super().__init__(cfg, n_samples)
        self.x_s, self.v_s = cfg.slave.x0, cfg.slave.v0

    def read(self):
        _, m_ad, m_ad_dot, d, _, wall = signals_at(self._sig, self._row(), self._po, self._pm, self._ps)
        _, f_s = slave_body(self.x_s, self.v_s, self._held, m_ad, m_ad_dot, d, self._ps, self._pe, wall)
        return self.x_s, self.v_s, f_s

    def write(self, tau_s):
        j = self._row()
        self._held = tau_s
        # the master of rk4_period is not used here (at rest, no input): the two bodies are uncoupled
        _, _, self.x_s, self.v_s = rk4_period(0.0, 0.0, self.x_s, self.v_s, 0.0, tau_s, self._sig, j,
                                              self._substeps, self._h, self._po, self._pm, self._ps,
                                              self._pe)
        self.k += 1


# -- n DOF --------------------------------------------------------------------------------------------
class NdofMasterDevice(MasterDevice):
    """An n-joint master (haptic) device: :class:`MasterDevice` with arrays.

    ``n`` is its number of joints (the scenario's; the bridge checks it).  ``read()`` ->
    (q_m [rad], v_m [rad/s], f_h [N], a_m [rad/s^2]), each a float64 array of shape (n,): f_h is the
    handle's force sensor in the task axes, a_m may be zeros if not measured (then configure
    ``asmc.a_m_source = "filtered"``).  ``write(u_m)``: joint torques [N m], shape (n,), held until the
    next write.  Anything else (a list, another shape or dtype, a NaN) puts the site controller into its
    fault state at once ("wrong input type: q_m = ...").
    """

    n: int = 1

    def stop(self) -> None:
        """Called once at the end: leave the actuators without torque."""
        self.write(np.zeros(self.n))


class NdofSlavePlant(SlavePlant):
    """An n-joint slave arm: :class:`SlavePlant` with arrays.

    ``read()`` -> (q_s [rad], v_s [rad/s], f_s [N]), each a float64 array of shape (n,): f_s is the
    tool's force sensor in the task axes.  ``write(tau_s)``: joint torques [N m], shape (n,), held until
    the next write.
    """

    n: int = 1

    def stop(self) -> None:
        """Called once at the end: leave the actuators without torque."""
        self.write(np.zeros(self.n))


class _SimNdof:
    """Shared by the two simulated n-DOF devices: the scenario's truth models (uwteleop.ndof.engine.Setup
    with a table of f_op* for ``n_samples`` periods) packed for the compiled plants."""

    def __init__(self, cfg, n_samples: int):
        from ..ndof.engine import Setup
        from ..ndof.plant import pack_plant_params

        self.n_samples = int(n_samples)
        T = cfg.sim.T
        # the operator's table covers the run and the period of ``stop``'s write after it
        self.cfg = cfg.with_overrides({"sim.t_final": (self.n_samples + 1) * T})
        self.S = S = Setup(self.cfg)
        self.n = S.n
        self._pp = pack_plant_params(S)
        self._T, self._sub = T, self.cfg.sim.substeps
        self._h = T / self._sub
        self.k = 0                           # sample index: the device is at t = k T

    def _check(self, cmd, name: str) -> np.ndarray:
        u = np.asarray(cmd, dtype=float)
        if u.shape != (self.n,):
            raise UwteleopError(f"simulated device: {name} of shape {u.shape}; must be ({self.n},)")
        if self.k > self.n_samples:
            raise UwteleopError(f"simulated device: beyond its {self.n_samples} samples")
        return u


class SimNdofMasterDevice(_SimNdof, NdofMasterDevice):
    """Operator hand + n-DOF master device of the scenario, simulated (MODEL.md, the n-DOF engine).

    Parameters
    ----------
    cfg : NdofConfig
        The scenario's configuration (operator, master, arm, sim sections).
    n_samples : int
        Periods it can run (the operator's force table is made for them).
    """

    def __init__(self, cfg, n_samples: int):
        from ..ndof.plant import master_accel
        from ..ndof.rbd import pack_chain

        super().__init__(cfg, n_samples)
        S = self.S
        self._mc = pack_chain(S.master)               # truth: the hand's mass on the handle
        self.q, self.v = S.q_m0.copy(), np.zeros(self.n)
        self._held = S.u_m0.copy()                    # the engine's command before the first sample
        a_m, f_h, *_, ok = master_accel(self._mc, self._pp, 0.0, self.q, self.v, self._held)
        self._sensed = (a_m, f_h)

    def read(self):
        a_m, f_h = self._sensed
        return self.q.copy(), self.v.copy(), f_h, a_m

    def write(self, u_m):
        from ..ndof.plant import master_period

        u = self._check(u_m, "u_m")
        t = self.k * self._T
        q, v, ok, a_m, f_h = master_period(self._mc, self._pp, self.q, self.v, t, self._h, self._sub, u,
                                           t + self._T)
        if not ok:
            raise UwteleopError(f"simulated device: the operator's force beyond its {self.n_samples} "
                                "samples")
        self.q, self.v, self._held, self._sensed = q, v, u, (a_m, f_h)
        self.k += 1


class SimNdofSlavePlant(_SimNdof, NdofSlavePlant):
    """The n-DOF slave arm in water and its environment, simulated (eqs. 1-2, the n-DOF engine).

    With LuGre friction (``slave.friction_model = "lugre"``, the default) the plant carries its bristle
    deflections z (n,) [rad] from period to period, starting undeflected, and each period is the
    simulator's own :func:`uwteleop.ndof.plant.rk4_period` on the whole plant state with the master's
    half held at its start (the two plants are uncoupled over a period: the slave's half is the
    simulator's arithmetic, bit for bit, at the cost of one master evaluation per RK4 stage).  With tanh
    friction (no friction states) it is :func:`uwteleop.ndof.plant.slave_period` (the same RK4 on the
    slave's half alone).

    Parameters
    ----------
    cfg : NdofConfig
        The scenario's configuration (slave, arm, environment, sim sections).
    n_samples : int
        Periods it can run.
    """

    def __init__(self, cfg, n_samples: int):
        from ..ndof.plant import plant_outputs, slave_force
        from ..ndof.rbd import pack_chain

        super().__init__(cfg, n_samples)
        S = self.S
        self._sc = pack_chain(S.slave)                # truth: the payload included
        self.q, self.v = S.q_s0.copy(), np.zeros(self.n)
        self.z = np.zeros(S.n_z)                      # LuGre bristles (empty with tanh)
        self._held = np.zeros(self.n)
        # LuGre bristles (slave.friction_model) and first-order actuators (slave.actuator) are plant
        # state: carried by the slave's half of the coupled period (plant.rk4_period, the simulator's own),
        # the master's half unused and put back at rest every period (the plants are uncoupled over a
        # period), as SimSlavePlant does in 1-DOF
        self._y = S.initial_state() if (S.n_z or S.n_a) else None
        if self._y is not None:
            self._mc = pack_chain(S.master)
            self._f_s = plant_outputs(self._mc, self._sc, self._pp, 0.0, self._y, S.u_m0, self._held)[7]
        else:
            self._f_s = slave_force(self._sc, self._pp, 0.0, self.q, self.v, self._held)

    def read(self):
        return self.q.copy(), self.v.copy(), self._f_s

    def write(self, tau_s):
        from ..ndof.plant import rk4_period, slave_period

        u = self._check(tau_s, "tau_s")
        t = self.k * self._T
        if self._y is not None:        # with bristle or actuator states: the slave's half of y
            n, y0 = self.n, self._y
            y0[2 * n : 3 * n], y0[3 * n : 4 * n], y0[4 * n : 4 * n + self.S.n_z] = self.q, self.v, self.z
            y, ok, *_, f_s = rk4_period(self._mc, self._sc, self._pp, y0, t, self._h, self._sub, self.S.u_m0,
                                        u, t + self._T)
            if not ok:
                raise UwteleopError(f"simulated device: beyond its {self.n_samples} samples")
            y[: 2 * n] = y0[: 2 * n]
            self._y, self._f_s = y, f_s
            self.q, self.v = y[2 * n : 3 * n].copy(), y[3 * n : 4 * n].copy()
            self.z = y[4 * n : 4 * n + self.S.n_z].copy()
        else:
            self.q, self.v, self._f_s = slave_period(self._sc, self._pp, self.q, self.v, t, self._h,
                                                     self._sub, u, t + self._T)
        self._held = u
        self.k += 1


# the --device / --plant choices of `uwteleop serve`, per family (the same names in both)
DEVICES = {"sim": SimMasterDevice}
PLANTS = {"sim": SimSlavePlant}
NDOF_DEVICES = {"sim": SimNdofMasterDevice}


def _reach_alpha5(cfg, n_samples: int, **options):
    """The Reach Alpha 5 over its UDP protocol (:class:`uwteleop.deploy.reach.ReachAlpha5`; ``arm=``)."""
    from .reach import ReachAlpha5

    return ReachAlpha5(cfg, n_samples, **options)


_reach_alpha5.hardware = True      # a real arm: the bridge warms up without commanding it
NDOF_PLANTS = {"sim": SimNdofSlavePlant, "alpha5": _reach_alpha5}

"""The two site controllers of a deployed teleoperator, in the shape of ros2_control controllers.

    master = MasterController(cfg).activate()        # the operator's computer, at 1 / cfg.sim.T Hz
    slave = SlaveController(cfg).activate()          # the vehicle's computer
    u_m, to_slave = master.update(t, x_m, v_m, f_h, from_slave, a_m=a_m)
    tau_s, to_master = slave.update(t, x_s, v_s, f_s, from_master)

Master site: DOB + force reflection (eqs. 28-34), :func:`uwteleop.blocks.master.master_control`.  Ports: in
x_m [m], v_m [m/s], f_h [N], a_m [m/s^2] (sent on for the slave's reference, ``asmc.a_m_source =
"exact"``) and the slave's message (f_s [N]); out u_m [N] and a message (x_m, v_m, a_m).
Slave site: ASMC (eqs. 16-25), :func:`uwteleop.blocks.slave.slave_control`.  Ports: in x_s [m], v_s [m/s],
f_s [N] and the master's message; out tau_s [N] and a message (f_s).

Messages are ``bytes`` in the wire format of :mod:`uwteleop.deploy.wire`.  ``msg=None`` means no new
message this sample (the last valid one is held); duplicate, stale and out-of-order messages are
dropped by sequence number, malformed ones rejected unread (``.stats`` counts both).  Each sample's
checks, the fault state, saturation and the watchdog are those of :mod:`uwteleop.deploy.safety`.

``update`` is ``receive(msg)`` + ``publish(t, ...)`` + ``command()``.  The message a site publishes at
t_k carries only its measurements at t_k, so a loop without delay (the simulator's) calls
``publish`` on both sites, then ``command`` on both with the other's message of the same sample;
a real link calls ``update`` with whatever arrived.  The flag of a published message says the site
was in its fault state before this sample, or that this sample's measurements are not finite.

State: the controller state vector ``state`` (the master's ``zm``, layout ``blocks.master.ZM_*``, the
slave's ``zs``, ``blocks.slave.ZS_*``: the simulator's),
read as a copy, set only with a float64 array of the right size.  The per-sample path allocates no
array; it creates the returned float and ``bytes`` only.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..blocks import channel as C
from ..blocks.master import (KM_BW0, KM_BW1, KM_BW2, KM_DOB_ON, N_KM, N_ZM, ZM_NAMES,
                             ZM_Z0, ZM_Z1, ZM_Z2, master_control, master_restart)
from ..blocks.slave import (KS_K_D, KS_LAMBDA, N_KS, N_ZS, ZS_ALPHA0, ZS_ALPHA2, ZS_ETA0, ZS_ETA2,
                            ZS_NAMES, ZS_TAUF, asmc_restart, slave_control, sliding_variable)
from ..errors import ConfigError
from ..system import Config
from . import safety as Z
from . import wire as W
from .session import SiteLink, check_key

__all__ = ["MasterController", "SlaveController"]


# --------------------------------------------------------------------------------------------------
# The per-block steps: the only places the site kernels call the controllers (the channel's passivity
# ports join here: master_pc before _master_step, slave_port before _slave_step).
# --------------------------------------------------------------------------------------------------
@jit
def _master_step(x_m, v_m, f_h, f_s, zm, km):
    """DOB + force reflection at one sample (eqs. 28-34); returns (tau_m, u_m, d_hat)."""
    return master_control(x_m, v_m, f_h, f_s, zm, km)


@jit
def _slave_step(x_m, v_m, a_m, x_s, v_s, zs, ks):
    """ASMC at one sample (eqs. 16-25); returns (tau_s, e, phi)."""
    return slave_control(x_m, v_m, a_m, x_s, v_s, zs, ks)


# input vector y of the master kernel: the measurements, the site's own sample index k, the newest
# message (new flag, the peer's fault flag, its sample index j and payload), the packet index held
(YM_T, YM_X, YM_V, YM_F_H, YM_A, YM_K, YM_NEW, YM_PEER_FAULT, YM_J_NEW, YM_F_NEW, YM_W_NEW, YM_E_NEW,
 YM_J, YM_F_S) = range(14)
N_YM = 14
# input vector y of the slave kernel
(YS_T, YS_X, YS_V, YS_F_S, YS_K, YS_NEW, YS_PEER_FAULT, YS_J_NEW, YS_XM_NEW, YS_VM_NEW, YS_AM_NEW,
 YS_UM_NEW, YS_EM_NEW, YS_J, YS_X_M, YS_V_M) = range(16)
N_YS = 16
# out vector: command, then internals of the step (master: tau_m, d_hat; slave: e, phi)
N_OUT = 4

# One work vector per site holds y | z | zc | ring_f | ring_b | s | out (z: the controller's state, zm
# or zs; zc: the channel's state, each site its own copy and its own half of it; the rings: one row
# each, the packet this site sends and the one it holds), one constant vector k | kc | lim (k: km or
# ks).  A kernel call passes two arrays (each array argument costs the dispatcher ~0.1 us).
N_Y_MAX = 16
W_Z = N_Y_MAX


def _offsets(n_z: int, n_k: int) -> tuple:
    """(zc, ring_f, ring_b, s, out, size) offsets of the work vector; (kc, lim, size) of the constants."""
    zc = W_Z + n_z
    rf = zc + C.N_ZC
    rb = rf + C.N_FWD
    sv = rb + C.N_BWD
    out = sv + Z.N_S
    return (zc, rf, rb, sv, out, out + N_OUT), (n_k, n_k + C.N_KC, n_k + C.N_KC + Z.N_LIM)


(MW_ZC, MW_RF, MW_RB, MW_S, MW_OUT, MN_W), (MK_KC, MK_LIM, MN_K) = _offsets(N_ZM, N_KM)
(SW_ZC, SW_RF, SW_RB, SW_S, SW_OUT, SN_W), (SK_KC, SK_LIM, SN_K) = _offsets(N_ZS, N_KS)


@jit
def _master_kernel(y, zm, zc, ring_f, ring_b, km, kc, lim, s, out):
    """One master sample: checks, the channel's master port and passivity controller, DOB + force
    reflection, saturation; out[0] <- the command u_m [N]; ring_f <- the packet to send."""
    t = y[YM_T]
    if s[Z.S_FAULT] == 0.0:
        code = Z.check_time(t, s)
        if code != 0:
            Z.enter_fault(s, code, 0, t, t)
    if s[Z.S_FAULT] == 0.0:
        for i in range(1, 5):             # x_m, v_m, f_h, a_m
            code = Z.check_value(y[i], lim[Z.LIM_SENSOR])
            if code != 0:
                Z.enter_fault(s, code, i, y[i], t)
                break
    if s[Z.S_FAULT] == 0.0 and y[YM_NEW] != 0.0:
        y[YM_NEW] = 0.0
        if y[YM_PEER_FAULT] != 0.0:
            Z.enter_fault(s, Z.F_PEER, 0, 0.0, t)
        elif Z.check_value(y[YM_F_NEW], lim[Z.LIM_SENSOR]) != 0:
            Z.enter_fault(s, Z.F_MSG, 5, y[YM_F_NEW], t)
        elif Z.check_value(y[YM_W_NEW], lim[Z.LIM_SENSOR]) != 0:
            Z.enter_fault(s, Z.F_MSG, 6, y[YM_W_NEW], t)
        elif not math.isfinite(y[YM_E_NEW]):
            Z.enter_fault(s, Z.F_MSG, 7, y[YM_E_NEW], t)
        else:                             # the packet the channel's master port takes (ring_b)
            ring_b[0, C.B_F], ring_b[0, C.B_W], ring_b[0, C.B_E] = y[YM_F_NEW], y[YM_W_NEW], y[YM_E_NEW]
            y[YM_J] = y[YM_J_NEW]
            s[Z.S_T_REF] = t
            s[Z.S_HAVE_MSG] = 1.0
    if s[Z.S_FAULT] == 0.0:
        if Z.watchdog(t, s, lim) != 0:
            Z.enter_fault(s, Z.F_LINK, 0, t - s[Z.S_T_REF], t)
        elif Z.stuck(y[YM_X], s, lim) != 0:
            Z.enter_fault(s, Z.F_STUCK, 1, y[YM_X], t)
    if s[Z.S_FAULT] != 0.0:
        u = Z.ramp_to_safe(0.0, s, lim)                         # safe: no force on the hand, ramped
        out[0], out[1], out[2] = u, 0.0, 0.0
        s[Z.S_LAST_CMD] = u
        return
    k, j = int(y[YM_K]), int(y[YM_J])
    x_m, v_m, a_m = y[YM_X], y[YM_V], y[YM_A]
    f_rx = C.master_port(k, j, x_m, v_m, a_m, zc, kc, ring_f, ring_b)
    f_s_rx = C.master_pc(v_m, f_rx, zc, kc)
    C.master_send(k, zc, ring_f)
    y[YM_F_S] = f_s_rx
    if s[Z.S_START] != 0.0:
        _master_start(x_m, v_m, zm, km, lim, s)
    tau_m, u_m, d_hat = _master_step(x_m, v_m, y[YM_F_H], f_s_rx, zm, km)
    u = Z.limit_master(u_m, lim[Z.LIM_CMD], zm, km)
    s[Z.S_SAT] = 0.0
    if u != u_m:
        s[Z.S_SAT] = 1.0
        s[Z.S_N_SAT] += 1.0
    if s[Z.S_IN_I] != 0.0:                # after a reset: from the force applied before, the DOB told
        u_in = Z.ramp_in(u, s, lim)
        _dob_applied(u_in - u, zm, km)
        u = u_in
    out[0], out[1], out[2] = u, tau_m, d_hat
    s[Z.S_LAST_CMD] = u


@jit
def _master_start(x_m, v_m, zm, km, lim, s):
    """The bumpless (re)start of the DOB at the first sample after activate / reset that does not fault:
    its filters at the measured x_m, v_m with d_hat = 0 (:func:`uwteleop.blocks.master.master_restart`);
    a first activation measured at the configured start keeps the configured state (the same state,
    computed as the simulator computes it, to the last bit).  After a reset the command ramps in."""
    clean = s[Z.S_START] == Z.START_CLEAN
    if not (clean and x_m == lim[Z.LIM_X0] and v_m == lim[Z.LIM_V0]):
        master_restart(zm, x_m, v_m, 0.0, lim[Z.LIM_T], km)
    if not clean and lim[Z.LIM_RAMP_N] > 1.0:
        s[Z.S_IN_I] = 1.0
        s[Z.S_RAMP_FROM] = s[Z.S_LAST_CMD] if math.isfinite(s[Z.S_LAST_CMD]) else 0.0
    s[Z.S_START] = 0.0


@jit
def _dob_applied(du, zm, km):
    """The DOB's state update told that the force applied differs from its u_m by du (the update is
    linear in w = u_m + f_h: z+ += B_w du; the anti-windup of :func:`uwteleop.blocks.master.limit_master`)."""
    if du != 0.0 and km[KM_DOB_ON] != 0.0:
        zm[ZM_Z0] += km[KM_BW0] * du
        zm[ZM_Z1] += km[KM_BW1] * du
        zm[ZM_Z2] += km[KM_BW2] * du


@jit
def _slave_safe(y, ks, lim, s):
    """The slave's safe command in its fault state (safety module docstring), before its ramp."""
    x_s, v_s = y[YS_X], y[YS_V]
    if lim[Z.LIM_HOLD] == 0.0 or s[Z.S_HOLD_SET] == 0.0 or Z.check_value(x_s, lim[Z.LIM_SENSOR]) != 0 \
            or Z.check_value(v_s, lim[Z.LIM_SENSOR]) != 0:
        return 0.0
    tau_max = lim[Z.LIM_CMD]
    phi = sliding_variable(x_s - s[Z.S_X_HOLD], v_s, ks[KS_LAMBDA])             # eq. (16), frozen ref
    return Z.clip(-ks[KS_K_D] * phi, -tau_max, tau_max)                         # eq. (18), PD part


@jit
def _slave_kernel(y, zs, zc, ring_f, ring_b, ks, kc, lim, s, out):
    """One slave sample: checks, the channel's slave port (passivity), ASMC, saturation with
    anti-windup, projection; out[0] <- tau_s [N]; ring_b <- the packet to send."""
    t = y[YS_T]
    if s[Z.S_HOLD_SET] == 0.0 and Z.check_value(y[YS_X], lim[Z.LIM_SENSOR]) == 0:
        s[Z.S_X_HOLD] = y[YS_X]           # before any check can fault: a first-sample fault holds here
        s[Z.S_HOLD_SET] = 1.0
    if s[Z.S_FAULT] == 0.0:
        code = Z.check_time(t, s)
        if code != 0:
            Z.enter_fault(s, code, 0, t, t)
    if s[Z.S_FAULT] == 0.0:
        for i in range(1, 4):             # x_s, v_s, f_s
            code = Z.check_value(y[i], lim[Z.LIM_SENSOR])
            if code != 0:
                Z.enter_fault(s, code, i, y[i], t)
                break
    if s[Z.S_FAULT] == 0.0 and y[YS_NEW] != 0.0:
        y[YS_NEW] = 0.0
        if y[YS_PEER_FAULT] != 0.0:
            Z.enter_fault(s, Z.F_PEER, 0, 0.0, t)
        else:
            for i in range(4):            # x_m, v_m, a_m, u_m (wave) of the message
                code = Z.check_value(y[YS_XM_NEW + i], lim[Z.LIM_SENSOR])
                if code != 0:
                    Z.enter_fault(s, Z.F_MSG, 4 + i, y[YS_XM_NEW + i], t)
                    break
            if s[Z.S_FAULT] == 0.0 and not math.isfinite(y[YS_EM_NEW]):
                Z.enter_fault(s, Z.F_MSG, 8, y[YS_EM_NEW], t)
            if s[Z.S_FAULT] == 0.0:       # the packet the channel's slave port takes (ring_f)
                r = ring_f[0]
                r[C.F_X], r[C.F_V], r[C.F_A] = y[YS_XM_NEW], y[YS_VM_NEW], y[YS_AM_NEW]
                r[C.F_U], r[C.F_E] = y[YS_UM_NEW], y[YS_EM_NEW]
                y[YS_J] = y[YS_J_NEW]
                s[Z.S_T_REF] = t
                s[Z.S_HAVE_MSG] = 1.0
    if s[Z.S_FAULT] == 0.0:
        if Z.watchdog(t, s, lim) != 0:
            Z.enter_fault(s, Z.F_LINK, 0, t - s[Z.S_T_REF], t)
        elif Z.stuck(y[YS_X], s, lim) != 0:
            Z.enter_fault(s, Z.F_STUCK, 1, y[YS_X], t)
    if s[Z.S_FAULT] != 0.0:
        tau = Z.ramp_to_safe(_slave_safe(y, ks, lim, s), s, lim)
        out[0], out[1], out[2] = tau, 0.0, 0.0
        s[Z.S_LAST_CMD] = tau
        return
    k, j = int(y[YS_K]), int(y[YS_J])
    x_s, v_s, f_s = y[YS_X], y[YS_V], y[YS_F_S]
    C.slave_send(k, f_s, zc, ring_b)
    if kc[C.KC_MODE] == 3.0:              # mmt: the object's estimate goes out in place of the force
        C.mmt_estimate(k, x_s, v_s, f_s, zc, kc, ring_b)
    if s[Z.S_START] != 0.0 and s[Z.S_HAVE_MSG] == 0.0 and not (
            s[Z.S_START] == Z.START_CLEAN and x_s == lim[Z.LIM_X0] and v_s == lim[Z.LIM_V0]):
        # nothing received since the (re)start: the reference is the slave's own state until a
        # message comes (the packet held from before, or the configured x_m0, is not where the master
        # is); a first activation measured at the configured start keeps the simulator's x_m0
        zc[C.ZC_X_RX], zc[C.ZC_V_RX], zc[C.ZC_A_RX] = x_s, v_s, 0.0
        zc[C.ZC_X_REF], zc[C.ZC_V_RXF] = x_s, v_s
    x_rx, v_rx, a_rx = C.slave_port(k, j, f_s, zc, kc, ring_f, ring_b)
    y[YS_X_M], y[YS_V_M] = x_rx, v_rx
    if s[Z.S_START] != 0.0:
        # the bumpless (re)start: W's filters, tau_f and v_m's at the measurement, the reference filter
        # from the slave to the master (the simulator's start, blocks.slave.asmc_restart); estimates kept
        asmc_restart(zs, x_s, v_s, x_rx, v_rx, ks)
        s[Z.S_START] = 0.0
    s[Z.S_X_HOLD] = Z.clip(x_s, -lim[Z.LIM_SENSOR], lim[Z.LIM_SENSOR])     # held if the next faults
    al0, al1, al2 = zs[ZS_ALPHA0], zs[ZS_ALPHA0 + 1], zs[ZS_ALPHA2]
    et0, et1, et2 = zs[ZS_ETA0], zs[ZS_ETA0 + 1], zs[ZS_ETA2]
    tauf = zs[ZS_TAUF]
    tau_s, e, phi = _slave_step(x_rx, v_rx, a_rx, x_s, v_s, zs, ks)
    tau = Z.limit_slave(tau_s, lim[Z.LIM_CMD], al0, al1, al2, et0, et1, et2, tauf, zs, ks)
    s[Z.S_SAT] = 0.0
    if tau != tau_s:
        s[Z.S_SAT] = 1.0
        s[Z.S_N_SAT] += 1.0
    out[0], out[1], out[2] = tau, e, phi
    s[Z.S_LAST_CMD] = tau


@jit
def _master_sample(w, k):
    """:func:`_master_kernel` on the views of the work vector ``w`` and constant vector ``k``."""
    _master_kernel(w[:W_Z], w[W_Z:MW_ZC], w[MW_ZC:MW_RF], w[MW_RF:MW_RB].reshape((1, C.N_FWD)),
                   w[MW_RB:MW_S].reshape((1, C.N_BWD)), k[:MK_KC], k[MK_KC:MK_LIM], k[MK_LIM:],
                   w[MW_S:MW_OUT], w[MW_OUT:])


@jit
def _slave_sample(w, k):
    """:func:`_slave_kernel` on the views of the work vector ``w`` and constant vector ``k``."""
    _slave_kernel(w[:W_Z], w[W_Z:SW_ZC], w[SW_ZC:SW_RF], w[SW_RF:SW_RB].reshape((1, C.N_FWD)),
                  w[SW_RB:SW_S].reshape((1, C.N_BWD)), k[:SK_KC], k[SK_KC:SK_LIM], k[SK_LIM:],
                  w[SW_S:SW_OUT], w[SW_OUT:])


_real = Z.real_scalar        # a real scalar within the float range (not bool, None, str, array, 10**400)


def _site_config(who: str, cfg) -> Config:
    """``cfg`` if it is a 1-DOF Config; ConfigError naming it and what is allowed otherwise (a
    scenario name is not a configuration: it says how to make one)."""
    if isinstance(cfg, Config):
        return cfg
    if isinstance(cfg, str):
        raise ConfigError(f"{who}({cfg!r}): the first argument must be a Config, not a scenario name; "
                          f"e.g. {who}(uwteleop.config.resolve.resolve_scenario({cfg!r}).config) "
                          "(n-DOF arms: uwteleop.deploy.NdofMasterController / NdofSlaveController)")
    shown = repr(cfg) if len(repr(cfg)) <= 60 else type(cfg).__name__
    raise ConfigError(f"{who}(cfg={shown}): must be a uwteleop Config (1-DOF) or None (the defaults)")


class _Site(SiteLink):
    """What both sites share: lifecycle, message bookkeeping, fault reporting, state access."""

    SITE = ""
    PEER = ""
    INPUTS: tuple = ()          # field names by index (the kernel's field codes)
    KIND_OUT = 0
    KIND_IN = 0
    N_Y = 0
    N_Z = N_K = 0                # sizes of the controller's state and parameter vectors
    Y_J = 0                      # where y holds the index of the packet held
    Z_NAMES: tuple = ()
    VECTORS = ("", "")           # their names in system.Packed and system.State

    def __init__(self, cfg: Config | None = None, limits: Z.SiteLimits | None = None,
                 key: bytes | None = None):
        self.cfg = Config() if cfg is None else _site_config(type(self).__name__, cfg)
        self.key = check_key(key, f"{type(self).__name__}(key=...)")
        if limits is not None and not isinstance(limits, Z.SiteLimits):
            raise ConfigError(f"{type(self).__name__}(limits={limits!r}): must be a SiteLimits (e.g. "
                              "SiteLimits.from_config(cfg)) or None (the configuration's)")
        self.limits = limits or Z.SiteLimits.from_config(self.cfg)
        self.lifecycle = "unconfigured"
        self.n_sent = self.n_received = 0
        self.configure()

    # -- lifecycle (ros2_control: on_configure / on_activate / on_deactivate) ---------------------
    def configure(self) -> _Site:
        """Build the parameter, state and limit vectors from ``cfg`` and ``limits``; -> "inactive"."""
        from ..system import initial_state, pack

        n_z, n_k = self.N_Z, self.N_K
        (o_zc, o_rf, o_rb, o_s, o_out, n_w), (o_kc, o_lim, n_kv) = _offsets(n_z, n_k)
        packed, s0 = pack(self.cfg), initial_state(self.cfg)
        self._k = np.zeros(n_kv)
        self._k[:n_k] = getattr(packed, self.VECTORS[0])
        self._k[o_kc:o_lim] = packed.kc
        self._k[o_lim:] = Z.limit_vector(self.limits, self.cfg, self.SITE)
        self._p, self._lim = self._k[:n_k], self._k[o_lim:]
        self._c0, self._zc0 = getattr(s0, self.VECTORS[1]), s0.zc
        self._w = np.zeros(n_w)
        self._y, self._c, self._zc = self._w[:W_Z], self._w[W_Z:o_zc], self._w[o_zc:o_rf]
        self._rf, self._rb = self._w[o_rf:o_rb], self._w[o_rb:o_s]
        self._s, self._out = self._w[o_s:o_out], self._w[o_out:]
        self._c[:] = self._c0
        self._zc[:] = self._zc0
        self._y[self.Y_J] = -1.0                 # no packet held yet
        self._rfv, self._rbv, self._zcv = memoryview(self._rf), memoryview(self._rb), memoryview(self._zc)
        self._init_link(self.KIND_OUT, self.KIND_IN, 1)               # sessions, authentication
        self._out_codec, self._in_codec = self._link.out, self._link.inc
        self._flags0 = W.FLAG_TAG if self.key is not None else 0       # of every message it packs
        # the hot path: memoryviews of the work vector (Python reads and writes them ~2x faster than
        # numpy's item access, and a read gives a float), bound methods, constants
        self._yv, self._sv, self._ov = memoryview(self._y), memoryview(self._s), memoryview(self._out)
        oc = self._out_codec
        self._pack, self._buf, self._seal = oc.pack_into, oc.buffer, self._link.seal
        self._seq_out = 0
        self._type_fault = ""
        self._flag = W.FLAG_FAULT                # of the last published packet
        self._started = False                    # activated since configure
        self.lifecycle = "inactive"
        return self

    def activate(self) -> _Site:
        """Start controlling; the watchdog is armed at the first ``update``.  -> "active".

        The controller restarts bumplessly at the first sample that does not fault (:meth:`reset`); the
        first activation after ``configure`` measured at the configured initial state is the simulator's
        start, bit for bit.  An active site stays as it is."""
        if self.lifecycle == "unconfigured":
            self.configure()
        if self.lifecycle != "active":
            s = self._s
            if self._started:                    # again after deactivate: time, watchdog, link anew
                s[Z.S_T_SET] = 0.0
                s[Z.S_HAVE_MSG] = 0.0
                self._restart_link()
            s[Z.S_START] = Z.START_RAMP if self._started else Z.START_CLEAN
            self._started = True
        self.lifecycle = "active"
        return self

    def deactivate(self) -> _Site:
        """Stop controlling: ``update`` returns a zero command.  -> "inactive"."""
        self.lifecycle = "inactive"
        self._s[Z.S_LAST_CMD] = 0.0              # what the actuator gets from now on
        return self

    def reset(self, restore_estimates: bool = False) -> None:
        """Leave the fault state; a new session (:mod:`uwteleop.deploy.session`: messages sent before
        the reset, in flight, are of the old one and dropped; the pair resumes once each side has heard
        the other's new session, a round trip), time and watchdog forgotten.  Until the peer's first
        message without the fault flag, its flagged ones are dropped, not obeyed (it may not have reset
        yet: it resumes when it does, or the watchdog says the link is lost).  Counters stay.

        Bumpless: the controller restarts at the first sample after the reset that does not fault, from
        that sample's measurement -- the master's DOB at the measured x_m, v_m with d_hat = 0
        (:func:`uwteleop.blocks.master.master_restart`), its command ramping in from the one applied
        before over ``limits.safe_ramp``; the slave's W, tau_f and reference filters at the measured
        x_s, v_s and the first received master motion, or its own position until a message arrives
        (:func:`uwteleop.blocks.slave.asmc_restart`).  The estimates alpha_hat, eta_hat are kept
        (projected onto their sets) unless ``restore_estimates``: then alpha_hat(0), eta_hat(0)."""
        last = self._s[Z.S_LAST_CMD]
        if restore_estimates:
            self._c[:] = self._c0                # the filters are restarted at the first sample anyway
        self._zc[:] = self._zc0
        self._rf[:] = 0.0
        self._rb[:] = 0.0
        self._s[:] = 0.0
        self._s[Z.S_LAST_CMD] = last             # the command the actuator holds: the ramps start there
        self._s[Z.S_START] = Z.START_RAMP
        self._y[:] = 0.0
        self._y[self.Y_J] = -1.0
        self._type_fault = ""
        self._restart_link()

    def _fault_age(self) -> float:
        # the last measured time (S_T_PREV stays at the fault: the checks skip a faulted site)
        return self._yv[0] - self._sv[Z.S_FAULT_T]

    def _after_sample(self) -> None:
        """After the kernel: a link lost (or a peer that lost it) under ``resume = "auto"``
        (:meth:`~uwteleop.deploy.session.SiteLink._link_lost`)."""
        if self._sv[Z.S_FAULT] in (Z.F_LINK, Z.F_PEER):
            self._link_lost()

    # -- messages ------------------------------------------------------------------------------------
    def receive(self, msg) -> bool:
        """Take one message from the peer (None: nothing new).  True if it is obeyed (the session
        protocol, :class:`uwteleop.deploy.session.Link`: well-formed, authentic with a key, of the
        peer's session, echoing this site's, not stale); it is acted on at the next ``update`` /
        ``command``."""
        if msg is None:
            return False
        v = self._admit_message(msg)                # (flags, session, echo, seq, t_send, payload...)
        if v is None:
            return False
        self.n_received += 1
        self._take(v)
        return True

    @property
    def stats(self) -> dict:
        """Messages sent, received (obeyed), dropped (valid but not obeyed: stale, of another session,
        not echoing this site's, a hello; ``dropped_by_reason``), rejected (malformed or not
        authentic; ``rejected_by_reason``), lost (gaps in the obeyed sequence numbers), and samples
        whose command was saturated."""
        lk = self._link
        return dict(sent=self.n_sent, received=self.n_received, dropped=lk.n_dropped,
                    rejected=lk.n_rejected, lost=lk.n_lost, saturated=int(self._s[Z.S_N_SAT]),
                    resumed=self.n_resumed)


    def _type_check_failed(self, values) -> None:
        """Check 1 (types), slow path: enter the fault state naming the first bad value."""
        for i, v in enumerate(values):
            if type(v) is not float and not _real(v):
                if self._s[Z.S_FAULT] == 0.0:
                    self._s[Z.S_FAULT] = Z.F_TYPE
                    self._s[Z.S_FAULT_FIELD] = i
                    t = values[0]
                    self._s[Z.S_FAULT_T] = t if _real(t) and math.isfinite(t) else self._s[Z.S_T_PREV]
                    self._type_fault = f"{self.INPUTS[i]} = {Z.describe_input(v)} ({Z.scalar_rule(v)})"
                return True
        return False

    # -- what a user reads -----------------------------------------------------------------------
    @property
    def fault(self) -> str | None:
        """None, or the cause of the fault state, e.g. ``"link lost: no valid message ... 0.101 s"``."""
        s = self._s
        code = int(s[Z.S_FAULT])
        if code == 0:
            return None
        field = self.INPUTS[int(s[Z.S_FAULT_FIELD])]
        value = float(s[Z.S_FAULT_VALUE])
        cmd = "u_m" if self.SITE == "master" else "tau_s"
        return Z.fault_text(code, field, value, self.limits, self.PEER, float(s[Z.S_T_PREV]),
                            self._type_fault,
                            f"{field} = {value!r} unchanged for {self.limits.stuck_samples} samples "
                            f"at |{cmd}| >= {self._lim[Z.LIM_STUCK_EFFORT]:g} N")

    @property
    def fault_time(self) -> float | None:
        """Time [s] of the sample at which the fault state was entered."""
        return None if self._s[Z.S_FAULT] == 0.0 else float(self._s[Z.S_FAULT_T])

    @property
    def saturated(self) -> bool:
        """Was the command of the last sample clipped to its limit?"""
        return self._s[Z.S_SAT] != 0.0

    @property
    def T(self) -> float:
        """Control period [s]."""
        return self.cfg.sim.T

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller state vector (``zm`` or ``zs``, names ``Z_NAMES``)."""
        return self._c.copy()

    @state.setter
    def state(self, value) -> None:
        if not isinstance(value, np.ndarray) or value.dtype != np.float64 or value.shape != (self.N_Z,):
            shape = getattr(value, "shape", None)
            dtype = getattr(value, "dtype", type(value).__name__)
            raise ConfigError(f"state = {dtype} of shape {shape}: must be a float64 array of shape "
                              f"({self.N_Z},) ({', '.join(self.Z_NAMES)})")
        if not np.all(np.isfinite(value)):
            raise ConfigError("state: must be finite")
        self._c[:] = value


_isfinite = math.isfinite


class MasterController(_Site):
    """Master site: DOB + force reflection (eqs. 28-34) with limits, fault state and watchdog.

    Parameters
    ----------
    cfg : Config
        Gains, nominal models, T (the plant sections are not used but for the initial filter state).
    limits : SiteLimits, optional
        Default :meth:`SiteLimits.from_config`.
    key : bytes, optional
        The pre-shared key (at least 16 bytes, :func:`uwteleop.deploy.session.load_key`): every message
        authenticated (HMAC-SHA256); both sites need the same.  None: the insecure mode (no tag;
        anyone on the network can drive the site: docs/deployment.md).
    """

    SITE, PEER = "master", "slave"
    INPUTS = ("t", "x_m", "v_m", "f_h", "a_m", "f_s", "w_s", "E_in_s")
    KIND_OUT, KIND_IN = W.KIND_M2S, W.KIND_S2M
    N_Y = N_YM
    N_Z, N_K, Z_NAMES, VECTORS, Y_J = N_ZM, N_KM, ZM_NAMES, ("km", "zm"), YM_J

    def publish(self, t, x_m, v_m, f_h, a_m=0.0) -> bytes:
        """Take the measurements at t [s] (x_m [m], v_m [m/s], f_h [N], a_m [m/s^2]) for the next
        ``command``; return the packet as known before it (x_m, v_m, a_m; the wave and the energy
        come with the command's message)."""
        if self._measure(t, x_m, v_m, f_h, a_m):
            lk = self._link
            self._pack(self._buf, 0, W.MAGIC, W.WIRE_VERSION, W.KIND_M2S, 1, self._flags0, lk.session,
                       lk.peer, self._seq_out, t, x_m, v_m, a_m, 0.0, self._zcv[C.ZC_E_IN_M])
            return self._seal()
        return self._faulty_message()

    def _measure(self, t, x_m, v_m, f_h, a_m) -> bool:
        """Store the measurements of the next sample; False if its packet carries the fault flag."""
        y = self._yv
        self._seq_out += 1
        self.n_sent += 1
        y[YM_K] = self._seq_out - 1
        if (type(t) is float and type(x_m) is float and type(v_m) is float and type(f_h) is float
                and type(a_m) is float) or not self._type_check_failed((t, x_m, v_m, f_h, a_m)):
            y[YM_T] = t
            y[YM_X] = x_m
            y[YM_V] = v_m
            y[YM_F_H] = f_h
            y[YM_A] = a_m
            if self._sv[Z.S_FAULT] == 0.0 and self.lifecycle == "active" and _isfinite(t) \
                    and _isfinite(x_m) and _isfinite(v_m) and _isfinite(a_m):
                self._flag = 0
                return True
        else:
            y[YM_X] = math.nan
        self._flag = W.FLAG_FAULT
        return False

    def _faulty_message(self) -> bytes:
        """The packet of a site in its fault state: the flag, zeros."""
        self._flag = W.FLAG_FAULT
        return self._link.encode(self._seq_out, 0.0, W.FLAG_FAULT, [0.0] * self._out_codec.n_values)

    def command(self, msg=None) -> tuple[float, bytes]:
        """(u_m [N], the message for the slave) at the last published sample, after taking ``msg``."""
        if msg is not None:
            self.receive(msg)
        if self.lifecycle != "active":
            return 0.0, self._faulty_message()
        _master_sample(self._w, self._k)
        if self._flag or self._sv[Z.S_FAULT] != 0.0:
            self._after_sample()
            return self._ov[0], self._faulty_message()
        r = self._rfv                               # the packet the channel's master port made
        lk = self._link
        self._pack(self._buf, 0, W.MAGIC, W.WIRE_VERSION, W.KIND_M2S, 1, self._flags0, lk.session, lk.peer,
                   self._seq_out, self._yv[YM_T], r[0], r[1], r[2], r[3], r[4])
        return self._ov[0], self._seal()

    def update(self, t, x_m, v_m, f_h, msg=None, a_m=0.0) -> tuple[float, bytes]:
        """One sample: (u_m [N], message for the slave)."""
        if msg is not None:
            self.receive(msg)
        self._measure(t, x_m, v_m, f_h, a_m)
        return self.command(None)

    def _take(self, v) -> None:
        y = self._yv                 # v: (flags, session, echo, seq, t_send, f_s, w_s, E_in_s)
        y[YM_PEER_FAULT] = v[0] & W.FLAG_FAULT
        y[YM_J_NEW] = v[3] - 1       # the slave's sample index
        y[YM_F_NEW] = v[5]
        y[YM_W_NEW] = v[6]
        y[YM_E_NEW] = v[7]
        y[YM_NEW] = 1.0

    @property
    def last(self) -> dict:
        """Internals of the last sample: u_m [N], tau_m [N] (eq. 34), d_hat [N], f_s used [N]."""
        o = self._out
        return dict(u_m=float(o[0]), tau_m=float(o[1]), d_hat=float(o[2]), f_s=float(self._y[YM_F_S]))


class SlaveController(_Site):
    """Slave site: ASMC (eqs. 16-25) with limits, anti-windup, projection, fault state and watchdog.

    Parameters
    ----------
    cfg : Config
        Gains, T, initial estimates (the plant sections are not used but for the initial filters).
    limits : SiteLimits, optional
        Default :meth:`SiteLimits.from_config`.
    key : bytes, optional
        The pre-shared key (at least 16 bytes, :func:`uwteleop.deploy.session.load_key`): every message
        authenticated (HMAC-SHA256); both sites need the same.  None: the insecure mode (no tag;
        anyone on the network can drive the site: docs/deployment.md).
    """

    SITE, PEER = "slave", "master"
    INPUTS = ("t", "x_s", "v_s", "f_s", "x_m", "v_m", "a_m", "u_m", "E_in_m")
    KIND_OUT, KIND_IN = W.KIND_S2M, W.KIND_M2S
    N_Y = N_YS
    N_Z, N_K, Z_NAMES, VECTORS, Y_J = N_ZS, N_KS, ZS_NAMES, ("ks", "zs"), YS_J

    def publish(self, t, x_s, v_s, f_s) -> bytes:
        """Take the measurements at t [s] (x_s [m], v_s [m/s], f_s [N]) for the next ``command``;
        return the packet as :func:`uwteleop.blocks.channel.slave_send` writes it (f_s, the slave
        port's E_in so far; the wave comes with the command's message)."""
        if self._measure(t, x_s, v_s, f_s):
            lk = self._link
            self._pack(self._buf, 0, W.MAGIC, W.WIRE_VERSION, W.KIND_S2M, 1, self._flags0, lk.session,
                       lk.peer, self._seq_out, t, f_s, 0.0, self._zcv[C.ZC_E_IN_S])
            return self._seal()
        return self._faulty_message()

    def _measure(self, t, x_s, v_s, f_s) -> bool:
        """Store the measurements of the next sample; False if its packet carries the fault flag."""
        y = self._yv
        self._seq_out += 1
        self.n_sent += 1
        y[YS_K] = self._seq_out - 1
        if (type(t) is float and type(x_s) is float and type(v_s) is float and type(f_s) is float) \
                or not self._type_check_failed((t, x_s, v_s, f_s)):
            y[YS_T] = t
            y[YS_X] = x_s
            y[YS_V] = v_s
            y[YS_F_S] = f_s
            if self._sv[Z.S_FAULT] == 0.0 and self.lifecycle == "active" and _isfinite(t) \
                    and _isfinite(f_s):
                self._flag = 0
                return True
        else:
            y[YS_X] = math.nan
        self._flag = W.FLAG_FAULT
        return False

    def _faulty_message(self) -> bytes:
        """The packet of a site in its fault state: the flag, zeros."""
        self._flag = W.FLAG_FAULT
        return self._link.encode(self._seq_out, 0.0, W.FLAG_FAULT, [0.0] * self._out_codec.n_values)

    def command(self, msg=None) -> tuple[float, bytes]:
        """(tau_s [N], the message for the master) at the last published sample, after taking ``msg``."""
        if msg is not None:
            self.receive(msg)
        if self.lifecycle != "active":
            return 0.0, self._faulty_message()
        _slave_sample(self._w, self._k)
        if self._flag or self._sv[Z.S_FAULT] != 0.0:
            self._after_sample()
            return self._ov[0], self._faulty_message()
        r = self._rbv                               # the packet the channel's slave port made
        lk = self._link
        self._pack(self._buf, 0, W.MAGIC, W.WIRE_VERSION, W.KIND_S2M, 1, self._flags0, lk.session, lk.peer,
                   self._seq_out, self._yv[YS_T], r[0], r[1], r[2])
        return self._ov[0], self._seal()

    def update(self, t, x_s, v_s, f_s, msg=None) -> tuple[float, bytes]:
        """One sample: (tau_s [N], message for the master)."""
        if msg is not None:
            self.receive(msg)
        self._measure(t, x_s, v_s, f_s)
        return self.command(None)

    def _take(self, v) -> None:
        y = self._yv                 # v: (flags, session, echo, seq, t_send, x_m, v_m, a_m, u_m, E_in_m)
        y[YS_PEER_FAULT] = v[0] & W.FLAG_FAULT
        y[YS_J_NEW] = v[3] - 1       # the master's sample index
        y[YS_XM_NEW] = v[5]
        y[YS_VM_NEW] = v[6]
        y[YS_AM_NEW] = v[7]
        y[YS_UM_NEW] = v[8]
        y[YS_EM_NEW] = v[9]
        y[YS_NEW] = 1.0

    @property
    def last(self) -> dict:
        """Internals of the last sample: tau_s [N], e [m], phi [m/s], x_m used [m], held x_hold [m]."""
        o = self._out
        return dict(tau_s=float(o[0]), e=float(o[1]), phi=float(o[2]), x_m=float(self._y[YS_X_M]),
                    x_hold=float(self._s[Z.S_X_HOLD]))

    @property
    def estimates(self) -> dict:
        """alpha_hat [kg, N s/m, N/m] and eta_hat [N, N/m, N s^2/m^2] now."""
        c = self._c
        return dict(alpha_hat=c[ZS_ALPHA0:ZS_ALPHA2 + 1].tolist(),
                    eta_hat=c[ZS_ETA0:ZS_ETA2 + 1].tolist())

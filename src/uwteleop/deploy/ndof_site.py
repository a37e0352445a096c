"""The n-DOF site controllers: the same interface, wire format and safety rules as the 1-DOF ones
(:mod:`uwteleop.deploy.site`, :mod:`uwteleop.deploy.safety`), around the n-DOF controllers of
:mod:`uwteleop.ndof.controller`.

    master = NdofMasterController(cfg).activate()     # cfg: uwteleop.ndof.NdofConfig
    slave = NdofSlaveController(cfg).activate()
    u_m, to_slave = master.update(t, q_m, v_m, f_h, from_slave, a_m=a_m)
    tau_s, to_master = slave.update(t, q_s, v_s, f_s, from_master)

Master site: per-joint DOB + force reflection (eqs. 28-34, :class:`~uwteleop.ndof.controller.JointDOB`)
with tau_h = J_m^T f_h and tau_r = J_m^T k_force f_s.  Ports: in q_m [rad], v_m [rad/s], f_h [N] (task
space, the handle's force sensor), a_m [rad/s^2] and the slave's message (f_s [N], task); out u_m
[N m] per joint and a message with the task-space x_m [m], xd_m [m/s], xdd_m [m/s^2] (J_m, Jdot_m v_m
of the master's nominal model).  Slave site: task-space ASMC (eqs. 16-25,
:class:`~uwteleop.ndof.controller.ASMC`) on x_d = x_s0 + k_pos (x_m - x_m0).  Ports: in q_s [rad],
v_s [rad/s], f_s [N] (task, the tool's force sensor) and the master's message; out tau_s [N m] per
joint and a message with f_s.

Every measurement is a float64 array of shape (n,); anything else (None, a list, another shape or
dtype) is the fault "wrong input type".  Checks, fault state, watchdog and sequence numbers as in 1-DOF.
Limits per joint: |u_m,i| <= f_max, |tau_s,i| <= tau_max [N m].  Anti-windup: on a sample with a
clipped joint, the DOB states get the applied torques (:func:`~uwteleop.deploy.safety.limit_master`
per joint) and the ASMC's theta_hat, eta_hat are not updated, tau_f filters the applied torque.
Projection: eta_hat_0 into [0, eps (2 m_min / T - K_d)] (m_min: the smallest task-space inertia at q0,
the n-DOF stability limit of the boundary layer), eta_hat_1, eta_hat_2 into [0, tau_max];
theta_hat as the ASMC projects it (physically non-negative groups >= 0).
Safe commands: master 0; slave ``"hold"``: the nominal static torque at q_s (gravity and buoyancy,
``inverse_dynamics(q_s, 0, 0)``) minus J^T K_d (xd_s + Lambda (x_s - x_hold)), clipped, or 0 when
q_s, v_s are unusable or no valid q_s was ever measured; ``"zero"``: 0.  x_hold is the tool's
measured position: the first valid q_s after activation or reset is taken before any check of that
sample can fault, then the x_s of every sample that did not fault.  Entering the safe command ramps
from the last applied command, per joint, over ``limits.safe_ramp`` (the 1-DOF rule,
:func:`uwteleop.deploy.safety.ramp_to_safe`).

Start and reset (the 1-DOF rules): the controller restarts bumplessly at the first sample after
``activate`` / ``reset`` that does not fault.  Master: each joint's DOB at the measured q_m, v_m with
d_hat = -g_m(q_m), the nominal static torque (the configured start's rule at the measured state,
:func:`uwteleop.blocks.master.master_restart`); after a reset its command ramps in from the one
applied before.  Slave: W and tau_f at the measured q_s, v_s (:meth:`ASMC.initial_state`, with
theta_hat and eta_hat kept, projected onto their sets, unless ``reset(restore_estimates=True)``), and
the ASMC's reference filter (``asmc.reference_filter``, :func:`uwteleop.ndof.step.shape_axes`, per task
axis, the simulator's) restarted on the tool when the command x_d is more than ``asmc.ref_jump`` from
it, so that it carries the tool to the master's command without a step.  Before the first message the
command is the tool's own position.

These run in Python with Pinocchio (not allocation-free): their cost is the n-DOF ASMC step's
(benchmarks/bench_deploy.py).
"""

from __future__ import annotations

import math

import numpy as np

from . import safety as Z
from . import wire as W
from ..blocks.master import master_restart
from ..ndof.small import mtv, mv
from ..ndof.step import asmc_step_limited, limit_asmc
from .session import SiteLink, check_key
from .site import _dob_applied

__all__ = ["NdofMasterController", "NdofSlaveController"]


class _NdofSite(SiteLink):
    """Lifecycle, messages, checks and fault reporting of an n-DOF site (the 1-DOF rules)."""

    SITE = PEER = ""
    INPUTS: tuple = ()
    KIND_OUT = KIND_IN = 0

    def __init__(self, cfg, limits: Z.SiteLimits | None = None, setup=None, key: bytes | None = None):
        from ..ndof.engine import Setup

        self.key = check_key(key, f"{type(self).__name__}(key=...)")
        self.cfg = cfg
        self.limits = limits or Z.SiteLimits.from_config(cfg)
        self.S = setup or Setup(cfg)
        self.n = self.S.n
        self.lifecycle = "unconfigured"
        self.n_sent = self.n_received = 0
        self.n_saturated = self.n_rate_limited = 0
        self.rate_limited = False          # the slave's reference rates held to its joints' limits
        self._n_ramp = Z.ramp_samples(self.limits.safe_ramp, cfg.sim.T)
        self.configure()

    def configure(self):
        """Build the state and the codecs; -> "inactive"."""
        self._init_link(self.KIND_OUT, self.KIND_IN, self.n)          # sessions, authentication
        self._out_codec, self._in_codec = self._link.out, self._link.inc
        self._seq_out = 0
        self._last_cmd = np.zeros(self.n)
        self._started = False              # activated since configure
        self._clear()
        self._start = 0.0
        self.lifecycle = "inactive"
        return self

    def activate(self):
        """Start controlling; the watchdog is armed at the first ``update``.  -> "active".  The controller
        restarts bumplessly at the first sample that does not fault (module docstring); an active site
        stays as it is."""
        if self.lifecycle != "active":
            if self._started:               # again after deactivate: time, watchdog, link anew
                self._t_prev = self._t_ref = None
                self._have_msg = False
                self._restart_link()
            self._start = Z.START_RAMP if self._started else Z.START_CLEAN
            self._started = True
        self.lifecycle = "active"
        return self

    def deactivate(self):
        """Stop controlling: ``update`` returns zero commands.  -> "inactive"."""
        self.lifecycle = "inactive"
        self._last_cmd = np.zeros(self.n)   # what the actuators get from now on
        return self

    def reset(self, restore_estimates: bool = False) -> None:
        """Leave the fault state; a new session (messages in flight from before are dropped; the flagged
        messages of the peer too until it sends one without the flag: the 1-DOF site's reset), time and
        watchdog forgotten; the controller restarts bumplessly at the first sample that does not fault,
        from its measurement, the estimates kept unless ``restore_estimates`` (module docstring)."""
        kept = self._estimates() if not restore_estimates else None
        self._clear()
        self._restart_link()
        if kept is not None:
            self._keep_estimates(kept)
        self._start = Z.START_RAMP

    def _fault_age(self) -> float:
        return (self._t_prev or 0.0) - self._fault[3]

    def command(self, msg=None) -> np.ndarray:
        """The command per joint at the last published sample, after taking ``msg`` (u_m [N m] of the
        master, tau_s [N m] of the slave)."""
        cmd = self._command(msg)
        self._after_sample()
        return cmd

    def _after_sample(self) -> None:
        """A link lost (or a peer that lost it) under ``resume = "auto"`` (``SiteLink._link_lost``)."""
        if self._fault is not None and self._fault[0] in (Z.F_LINK, Z.F_PEER):
            self._link_lost()

    def _estimates(self):
        return None

    def _keep_estimates(self, kept) -> None:
        return None

    def _clear(self) -> None:
        self._fault = None                 # (code, field, value, t)
        self._type_msg = ""
        self._t_prev = None
        self._t_ref = None
        self._new = None                   # decoded payload of the newest accepted message
        self._have_msg = False             # a message accepted since the (re)start
        self._peer_fault = False
        self._stuck_n = 0
        self._x_prev = None
        self._ramp_i = 0                   # samples in the fault state (the ramp to the safe command)
        self._ramp_from = np.zeros(self.n)
        self._in_i = 0                     # samples of the master's ramp-in (0: none)
        self.saturated = False             # (_last_cmd stays: the actuators hold it, the ramps start there)
        self._init_state()

    def _ramp_to_safe(self, safe, limit) -> np.ndarray:
        """The command of one sample in the fault state (safety.ramp_to_safe, per joint)."""
        if self._ramp_i == 0:
            c0 = self._last_cmd
            self._ramp_from = np.where(np.isfinite(c0), c0, 0.0)
        n = self._n_ramp
        if self._ramp_i < n:
            self._ramp_i += 1
        if self._ramp_i >= n:
            return np.clip(safe, -limit, limit)
        c0 = self._ramp_from
        return np.clip(c0 + self._ramp_i / n * (safe - c0), -limit, limit)

    # -- messages -----------------------------------------------------------------------------------
    def receive(self, msg) -> bool:
        """Take one message (None: nothing new); True if obeyed (the session protocol of
        :class:`uwteleop.deploy.session.Link`, as the 1-DOF site's ``receive``); acted on at the next
        command."""
        if msg is None:
            return False
        v = self._admit_message(msg)        # (flags, session, echo, seq, t_send, payload...)
        if v is None:
            return False
        self.n_received += 1
        self._peer_fault = bool(v[0] & W.FLAG_FAULT)
        self._new = np.array(v[5:])
        return True

    def _send(self, t, values) -> bytes:
        self._seq_out += 1
        self.n_sent += 1
        bad = self._fault is not None or self.lifecycle != "active" or not np.all(np.isfinite(values))
        if bad:
            values = np.zeros(self._out_codec.n_values)
        t = t if isinstance(t, float) and math.isfinite(t) else 0.0
        return self._link.encode(self._seq_out, t, W.FLAG_FAULT if bad else 0, values.tolist())

    # -- checks -------------------------------------------------------------------------------------
    def _enter(self, code, field, value, t) -> None:
        if self._fault is None:
            self._fault = (code, field, float(value), t)

    def _check_inputs(self, t, arrays) -> bool:
        """Checks 1-3 of the safety module on t and the measurement arrays; False on a fault."""
        if not Z.real_scalar(t):
            self._type_msg = f"t = {Z.describe_input(t)} ({Z.scalar_rule(t)})"
            self._enter(Z.F_TYPE, 0, math.nan, self._t_prev or 0.0)
            return False
        t = float(t)
        if not math.isfinite(t):
            self._enter(Z.F_NONFINITE, 0, t, self._t_prev or 0.0)
            return False
        if self._t_prev is not None and not t > self._t_prev:
            self._enter(Z.F_TIME, 0, t, t)
            return False
        for i, a in enumerate(arrays, start=1):
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != (self.n,):
                self._type_msg = (f"{self.INPUTS[i]} = {Z.describe_input(a)} "
                                  f"(must be float64 of shape ({self.n},))")
                self._enter(Z.F_TYPE, i, math.nan, t)
                return False
            if not np.abs(a).max() <= self.limits.sensor_limit:   # (one pass; NaN fails it too)
                if not np.all(np.isfinite(a)):
                    self._enter(Z.F_NONFINITE, i, a[~np.isfinite(a)][0], t)
                else:
                    self._enter(Z.F_RANGE, i, a[np.abs(a) > self.limits.sensor_limit][0], t)
                return False
        if self._t_ref is None:
            self._t_ref = t
        self._t_prev = t
        return True

    def _check_link_and_stuck(self, t, x, limit) -> bool:
        """Checks 4-6: the new message, the watchdog, the stuck position sensor."""
        if self._new is not None:
            new, self._new = self._new, None
            if self._peer_fault:
                self._enter(Z.F_PEER, 0, 0.0, t)
                return False
            if new.size and not np.abs(new).max() <= self.limits.sensor_limit:   # one pass; NaN fails it
                bad = ~np.isfinite(new) | (np.abs(new) > self.limits.sensor_limit)
                i = int(np.argmax(bad))
                self._enter(Z.F_MSG, len(self.INPUTS) - 1, new[i], t)
                return False
            self._take(new)
            self._t_ref = t
        if t - self._t_ref > self.limits.timeout:
            self._enter(Z.F_LINK, 0, t - self._t_ref, t)
            return False
        large = np.abs(self._last_cmd).max() >= self.limits.stuck_fraction * limit
        if self._x_prev is not None and np.array_equal(x, self._x_prev) and large:
            self._stuck_n += 1
        else:
            self._stuck_n = 0
        self._x_prev = x.copy()
        if self._stuck_n >= self.limits.stuck_samples:
            self._enter(Z.F_STUCK, 1, float(x[0]), t)
            return False
        return True

    # -- what a user reads ------------------------------------------------------------------------
    @property
    def fault(self) -> str | None:
        """None, or the cause of the fault state (the 1-DOF wording)."""
        if self._fault is None:
            return None
        code, field, value, _ = self._fault
        f = self.INPUTS[field]
        return Z.fault_text(code, f, value, self.limits, self.PEER, self._t_prev, self._type_msg,
                            f"{f} unchanged for {self.limits.stuck_samples} samples under a large command")

    @property
    def fault_time(self) -> float | None:
        return None if self._fault is None else self._fault[3]

    @property
    def stats(self) -> dict:
        lk = self._link
        return dict(sent=self.n_sent, received=self.n_received, dropped=lk.n_dropped, rejected=lk.n_rejected,
                    lost=lk.n_lost, saturated=self.n_saturated, rate_limited=self.n_rate_limited,
                    resumed=self.n_resumed)




class NdofMasterController(_NdofSite):
    """Master site of an n-DOF teleoperator (module docstring).

    Parameters
    ----------
    cfg : NdofConfig
        The n-DOF configuration (master arm, DOB, k_force).
    limits : SiteLimits, optional
        f_max is per joint [N m].
    setup : uwteleop.ndof.engine.Setup, optional
        Its models and controllers (default: built from cfg; each site needs its own).
    """

    SITE, PEER = "master", "slave"
    INPUTS = ("t", "q_m", "v_m", "f_h", "a_m", "f_s")
    KIND_OUT, KIND_IN = W.KIND_M2S, W.KIND_S2M

    def _init_state(self) -> None:
        from ..ndof.controller import JointDOB

        S, cfg = self.S, self.cfg
        self.dob = JointDOB(S.m_n, S.master_nom.damping, cfg.dob, cfg.sim.T, cfg.master.reflection,
                            S.q_m0, S.u_m0)
        self._z = self.dob.initial_state()
        self._f_s = np.zeros(self.n)
        self._f_lim = np.minimum(S.f_limit, self.limits.f_max)      # per joint [N m]
        self._meas = None

    def _take(self, new) -> None:
        self._f_s = new[:self.n]

    @property
    def state(self) -> np.ndarray:
        """A copy of the DOB states, shape (n, N_ZM) (layout ``blocks.master.ZM_*``)."""
        return self._z.copy()

    def _restart(self, q_m, v_m) -> None:
        """The DOB's bumpless (re)start at the measured q_m, v_m (module docstring); a first activation
        measured at the configured start keeps the configured state (the same, as the simulator
        computes it)."""
        from ..ndof.arm import Fluid

        S, clean = self.S, self._start == Z.START_CLEAN
        if not (clean and np.array_equal(q_m, S.q_m0) and not np.any(v_m)):
            z = np.zeros(self.n)
            g = (S.master_nom.inverse_dynamics(q_m, z, z, Fluid(s_F=0.0)) if self.cfg.dob.enabled else z)
            for i in range(self.n):
                master_restart(self._z[i], float(q_m[i]), float(v_m[i]), -float(g[i]), self.cfg.sim.T,
                               self.dob.p[i])
        if not clean and self._n_ramp > 1:
            self._in_i = 1
            self._ramp_from = np.where(np.isfinite(self._last_cmd), self._last_cmd, 0.0)
        self._start = 0.0

    def publish(self, t, q_m, v_m, f_h, a_m) -> bytes:
        """Take the measurements at t; return the message for the slave (task x_m, xd_m, xdd_m)."""
        ok = self._fault is None and self._check_inputs(t, (q_m, v_m, f_h, a_m))
        if not ok:
            self._meas = None
            return self._send(t, np.zeros(0) + math.nan)
        x, J, jdv = self.S.master_nom.task(q_m, v_m)
        xd = mv(J, v_m)                   # (the simulator's kernels: the replay is bit for bit)
        xdd = mv(J, a_m) + jdv
        self._meas = (float(t), q_m, v_m, mtv(J, f_h), J, x)
        # u_m (wave) and E_m (TDPA): the n-DOF sites run the raw link
        return self._send(t, np.concatenate([x, xd, xdd, np.zeros(2 * self.n)]))

    def _command(self, msg=None) -> np.ndarray:
        """u_m [N m] per joint at the last published sample, after taking ``msg``."""
        self.receive(msg)
        if self.lifecycle != "active":
            return np.zeros(self.n)
        if self._meas is None:                # this sample's inputs faulted (or none published)
            u = self._ramp_to_safe(np.zeros(self.n), self._f_lim)
            self._last_cmd = u
            return u
        t, q_m, v_m, tau_h, J, x = self._meas
        if self._fault is None and self._check_link_and_stuck(t, q_m, self.limits.f_max):
            if self._start:
                self._restart(q_m, v_m)
            tau_r = mtv(J, self.cfg.master.k_force * self._f_s)
            _, u_m, _ = self.dob.step(q_m, v_m, tau_h, tau_r, self._z)
            u = np.empty(self.n)
            for i in range(self.n):           # anti-windup per joint: the applied torque to the DOB
                u[i] = Z.limit_master(float(u_m[i]), float(self._f_lim[i]), self._z[i], self.dob.p[i])
            self.saturated = bool(np.any(u != u_m))
            self.n_saturated += self.saturated
            if self._in_i:                    # after a reset: from the torque applied before
                self._in_i, u_in = self._ramp_in(u)
                for i in range(self.n):
                    _dob_applied(float(u_in[i] - u[i]), self._z[i], self.dob.p[i])
                u = u_in
        else:
            u = self._ramp_to_safe(np.zeros(self.n), self._f_lim)
            self.saturated = False
        self._last_cmd = u
        return u

    def _ramp_in(self, u):
        """(the next ramp-in index, the command): safety.ramp_in per joint."""
        i, n = self._in_i, self._n_ramp
        if i >= n:
            return 0, u
        c0 = self._ramp_from
        return i + 1, np.clip(c0 + i / n * (u - c0), -self._f_lim, self._f_lim)

    def update(self, t, q_m, v_m, f_h, msg=None, a_m=None):
        """One sample: (u_m [N m] per joint, message for the slave)."""
        self.receive(msg)
        out = self.publish(t, q_m, v_m, f_h, np.zeros(self.n) if a_m is None else a_m)
        return self.command(None), out


class NdofSlaveController(_NdofSite):
    """Slave site of an n-DOF teleoperator (module docstring).

    Parameters
    ----------
    cfg : NdofConfig
        The n-DOF configuration (slave arm, ASMC, k_pos).
    limits : SiteLimits, optional
        tau_max is per joint [N m].
    setup : uwteleop.ndof.engine.Setup, optional
        Its models and controllers (default: built from cfg; each site needs its own).
    """

    SITE, PEER = "slave", "master"
    INPUTS = ("t", "q_s", "v_s", "f_s", "x_m")
    KIND_OUT, KIND_IN = W.KIND_S2M, W.KIND_M2S

    def _init_state(self) -> None:
        S, cfg = self.S, self.cfg
        n = self.n
        self.st = S.asmc.initial_state(S.q_s0, np.zeros(n))
        self._st_arrays = tuple(self.st[k] for k in ("theta_hat", "eta_hat", "W", "tau_f", "q_prev", "v_prev",
                                                     "x_prev", "J_prev", "jdv_prev", "gate_prev", "ref"))
        self._xm = np.concatenate([S.x_m0, np.zeros(2 * n)])       # x_m, xd_m, xdd_m held
        self._v_mf = np.zeros(n)
        self._x_hold = None
        self._meas = None
        a = cfg.asmc
        self._aa = math.exp(-a.lambda_a * cfg.sim.T)
        self._tau_lim = np.minimum(S.tau_limit, self.limits.tau_max)   # per joint [N m]
        self.x_d = S.x_s0.copy()          # the task-space command of the last controlled sample [m]

    def _take(self, new) -> None:
        self._xm = new[:3 * self.n]
        self._have_msg = True

    def _estimates(self):
        return self.st["theta_hat"].copy(), self.st["eta_hat"].copy()

    def _keep_estimates(self, kept) -> None:
        self.st["theta_hat"][:] = kept[0]
        self.st["eta_hat"][:] = kept[1]

    def _restart(self, q_s, v_s, x_s, xd_s) -> None:
        """The ASMC's bumpless (re)start at the measured q_s, v_s (module docstring): W, tau_f and the
        last sample's at the measurement, theta_hat and eta_hat kept (projected onto their sets), tau_f
        = W theta_hat (E_w starts at 0, eq. 25); the reference filter started where it jumps."""
        S, n, k_pos = self.S, self.n, self.cfg.master.k_pos
        # a first activation measured at the configured start is the simulator's start: its state and
        # its reference before the first message (x_m0) as they are, to the last bit
        at_start = self._start == Z.START_CLEAN and np.array_equal(q_s, S.q_s0) and not np.any(v_s)
        if not self._have_msg and not at_start:   # nothing received: the tool's own position
            self._xm = np.concatenate([S.x_m0 + (x_s - S.x_s0) / k_pos, xd_s / k_pos, np.zeros(n)])
        st, ka = self.st, S.asmc.pack
        new = S.asmc.initial_state(q_s, v_s)
        th = st["theta_hat"]
        if not at_start:
            np.clip(th, ka.lower, ka.upper, out=th)
            np.clip(st["eta_hat"], 0.0, ka.eta_max, out=st["eta_hat"])
        new["tau_f"] = new["W"] @ th
        for key in ("W", "tau_f", "q_prev", "v_prev", "x_prev", "J_prev", "jdv_prev", "gate_prev"):
            st[key][...] = new[key]       # in place: the compiled step holds these arrays
        self._v_mf = self._xm[n:2 * n].copy()
        if not at_start:                  # the reference filter on the tool, unless the command is there
            x_d = S.x_s0 + k_pos * (self._xm[:n] - S.x_m0)
            st["ref"][:] = S.asmc.reference_state(x_s, xd_s, x_d, k_pos * self._xm[n:2 * n])
        self._start = 0.0

    @property
    def state(self) -> dict:
        """A copy of the ASMC state (ndof.controller.ASMC: theta_hat, eta_hat, W, tau_f, last sample's)."""
        return {k: v.copy() for k, v in self.st.items()}

    @property
    def estimates(self) -> dict:
        return dict(theta_hat=self.st["theta_hat"].tolist(), eta_hat=self.st["eta_hat"].tolist())

    def publish(self, t, q_s, v_s, f_s) -> bytes:
        """Take the measurements at t; return the message for the master (task f_s)."""
        if self._x_hold is None and isinstance(q_s, np.ndarray) and q_s.dtype == np.float64 \
                and q_s.shape == (self.n,) and np.abs(q_s).max() <= self.limits.sensor_limit:
            # before any check can fault: a fault on this first sample holds the tool where it is
            self._x_hold = np.array(self.S.slave_nom.task(q_s, np.zeros(self.n))[0], dtype=float)
        ok = self._fault is None and self._check_inputs(t, (q_s, v_s, f_s))
        self._meas = (float(t), q_s, v_s, f_s) if ok else None
        if not ok:
            self._bad = (q_s, v_s)
            return self._send(t, np.zeros(0) + math.nan)
        return self._send(t, np.concatenate([f_s, np.zeros(2 * self.n)]))

    def _safe(self, q_s, v_s) -> np.ndarray:
        usable = all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (self.n,)
                     and np.all(np.isfinite(a)) and np.abs(a).max() <= self.limits.sensor_limit
                     for a in (q_s, v_s))
        if self.limits.safe_mode != "hold" or not usable or self._x_hold is None:
            return np.zeros(self.n)
        S, a = self.S, self.cfg.asmc
        from ..ndof.arm import Fluid

        x, J, _ = S.slave_nom.task(q_s, v_s)
        phi = J @ v_s + a.Lambda * (x - self._x_hold)                        # eq. (16), frozen ref
        tau = S.slave_nom.inverse_dynamics(q_s, np.zeros(self.n), np.zeros(self.n), Fluid(s_F=0.0)) \
            - J.T @ (a.K_d * phi)                                            # eq. (18), static + PD
        return np.clip(tau, -self._tau_lim, self._tau_lim)

    def _command(self, msg=None) -> np.ndarray:
        """tau_s [N m] per joint at the last published sample, after taking ``msg``."""
        self.receive(msg)
        if self.lifecycle != "active":
            return np.zeros(self.n)
        if self._meas is None:
            q_s, v_s = getattr(self, "_bad", (None, None))
            tau = self._ramp_to_safe(self._safe(q_s, v_s), self._tau_lim)
            self._last_cmd = tau
            return tau
        t, q_s, v_s, f_s = self._meas
        if self._fault is not None or not self._check_link_and_stuck(t, q_s, self.limits.tau_max):
            tau = self._ramp_to_safe(self._safe(q_s, v_s), self._tau_lim)
            self._last_cmd = tau
            self.saturated = self.rate_limited = False
            return tau
        S, cfg, n = self.S, self.cfg, self.n
        k_pos = cfg.master.k_pos
        if self._start:
            x_s, J_s, _ = S.slave_nom.task(q_s, v_s)
            self._restart(q_s, v_s, np.array(x_s, dtype=float), np.asarray(J_s) @ v_s)
        x_m, xd_m, xdd_m = self._xm[:n], self._xm[n:2 * n], self._xm[2 * n:]
        if cfg.asmc.a_m_source != "exact":
            xdd_m = cfg.asmc.lambda_a * (xd_m - self._v_mf)
            self._v_mf = self._aa * self._v_mf + (1.0 - self._aa) * xd_m
        x_d, xd_d, xdd_d = S.x_s0 + k_pos * (x_m - S.x_m0), k_pos * xd_m, k_pos * xdd_m
        self.x_d = x_d                    # the command; the ASMC shapes a jump of it (step.shape_axes)
        st, a = self.st, S.asmc
        if a.reg.chain is not None:   # compiled: one call, the state in place (the simulator's sample)
            tau, _, e, smin, sat, gov = asmc_step_limited(
                a.reg.chain, a.pack, q_s, v_s, x_d, xd_d, xdd_d, f_s, *self._st_arrays, a._Y,
                a._Ya, self._tau_lim)
            a.note_sigma(t, smin)
            a.rate_limited = bool(gov)
        else:                          # the Pinocchio reference: the same laws through ASMC.step
            th0, eta0, tauf0 = st["theta_hat"], st["eta_hat"], st["tau_f"]
            tau_s, _, e, st = a.step(t, q_s, v_s, x_d, xd_d, xdd_d, f_s, st)
            # anti-windup: no adaptation; tau_f of the applied torque (the simulator's step.limit_asmc)
            tau, sat = limit_asmc(tau_s, self._tau_lim, st["theta_hat"], th0, st["eta_hat"], eta0,
                                  st["tau_f"], tauf0, a.af)
        self._x_hold = x_d + e                # x_s, held if the next sample faults
        self.saturated = bool(sat)
        if self.saturated:
            self.n_saturated += 1
        self.rate_limited = a.rate_limited    # the reference rates held to the joints' limits
        if self.rate_limited:
            self.n_rate_limited += 1
        self._last_cmd = tau
        return tau

    def update(self, t, q_s, v_s, f_s, msg=None):
        """One sample: (tau_s [N m] per joint, message for the master)."""
        self.receive(msg)
        out = self.publish(t, q_s, v_s, f_s)
        return self.command(None), out

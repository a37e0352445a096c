"""Start, reset and fault transitions of the site controllers, off the nominal path (issue 19).

The two sites run in process against the simulated devices (:mod:`uwteleop.deploy.devices`, the
simulator's physics) over a zero-delay link, and each test asserts physics, not numbers: the arm does
not run away, tracking comes back, the hold keeps the arm where it was, the operator's hand gets no
kick, the commands stay within their limits and are saturated no longer than the ramp into the safe
command lasts.  Before (the reviewer's measurements on the old main): a 5 cm initial offset, a
reference step or a reset of both sites saturated tau_s at -1000 N on 5734 of 5747 samples and drove
x_s to -609 m; the master's reset kicked the hand with +-500 N; a fault on the first sample held the
arm at 0 from 0.3 m with -1000 N.

In-process resets: both sites are reset at the same sample and then exchange only messages published
after it (an in-process reset of both with the messages in flight deadlocks: issue 21).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import uwteleop
from uwteleop.deploy import MasterController, SiteLimits, SlaveController
from uwteleop.deploy import wire as W
from uwteleop.deploy.devices import SimMasterDevice, SimSlavePlant

T = 1e-3
RAMP = 0.05                        # SiteLimits.safe_ramp's default [s]
N_RAMP = 50


def longest_run(flags) -> int:
    """The longest run of consecutive True in ``flags``."""
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


class Loop:
    """Two sites, the simulated master device and slave plant, one zero-delay link (the simulator's
    order: the slave publishes, the master commands with it, the slave commands with the master's).

    ``edit_m2s(k, msg) -> msg`` may change the master's message on its way (a reference step);
    ``drop(k) -> bool`` loses both messages of sample k (a link loss)."""

    def __init__(self, cfg_plant, cfg_site, n, limits=None):
        self.dev, self.plant = SimMasterDevice(cfg_plant, n), SimSlavePlant(cfg_plant, n)
        lim = limits or SiteLimits.from_config(cfg_site)
        self.m = MasterController(cfg_site, lim).activate()
        self.s = SlaveController(cfg_site, lim).activate()
        self.cfg_site, self.lim = cfg_site, lim
        self.k = 0
        self.log = {key: [] for key in ("t", "x_m", "x_s", "f_s", "u_m", "tau_s", "sat_s", "sat_m",
                                        "fault_m", "fault_s")}

    def run(self, n, edit_m2s=None, drop=None, before=None):
        for _ in range(n):
            k = self.k
            if before is not None:
                before(k, self)
            t = k * T
            x_m, v_m, f_h, a_m = self.dev.read()
            x_s, v_s, f_s = self.plant.read()
            to_master = self.s.publish(t, x_s, v_s, f_s)
            self.m.publish(t, x_m, v_m, f_h, a_m)
            lost = drop is not None and drop(k)
            u, to_slave = self.m.command(None if lost else to_master)
            if edit_m2s is not None:
                to_slave = edit_m2s(k, to_slave)
            tau, _ = self.s.command(None if lost else to_slave)
            for key, val in zip(self.log, (t, x_m, x_s, f_s, u, tau, self.s.saturated, self.m.saturated,
                                           self.m.fault is not None, self.s.fault is not None), strict=True):
                self.log[key].append(val)
            self.dev.write(u)
            self.plant.write(tau)
            self.k += 1
        return {key: np.array(val) for key, val in self.log.items()}


def assert_sane(log, lim, since=0):
    """Commands finite and within their limits; saturated no longer than the ramp; x_s bounded."""
    for key, cap in (("u_m", lim.f_max), ("tau_s", lim.tau_max)):
        assert np.all(np.isfinite(log[key])) and np.abs(log[key]).max() <= cap, key
    assert longest_run(log["sat_s"][since:]) <= N_RAMP, "tau_s saturated for longer than the ramp"
    assert longest_run(log["sat_m"][since:]) <= N_RAMP, "u_m saturated for longer than the ramp"
    assert np.abs(log["x_s"]).max() < 1.0                                     # no runaway


def tracking_error(log, t0, t1):
    sel = (log["t"] >= t0) & (log["t"] < t1)
    return np.abs(log["x_s"][sel] - log["x_m"][sel]).max()


# ------------------------------------------------------------------------------------------------
# (a) a start 5 cm away from the master
# ------------------------------------------------------------------------------------------------
def test_a_start_5_cm_from_the_master_converges_without_saturating():
    """The slave starts at 5 cm, the master at 0 (the sites configured at 0: the filters start from the
    measurement, not from the configuration); the reference filter carries the slave to the master."""
    n = 3000
    cfg = uwteleop.Config().with_overrides({"sim.t_final": n * T})
    plant_cfg = cfg.with_overrides({"slave.x0": 0.05})
    loop = Loop(plant_cfg, cfg, n + 1)
    log = loop.run(n)
    assert loop.m.fault is None and loop.s.fault is None
    assert_sane(log, loop.lim)
    assert log["sat_s"].sum() == 0                        # before: 5734 of 5747 samples at -1000 N
    assert tracking_error(log, 2.0, 3.0) < 3e-3


# ------------------------------------------------------------------------------------------------
# (b) a step of the reference mid-run
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("step,wall", [(0.05, True), (-0.1, False)], ids=["+5cm-wall", "-10cm-free"])
def test_a_reference_step_mid_run_is_shaped_not_saturated(step, wall):
    """From t = 1 s the master's messages carry x_m + step (a re-homed encoder, an acoustic update):
    the slave moves there without saturating and tracks the shifted reference within a few mm; the
    hand feels the contact force build up (+5 cm into the wall), never a step of it."""
    n, k_step = 3500, 1000
    cfg = uwteleop.Config().with_overrides({"sim.t_final": n * T, "environment.enabled": wall})
    codec = W.Codec(W.KIND_M2S)

    def shifted(k, msg):
        if k < k_step:
            return msg
        flags, session, echo, seq, t, x, *rest = codec.decode_all(msg)
        return codec.encode(seq, t, flags, x + step, *rest, session=session, echo=echo)
    loop = Loop(cfg, cfg, n + 1)
    log = loop.run(n, edit_m2s=shifted)
    assert loop.m.fault is None and loop.s.fault is None
    assert_sane(log, loop.lim)
    assert log["sat_s"].sum() == 0
    sel = log["t"] >= 3.0
    assert np.abs(log["x_s"][sel] - (log["x_m"][sel] + step)).max() < 3e-3
    assert np.abs(np.diff(log["u_m"])).max() < 3.0          # N per sample: no kick on the hand


# ------------------------------------------------------------------------------------------------
# (c) a reset of both sites mid-run
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["free", "contact"])
def test_a_reset_of_both_sites_mid_run_is_bumpless(scenario):
    """Both sites reset at t = 1.2 s, moving (and in contact): no saturation, the master's command
    continues without a step, the slave's stays near its last, tracking continues."""
    n, k_reset = 3000, 1200
    cfg = uwteleop.simulate(scenario, **{"sim.t_final": n * T}).config
    loop = Loop(cfg, cfg, n + 1)

    def reset(k, lp):
        if k == k_reset:
            assert abs(lp.dev.x_m) > 1e-3                 # not at the configured start
            lp.m.reset()
            lp.s.reset()
    log = loop.run(n, before=reset)
    assert loop.m.fault is None and loop.s.fault is None
    assert_sane(log, loop.lim)
    assert log["sat_s"].sum() == 0 and log["sat_m"].sum() == 0
    du = np.abs(np.diff(log["u_m"][k_reset - 1:k_reset + N_RAMP + 5]))
    assert du.max() < 3.0, du.max()                        # before: +-500 N
    dtau = np.abs(np.diff(log["tau_s"][k_reset - 1:k_reset + 5]))
    assert dtau.max() < 100.0, dtau.max()
    assert tracking_error(log, k_reset * T + 0.5, n * T) < 5e-3


def test_resynchronisation_after_a_link_loss_holds_then_tracks():
    """The documented resynchronisation: the link is lost for 0.4 s (both sites fault: the slave holds,
    the master's force ramps to 0), the master is restarted (a new controller, configured at x_m = 0,
    the handle elsewhere) and the slave reset; then the pair tracks again without a kick."""
    n, k_cut, k_back = 3500, 800, 1200
    cfg = uwteleop.simulate("free", **{"sim.t_final": n * T}).config
    loop = Loop(cfg, cfg, n + 1)
    k_fault = {}

    def events(k, lp):
        if k == k_back:
            assert lp.m.fault.startswith("link lost") and lp.s.fault.startswith("link lost")
            k_fault["m"] = int(round(lp.m.fault_time / T))
            k_fault["s"] = int(round(lp.s.fault_time / T))
            lp.m = MasterController(cfg, lp.lim).activate()   # a new master process
            lp.s.reset()
    log = loop.run(n, drop=lambda k: k_cut <= k < k_back, before=events)
    assert loop.m.fault is None and loop.s.fault is None
    assert_sane(log, loop.lim)
    # entering the safe command: ramps over safe_ramp, from the last command (no step)
    km, ks = k_fault["m"], k_fault["s"]
    u_ramp = log["u_m"][km - 1:km + N_RAMP]
    np.testing.assert_allclose(u_ramp, u_ramp[0] * (1.0 - np.arange(N_RAMP + 1) / N_RAMP), atol=1e-9)
    assert np.abs(np.diff(log["tau_s"][ks - 1:ks + N_RAMP])).max() < 5.0
    # the hold: the arm stays where it was at the fault (the disturbance d(t) = 30 N on K_d Lambda)
    held = slice(ks + N_RAMP, k_back)
    assert np.abs(log["x_s"][held] - log["x_s"][ks - 1]).max() < 6e-3
    # after: no kick on the hand (a new master whose configured start is not where the handle is)
    assert abs(log["x_m"][k_back]) > 1e-3
    assert np.abs(np.diff(log["u_m"][k_back - 1:k_back + N_RAMP + 5])).max() < 3.0
    assert log["sat_s"][k_back:].sum() == 0
    assert tracking_error(log, k_back * T + 1.5, n * T) < 5e-3


def test_a_link_loss_in_contact_ramps_both_commands_into_the_safe_ones():
    """In contact (f_s ~ 97 N, the hand held back by u_m ~ -99 N) the link is lost: the reflected force
    and the arm's torque reach the safe commands in steps of at most |c_0| / n per sample (before: 99 N
    and 106 N in one sample).  What the ramp cannot change: once the reflected force is gone the hand's
    push moves the handle (~8 cm in 0.2 s here), and the hold, a PD about x_hold, lets the wall push the
    arm back by f_s / (K_d Lambda) (~2 cm): both are the safe commands' (docs/deployment.md)."""
    n, k_cut = 1700, 1200
    cfg = uwteleop.simulate("contact", **{"sim.t_final": n * T}).config
    loop = Loop(cfg, cfg, n + 1)
    log = loop.run(n, drop=lambda k: k >= k_cut)
    assert loop.m.fault.startswith("link lost") and loop.s.fault.startswith("link lost")
    assert_sane(log, loop.lim)
    km, ks = (int(round(c.fault_time / T)) for c in (loop.m, loop.s))
    u0, tau0 = log["u_m"][km - 1], log["tau_s"][ks - 1]
    assert abs(u0) > 50.0 and log["f_s"][ks - 1] > 50.0                    # in contact, pushing
    assert np.abs(np.diff(log["u_m"][km - 1:])).max() <= abs(u0) / N_RAMP * (1 + 1e-9)
    assert np.all(log["u_m"][km + N_RAMP - 1:] == 0.0)
    assert np.abs(np.diff(log["tau_s"][ks - 1:])).max() < 0.05 * abs(tau0)
    # the hold's static yield under the wall's force and the disturbance d(t), with some overshoot
    yield_ = (log["f_s"][ks - 1] + cfg.slave.d_amp) / (cfg.asmc.K_d * cfg.asmc.Lambda)
    assert np.abs(log["x_s"][ks:] - log["x_s"][ks - 1]).max() < 1.3 * yield_


# ------------------------------------------------------------------------------------------------
# (d) a fault on the very first sample
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["peer fault", "bad f_s"])
def test_a_fault_on_the_first_sample_holds_the_arm_where_it_is(how):
    """The arm at rest at 0.3 m, the sites configured at 0; the first sample faults (the master's first
    message carries the fault flag, or f_s is NaN): the hold keeps the arm at 0.3 m (before: -1000 N
    toward 0)."""
    n = 1000
    cfg = uwteleop.Config().with_overrides({"sim.t_final": n * T, "slave.d_amp": 0.0,
                                            "environment.enabled": False})
    plant = SimSlavePlant(cfg.with_overrides({"slave.x0": 0.3}), n + 1)
    s = SlaveController(cfg).activate()
    codec = W.Codec(W.KIND_M2S)
    xs, taus = [], []
    for k in range(n):
        t = k * T
        x_s, v_s, f_s = plant.read()
        if k == 0 and how == "bad f_s":
            f_s = math.nan
        s.publish(t, x_s, v_s, f_s)
        msg = codec.encode(k + 1, t, W.FLAG_FAULT if (k == 0 and how == "peer fault") else 0,
                           0.0, 0.0, 0.0, 0.0, 0.0)
        tau, _ = s.command(msg)
        plant.write(tau)
        xs.append(x_s)
        taus.append(tau)
    assert s.fault is not None and s.fault_time == 0.0
    assert s.last["x_hold"] == 0.3
    assert np.abs(np.array(xs) - 0.3).max() < 1e-3
    assert np.abs(taus).max() < 10.0


def test_a_fault_before_any_valid_position_commands_no_force():
    s = SlaveController().activate()
    s.publish(0.0, math.nan, 0.0, 0.0)
    tau, _ = s.command(None)
    assert s.fault.startswith("non-finite input") and tau == 0.0


# ------------------------------------------------------------------------------------------------
# the ramp itself
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("ramp", [0.0, 0.02, RAMP])
def test_the_safe_command_ramp_lasts_the_configured_time(ramp):
    """A master pushing 40 N on the hand (a constant reflected force) loses its link: its command
    reaches 0 after exactly ceil(safe_ramp / T) samples, linearly, within the limit."""
    cfg = uwteleop.Config().with_overrides({"dob.enabled": False})     # u_m = tau_m = -f_s (eq. 34)
    lim = SiteLimits.from_config(cfg, safe_ramp=ramp)
    m = MasterController(cfg, lim).activate()
    codec = W.Codec(W.KIND_S2M)
    u = []
    for k in range(300):
        t = k * T
        m.publish(t, 0.0, 0.0, 0.0, 0.0)
        msg = codec.encode(k + 1, t, 0, 40.0, 0.0, 0.0) if k < 50 else None
        u.append(m.command(msg)[0])
    u = np.array(u)
    k_f = int(round(m.fault_time / T))
    n = int(math.ceil(ramp / T - 1e-9))
    assert m.fault.startswith("link lost") and abs(u[k_f - 1]) > 30.0
    if n:
        np.testing.assert_allclose(u[k_f:k_f + n], u[k_f - 1] * (1.0 - np.arange(1, n + 1) / n), atol=1e-12)
        assert np.all(u[k_f:k_f + n - 1] != 0.0)
    assert np.all(u[k_f + max(n, 1) - 1:] == 0.0)


# ------------------------------------------------------------------------------------------------
# n DOF: planar2 (the cheapest arm to build), the same rules
# ------------------------------------------------------------------------------------------------
NDOF = "planar2-contact"


@pytest.fixture(scope="module")
def ndof_cfg():
    from uwteleop import ndof

    return ndof.resolve(NDOF, None, {"sim.t_final": 3.5})


class NdofLoop:
    """The n-DOF sites with the simulated n-DOF devices over a zero-delay link (the 1-DOF Loop's order);
    logs the task-space tool position x_s and the reference x_d the master commands."""

    def __init__(self, cfg, n):
        from uwteleop.deploy import NdofMasterController, NdofSlaveController
        from uwteleop.deploy.devices import SimNdofMasterDevice, SimNdofSlavePlant

        self.cfg, self.T = cfg, cfg.sim.T
        self.dev, self.plant = SimNdofMasterDevice(cfg, n + 1), SimNdofSlavePlant(cfg, n + 1)
        self.lim = SiteLimits.from_config(cfg)
        self.m = NdofMasterController(cfg, self.lim).activate()
        self.s = NdofSlaveController(cfg, self.lim).activate()
        self.k = 0
        self.log = {key: [] for key in ("u_m", "tau_s", "x_s", "x_d", "sat_s", "sat_m")}

    def run(self, n, drop=None, before=None):
        S, k_pos = self.s.S, self.cfg.master.k_pos
        for _ in range(n):
            k = self.k
            if before is not None:
                before(k, self)
            t = k * self.T
            q_m, v_m, f_h, a_m = self.dev.read()
            q_s, v_s, f_s = self.plant.read()
            to_m, to_s = self.s.publish(t, q_s, v_s, f_s), self.m.publish(t, q_m, v_m, f_h, a_m)
            lost = drop is not None and drop(k)
            u = self.m.command(None if lost else to_m)
            tau = self.s.command(None if lost else to_s)
            x_s = np.array(S.slave_nom.task(q_s, v_s)[0], dtype=float)
            x_d = S.x_s0 + k_pos * (self.s._xm[:S.n] - S.x_m0)
            vals = (u, tau, x_s, x_d, self.s.saturated, self.m.saturated)
            for key, val in zip(self.log, vals, strict=True):
                self.log[key].append(np.copy(val))
            self.dev.write(u)
            self.plant.write(tau)
            self.k += 1
        return {key: np.array(val) for key, val in self.log.items()}


def assert_ndof_sane(log, lim):
    assert np.all(np.isfinite(log["u_m"])) and np.abs(log["u_m"]).max() <= lim.f_max
    assert np.all(np.isfinite(log["tau_s"])) and np.abs(log["tau_s"]).max() <= lim.tau_max
    assert longest_run(log["sat_s"]) <= N_RAMP and longest_run(log["sat_m"]) <= N_RAMP
    assert np.abs(log["x_s"]).max() < 5.0                                   # no runaway


def test_ndof_a_reset_of_both_sites_mid_run_is_bumpless(ndof_cfg):
    """planar2 in contact, both sites reset at 1.2 s (moving, the master away from its start): no
    saturated sample (before: 25 at the 200 N m joint limit), no step of the master's torques, the tool
    tracks on."""
    n, k_reset = 2500, 1200
    loop = NdofLoop(ndof_cfg, n)

    def reset(k, lp):
        if k == k_reset:
            lp.m.reset()
            lp.s.reset()
    log = loop.run(n, before=reset)
    assert loop.m.fault is None and loop.s.fault is None
    assert_ndof_sane(log, loop.lim)
    assert log["sat_s"].sum() == 0 and log["sat_m"].sum() == 0
    assert np.abs(np.diff(log["u_m"][k_reset - 1:k_reset + N_RAMP + 5], axis=0)).max() < 0.5   # N m
    e = np.linalg.norm(log["x_s"] - log["x_d"], axis=1)
    assert e[k_reset + 300:].max() < 2e-3
    jump = np.linalg.norm(log["x_s"][k_reset:k_reset + 200] - log["x_s"][k_reset], axis=1).max()
    assert jump < 0.02                                    # before: oberon3's tool snapped 90 mm in 0.2 s


def test_ndof_link_loss_holds_ramps_and_resynchronises(ndof_cfg):
    """The link lost for 0.4 s: the master's torques ramp to 0 over safe_ramp, the slave ramps into its
    hold and the tool stays where it was; a new master (configured at q_m0, the handle elsewhere) and a
    reset slave then track again within the limits."""
    from uwteleop.deploy import NdofMasterController

    n, k_cut, k_back = 2500, 700, 1100
    loop = NdofLoop(ndof_cfg, n)
    k_fault = {}

    def events(k, lp):
        if k == k_back:
            assert lp.m.fault.startswith("link lost") and lp.s.fault.startswith("link lost")
            k_fault["m"], k_fault["s"] = (int(round(c.fault_time / lp.T)) for c in (lp.m, lp.s))
            lp.m = NdofMasterController(lp.cfg, lp.lim).activate()
            lp.s.reset()
    log = loop.run(n, drop=lambda k: k_cut <= k < k_back, before=events)
    assert loop.m.fault is None and loop.s.fault is None
    assert_ndof_sane(log, loop.lim)
    km, ks = k_fault["m"], k_fault["s"]
    u = log["u_m"][km - 1:km + N_RAMP]
    w = (np.arange(N_RAMP + 1) / N_RAMP)[:, None]
    np.testing.assert_allclose(u, (1.0 - w) * u[0], atol=1e-9)              # the ramp to no torque
    assert np.all(log["u_m"][km + N_RAMP - 1:k_back] == 0.0)
    step = np.abs(np.diff(log["tau_s"][ks - 1:ks + N_RAMP + 1], axis=0)).max()
    assert step < 0.1 * np.abs(log["tau_s"][ks - 1]).max() + 1.0            # no step into the hold
    x_hold = log["x_s"][ks - 1]
    assert np.linalg.norm(log["x_s"][ks:k_back] - x_hold, axis=1).max() < 5e-3
    e = np.linalg.norm(log["x_s"] - log["x_d"], axis=1)
    assert e[k_back + 1000:].max() < 2e-3


def test_ndof_a_fault_on_the_first_sample_holds_the_tool_where_it_is(ndof_cfg):
    """The master's first message carries the fault flag: the slave holds the tool at its first
    measured position against gravity and buoyancy (before: x_hold unset, zero torque, the arm fell)."""
    from uwteleop.deploy import NdofSlaveController
    from uwteleop.deploy.devices import SimNdofSlavePlant

    n = 600
    cfg = ndof_cfg
    plant = SimNdofSlavePlant(cfg, n + 1)
    s = NdofSlaveController(cfg).activate()
    codec = W.Codec(W.KIND_M2S, s.n)
    xs = []
    for k in range(n):
        t = k * cfg.sim.T
        q_s, v_s, f_s = plant.read()
        s.publish(t, q_s, v_s, f_s)
        tau = s.command(codec.encode(k + 1, t, W.FLAG_FAULT if k == 0 else 0, *([0.0] * (5 * s.n))))
        plant.write(tau)
        xs.append(np.array(s.S.slave_nom.task(q_s, v_s)[0], dtype=float))
    assert s.fault == "peer fault: the master is in its fault state" and s.fault_time == 0.0
    assert np.linalg.norm(np.array(xs) - xs[0], axis=1).max() < 5e-3


# ------------------------------------------------------------------------------------------------
# the DOB's restart (blocks.master.master_restart): identities
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("x,v,d_hat", [(0.05, 0.0, 0.0), (0.05, 0.2, 0.0), (-0.3, -0.5, -3.0)])
def test_master_restart_is_the_observers_steady_state(method, x, v, d_hat):
    """Restarted on a master moving at v through x, fed that ramp and the input w that made d_hat, the
    observer's output stays d_hat (it is the steady state); at rest it is master_state0's state."""
    from uwteleop.blocks.master import DOBParams, master_control, master_restart, master_state0, \
        pack_master_controller

    dob = DOBParams(method=method)
    km = pack_master_controller(dob, True, T)
    z = np.zeros(3)
    master_restart(z, x, v, d_hat, T, km)
    out = [master_control(x + v * T * k, v, 0.0, 0.0, z, km)[2] for k in range(200)]
    # f_h = 0, f_s = 0: w = u_m = b_n v - d_hat, the input of the history (Z_m^q of a ramp is b_n v)
    np.testing.assert_allclose(out, d_hat, atol=1e-6 * max(1.0, abs(x) * 1e3))
    if v == 0.0 and d_hat == 0.0:
        # two solvers of I - A_d (LAPACK, ours): apart by its conditioning (zoh: states ~4e7)
        np.testing.assert_allclose(z, master_state0(dob, T, x), rtol=1e-8)


def test_ndof_a_lost_link_resumes_by_itself_with_resume_auto(ndof_cfg):
    """The same 0.4 s loss with ``channel.resume = "auto"`` (and resume_max 1 s): no new master, no
    reset; each site starts a new session at its fault and both resume by themselves, bumplessly, at
    the link's return, within the limits, and track again (the session protocol, n DOF)."""
    n, k_cut, k_back = 2500, 700, 1100
    cfg = ndof_cfg.with_overrides({"channel.resume": "auto"})
    loop = NdofLoop(cfg, n)
    log = loop.run(n, drop=lambda k: k_cut <= k < k_back)
    assert loop.m.fault is None and loop.s.fault is None
    assert loop.m.stats["resumed"] == 1 and loop.s.stats["resumed"] == 1
    assert_ndof_sane(log, loop.lim)
    e = np.linalg.norm(log["x_s"] - log["x_d"], axis=1)
    assert e[k_back + 1000:].max() < 2e-3

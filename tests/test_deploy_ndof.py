"""The n-DOF site controllers: the n-DOF simulator's commands bit for bit, and the 1-DOF safety rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwteleop import ndof
from uwteleop.deploy import NdofMasterController, NdofSlaveController, SiteLimits
from uwteleop.deploy import wire as W
from uwteleop.ndof.config import EXACT_SENSORS, IDEALISED
from uwteleop.ndof.engine import Setup


# the reference implementation of the arm model (Pinocchio) in the simulator and in the sites, so that
# both compute the kinematics with the same code (the compiled one agrees to rounding: test_ndof_plant)
MODEL = "pinocchio"


@pytest.fixture(scope="module")
def run():
    from uwteleop.ndof.engine import simulate_config

    # the idealised set-up: the sites read the logged exact states, as the simulator's controllers do
    traj = simulate_config(ndof.resolve("planar2-contact", None, {**IDEALISED, "sim.t_final": 0.4}),
                           model=MODEL)
    S = Setup(traj.config, MODEL)
    n = S.n

    def g(name, k):
        return np.array([traj[f"{name}_{i}"][k] for i in range(n)])
    rows = []
    u_prev = S.u_m0.copy()
    for k in range(traj.t.size):
        t = float(traj.t[k])
        q_m, v_m = g("q_m", k), g("v_m", k)
        a_m = S.master_accel(t, q_m, v_m, u_prev)[0]          # the simulator's sensed acceleration
        rows.append(dict(t=t, q_m=q_m, v_m=v_m, f_h=g("f_h", k), a_m=a_m, q_s=g("q_s", k),
                         v_s=g("v_s", k), f_s=g("f_s", k), u_m=g("u_m", k), tau_s=g("tau_s", k)))
        u_prev = rows[-1]["u_m"]
    return traj, rows


def replay(rows, m, s, edit=None):
    U, TAU = [], []
    for k, r in enumerate(rows):
        mv = [r["t"], r["q_m"], r["v_m"], r["f_h"], r["a_m"]]
        sv = [r["t"], r["q_s"], r["v_s"], r["f_s"]]
        if edit is not None:
            mv, sv = edit(k, "master", mv), edit(k, "slave", sv)
        to_s, to_m = m.publish(*mv), s.publish(*sv)
        U.append(m.command(to_m))
        TAU.append(s.command(to_s))
    return np.array(U), np.array(TAU)


def sites(cfg, **limits):
    lim = SiteLimits.from_config(cfg, **limits)
    return (NdofMasterController(cfg, lim, Setup(cfg, MODEL)).activate(),
            NdofSlaveController(cfg, lim, Setup(cfg, MODEL)).activate())


def test_replay_equals_the_ndof_simulator_bit_for_bit(run):
    traj, rows = run
    m, s = sites(traj.config)
    U, TAU = replay(rows, m, s)
    np.testing.assert_array_equal(U, np.array([r["u_m"] for r in rows]))
    np.testing.assert_array_equal(TAU, np.array([r["tau_s"] for r in rows]))
    assert m.fault is None and s.fault is None
    assert len(m._out_codec.encode(1, 0.0, 0, *([0.0] * 10))) == W.message_length(W.KIND_M2S, 2)


K = 150
BAD = [(lambda a: a * math.nan, "non-finite input"), (lambda a: a + 1e9, "input out of range"),
       (lambda a: None, "wrong input type"), (lambda a: a.tolist(), "wrong input type"),
       (lambda a: a[:1], "wrong input type"), (lambda a: a.astype(np.float32), "wrong input type")]


@pytest.mark.parametrize("site,field", [("master", 1), ("master", 3), ("slave", 1), ("slave", 3)])
@pytest.mark.parametrize("bad,cause", BAD)
def test_bad_inputs(run, site, field, bad, cause):
    traj, rows = run

    def edit(k, which, vals):
        if which == site and k == K:
            vals = list(vals)
            vals[field] = bad(vals[field])
        return vals
    m, s = sites(traj.config)
    U, TAU = replay(rows, m, s, edit)
    ctl = m if site == "master" else s
    assert ctl.fault.startswith(cause) and ctl.INPUTS[field] in ctl.fault, ctl.fault
    assert np.all(np.isfinite(U)) and np.all(np.isfinite(TAU))
    assert np.abs(U).max() <= m.limits.f_max and np.abs(TAU).max() <= s.limits.tau_max
    np.testing.assert_array_equal(TAU[:K], np.array([r["tau_s"] for r in rows[:K]]))
    if site == "master":                  # the ramp from the last torques to none (safety.ramp_to_safe)
        n = m._n_ramp
        w = np.minimum(np.arange(1, len(U) - K + 1) / n, 1.0)[:, None]
        np.testing.assert_allclose(U[K:], (1.0 - w) * U[K - 1], rtol=1e-12, atol=1e-12)
        assert np.all(U[K + n - 1:] == 0.0)
    # the peer sees the fault flag from the next message on
    other = s if site == "master" else m
    assert other.fault == f"peer fault: the {ctl.SITE} is in its fault state"
    # after reset(restore_estimates=True) the pair computes what a fresh pair does after its reset
    m.reset(restore_estimates=True)
    s.reset(restore_estimates=True)
    m2, s2 = sites(traj.config)
    m2.reset(restore_estimates=True)
    s2.reset(restore_estimates=True)
    m2._last_cmd[:] = m._last_cmd         # the master's ramp-in starts at the torque held before
    a, b = replay(rows[:60], m, s), replay(rows[:60], m2, s2)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_time_backwards_and_link_lost(run):
    traj, rows = run
    m, s = sites(traj.config)
    r = rows[0]
    s.update(0.01, r["q_s"], r["v_s"], r["f_s"])
    s.update(0.005, r["q_s"], r["v_s"], r["f_s"])
    assert s.fault == "time went backwards: t = 0.005 after t = 0.01"
    m = NdofMasterController(traj.config, setup=Setup(traj.config, MODEL)).activate()
    for k in range(101 + m._n_ramp):      # the fault at 0.101 s, then its ramp to no torque
        u, _ = m.update(k * 1e-3, r["q_m"], r["v_m"], r["f_h"], None, r["a_m"])
    assert m.fault.startswith("link lost: no valid message from the slave") and np.all(u == 0.0)


def test_slave_saturation_stops_adaptation_and_holds_within_limits(run):
    traj, rows = run
    m, s = sites(traj.config, tau_max=2.0)
    n_sat = 0
    for r in rows:
        to_s = m.publish(r["t"], r["q_m"], r["v_m"], r["f_h"], r["a_m"])
        s.publish(r["t"], r["q_s"], r["v_s"], r["f_s"])
        before = s.state
        tau = s.command(to_s)
        assert np.abs(tau).max() <= 2.0
        if s.saturated:
            n_sat += 1
            np.testing.assert_array_equal(s.state["theta_hat"], before["theta_hat"])
            af = s.S.asmc.af
            np.testing.assert_array_equal(s.state["tau_f"], af * before["tau_f"] + (1.0 - af) * tau)
    assert n_sat > 20 and s.stats["saturated"] == n_sat


def test_a_restarted_peer_is_not_obeyed_the_watchdog_says_so_and_a_reset_takes_it(run):
    """The session protocol, n DOF (the 1-DOF rule): a restarted master is a new site with a new session;
    the linked slave obeys none of its messages, so its watchdog finds the lost link after the timeout,
    holds within its limits and tells the master; after reset() the new master is obeyed."""
    traj, rows = run
    m, s = sites(traj.config)
    for r in rows[:20]:
        to_s = m.publish(r["t"], r["q_m"], r["v_m"], r["f_h"], r["a_m"])
        s.update(r["t"], r["q_s"], r["v_s"], r["f_s"], to_s)
    assert s.fault is None and s.stats["received"] == 20
    m2 = sites(traj.config)[0]                      # the restarted master
    k = 20
    while s.fault is None:
        r = rows[k]
        tau, out = s.update(r["t"], r["q_s"], r["v_s"], r["f_s"],
                            m2.publish(r["t"], r["q_m"], r["v_m"], r["f_h"], r["a_m"]))
        assert np.all(np.isfinite(tau)) and np.abs(tau).max() <= s.limits.tau_max
        k += 1
        assert k < len(rows)
    assert s.fault.startswith("link lost") and s.stats["received"] == 20
    assert rows[k - 1]["t"] - rows[19]["t"] > s.limits.timeout
    assert s.dropped_by_reason["another session"] == k - 20
    r = rows[k]                                     # the next message says so: the master learns it
    _, out = s.update(r["t"], r["q_s"], r["v_s"], r["f_s"], None)
    assert W.Codec(W.KIND_S2M, s.n).decode(out)[0] & W.FLAG_FAULT
    s.reset()
    k += 1
    r = rows[k]
    s.update(r["t"], r["q_s"], r["v_s"], r["f_s"], m2.publish(r["t"], r["q_m"], r["v_m"], r["f_h"], r["a_m"]))
    assert s.fault is None and s.stats["received"] == 21


# the sites read what the devices give; the simulated devices give the exact states (the bridge has no
# sensor models): the simulator's sensors exact too (EXACT_SENSORS), its other defaults kept (LuGre,
# filtered a_m)


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [EXACT_SENSORS,
                                       {**EXACT_SENSORS, "environment.m_e": 0.5, "sim.substeps": 2},
                                       IDEALISED])
def test_simulated_ndof_devices_close_the_loop_as_the_ndof_simulator(overrides):
    """The bridge's simulated n-DOF devices (the engine's compiled plants, one plant each; the slave with
    its LuGre bristle states, or tanh) with the two site controllers in lock step, no delay: the n-DOF
    simulator's u_m and tau_s, to rounding (the master site's kinematics are Pinocchio's, the
    simulator's the compiled ones)."""
    from uwteleop.deploy.devices import SimNdofMasterDevice, SimNdofSlavePlant
    from uwteleop.errors import UwteleopError
    from uwteleop.ndof.engine import simulate_config

    N = 300
    cfg = ndof.resolve("alpha3-contact", None, {**overrides, "sim.t_final": N * 1e-3})
    md, sp = SimNdofMasterDevice(cfg, N), SimNdofSlavePlant(cfg, N)
    m, s = NdofMasterController(cfg).activate(), NdofSlaveController(cfg).activate()
    U, TAU = [], []
    for k in range(N):
        t = k * cfg.sim.T
        q_m, v_m, f_h, a_m = md.read()
        q_s, v_s, f_s = sp.read()
        assert all(a.shape == (3,) and a.dtype == np.float64 for a in (q_m, v_m, f_h, a_m, q_s, v_s, f_s))
        to_s, to_m = m.publish(t, q_m, v_m, f_h, a_m), s.publish(t, q_s, v_s, f_s)
        U.append(m.command(to_m))
        TAU.append(s.command(to_s))
        md.write(U[-1])
        sp.write(TAU[-1])
    assert m.fault is None and s.fault is None
    traj = simulate_config(cfg)
    for got, name in ((np.array(U), "u_m"), (np.array(TAU), "tau_s")):
        ref = np.column_stack([traj[f"{name}_{i}"] for i in range(3)])[:N]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert np.abs(np.array(TAU)).max() > 0.1 and np.linalg.norm(sp.read()[2]) > 0.0   # in contact
    with pytest.raises(UwteleopError, match=r"tau_s of shape \(2,\); must be \(3,\)"):
        sp.write(np.zeros(2))


@pytest.mark.parametrize("name, overrides", [("oberon3-contact", {}),
                                             ("alpha3-intermittent", {"sim.substeps": 2}),
                                             ("planar2-contact", {"environment.m_e": 0.5})])
def test_simulated_slave_plant_carries_the_lugre_bristles_as_the_simulator(name, overrides):
    """The bridge's simulated slave with LuGre friction (the default), driven by the simulator's logged
    torques tau_s(k), reads the simulator's q_s, v_s, f_s at every sample to 1e-12 (relative to each
    signal's range; measured: bit for bit) over 0.5 s: it carries the bristle deflections z from period
    to period as the simulator's plant state does.  Without them (z reset every period) the stuck joints'
    presliding would start over each period and the run would leave the simulator's."""
    from uwteleop.deploy.devices import SimNdofSlavePlant
    from uwteleop.ndof.engine import simulate_config

    N = 500
    cfg = ndof.resolve(name, None, {**EXACT_SENSORS, **overrides, "sim.t_final": N * 1e-3})
    assert cfg.slave.friction_model == "lugre"
    traj = simulate_config(cfg)
    n = int(traj.settings["n_dof"])
    log = {s: np.column_stack([traj[f"{s}_{i}"] for i in range(n)]) for s in ("q_s", "v_s", "f_s", "tau_s")}
    sp = SimNdofSlavePlant(cfg, N)
    assert sp.z.shape == (n,) and not sp.z.any()
    got = {s: [] for s in ("q_s", "v_s", "f_s")}
    for k in range(N):
        for s, a in zip(("q_s", "v_s", "f_s"), sp.read(), strict=True):
            got[s].append(a)
        sp.write(log["tau_s"][k])
    for s, a in got.items():
        ref = log[s][:N]
        np.testing.assert_allclose(np.array(a), ref, rtol=0, atol=1e-12 * max(np.abs(ref).max(), 1e-300),
                                   err_msg=s)
    assert np.abs(sp.z).max() > 0.0                        # the bristles did deflect
    assert np.abs(log["f_s"]).max() > 0.0 or name == "alpha3-intermittent"
    # the same torques into a plant whose bristles are reset every period leave the simulator's motion
    sp2 = SimNdofSlavePlant(cfg, N)
    dev = 0.0
    for k in range(N):
        dev = max(dev, float(np.abs(sp2.read()[0] - log["q_s"][k]).max()))
        sp2.z[:] = 0.0
        sp2.write(log["tau_s"][k])
    assert dev > 1e-3, dev                                 # measured 0.015-0.064 rad


def test_the_slave_site_limits_the_reference_rates_as_the_simulator():
    """The reference-rate governor (asmc.v_limit_scale, here at 5 % of planar2's ratings so that it
    binds) in the slave site: the same torques as the simulator's, bit for bit, and its count of
    rate-limited samples is the simulator's log's (sat_v)."""
    from uwteleop.ndof.engine import simulate_config

    traj = simulate_config(ndof.resolve("planar2-contact", None, {**IDEALISED, "sim.t_final": 0.3,
                                                                   "asmc.v_limit_scale": 0.05}), model=MODEL)
    S = Setup(traj.config, MODEL)
    n = S.n
    rows, u_prev = [], S.u_m0.copy()
    for k in range(traj.t.size):
        t = float(traj.t[k])
        g = {name: np.array([traj[f"{name}_{i}"][k] for i in range(n)])
             for name in ("q_m", "v_m", "f_h", "q_s", "v_s", "f_s", "u_m", "tau_s")}
        a_m = S.master_accel(t, g["q_m"], g["v_m"], u_prev)[0]
        rows.append(dict(t=t, a_m=a_m, **g))
        u_prev = g["u_m"]
    m, s = sites(traj.config)
    _, TAU = replay(rows, m, s)
    np.testing.assert_array_equal(TAU, np.array([r["tau_s"] for r in rows]))
    bound = int(traj["sat_v"].sum())
    assert bound > 10 and s.stats["rate_limited"] == bound

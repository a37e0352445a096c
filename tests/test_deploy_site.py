"""The site controllers: bit-for-bit equal to the simulator, and safe against every bad input.

Each fault test checks the same four things: the command of the faulty sample and every later one is
finite and within its limit (the ramp from the last applied command to the safe command, both computed
independently here), ``.fault`` names the cause and the input, the fault stays until ``reset()``, and
after ``reset(restore_estimates=True)`` the controller computes exactly what a fresh one does after its
reset (nothing of the fault is left).
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

import uwteleop
from uwteleop.blocks.master import N_ZM, ZM_Z0, ZM_Z2, dob_discrete
from uwteleop.blocks.slave import N_ZS, ZS_ALPHA0, ZS_ETA2, ZS_TAUF
from uwteleop.deploy import MasterController, SiteLimits, SlaveController
from uwteleop.deploy import safety as Z
from uwteleop.deploy import wire as W
from uwteleop.deploy.devices import SimMasterDevice, SimSlavePlant
from uwteleop.errors import ConfigError

M_IN = ("x_m", "v_m", "f_h", "a_m")
S_IN = ("x_s", "v_s", "f_s")


@pytest.fixture(scope="module")
def run():
    """A recorded contact run (0.6 s): the measurements both sites see, as Python floats."""
    traj = uwteleop.simulate("contact", **{"sim.t_final": 0.6})
    cols = {n: traj[n].tolist() for n in ("t", "x_m", "v_m", "a_m", "f_h", "x_s", "v_s", "f_s")}
    return traj, cols


def replay(cols, master, slave, n=None, edit=None):
    """The zero-delay loop of the simulator (engine.step.control_sample's order): the slave publishes
    its packet of t_k (f_s), the master commands with it and sends its packet of t_k, the slave commands
    with that.  ``edit(k, site, values) -> values`` may corrupt a measurement."""
    n = len(cols["t"]) if n is None else n
    u, tau = [], []
    for k in range(n):
        mv = [cols["t"][k]] + [cols[f][k] for f in M_IN]
        sv = [cols["t"][k]] + [cols[f][k] for f in S_IN]
        if edit is not None:
            mv, sv = edit(k, "master", mv), edit(k, "slave", sv)
        to_master = slave.publish(*sv)
        master.publish(*mv)
        um, to_slave = master.command(to_master)
        ts, _ = slave.command(to_slave)
        u.append(um)
        tau.append(ts)
    return np.array(u, dtype=float), np.array(tau, dtype=float)


def sites(cfg, **limits):
    lim = SiteLimits.from_config(cfg, **limits)
    return MasterController(cfg, lim).activate(), SlaveController(cfg, lim).activate()


def n_ramp(ctl):
    """Samples of the ramp into the safe command: ceil(safe_ramp / T)."""
    return int(math.ceil(ctl.limits.safe_ramp / ctl.T - 1e-9))


def assert_ramp(cmd, k_fault, safe, n):
    """cmd[k_fault:] is the ramp from cmd[k_fault - 1] to ``safe`` (an array from k_fault on, or a
    number): c_i = c_0 + min(i / n, 1) (safe_i - c_0), i = 1 at the faulty sample (safety docstring)."""
    c0 = cmd[k_fault - 1]
    rest = np.asarray(cmd[k_fault:], dtype=float)
    safe = np.broadcast_to(np.asarray(safe, dtype=float), rest.shape)
    w = np.minimum(np.arange(1, rest.size + 1) / n, 1.0) if n else np.ones(rest.size)
    np.testing.assert_allclose(rest, c0 + w * (safe - c0), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(rest[n:], safe[n:])              # then the safe command itself


# ------------------------------------------------------------------------------------------------
# equality with the simulator
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["free", "contact", "intermittent", "free-friction"])
def test_replay_equals_the_simulator_bit_for_bit(scenario):
    traj = uwteleop.simulate(scenario, **{"sim.t_final": 2.0})
    cols = {n: traj[n].tolist() for n in ("t", "x_m", "v_m", "a_m", "f_h", "x_s", "v_s", "f_s")}
    m, s = sites(traj.config)
    u, tau = replay(cols, m, s)
    np.testing.assert_array_equal(u, traj["u_m"])
    np.testing.assert_array_equal(tau, traj["tau_s"])
    assert m.fault is None and s.fault is None
    assert s.estimates["alpha_hat"] != list(traj.config.asmc.alpha_hat0)


def test_closed_loop_with_the_simulated_devices_equals_the_simulator():
    """Site controllers + simulated master device + simulated slave plant + an ideal channel = the
    simulator: states, forces and commands bit for bit (the devices are the simulator's physics)."""
    traj = uwteleop.simulate("intermittent", **{"sim.t_final": 1.5})
    cfg = traj.config
    n = traj.t.size - 1
    dev, plant = SimMasterDevice(cfg, n), SimSlavePlant(cfg, n)
    m, s = sites(cfg)
    rec = {k: [] for k in ("x_m", "f_h", "x_s", "f_s", "u_m", "tau_s")}
    for k in range(n + 1):
        t = k * cfg.sim.T
        x_m, v_m, f_h, a_m = dev.read()
        x_s, v_s, f_s = plant.read()
        to_master = s.publish(t, x_s, v_s, f_s)
        m.publish(t, x_m, v_m, f_h, a_m)
        u, to_slave = m.command(to_master)
        tau, _ = s.command(to_slave)
        for key, val in zip(rec, (x_m, f_h, x_s, f_s, u, tau), strict=True):
            rec[key].append(val)
        if k < n:
            dev.write(u)
            plant.write(tau)
    for key, val in rec.items():
        np.testing.assert_array_equal(np.array(val), traj[key], err_msg=key)


CHANNELS = [
    {"channel.delay_fwd": 0.005, "channel.delay_bwd": 0.003},
    {"channel.delay_fwd": 0.005, "channel.delay_bwd": 0.003, "channel.loss": 0.1, "channel.jitter": 0.002},
    {"channel.preset": "tether"},
    {"channel.delay_fwd": 0.01, "channel.delay_bwd": 0.01, "channel.passivity": "wave"},
    {"channel.delay_fwd": 0.01, "channel.delay_bwd": 0.01, "channel.passivity": "tdpa", "channel.loss": 0.05,
     "channel.burst": 3.0},
    # the wave drift compensation (its budget travels in the packets' energy field) and the smooth TDPA
    {"channel.preset": "tether", "channel.passivity": "wave", "channel.wave_drift_gain": 5.0},
    {"channel.preset": "tether", "channel.passivity": "tdpa", "channel.tdpa_reserve": 0.2},
    # model-mediated: the slave site estimates the object, its messages carry the model, the master
    # site renders it (blocks.channel.mmt_estimate, mmt_render)
    {"channel.delay_fwd": 0.05, "channel.delay_bwd": 0.05, "channel.passivity": "mmt", "channel.rate": 100.0,
     "channel.loss": 0.05},
]


@pytest.mark.parametrize("channel", CHANNELS, ids=lambda c: ",".join(f"{k[8:]}={v}" for k, v in c.items()))
def test_replay_through_a_link_with_delay_and_loss_equals_the_simulator(channel):
    """The simulated run's measurements through the two site controllers and a Python channel that
    delivers, at each sample, the packet the simulator's link schedule says each side holds: the
    simulator's u_m and tau_s bit for bit, with delay, jitter, loss and each passivity layer (the sites
    run the channel block's ports; their messages carry its packets)."""
    from uwteleop.blocks.channel import KC_NB, KC_NF, pack_channel
    from uwteleop.system import link

    traj = uwteleop.simulate("contact", **{"sim.t_final": 1.5, **channel})
    cfg = traj.config
    n = traj.t.size
    sched = link(cfg, n - 1).sched
    kc = pack_channel(cfg.channel, cfg.sim.T)
    delay = {0: int(kc[KC_NF]), 1: int(kc[KC_NB])}

    def held(k, col):           # the send sample of the packet a side holds at k (blocks.channel.rx_index)
        if sched.shape[0]:
            return int(sched[k, col])
        return k - delay[col] if k >= delay[col] else -1
    cols = {c: traj[c].tolist() for c in ("t", "x_m", "v_m", "a_m", "f_h", "x_s", "v_s", "f_s")}
    m, s = sites(cfg)
    to_slave, to_master, u, tau = [None] * n, [None] * n, [], []
    for k in range(n):
        t = cols["t"][k]
        to_master[k] = s.publish(t, cols["x_s"][k], cols["v_s"][k], cols["f_s"][k])
        m.publish(t, cols["x_m"][k], cols["v_m"][k], cols["f_h"][k], cols["a_m"][k])
        j = held(k, 1)
        um, to_slave[k] = m.command(to_master[j] if j >= 0 else None)
        j = held(k, 0)
        ts, to_master[k] = s.command(to_slave[j] if j >= 0 else None)
        u.append(um)
        tau.append(ts)
    np.testing.assert_array_equal(np.array(u), traj["u_m"])
    np.testing.assert_array_equal(np.array(tau), traj["tau_s"])
    assert m.fault is None and s.fault is None


# ------------------------------------------------------------------------------------------------
# bad inputs: non-finite, huge, wrong type or shape, time
# ------------------------------------------------------------------------------------------------
BAD = [(math.nan, "non-finite input"), (math.inf, "non-finite input"), (-math.inf, "non-finite input"),
       (-1e9, "input out of range"), (1e300, "input out of range"), (None, "wrong input type"),
       ("1.0", "wrong input type"), (True, "wrong input type"), (np.ones(3), "wrong input type"),
       ([0.1], "wrong input type"), (np.float64(math.nan), "non-finite input")]
K_BAD = 300


def _inject(field, value, site):
    index = {"master": ("t",) + M_IN, "slave": ("t",) + S_IN}[site].index(field)

    def edit(k, which, vals):
        if which == site and k == K_BAD:
            vals = list(vals)
            vals[index] = value
        return vals
    return edit


def _check_reset(cfg, cols, m, s):
    """After reset(restore_estimates=True) the pair computes what a fresh pair does after its own reset
    (the master's command ramps in, from 0: the fault's ramp is over)."""
    assert m._s[Z.S_LAST_CMD] == 0.0
    m.reset(restore_estimates=True)
    s.reset(restore_estimates=True)
    u, tau = replay(cols, m, s, n=200)
    m2, s2 = sites(cfg)
    m2.reset(restore_estimates=True)
    s2.reset(restore_estimates=True)
    u2, tau2 = replay(cols, m2, s2, n=200)
    np.testing.assert_array_equal(u, u2)
    np.testing.assert_array_equal(tau, tau2)
    assert m.fault is None and s.fault is None


@pytest.mark.parametrize("field", M_IN)
@pytest.mark.parametrize("value,cause", BAD)
def test_bad_master_input(run, field, value, cause):
    traj, cols = run
    m, s = sites(traj.config)
    u, tau = replay(cols, m, s, edit=_inject(field, value, "master"))
    assert m.fault.startswith(cause) and f"{field} = " in m.fault, m.fault
    assert m.fault_time is None or m.fault_time == pytest.approx(cols["t"][K_BAD])
    np.testing.assert_array_equal(u[:K_BAD], traj["u_m"][:K_BAD])     # untouched before
    assert_ramp(u, K_BAD, 0.0, n_ramp(m))                               # safe: no force on the hand
    # the slave sees the master's fault flag (or, for a finite value out of range, the value itself)
    assert s.fault in ("peer fault: the master is in its fault state",
                       f"bad message: {field} = {value!r} from the master"), s.fault
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= s.limits.tau_max)
    _check_reset(traj.config, cols, m, s)


def _hold(cfg, x_s, v_s, x_hold, tau_max):
    """The slave's hold command, written out: -K_d (v_s + Lambda (x_s - x_hold)), clipped."""
    a = cfg.asmc
    return float(np.clip(-a.K_d * (v_s + a.Lambda * (x_s - x_hold)), -tau_max, tau_max))


@pytest.mark.parametrize("field", S_IN)
@pytest.mark.parametrize("value,cause", BAD)
def test_bad_slave_input(run, field, value, cause):
    traj, cols = run
    cfg = traj.config
    m, s = sites(cfg)
    u, tau = replay(cols, m, s, edit=_inject(field, value, "slave"))
    assert s.fault.startswith(cause) and f"{field} = " in s.fault, s.fault
    np.testing.assert_array_equal(tau[:K_BAD], traj["tau_s"][:K_BAD])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= s.limits.tau_max)
    x_hold = cols["x_s"][K_BAD - 1]
    expect = [_hold(cfg, cols["x_s"][k], cols["v_s"][k], x_hold, s.limits.tau_max)
              for k in range(K_BAD, len(cols["t"]))]
    if field != "f_s" or cause == "wrong input type":                  # x_s or v_s unusable: 0
        expect[0] = 0.0                                                 # (a type fault: none read)
    assert_ramp(tau, K_BAD, expect, n_ramp(s))                          # to the hold of x_s at the fault
    assert m.fault in ("peer fault: the slave is in its fault state",
                       f"bad message: {field} = {value!r} from the slave"), m.fault
    assert_ramp(u, int(round(m.fault_time / cfg.sim.T)), 0.0, n_ramp(m))
    _check_reset(cfg, cols, m, s)


def test_zero_torque_safe_mode(run):
    traj, cols = run
    m, s = sites(traj.config, safe_mode="zero")
    _, tau = replay(cols, m, s, edit=_inject("f_s", math.nan, "slave"))
    assert_ramp(tau, K_BAD, 0.0, n_ramp(s))


def test_no_ramp_is_a_step_into_the_safe_command(run):
    traj, cols = run
    m, s = sites(traj.config, safe_mode="zero", safe_ramp=0.0)
    u, tau = replay(cols, m, s, edit=_inject("f_s", math.nan, "slave"))
    assert np.all(tau[K_BAD:] == 0.0) and np.all(u[K_BAD + 1:] == 0.0)


@pytest.mark.parametrize("site", ["master", "slave"])
@pytest.mark.parametrize("dt", [-0.01, 0.0])
def test_time_going_backwards_or_standing_still(run, site, dt):
    traj, cols = run
    m, s = sites(traj.config)
    t_bad = cols["t"][K_BAD - 1] + dt
    replay(cols, m, s, edit=_inject("t", t_bad, site))
    ctl = m if site == "master" else s
    assert ctl.fault == f"time went backwards: t = {t_bad!r} after t = {cols['t'][K_BAD - 1]!r}"
    _check_reset(traj.config, cols, m, s)


def test_non_finite_time(run):
    traj, cols = run
    m, s = sites(traj.config)
    replay(cols, m, s, edit=_inject("t", math.nan, "slave"))
    assert s.fault == "non-finite input: t = nan"


# ------------------------------------------------------------------------------------------------
# the three measured failures of the old single controller
# ------------------------------------------------------------------------------------------------
def test_a_huge_force_reading_commands_no_force(run):
    """Before: f_s = -1e9 N commanded 1.02e9 N to the operator's hand."""
    traj, cols = run
    m, s = sites(traj.config)
    u, _ = replay(cols, m, s, edit=_inject("f_s", -1e9, "slave"))
    assert np.abs(u).max() <= m.limits.f_max
    assert_ramp(u, int(round(m.fault_time / traj.config.sim.T)), 0.0, n_ramp(m))


def test_a_stuck_encoder_is_caught_and_the_torque_stays_bounded():
    """Before: a stuck x_s drove tau_s to 1.4e10 N in 20 s.  Now |tau_s| <= tau_max, and the fault
    comes exactly stuck_samples after the first large command on the frozen reading (safety rule 6)."""
    traj = uwteleop.simulate("free", **{"sim.t_final": 3.0})
    cols = {n: traj[n].tolist() for n in ("t", "x_m", "v_m", "a_m", "f_h", "x_s", "v_s", "f_s")}
    m, s = sites(traj.config, tau_max=60.0)
    frozen = cols["x_s"][500]

    def edit(k, which, vals):
        if which == "slave" and k >= 500:
            vals = list(vals)
            vals[1] = frozen
        return vals
    _, tau = replay(cols, m, s, edit=edit)
    assert np.abs(tau).max() <= 60.0
    assert s.fault.startswith("stuck sensor: x_s = ") and "unchanged for 100 samples" in s.fault
    k_fault = int(round(s.fault_time / traj.config.sim.T))
    large = np.flatnonzero(np.abs(tau[500:]) >= 0.5 * 60.0)
    assert k_fault == 500 + large[0] + 100


def test_a_robot_at_rest_never_counts_as_stuck():
    m, s = sites(uwteleop.Config())
    for k in range(2000):
        t = k * 1e-3
        b = s.publish(t, 0.0, 0.0, 0.0)
        m.publish(t, 0.0, 0.0, 0.0, 0.0)
        u, a = m.command(b)
        assert u == 0.0 and s.command(a)[0] == 0.0
    assert m.fault is None and s.fault is None


def test_one_nan_no_longer_poisons_later_commands(run):
    traj, cols = run
    m, s = sites(traj.config)
    u, tau = replay(cols, m, s, edit=_inject("v_m", math.nan, "master"))
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(tau))


# ------------------------------------------------------------------------------------------------
# the link: lost, duplicated, reordered, corrupted messages; the peer's fault; bad payloads
# ------------------------------------------------------------------------------------------------
def delayed_loop(cols, master, slave, deliver_m2s, deliver_s2m, n=None):
    """A loop over a link: at sample k each site receives the messages ``deliver(k, sent)`` lists
    (from those sent so far), then updates.  Returns the commands."""
    n = len(cols["t"]) if n is None else n
    sent_m, sent_s, u, tau = [], [], [], []
    for k in range(n):
        t = cols["t"][k]
        for msg in deliver_s2m(k, sent_s):
            master.receive(msg)
        for msg in deliver_m2s(k, sent_m):
            slave.receive(msg)
        um, out_m = master.update(t, *(cols[f][k] for f in ("x_m", "v_m", "f_h")), None, cols["a_m"][k])
        ts, out_s = slave.update(t, *(cols[f][k] for f in S_IN), None)
        sent_m.append(out_m)
        sent_s.append(out_s)
        u.append(um)
        tau.append(ts)
    return np.array(u), np.array(tau)


def one_late(k, sent):
    return sent[k - 1:k] if k >= 1 else []


def test_duplicates_and_reordering_are_dropped_by_sequence_number(run):
    """Every message delivered twice and the one before it after it: the same commands as an in-order
    link with one sample of delay, and the extra copies counted as dropped."""
    traj, cols = run
    m_ref, s_ref = sites(traj.config)
    u_ref, tau_ref = delayed_loop(cols, m_ref, s_ref, one_late, one_late)

    def messy(k, sent):
        if k < 2:
            return sent[k - 1:k]
        return [sent[k - 1], sent[k - 1], sent[k - 2]]      # new, duplicate, older (out of order)
    m, s = sites(traj.config)
    u, tau = delayed_loop(cols, m, s, messy, messy)
    np.testing.assert_array_equal(u, u_ref)
    np.testing.assert_array_equal(tau, tau_ref)
    n = len(cols["t"])
    assert m.stats["dropped"] == s.stats["dropped"] == 2 * (n - 2)
    assert m.fault is None and s.fault is None


def test_corrupted_messages_are_rejected_unread(run):
    """Every third message with one flipped bit (a different bit each time) acts as a lost message."""
    traj, cols = run

    def lossy(k, sent):
        return sent[k - 1:k] if k >= 1 and k % 3 else []

    def corrupt(k, sent):
        if k < 1:
            return []
        msg = sent[k - 1]
        if k % 3:
            return [msg]
        bad = bytearray(msg)
        bit = (7 * k) % (8 * len(msg))
        bad[bit // 8] ^= 1 << (bit % 8)
        return [bytes(bad)]
    m_ref, s_ref = sites(traj.config)
    u_ref, tau_ref = delayed_loop(cols, m_ref, s_ref, lossy, lossy)
    m, s = sites(traj.config)
    u, tau = delayed_loop(cols, m, s, corrupt, corrupt)
    np.testing.assert_array_equal(u, u_ref)
    np.testing.assert_array_equal(tau, tau_ref)
    assert m.stats["rejected"] == s.stats["rejected"] == m.rejected_by_reason["CRC mismatch"] > 150


@pytest.mark.parametrize("site", ["master", "slave"])
def test_link_lost_after_exactly_the_timeout(run, site):
    traj, cols = run
    k_last = 250

    def cut(k, sent):
        return sent[k - 1:k] if 1 <= k <= k_last + 1 else []
    m, s = sites(traj.config)
    u, tau = delayed_loop(cols, m, s, cut if site == "slave" else one_late,
                          cut if site == "master" else one_late)
    ctl = m if site == "master" else s
    assert ctl.fault.startswith(f"link lost: no valid message from the {ctl.PEER} for ")
    t_last = cols["t"][k_last + 1]                     # received at sample k_last + 1
    T = traj.config.sim.T
    assert ctl.fault_time - t_last > ctl.limits.timeout >= ctl.fault_time - T - t_last
    cmd = u if site == "master" else tau
    assert np.all(np.isfinite(cmd)) and np.abs(cmd).max() <= ctl._lim[0]
    if site == "master":
        assert_ramp(u, int(round(m.fault_time / T)), 0.0, n_ramp(m))


def test_no_message_ever_is_link_lost():
    m = MasterController().activate()
    for k in range(200):
        u, _ = m.update(k * 1e-3, 0.0, 0.0, 0.0, None, 0.0)
    assert m.fault.startswith("link lost") and m.fault_time == pytest.approx(0.101)


def _sealed(codec, seq, flags, *values):
    values = values + (0.0,) * (codec.n_values - len(values))
    return codec.encode(seq, 0.0, flags, *values)


def test_the_peers_fault_flag_faults_this_site():
    s = SlaveController().activate()
    s.update(0.0, 0.0, 0.0, 0.0, _sealed(W.Codec(W.KIND_M2S), 1, 0, 0.0, 0.0, 0.0, 0.0))
    assert s.fault is None
    s.update(0.001, 0.0, 0.0, 0.0, _sealed(W.Codec(W.KIND_M2S), 2, W.FLAG_FAULT, 0.0, 0.0, 0.0, 0.0))
    assert s.fault == "peer fault: the master is in its fault state"


@pytest.mark.parametrize("values,field", [((math.nan, 0.0, 0.0, 0.0), "x_m"),
                                           ((0.0, 0.0, 1e12, 0.0), "a_m")])
def test_a_bad_payload_with_a_valid_crc_faults(values, field):
    s = SlaveController().activate()
    tau, _ = s.update(0.0, 0.01, 0.0, 0.0, _sealed(W.Codec(W.KIND_M2S), 1, 0, *values))
    assert s.fault.startswith(f"bad message: {field} = ") and s.fault.endswith("from the master")
    # x_hold: the x_s of this first sample, taken before its message faults (at rest there: no force;
    # before, the hold pulled the arm to 0 with K_d Lambda 0.01 m)
    assert s.last["x_hold"] == 0.01 and tau == 0.0


def test_a_message_of_another_version_is_rejected_unread():
    m = MasterController().activate()
    msg = bytearray(_sealed(W.Codec(W.KIND_S2M), 1, 0, 123.0, 0.0))
    msg[4] = 1                       # the previous wire format's version
    msg = bytes(msg[:-4]) + struct.pack("<I", zlib.crc32(bytes(msg[:-4])))
    m.update(0.0, 0.0, 0.0, 0.0, msg, 0.0)
    assert m.rejected_by_reason["wrong wire-format version"] == 1
    assert m.last["f_s"] == 0.0 and m.stats["received"] == 0


# ------------------------------------------------------------------------------------------------
# saturation, anti-windup, projection
# ------------------------------------------------------------------------------------------------
def test_slave_saturation_stops_adaptation(run):
    traj, cols = run
    cfg = traj.config
    m, s = sites(cfg, tau_max=20.0)
    af = math.exp(-cfg.asmc.lambda_f * cfg.sim.T)
    n_sat = 0
    for k in range(len(cols["t"])):
        t = cols["t"][k]
        to_s = m.publish(t, *(cols[f][k] for f in M_IN))
        s.publish(t, *(cols[f][k] for f in S_IN))
        before = s.state
        tau, _ = s.command(to_s)
        after = s.state
        assert abs(tau) <= 20.0
        est = slice(ZS_ALPHA0, ZS_ETA2 + 1)
        if s.saturated:
            n_sat += 1
            assert abs(tau) == 20.0
            np.testing.assert_array_equal(after[est], before[est])           # no adaptation
            assert after[ZS_TAUF] == af * before[ZS_TAUF] + (1.0 - af) * tau  # applied torque
    assert n_sat > 50 and s.stats["saturated"] == n_sat


def test_master_saturation_feeds_the_applied_force_to_the_observer(run):
    traj, cols = run
    cfg = traj.config
    m, s = sites(cfg, f_max=1.0)
    Ad, Bd, _, _ = dob_discrete(cfg.dob.tau_c, cfg.dob.m_n, cfg.dob.b_n, cfg.sim.T, cfg.dob.method)
    n_sat = 0
    for k in range(len(cols["t"])):
        t = cols["t"][k]
        m.publish(t, *(cols[f][k] for f in M_IN))
        to_m = s.publish(t, *(cols[f][k] for f in S_IN))
        z = m.state[ZM_Z0:ZM_Z2 + 1]
        u, _ = m.command(to_m)
        assert abs(u) <= 1.0
        if m.saturated:
            n_sat += 1
            expect = Ad @ z + Bd[:, 0] * cols["x_m"][k] + Bd[:, 1] * (u + cols["f_h"][k])   # eq. (33)
            np.testing.assert_allclose(m.state[ZM_Z0:ZM_Z2 + 1], expect, rtol=1e-12, atol=1e-12)
    assert n_sat > 50


def test_estimates_are_projected_to_their_bounds(run):
    """The site runs the slave block's safe law: alpha_hat in [asmc.alpha_min, asmc.alpha_max], eta_hat_0
    at most half the boundary layer's discrete limit, eps (2 m_min / T - K_d) / 2 (MODEL.md)."""
    traj, cols = run
    lo, hi = (1.5, 0.1, 0.0), (3.0, 1.0, 50.0)
    cfg = traj.config.with_overrides({"asmc.eps": 0.002, "asmc.Omega": [1e5, 0.0, 0.0],
                                      "asmc.alpha_min": list(lo), "asmc.alpha_max": list(hi),
                                      "asmc.alpha_hat0": [2.0, 0.2, 0.0]})
    lim = SiteLimits.from_config(cfg)
    m, s = MasterController(cfg, lim).activate(), SlaveController(cfg, lim).activate()
    eta0_max = 0.5 * 0.002 * (2 * cfg.slave.m_s / cfg.sim.T - cfg.asmc.K_d)
    seen, hit = [], [set(), set()]
    for k in range(len(cols["t"])):
        t = cols["t"][k]
        to_s = m.publish(t, *(cols[f][k] for f in M_IN))
        s.publish(t, *(cols[f][k] for f in S_IN))
        s.command(to_s)
        e = s.estimates
        for i, a in enumerate(e["alpha_hat"]):
            assert lo[i] <= a <= hi[i]
            if a in (lo[i], hi[i]):
                hit[a == hi[i]].add(i)
        assert 0.0 <= e["eta_hat"][0] <= eta0_max
        seen.append(e["eta_hat"][0])
    assert max(seen) == eta0_max                     # the bound is reached and holds
    assert hit[0] and hit[1]                         # a lower and an upper face of the box are reached


# ------------------------------------------------------------------------------------------------
# state, lifecycle, limits
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.zeros(N_ZS - 1), np.zeros(N_ZS + 1), np.zeros((N_ZS, 1)),
                                 np.zeros(N_ZS, dtype=np.float32), list(range(N_ZS)),
                                 np.full(N_ZS, np.nan), np.zeros(N_ZM)])
def test_state_cannot_be_set_to_a_wrong_size_or_type(bad):
    s = SlaveController()
    before = s.state
    with pytest.raises(ConfigError, match="state"):
        s.state = bad
    np.testing.assert_array_equal(s.state, before)


def test_state_round_trip_and_copy():
    s = SlaveController()
    new = np.arange(N_ZS, dtype=float)
    s.state = new
    np.testing.assert_array_equal(s.state, new)
    got = s.state
    got[0] = 99.0
    assert s.state[0] == 0.0


def test_lifecycle():
    s = SlaveController()
    assert s.lifecycle == "inactive"
    tau, msg = s.update(0.0, 0.5, 0.0, 0.0)
    assert tau == 0.0 and msg[7] & W.FLAG_FAULT
    s.activate()
    s.update(0.001, 0.0, 0.0, 0.0)
    s.deactivate()
    assert s.update(0.002, 0.5, 0.0, 0.0)[0] == 0.0


@pytest.mark.parametrize("kwargs,key", [(dict(f_max=0.0), "master.f_max"),
                                        (dict(tau_max=-1.0), "slave.tau_max"),
                                        (dict(timeout=math.nan), "channel.timeout"),
                                        (dict(f_max=math.inf), "master.f_max"),
                                        (dict(safe_mode="brake"), "slave.safe_mode"),
                                        (dict(stuck_samples=1), "stuck_samples"),
                                        (dict(stuck_fraction=1.5), "stuck_fraction"),
                                        (dict(safe_ramp=-0.01), "safe_ramp"),
                                        (dict(safe_ramp=math.nan), "safe_ramp")])
def test_limits_must_be_positive(kwargs, key):
    with pytest.raises(ConfigError, match=f"^{key}"):
        SiteLimits(**kwargs)


def test_realtime_reexports_the_site_controllers():
    from uwteleop import realtime

    assert realtime.MasterController is MasterController and realtime.SlaveController is SlaveController


def test_update_allocates_nothing_that_stays():
    """The hot path keeps no memory: over 2000 periods the traced memory does not grow and its peak
    stays within a few objects (the returned float and message, freed by the caller)."""
    import tracemalloc

    m, s = sites(uwteleop.Config())
    to_master = [s.publish(k * 1e-3, 1e-3 * k, 0.1, 2.0) for k in range(2100)]
    upd = m.update
    for k in range(100):
        upd(k * 1e-3, 1e-3 * k, 0.1, 1.0, to_master[k], 0.5)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for k in range(100, 2100):
            upd(k * 1e-3, 1e-3 * k, 0.1, 1.0, to_master[k], 0.5)
        now, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert m.fault is None and m.stats["received"] == 2100
    assert now - before < 256 and peak - before < 2048


def test_a_restarted_peer_is_not_obeyed_the_watchdog_says_so_and_a_reset_takes_it():
    """The session protocol (deploy.session): a peer that restarted sends a new session; while the slave
    is linked to the old one it obeys none of the new session's messages (a hello or a packet of
    another session could be anyone's replay), so the watchdog finds the lost link after its timeout
    and names it; after reset() the new session is adopted and obeyed."""
    import uwteleop.deploy.wire as W
    from uwteleop.deploy import SlaveController

    cfg = uwteleop.Config()
    T = cfg.sim.T
    slave = SlaveController(cfg).activate()
    codec = W.Codec(W.KIND_M2S)

    def msg(seq, t, session):
        return codec.encode(seq, t, 0, 0.0, 0.0, 0.0, 0.0, 0.0, session=session, echo=slave.session)
    for seq in range(1, 20):
        slave.update(seq * T, 0.0, 0.0, 0.0, msg(seq, seq * T, 111))
    assert slave.fault is None and slave.stats["received"] == 19
    k = 20
    slave.update(k * T, 0.0, 0.0, 0.0, codec.encode(0, 0.0, 0, *[0.0] * 5, session=222))   # its hello
    while slave.fault is None:
        k += 1
        tau, _ = slave.update(k * T, 0.0, 0.0, 0.0, msg(k - 20, k * T, 222))
        assert np.isfinite(tau) and k < 200
    assert slave.fault.startswith("link lost") and slave.stats["received"] == 19
    assert (k - 19) * T > slave.limits.timeout                        # found by the watchdog
    assert slave.dropped_by_reason["another session"] == k - 20 + 1
    slave.reset()
    assert slave.fault is None
    slave.update((k + 1) * T, 0.0, 0.0, 0.0, msg(k - 19, (k + 1) * T, 222))
    assert slave.fault is None and slave.stats["received"] == 20

"""The channel block: delays exact to the sample, link statistics, the wave transform's energy identities,
TDPA's passivity, presets, the batch equal to single runs, and bad input (MODEL.md, "Communication
channel and passivity")."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import uwteleop
from uwteleop import Config, ConfigError
from uwteleop.blocks import channel as C
from uwteleop.engine.batch import run_batch

T = 1e-3


def _sim(name, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return uwteleop.simulate(name, **kw)


def test_pure_delay_is_exact_to_the_sample():
    """x_m_rx[k] == x_m[k - n_fwd] and f_s_rx[k] == f_s[k - n_bwd], bit for bit (no passivity layer)."""
    tr = _sim("contact", **{"channel.delay_fwd": 0.007, "channel.delay_bwd": 0.013, "sim.t_final": 2.0})
    nf, nb = 7, 13
    np.testing.assert_array_equal(tr["x_m_rx"][nf:], tr["x_m"][:-nf])
    np.testing.assert_array_equal(tr["v_m_rx"][nf:], tr["v_m"][:-nf])
    np.testing.assert_array_equal(tr["a_m_rx"][nf:], tr["a_m"][:-nf])
    np.testing.assert_array_equal(tr["f_s_rx"][nb:], tr["f_s"][:-nb])
    assert np.all(tr["x_m_rx"][:nf] == 0.0) and np.all(tr["f_s_rx"][:nb] == 0.0)   # nothing arrived yet


def test_ideal_channel_is_the_perfect_wire():
    tr = _sim("intermittent", **{"sim.t_final": 2.0})
    for a, b in (("x_m_rx", "x_m"), ("v_m_rx", "v_m"), ("a_m_rx", "a_m"), ("f_s_rx", "f_s")):
        np.testing.assert_array_equal(tr[a], tr[b])
    assert np.all(tr["E_channel"] == 0.0)
    same = _sim("intermittent", **{"sim.t_final": 2.0, "channel.preset": "ideal"})
    np.testing.assert_array_equal(same["x_s"], tr["x_s"])


def test_raw_delay_energy_matches_its_definition():
    """E_channel(t_k) = T sum_{j<=k} (f_s_rx v_m - f_s v_m_rx), recomputed from the log."""
    tr = _sim("contact", **{"channel.delay_fwd": 0.02, "channel.delay_bwd": 0.02, "sim.t_final": 2.0})
    e = np.cumsum(T * (tr["f_s_rx"] * tr["v_m"] - tr["f_s"] * tr["v_m_rx"]))
    np.testing.assert_allclose(tr["E_channel"], e, rtol=1e-9, atol=1e-9)
    assert tr["E_channel"].min() < 0.0                     # a raw delay in contact is not passive


def test_bernoulli_and_burst_loss_statistics():
    n = 400_000
    rng = np.random.default_rng(1)
    lost = C._losses(n, 0.2, 1.0, rng.random(n))
    sd = math.sqrt(0.2 * 0.8 / n)
    assert abs(lost.mean() - 0.2) < 5 * sd
    # independent: P(lost | previous lost) = P(lost)
    assert abs(lost[1:][lost[:-1]].mean() - 0.2) < 5 * math.sqrt(0.2 * 0.8 / lost.sum())
    lost = C._losses(n, 0.2, 4.0, rng.random(n))
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    bursts = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert abs(lost.mean() - 0.2) < 0.01                   # stationary loss
    assert abs(bursts.mean() - 4.0) < 5 * bursts.std() / math.sqrt(bursts.size)   # geometric, mean 4


def test_bursts_are_counted_in_packets_at_a_packet_rate():
    """At 4 packets/s (the acoustic preset) a burst of mean length 3 is 3 packets (0.75 s of silence),
    not 3 samples: the chain steps once per packet. Read back from the schedule: the send indices a
    receiver ever holds are the packets that arrived; the rest of the sent ones were lost."""
    n = 2_000_000
    ch = Config().with_overrides({"channel.delay_fwd": 0.01, "channel.rate": 4.0, "channel.loss": 0.1,
                                  "channel.burst": 3.0}).channel
    sched = C.schedule(ch, T, n, seed=5)
    n_hold = 250
    sent = np.arange(0, n - 20, n_hold)                     # the packets that had time to arrive
    got = np.isin(sent, np.unique(sched[:, 0]))
    lost = ~got
    assert abs(lost.mean() - 0.1) < 0.02
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    bursts = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert abs(bursts.mean() - 3.0) < 5 * bursts.std() / math.sqrt(bursts.size), bursts.mean()
    # every sample a packet: the chain over the samples, as before (bit for bit)
    full = Config().with_overrides({"channel.delay_fwd": 0.01, "channel.loss": 0.1,
                                    "channel.burst": 3.0}).channel
    rng = np.random.default_rng([5, 7])
    u = rng.random((4, 10_001))
    lost_full = C._losses(10_001, 0.1, 3.0, u[0])
    k = np.arange(10_001)
    rx = C._receiver(10_000, ~lost_full, k + 10)
    np.testing.assert_array_equal(C.schedule(full, T, 10_000, seed=5)[:, 0], rx)


def test_jitter_rate_and_seed():
    ch = Config().with_overrides({"channel.delay_fwd": 0.01, "channel.jitter": 0.005}).channel
    n = 100_000
    s1 = C.schedule(ch, T, n, seed=3)
    np.testing.assert_array_equal(s1, C.schedule(ch, T, n, seed=3))
    assert not np.array_equal(s1, C.schedule(ch, T, n, seed=4))
    # the newest packet held is never from the future, and at least the base delay old
    k = np.arange(n + 1)
    age = k - s1[:, 0]
    assert np.all(age[s1[:, 0] >= 0] >= 10)
    # with an exponential jitter of mean 5 samples some packets overtake others and are dropped: the
    # age the receiver sees is below the mean age of the packets sent (10 + 5)
    steady = age[1000:]
    assert 10.0 < steady.mean() < 15.0
    # a packet rate: a new packet every round(1 / (rate T)) samples
    ch = Config().with_overrides({"channel.rate": 50.0}).channel
    s = C.schedule(ch, T, 1000, seed=0)
    assert set(np.diff(np.unique(s[:, 0]))) == {20}


def _wave_sequences(tr, b):
    """The four waves from the logged port variables (no noise, so the ports saw the logged values)."""
    s2b = math.sqrt(2.0 * b)
    w_m = (b * tr["v_m"] - tr["f_s_rx"]) / s2b             # F_m = b v_m - sqrt(2b) w_m
    u_m = s2b * tr["v_m"] - w_m
    u_s = (b * tr["v_m_rx"] + tr["f_s"]) / s2b             # xd_s = (sqrt(2b) u_s - f_s) / b
    w_s = u_s - math.sqrt(2.0 / b) * tr["f_s"]
    return u_m, w_m, u_s, w_s


def test_wave_energy_is_the_energy_in_flight():
    """Without the wave filter, per sample f v = (u^2 - w^2)/2 at each port, the waves arrive exactly
    delayed, and E_channel equals the wave energy stored in the delay lines at every sample."""
    b, nf, nb = 200.0, 20, 30
    tr = _sim("free", **{"channel.passivity": "wave", "channel.b_wave": b, "channel.wave_filter": 0.0,
                         "channel.delay_fwd": nf * T, "channel.delay_bwd": nb * T, "sim.t_final": 0.25})
    u_m, w_m, u_s, w_s = _wave_sequences(tr, b)
    np.testing.assert_allclose(tr["f_s_rx"] * tr["v_m"], 0.5 * (u_m**2 - w_m**2), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(tr["f_s"] * tr["v_m_rx"], 0.5 * (u_s**2 - w_s**2), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(u_s[nf:], u_m[:-nf], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(w_m[nb:], w_s[:-nb], rtol=1e-9, atol=1e-9)
    k = np.arange(tr.t.size)
    cu, cw = np.cumsum(u_m**2), np.cumsum(w_s**2)
    in_flight = 0.5 * T * ((cu - np.where(k >= nf, cu[np.maximum(k - nf, 0)], 0.0))
                           + (cw - np.where(k >= nb, cw[np.maximum(k - nb, 0)], 0.0)))
    np.testing.assert_allclose(tr["E_channel"], in_flight, rtol=1e-7, atol=1e-9)


def test_wave_channel_is_passive_with_filter_loss_and_rate():
    tr = _sim("contact", **{"channel.passivity": "wave", "channel.delay_fwd": 0.1,
                            "channel.delay_bwd": 0.1, "channel.jitter": 0.01, "channel.loss": 0.1,
                            "channel.burst": 3.0, "channel.rate": 100.0})
    assert tr["E_channel"].min() >= -1e-9
    assert tr.diverged is None


@pytest.mark.parametrize("scenario", ["contact", "intermittent"])
def test_tdpa_keeps_the_channel_passive_where_the_raw_link_is_not(scenario):
    """E_channel >= 0 at every sample with TDPA (damping cap lifted: a capped sample is the one place it
    may not hold), in contact, with delay, jitter and bursty loss; the same raw link goes negative."""
    link = {"channel.delay_fwd": 0.05, "channel.delay_bwd": 0.05, "channel.jitter": 0.005,
            "channel.loss": 0.1, "channel.burst": 3.0, "sim.t_final": 5.0}
    tdpa = _sim(scenario, **link, **{"channel.passivity": "tdpa", "channel.tdpa_b_max": 1e12,
                                     "channel.tdpa_v_floor": 1e-12})
    assert tdpa["E_channel"].min() >= -1e-9 * max(1.0, float(np.abs(tdpa["E_channel"]).max()))
    assert tdpa.metrics["E_passivity"] > 0.0 and tdpa.metrics["passivity_active_fraction"] > 0.0
    try:
        raw = _sim(scenario, **link)
    except uwteleop.SimulationDiverged as exc:            # the raw link may well go unstable
        raw = exc.trajectory
    assert raw["E_channel"].min() < -1e-3


def test_batch_equals_single_runs_with_channels():
    cases = [{"channel.delay_fwd": 0.03, "channel.delay_bwd": 0.02},
             {"channel.passivity": "tdpa", "channel.delay_fwd": 0.05, "channel.delay_bwd": 0.05,
              "channel.loss": 0.1, "channel.burst": 2.0, "channel.jitter": 0.004},
             {"channel.passivity": "wave", "channel.delay_fwd": 0.02, "channel.delay_bwd": 0.01,
              "channel.rate": 200.0},
             {"channel.passivity": "mmt", "channel.preset": "acoustic", "channel.range": 100.0},
             {"channel.passivity": "wave", "channel.preset": "tether", "channel.wave_drift_gain": 5.0},
             {"channel.passivity": "tdpa", "channel.preset": "tether", "channel.tdpa_reserve": 0.2},
             {}]
    base = uwteleop.get_scenario("contact").config()
    cfgs = [base.with_overrides({**c, "sim.t_final": 1.0}) for c in cases]
    res = run_batch(cfgs, log=True)
    for b, cfg in enumerate(cfgs):
        single = _sim(cfg)
        batch = res.trajectory(b)
        for name in ("x_s", "f_s_rx", "x_m_rx", "E_channel", "tau_s", "k_model", "x_hat_wall"):
            np.testing.assert_array_equal(batch[name], single[name], err_msg=f"{b}: {name}")


def test_presets_fill_the_link_and_show_every_value():
    cfg = Config().with_overrides({"channel.preset": "acoustic", "channel.range": 1500.0})
    assert cfg.channel.delay_fwd == pytest.approx(1.0) and cfg.channel.delay_bwd == pytest.approx(1.0)
    assert cfg.channel.rate == 4.0 and cfg.channel.loss == 0.1 and cfg.channel.burst == 3.0
    assert "delay_fwd = 1.0" in cfg.to_toml()
    tether = Config().with_overrides({"channel.preset": "tether", "channel.loss": 0.0})
    assert tether.channel.delay_fwd == 0.005 and tether.channel.loss == 0.0     # a key beside it wins
    custom = Config().with_overrides({"channel.delay_fwd": 0.1})
    assert custom.channel.preset == "custom"
    # a written config reads back as itself
    assert Config.from_dict(cfg.to_dict()) == cfg


def test_a_new_range_on_an_acoustic_link_moves_its_delays():
    """The acoustic preset's delay is range / sound_speed: a later range (a scenario's --set, a
    study's grid over channel.range beside channel.loss) moves both delays with it; it kept 0.67 s
    (a study over range gave one result per range, the same). Delays given with it win."""
    from uwteleop.config.resolve import resolve_scenario

    cfg = resolve_scenario("contact-acoustic", None, ["channel.range=100"]).config
    assert cfg.channel.delay_fwd == cfg.channel.delay_bwd == 100.0 / 1500.0
    base = Config().with_overrides({"channel.preset": "acoustic"})
    assert base.channel.delay_fwd == 1000.0 / 1500.0
    swept = base.with_overrides({"channel.range": 300.0, "channel.loss": 0.2, "channel.passivity": "mmt"})
    assert swept.channel.delay_fwd == swept.channel.delay_bwd == 300.0 / 1500.0
    assert swept.channel.loss == 0.2 and swept.channel.preset == "custom"
    faster = base.with_overrides({"channel.sound_speed": 1000.0})
    assert faster.channel.delay_fwd == 1.0
    given = base.with_overrides({"channel.range": 300.0, "channel.delay_fwd": 0.05})
    assert given.channel.delay_fwd == 0.05 and given.channel.delay_bwd == 0.2
    # on a link that is not acoustic the range means nothing and moves nothing
    assert Config().with_overrides({"channel.range": 300.0}).channel.delay_fwd == 0.0
    tether = Config().with_overrides({"channel.preset": "tether"}).with_overrides({"channel.range": 300.0})
    assert tether.channel.delay_fwd == 0.005


@pytest.mark.parametrize(("key", "value", "words"), [
    ("channel.delay_fwd", -0.01, ">= 0.0"),
    ("channel.delay_bwd", 1e9, "<= 60.0"),
    ("channel.loss", 1.0, "[0, 1)"),
    ("channel.loss", -0.1, ">= 0.0"),
    ("channel.burst", 0.5, ">= 1.0"),
    ("channel.rate", -1.0, ">= 0.0"),
    ("channel.b_wave", 0.0, "> 0.0"),
    ("channel.passivity", "magic", "none, wave, tdpa"),
    ("channel.jitter", float("nan"), "finite"),
])
def test_bad_channel_values_name_the_key(key, value, words):
    with pytest.raises(ConfigError) as exc:
        Config().with_overrides({key: value})
    assert key in str(exc.value) and words in str(exc.value)


def test_a_rate_faster_than_the_loop_is_refused():
    with pytest.raises(ConfigError, match=r"channel.rate = 2000.0: must be <= 1 / sim.T"):
        _sim("contact", **{"channel.rate": 2000.0})


def _grows(cfg, delay: float) -> bool:
    """Whether the simulated loop with one-way delay ``delay`` each way is unstable: it diverges, or its
    tracking error grows twentyfold from the 2nd second to the last (stable: a ratio of ~1.3, the
    operator's force growing; measured 1.3 below the onset, 22 and more beyond it)."""
    try:
        tr = _sim(cfg.with_overrides({"channel.delay_fwd": delay, "channel.delay_bwd": delay}))
    except uwteleop.SimulationDiverged:
        return True
    e = tr["x_s"] - tr["x_m"]
    early, late = e[2000:4000], e[-2000:]
    return bool(np.sqrt(np.mean(late**2)) > 20.0 * np.sqrt(np.mean(early**2)))


def test_the_simulator_goes_unstable_at_the_analysis_critical_delay():
    """The simulator, with the ASMC converged (the linear loop the analysis sees: estimates at the
    true values, no adaptation or switching, no added mass or disturbance, the object attached), goes
    unstable within 10 % of the critical one-way delay the Nyquist analysis finds (31.8 ms): bisection
    on whole-sample delays."""
    lin = pytest.importorskip("uwteleop.linear")
    cfg = uwteleop.get_scenario("contact").config().with_overrides({
        "asmc.Gamma": [0.0, 0.0, 0.0], "asmc.Omega": [0.0, 0.0, 0.0], "asmc.eta_hat0": [0.0, 0.0, 0.0],
        "asmc.alpha_hat0": [2.0, 50.2, 1000.0], "asmc.composite": False, "slave.m_ad_amp": 0.0,
        "slave.d_amp": 0.0, "environment.unilateral": False, "sim.t_final": 20.0})
    d_lin = lin.critical_delay(lin.architecture("paper", cfg), lin.operator_impedance(cfg),
                               lin.environment_impedance(cfg)).critical_delay
    lo, hi = 0, 80                                     # samples: stable at lo, unstable at hi
    assert not _grows(cfg, lo * T) and _grows(cfg, hi * T)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if _grows(cfg, mid * T) else (mid, hi)
    d_sim = hi * T
    assert abs(d_sim - d_lin) / d_lin < 0.10, (d_sim, d_lin)


def test_ndof_arm_gets_the_channel_per_axis():
    """oberon3 in contact: a pure delay gives the slave the master's task position of 20 samples ago
    (x_d = x_s0 + k_pos (x_m[k - 20] - x_m0), exactly), and over a tether with TDPA the run completes
    with the channel passive (damping cap lifted)."""
    pytest.importorskip("pinocchio")
    from uwteleop.ndof.config import EXACT_SENSORS

    # exact sensors: the logged x_m is then what the master site measured and sent
    tr = _sim("oberon3-contact", **{**EXACT_SENSORS, "sim.t_final": 0.5, "channel.delay_fwd": 0.02})
    cfg = tr.config
    n = 20
    for i in range(3):
        x_m, x_d = tr[f"x_m_{i}"], tr[f"x_d_{i}"]
        x_s0 = x_d[0] - cfg.master.k_pos * (x_m[0] - x_m[0])      # before anything arrives: x_d = x_s0
        np.testing.assert_allclose(x_d[n:], x_s0 + cfg.master.k_pos * (x_m[:-n] - x_m[0]), rtol=0,
                                   atol=1e-15)
    tdpa = _sim("oberon3-contact", **{"sim.t_final": 2.0, "channel.preset": "tether",
                                      "channel.passivity": "tdpa", "channel.tdpa_b_max": 1e12,
                                      "channel.tdpa_v_floor": 1e-12})
    assert tdpa.diverged is None
    assert tdpa["E_channel"].min() >= -1e-9


# -- wave drift compensation and the smooth TDPA (issue 22; MODEL.md) ---------------------------------
def _kc(**over):
    """kc of a channel with the given keys at T."""
    return C.pack_channel(Config().with_overrides({f"channel.{k}": v for k, v in over.items()}).channel, T)


def test_wave_drift_correction_spends_only_the_forward_waves_energy():
    """wave_drift_correct: u_s' = u_s + k_w (x_m_rx - x_ref) sqrt(b/2) when the budget allows it (the
    reference velocity gains exactly k_w times the drift), clipped so that T/2 sum u_s'^2 never passes
    the energy the master's wave carried; a correction that lowers |u_s| always passes."""
    b, kw = 200.0, 5.0
    kc = _kc(passivity="wave", b_wave=b, wave_drift_gain=kw)
    r = math.sqrt(b / 2.0)
    zc = C.channel_state0(0.0, 0.0)
    zc[C.ZC_X_RX], zc[C.ZC_X_REF] = 0.01, 0.0                     # the reference 10 mm behind
    zc[C.ZC_E_IN_M_RX] = 10.0                                      # ample budget
    u = 1.0
    u_c = C.wave_drift_correct(u, zc, kc)
    assert u_c == pytest.approx(u + kw * 0.01 * r, rel=1e-15)
    assert zc[C.ZC_PC_S] == pytest.approx(-kw * 0.01, rel=1e-12)  # xd_s' - xd_s = k_w drift
    assert zc[C.ZC_E_OUT_S] == pytest.approx(0.5 * T * u_c**2, rel=1e-15)
    # a thin budget: the wave delivered carries exactly what is left, not more
    zc = C.channel_state0(0.0, 0.0)
    zc[C.ZC_X_RX] = 0.05
    zc[C.ZC_E_IN_M_RX] = 0.5 * T * 1.2**2
    u_c = C.wave_drift_correct(1.0, zc, kc)
    assert abs(u_c) <= 1.2 * (1 + 1e-15) and zc[C.ZC_E_OUT_S] <= zc[C.ZC_E_IN_M_RX] * (1 + 1e-15)
    # the reference ahead of the master: the correction lowers |u_s| and needs no budget
    zc = C.channel_state0(0.0, 0.0)
    zc[C.ZC_X_RX], zc[C.ZC_X_REF] = 0.0, 0.01
    zc[C.ZC_E_IN_M_RX] = 0.5 * T * 1.0                             # exactly u_s^2 T / 2
    u_c = C.wave_drift_correct(1.0, zc, kc)
    assert u_c == pytest.approx(1.0 - kw * 0.01 * r, rel=1e-15)


def test_wave_drift_compensation_keeps_the_channel_passive_and_cuts_the_drift():
    """Over the tether (contact, the paper's operator): E_channel = T/2 sum (u_m^2 - u_s'^2) +
    T/2 sum (w_s^2 - w_m^2) with the backward line passive, so E_channel >= E_in_m - E_out_s (the
    forward wave's energy sent minus what the slave took) >= 0 at every sample; the largest drift
    between the received master position and the slave's reference falls from 76 mm to 25 mm
    (measured; asserted: below half)."""
    off = _sim("contact-tether", **{"channel.passivity": "wave"})
    on = _sim("contact-tether", **{"channel.passivity": "wave", "channel.wave_drift_gain": 5.0})
    tol = 1e-9 * max(1.0, float(np.abs(on["E_channel"]).max()))
    budget = on["E_in_m"] - on["E_out_s"]
    assert budget.min() >= -tol and on["E_in_m"][-1] > 1.0         # the budget is used, never overdrawn
    assert np.all(on["E_channel"] >= budget - tol)
    assert on["E_channel"].min() >= -tol
    assert on.metrics["max_drift"] < 0.5 * off.metrics["max_drift"]
    assert on.diverged is None


@pytest.mark.parametrize("link", [
    {"channel.delay_fwd": 0.1, "channel.delay_bwd": 0.1, "channel.jitter": 0.01, "channel.loss": 0.1,
     "channel.burst": 3.0, "channel.rate": 100.0},
    {"channel.delay_fwd": 0.05, "channel.delay_bwd": 0.05, "channel.wave_filter": 0.0, "channel.loss": 0.05}])
def test_wave_drift_compensation_is_passive_with_loss_rate_and_no_filter(link):
    """The budget argument needs neither the filter nor a packet every sample: a packet's mean wave
    used for its interval carries at most the interval's energy (Cauchy-Schwarz), and held waves are
    paid from the budget; E_channel >= E_in_m - E_out_s >= 0 at every sample, in contact."""
    tr = _sim("contact", **link, **{"channel.passivity": "wave", "channel.wave_drift_gain": 5.0,
                                    "sim.t_final": 5.0})
    tol = 1e-9 * max(1.0, float(np.abs(tr["E_channel"]).max()))
    budget = tr["E_in_m"] - tr["E_out_s"]
    assert budget.min() >= -tol
    assert np.all(tr["E_channel"] >= budget - tol)
    assert np.any(tr["pc_s"] != 0.0)                       # the correction acted


def test_smooth_tdpa_fades_the_force_by_the_loan_it_has_drawn():
    """master_pc with tdpa_reserve D: f' = f clip((B + D) / D, 0, 1) for the budget B = E_in_s_rx -
    E_out_m, in either direction of motion, and the sample never draws more than B + D."""
    D = 0.2
    kc = _kc(passivity="tdpa", tdpa_reserve=D, tdpa_b_max=1e12, tdpa_v_floor=1e-12)
    for B, scale in ((0.3, 1.0), (0.0, 1.0), (-0.05, 0.75), (-0.1, 0.5), (-0.25, 0.0)):
        for v_m in (0.01, -1e-4):
            zc = C.channel_state0(0.0, 0.0)
            zc[C.ZC_E_IN_S_RX] = 1.0
            zc[C.ZC_E_OUT_M] = 1.0 - B
            f = C.master_pc(v_m, 100.0, zc, kc)
            if v_m > 0.0:                                      # the hand pushes in: the fade alone
                assert f == pytest.approx(100.0 * scale, rel=1e-12, abs=1e-12)
            else:                                              # it draws: at most B + D
                assert -f * v_m * T <= max(B + D, 0.0) + 1e-15
                assert f <= 100.0 * scale + 1e-9
    # off (D = 0) is the exact-budget switch of before
    kc0 = _kc(passivity="tdpa", tdpa_b_max=1e12, tdpa_v_floor=1e-12)
    zc = C.channel_state0(0.0, 0.0)
    assert C.master_pc(0.01, 100.0, zc, kc0) == 100.0


def test_smooth_tdpa_bounds_the_loan_and_smooths_the_master():
    """Over the tether in contact: with the damping cap lifted, E_in_s - E_out_m >= -D and E_in_m -
    E_out_s >= 0 at every sample, so E_channel >= -D (the loan's bound, MODEL.md); at the default cap
    the master's command is smooth where the exact-budget switch slams it (RMS second difference of u_m
    16.8 -> 0.61 N, largest step 141 -> 18 N, measured; asserted: below a fifth and a half)."""
    D = 0.2
    lifted = {"channel.tdpa_b_max": 1e12, "channel.tdpa_v_floor": 1e-12}
    tr = _sim("contact-tether-tdpa", **{"channel.tdpa_reserve": D, **lifted})
    tol = 1e-9 * max(1.0, float(np.abs(tr["E_in_m"]).max()))
    assert (tr["E_in_s"] - tr["E_out_m"]).min() >= -D - tol
    assert (tr["E_in_m"] - tr["E_out_s"]).min() >= -tol
    assert tr["E_channel"].min() >= -D - tol
    assert tr.metrics["passivity_active_fraction"] > 0.0
    switch = _sim("contact-tether-tdpa")
    smooth = _sim("contact-tether-tdpa", **{"channel.tdpa_reserve": D})
    assert smooth.metrics["smoothness_u_m"] < 0.2 * switch.metrics["smoothness_u_m"]
    assert smooth.metrics["max_step_u_m"] < 0.5 * switch.metrics["max_step_u_m"]
    assert smooth.metrics["min_E_channel"] >= -D
    assert smooth.diverged is None

"""The stability verdict (issue 19): the detector on constructed signals, the streaming monitor against
an independent filter, the physics it must tell apart (the linear analysis' unstable delays flagged,
the paper's scenarios and the stable delayed cases not), one implementation for single runs, batches
and studies, and what a user sees (metrics.json, the summary line, the exit code).

No exact float compares of switching-controller outputs: the verdicts are asserted with the margins
measured in docs/analysis.md ("Stability verdict"), the single/batch identity is between two callers of
the same code on this machine."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy import signal

import uwteleop
from uwteleop.analysis import verdict as V
from uwteleop.analysis.metrics import VERDICT_METRICS, compute_metrics
from uwteleop.engine.batch import run_batch
from uwteleop.scenarios import get_scenario

T = 1e-3
t10 = np.arange(0.0, 10.0 + T / 2, T)


def _delay(d: float, **extra) -> dict:
    return {"channel.delay_fwd": d, "channel.delay_bwd": d, **extra}


def _run(name: str, overrides: dict | None = None, t_final: float = 10.0):
    cfg = get_scenario(name).config().with_overrides({**(overrides or {}), "sim.t_final": t_final})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return uwteleop.simulate(cfg)
        except uwteleop.SimulationDiverged as exc:
            return exc.trajectory


# -- the detector on constructed signals ----------------------------------------------------------------
def _sine(amp, t=t10):
    return amp * np.sin(2.0 * np.pi * 5.0 * t)


@pytest.mark.parametrize("name, x, unstable", [
    ("decaying sine", _sine(np.exp(-0.3 * t10)), False),
    ("growing sine", _sine(1e-2 * np.exp(0.3 * t10)), True),
    ("constant-amplitude periodic", _sine(1.0) + 0.5 * np.sin(2.0 * np.pi * t10), False),
    ("white noise", np.random.default_rng(1).standard_normal(t10.size), False),
    # a slow large motion (what the operator commands) with a small growing oscillation on it: the
    # high-pass sees the oscillation
    ("growing sine on a slow motion", 0.3 * np.sin(np.pi * t10 / 2.0) + _sine(1e-3 * np.exp(0.3 * t10)),
     True),
    ("slow motion alone", 0.3 * np.sin(np.pi * t10 / 2.0) * (1.0 + 0.1 * t10), False),
])
def test_detector_on_constructed_signals(name, x, unstable):
    d = V.detect(t10, x, t_transient=1.0, floor=1e-3)
    assert d["unstable"] is unstable, (name, d)
    assert d["windows"] == V.SPAN
    if unstable:      # a rising trend, at the sine's frequency
        assert d["tau"] >= 0.9 and d["freq"] == pytest.approx(5.0, rel=0.05)
    if name == "growing sine":        # growth over the 8 s span: e^(0.3 * 6) = 6, every window larger
        assert d["G"] == pytest.approx(math.exp(0.3 * 6.0), rel=0.05) and d["tau"] == 1.0


def test_growth_below_the_floor_or_too_short_is_not_judged_unstable():
    tiny = _sine(1e-9 * np.exp(0.3 * t10))                  # rounding-noise scale growth
    assert not V.detect(t10, tiny, 1.0, floor=1e-3)["unstable"]
    short = t10[t10 <= 6.0]                                   # 5 complete windows < MIN_WINDOWS
    d = V.detect(short, _sine(1e-2 * np.exp(0.3 * short), short), 1.0, floor=1e-3)
    assert d["windows"] == 5 and not d["unstable"]


def test_growth_statistics_closed_forms():
    G, tau = V.growth_statistics(np.arange(1.0, 9.0))
    assert tau == 1.0 and G == pytest.approx(math.sqrt((64 + 49) / (1 + 4)))
    G, tau = V.growth_statistics(np.arange(8.0, 0.0, -1.0))
    assert tau == -1.0
    assert V.growth_statistics(np.ones(8))[1] == 0.0


def test_monitor_equals_an_independent_filter_and_windows():
    """The streaming monitor's window RMS = scipy's Butterworth high-pass (lfilter from the steady
    state of x_0) cut into 1 s windows after t_transient: the same G, to rounding."""
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.standard_normal(t10.size)) * 1e-3 + _sine(np.exp(0.1 * t10))
    b, a = signal.butter(2, V.HP_CUTOFF, "highpass", fs=1.0 / T)
    y = signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * x[0])[0]
    r = np.array([np.sqrt(np.mean(y[(t10 >= 1.0 + i) & (t10 < 2.0 + i)] ** 2)) for i in range(9)])[-8:]
    G_ref, tau_ref = V.growth_statistics(r)
    d = V.detect(t10, x, 1.0, 0.0)
    assert d["G"] == pytest.approx(G_ref, rel=1e-9) and d["tau"] == tau_ref


def test_detect_refuses_bad_shapes():
    with pytest.raises(ValueError, match="same 1-D shape"):
        V.detect(t10, t10[:-1])


# -- the 1-DOF physics ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name, overrides", [
    ("free", {}), ("contact", {}), ("intermittent", {}), ("free-friction", {}),
    ("contact", _delay(0.010)), ("contact", _delay(0.020)),
    ("contact", _delay(0.050, **{"channel.passivity": "wave"})),
    ("contact", _delay(0.050, **{"channel.passivity": "tdpa"})),
])
def test_stable_runs_are_stable(name, overrides):
    m = _run(name, overrides).metrics
    assert m["verdict"] == "stable", (name, overrides, m["verdict_reason"])
    # measured margin: the trend of the most-growing signal stays far below TREND (<= 0.36 here)
    assert not (m["verdict_growth"] >= V.GROWTH and m["verdict_trend"] >= V.TREND - 0.2)


def test_stable_paper_runs_stay_stable_on_20_s():
    for name in ("free", "contact", "intermittent"):
        m = _run(name, t_final=20.0).metrics
        assert m["verdict"] == "stable", (name, m["verdict_reason"])


@pytest.mark.parametrize("d, t_final", [(0.032, 20.0), (0.140, 10.0), (0.150, 10.0)])
def test_growing_oscillation_in_delayed_contact_is_unstable(d, t_final):
    """Contact with no passivity layer beyond the critical delay d* = 31.84 ms (and beyond the stable
    pocket 86-131 ms): the run completes, but the slave oscillates at 4-5 Hz with a growing envelope."""
    traj = _run("contact", _delay(d), t_final)
    m = traj.metrics
    assert traj.diverged is None and m["verdict"] == "unstable", m["verdict_reason"]
    assert m["verdict_growth"] >= 1.5 * V.GROWTH ** 0.5 and m["verdict_trend"] >= V.TREND
    assert 3.0 <= m["verdict_frequency"] <= 7.0
    assert m["verdict_reason"].startswith("growing oscillation in")


@pytest.mark.parametrize("d", [0.036, 0.066])
def test_limit_cycle_in_delayed_contact_is_unstable(d):
    """Linearly unstable delays where the safe law's projection keeps the estimates bounded: the run ends
    on a limit cycle that no longer grows (the paper's unprojected law diverged at 38-64 ms).  Rule 6
    flags it: the position error's high-passed RMS (measured 17-32 mm over the last 2 s, 3-5 Hz) far
    above the 5 mm level, against <= 0.2 mm on the stable runs (test_stable_runs_are_stable).
    54 ms, a limit cycle here inside the band that diverges (38-64 ms), is not an example: with the
    signals' last bits moved (tests/last_bits.py) it diverges within 10 s in 27 of 30 runs -- the
    machine decides.  36 and 66 ms keep their verdict, amplitude and frequency to the printed digit."""
    traj = _run("contact", _delay(d))
    m = traj.metrics
    assert traj.diverged is None and m["verdict"] == "unstable", m["verdict_reason"]
    assert m["verdict_amplitude"] >= 2.0 * V.SUSTAINED_LEVEL
    assert 2.0 <= m["verdict_frequency"] <= 8.0


def test_a_slow_link_is_not_an_oscillation():
    """Over the acoustic preset (4 packets/s, 0.67 s one way) in free motion the reference the slave
    receives steps at every packet: its error against the master lags but does not oscillate above 2 Hz
    (measured 1.3 mm high-passed RMS, below the 5 mm level): stable."""
    m = _run("free", {"channel.preset": "acoustic"}).metrics
    assert m["verdict"] == "stable", m["verdict_reason"]        # so e's level is below SUSTAINED_LEVEL


def test_verdict_agrees_with_the_linear_analysis():
    """50 ms is linearly unstable (the run diverges: not "stable"); 100 ms is in the linear stability
    pocket (stable).  The linear verdict from uwteleop.linear (critical_delay at that delay)."""
    from uwteleop.linear.paper import architecture, environment_impedance, operator_impedance
    from uwteleop.linear.stability import critical_delay
    from uwteleop.linear.twoport import Link

    base = get_scenario("contact").config()
    arch = architecture("paper", base)
    Z_h, Z_e = operator_impedance(base), environment_impedance(base)
    for d in (0.050, 0.100):
        linear_stable = critical_delay(arch, Z_h, Z_e, Link.symmetric(d)).stable
        verdict = _run("contact", _delay(d)).metrics["verdict"]
        assert (verdict == "stable") == bool(linear_stable), (d, verdict, linear_stable)


def test_diverged_outranks_and_explains():
    traj = _run("contact", _delay(0.050))
    assert traj.diverged is not None
    assert traj.metrics["verdict"] == "diverged" and "state_limit" in traj.metrics["verdict_reason"]


# -- one implementation: single run, batch, study -----------------------------------------------------
def test_single_run_and_batch_give_the_same_verdict_bit_for_bit():
    cfgs = [get_scenario("contact").config().with_overrides({**_delay(d), "sim.t_final": tf})
            for d, tf in ((0.0, 10.0), (0.150, 10.0), (0.050, 10.0), (0.032, 20.0), (0.1, 6.0))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_batch(cfgs, log=[0, 1])
    for b, cfg in enumerate(cfgs):
        traj = _run("contact", _delay(cfg.channel.delay_fwd), cfg.sim.t_final)
        assert res.verdict[b] == traj.metrics["verdict"], b
        if not res.diverged[b]:
            for k in VERDICT_METRICS:
                x, y = res.metrics[k][b], traj.metrics[k]
                assert x == y or (math.isnan(x) and math.isnan(y)), (b, k)
    assert list(res.verdict) == ["stable", "unstable", "diverged", "unstable", "stable"]
    # a stored trajectory's metrics (the accumulator over its columns, no log) agree too
    traj = res.trajectory(1)
    again = compute_metrics(traj, cfgs[1])
    assert {k: again[k] for k in VERDICT_METRICS} == {k: traj.metrics[k] for k in VERDICT_METRICS}
    assert res.metric_rows()[1]["verdict"] == "unstable"


def test_study_dataset_carries_the_verdict_per_member():
    pytest.importorskip("xarray")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = uwteleop.sweep("contact", {"channel.passivity": ["none", "wave"]}, overrides=_delay(0.150))
    assert ds["verdict"].values.tolist() == [V.VERDICT_CODES["unstable"], V.VERDICT_CODES["stable"]]
    assert "1 unstable" in ds.attrs["verdict_codes"]
    assert ds["verdict_unstable"].values.tolist() == [1.0, 0.0]


# -- what a user sees ----------------------------------------------------------------------------------
def test_cli_run_exits_1_on_unstable_with_the_evidence(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "uwteleop.cli", "run", "contact", "--out", str(out),
                          "--set", "channel.delay_fwd=0.15", "--set", "channel.delay_bwd=0.15"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stderr
    assert "verdict unstable (growing oscillation in v_s" in res.stdout
    assert "unstable" in res.stderr and "Traceback" not in res.stderr
    m = json.loads((out / "metrics.json").read_text())          # strict JSON (no NaN tokens)
    assert m["verdict"] == "unstable" and m["diverged"] is False
    assert "dominant frequency" in m["verdict_reason"]


# -- n-DOF ---------------------------------------------------------------------------------------------
def test_ndof_velocity_limit_and_growth_from_signals():
    """The n-DOF side on given signals: a joint beyond its velocity limit is "unstable" and named; a
    growing joint oscillation is too; a quiet arm is "stable"."""
    quiet = {"v_s_0": 0.1 * np.sin(np.pi * t10 / 2.0), "v_s_1": 0.05 * np.cos(np.pi * t10 / 2.0)}
    v_max = np.array([1.0, 1.0])
    assert V.ndof_verdict(t10, quiet, 1.0, v_max)["verdict"] == "stable"
    # a joint moved (slowly) beyond its rating: reported, not an instability (unless asked)
    fast = dict(quiet, v_s_1=3.0 * np.sin(2.0 * np.pi * 0.25 * t10))
    out = V.ndof_verdict(t10, fast, 1.0, v_max)
    assert out["verdict"] == "stable" and out["velocity_limit_joint"] == 1
    assert out["velocity_limit_ratio"] == pytest.approx(3.0, rel=1e-3)
    assert "joint 1 at 3x its velocity limit" in out["verdict_reason"]
    assert V.ndof_verdict(t10, fast, 1.0, v_max, velocity_rule="any")["verdict"] == "unstable"
    # a joint oscillating (constant amplitude, 30 Hz) beyond its rating: unstable, named
    shaking = dict(quiet, v_s_1=3.0 * np.sin(2.0 * np.pi * 30.0 * t10))
    out = V.ndof_verdict(t10, shaking, 1.0, v_max)
    assert out["verdict"] == "unstable" and out["oscillation_limit_joint"] == 1
    assert out["oscillation_limit_ratio"] == pytest.approx(3.0, rel=0.02)
    assert out["verdict_reason"].startswith("joint 1 oscillates at 3")
    growing = dict(quiet, v_s_0=quiet["v_s_0"] + _sine(1e-2 * np.exp(0.3 * t10)))
    out = V.ndof_verdict(t10, growing, 1.0, 100.0 * v_max)
    assert out["verdict"] == "unstable" and out["verdict_signal"] == "v_s_0"


def _ndof(name: str, sets: list[str]):
    from uwteleop.config.resolve import resolve_scenario
    from uwteleop.ndof import simulate_config

    res = resolve_scenario(name, None, sets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return simulate_config(res.config, name)
        except uwteleop.SimulationDiverged as exc:
            return exc.trajectory


@pytest.mark.parametrize("name", ["planar2-contact", "alpha3-free"])
def test_ndof_nominal_scenarios_are_stable(name):
    m = _ndof(name, []).metrics
    assert m["verdict"] == "stable", m["verdict_reason"]
    assert m["velocity_limit_ratio"] < 1.0 + V.VELOCITY_TOLERANCE


def test_ndof_gain_beyond_the_discrete_limit_grows_and_overspeeds():
    """alpha3's task inertia ~0.13 kg: K_d = 300 N s/m is beyond the sampled loop's 2 m / T ~ 260
    (MODEL.md): the joints oscillate at 100-200 Hz with a growing envelope, beyond their velocity
    limits; K_d = 80 (the scenario's) is stable (test above)."""
    m = _ndof("alpha3-free", ["asmc.K_d=300"]).metrics
    assert m["verdict"] == "unstable", m["verdict_reason"]
    assert m["oscillation_limit_ratio"] > 3.0 and m["verdict_frequency"] > 50.0
    assert "oscillates at" in m["verdict_reason"]


def test_ndof_commanded_overspeed_is_reported_but_is_not_an_instability():
    """oberon3 at the workspace scaling its scenarios had before issue 19 (k_pos = 5), the reference-rate
    governor off: joint 2 (URDF 0.15 rad/s) driven at ~3.7x its rating with a smooth motion: the
    evidence names the joint, the verdict stays "stable" (no oscillation beyond the limit).  (The
    issue's alpha5-handle-contact wrist oscillation is not pinned here: its cause is being fixed in the
    slave block; the gain test above provokes the same physics.)"""
    m = _ndof("oberon3-free", ["master.k_pos=5", "master.k_force=0.02", "asmc.v_limit_scale=0"]).metrics
    assert m["verdict"] == "stable", m["verdict_reason"]
    assert m["velocity_limit_joint"] == 2 and m["velocity_limit_ratio"] > 2.0
    assert m["oscillation_limit_ratio"] < 1.0
    assert "joint 2 at" in m["verdict_reason"] and "not an oscillation" in m["verdict_reason"]

"""The n-DOF closed loop compiled as one call (``ndof/step.py`` ``run_loop``) against the same loop run
period by period in Python over the same compiled stages: every logged signal bit for bit, on the
perfect wire and through a delayed, lossy, passivated channel; divergence reported at the same sample
and signal with the same samples kept; the ASMC's laws shared by the Pinocchio reference path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uwteleop.errors import ConfigError, SimulationDiverged
from uwteleop.ndof import FAMILY
from uwteleop.ndof.config import EXACT_SENSORS
from uwteleop.ndof.engine import Setup, simulate_config
from uwteleop.ndof.step import LOG_PREFIXES, LOG_SCALARS


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("alpha3-contact", {"sim.t_final": 0.6}),
        ("oberon3-current", {"sim.t_final": 0.4, "asmc.a_m_source": "exact"}),
        ("planar2-intermittent", {"sim.t_final": 1.5, "environment.m_e": 0.3, "sim.substeps": 2}),
        ("alpha3-contact", {"sim.t_final": 0.5, "channel.delay_fwd": 0.01, "channel.delay_bwd": 0.01,
                            "channel.loss": 0.1, "channel.burst": 3.0, "channel.passivity": "tdpa"}),
        ("alpha3-contact", {"sim.t_final": 0.5, "channel.delay_fwd": 0.02, "channel.delay_bwd": 0.02,
                             "channel.passivity": "wave", "channel.jitter": 0.002,
                             "channel.jitter_buffer": 0.004}),
    ],
)
def test_compiled_loop_equals_the_period_by_period_loop(name, overrides):
    # the period-by-period loop reads the exact states (no sensor models): the plants' defaults kept
    cfg = FAMILY.resolve(name, overrides={**EXACT_SENSORS, **overrides})
    a = simulate_config(cfg, name)
    b = simulate_config(cfg, name, loop="python")
    assert list(a.signals) == list(b.signals)
    for key in a.signals:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert json.dumps(a.metrics) == json.dumps(b.metrics)      # (NaN: the steady part is empty)


def test_log_columns_are_the_layout():
    """The engine's signal names are step.py's layout: prefixes per axis, then the scalars."""
    # x_s = x_d + e holds for the exact states the ASMC then reads
    cfg = FAMILY.resolve("planar2-free", overrides={**EXACT_SENSORS, "sim.t_final": 0.01})
    traj = simulate_config(cfg)
    n = 2
    assert list(traj.signals) == [f"{p}_{i}" for p in LOG_PREFIXES for i in range(n)] + list(LOG_SCALARS)
    # x_s = x_d + e and the first sample starts at rest where the arms are
    for i in range(n):
        np.testing.assert_allclose(traj[f"x_s_{i}"], traj[f"x_d_{i}"] + traj[f"e_{i}"], rtol=0, atol=1e-15)
    S = Setup(cfg)
    np.testing.assert_allclose([traj[f"x_s_{i}"][0] for i in range(n)], S.x_s0, atol=1e-15)


def test_divergence_is_reported_alike_by_both_loops():
    # the force-reflection loop 250x beyond its stability rule k_force k_pos k_e < k_op (docs/ndof.md);
    # the reference-rate governor off (it holds the joints at their ratings, so the loop grows slower)
    over = {**EXACT_SENSORS, "master.k_force": 50.0, "sim.t_final": 1.0, "sim.state_limit": 1e3,
            "asmc.v_limit_scale": 0.0}
    cfg = FAMILY.resolve("alpha3-contact", overrides=over)
    errs = []
    for loop in ("compiled", "python"):
        with pytest.raises(SimulationDiverged) as exc:
            simulate_config(cfg, "alpha3-contact", Setup(cfg) if loop == "python" else None, loop=loop)
        errs.append(exc.value)
    a, b = errs
    assert a.t == b.t and a.signal == b.signal and a.value == b.value
    assert 0.0 < a.t < 1.0
    for key in a.trajectory.signals:
        np.testing.assert_array_equal(a.trajectory[key], b.trajectory[key], err_msg=key)
    assert a.trajectory.t.size == round(a.t / cfg.sim.T)         # every sample before the bad one


def test_the_reference_path_runs_the_same_laws():
    """ASMC.step on Pinocchio and on the compiled model: the same torque to rounding at a contact state
    (both call step.asmc_references and step.asmc_law; only the regressor's source differs)."""
    cfg = FAMILY.resolve("alpha3-contact")
    ref, fast = Setup(cfg, "pinocchio"), Setup(cfg, "compiled")
    rng = np.random.default_rng(3)
    n = ref.n
    q = ref.q_s0 + 0.1 * rng.standard_normal(n)
    v = 0.2 * rng.standard_normal(n)
    x_d = ref.x_s0 + 0.01 * rng.standard_normal(n)
    f_s = np.array([0.0, 0.0, -3.0])
    outs = []
    for S in (ref, fast):
        st = S.asmc.initial_state(S.q_s0, np.zeros(n))
        for _ in range(3):
            tau, phi, e, st = S.asmc.step(0.0, q, v, x_d, np.ones(n) * 0.01, np.zeros(n), f_s, st)
        outs.append((tau, st["theta_hat"], st["W"]))
    for x, y in zip(*outs, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-10)


def test_unknown_loop_is_refused():
    cfg = FAMILY.resolve("planar2-free", overrides={"sim.t_final": 0.01})
    with pytest.raises(ConfigError, match="loop = 'fast'"):
        simulate_config(cfg, loop="fast")

"""The DOB's transfer functions, eqs. (29)-(32): closed forms, limits, the printed formula."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import uwteleop
from uwteleop.linear import dob_transfer_functions, q_filter

s = ct.tf("s")
CASES = [
    {},                                                        # the paper's: nominal = true master
    {"master.m_m": 3.0, "master.b_m": 1.0},                    # model mismatch
    {"operator.k_op": 0.0},                                    # hand without stiffness: pole at 0
    {"master.m_m": 1.2, "dob.tau_c": 0.02, "operator.b_op": 5.0},
]


def _printed(cfg):
    """Eqs. (29)-(31) exactly as printed, with python-control arithmetic (no cancellation)."""
    M = 1.0 / (cfg.master.m_m * s**2 + cfg.master.b_m * s)
    Z_h = cfg.operator.m_op * s**2 + cfg.operator.b_op * s + cfg.operator.k_op
    Z_n = cfg.dob.m_n * s**2 + cfg.dob.b_n * s
    Q = q_filter(cfg.dob.tau_c)
    den = M * Z_h + 1 + Q * (M * Z_n - 1)
    return {"G_fq": M * (1 - Q) / den, "G_vq": M / den, "G_hq": M / den}


@pytest.mark.parametrize("overrides", CASES)
def test_equals_printed_formula(overrides):
    cfg = uwteleop.Config().with_overrides(overrides)
    tfs = dob_transfer_functions(cfg)
    w = np.logspace(-1, 4, 60)
    for name, G in _printed(cfg).items():
        ref = G(1j * w)
        assert np.allclose(tfs[name](1j * w), ref, rtol=1e-6, atol=0), name
    assert all(isinstance(v, ct.TransferFunction) for v in tfs.values())


@pytest.mark.parametrize("overrides", CASES)
def test_low_frequency_limits(overrides):
    """Q(0) = 1: G_fq -> 0 and G_vq = G_hq -> 1 / (Z_h + Z_m^q) (Sec. 4, below eq. 31)."""
    cfg = uwteleop.Config().with_overrides(overrides)
    tfs = dob_transfer_functions(cfg)
    assert tfs["Q"](0) == pytest.approx(1.0)
    Z_h = cfg.operator.m_op * s**2 + cfg.operator.b_op * s + cfg.operator.k_op
    Z_n = cfg.dob.m_n * s**2 + cfg.dob.b_n * s
    ideal = 1.0 / (Z_h + Z_n)
    for w in (1e-3, 1e-2):
        jw = 1j * w
        assert abs(tfs["G_fq"](jw)) < 1e-6 * abs(ideal(jw))
        assert tfs["G_hq"](jw) == pytest.approx(ideal(jw), rel=1e-3)
        assert tfs["G_vq"](jw) == pytest.approx(tfs["G_hq"](jw), rel=1e-12)


def test_exact_model_is_minimal():
    """Nominal = true master: G_vq = 1 / (Z_h + Z_m^q) with nothing left of Q (minimal realisation)."""
    tfs = dob_transfer_functions(uwteleop.Config())
    G = tfs["G_vq"]
    assert len(G.den[0][0]) == 3 and len(G.num[0][0]) == 1
    # (m_op + m_m) s^2 + (b_op + b_m) s + k_op = 3 s^2 + 50.2 s + 2000
    assert np.allclose(np.array(G.den[0][0]) / G.num[0][0][0], [3.0, 50.2, 2000.0])


def test_q_filter_high_frequency_and_bandwidth():
    """Q(s) = (3 tau_c s + 1) / (tau_c s + 1)^3 rolls off at -40 dB/dec (relative degree 2)."""
    tau_c = 0.005
    Q = q_filter(tau_c)
    w = 1e3 / tau_c
    assert abs(Q(1j * w)) == pytest.approx(3.0 / (tau_c * w) ** 2, rel=1e-3)
    assert abs(Q(1j * 0.01 / tau_c)) == pytest.approx(1.0, abs=1e-3)

"""The paper's scheme as a two-port (eqs. 36-43) and the linearised closed loop against a simulation of
the nonlinear sampled loop with adaptation frozen (Gamma = 0, Omega = 0, eta_hat0 = 0)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import uwteleop
from uwteleop.linear import (
    architecture,
    asmc_converged,
    closed_loop,
    environment_impedance,
    hybrid_matrix,
    master_impedance,
    operator_impedance,
    q_filter,
)

s = ct.tf("s")
W = np.logspace(-1, 3, 30)


def _r(G, w=W):
    return np.asarray(G(1j * w), dtype=complex)


def test_eq42_master_two_port():
    """Eq. (42): f_h = (Z_m - Zhat_m) v_m + f_s, i.e. h11 = Z_m - b_n, h12 = 1 (and C3 = C4 = 0: no
    path from the hand force to the slave, h22 = 1 / Z_cs)."""
    cfg = uwteleop.get_scenario("contact").config()
    arch = architecture("paper", cfg)
    H = hybrid_matrix(arch)
    eq = asmc_converged(cfg)
    assert np.allclose(_r(H.h11), _r(eq["Z_m_minus_Zhat_m"]), rtol=1e-9)
    assert np.allclose(_r(H.h11), _r(cfg.dob.m_n * s), rtol=1e-9)      # DOB exact: a pure mass
    assert np.allclose(_r(H.h12), 1.0)
    assert np.allclose(_r(H.h22), _r(1 / arch.Z_cs), rtol=1e-9)


@pytest.mark.parametrize("eq41", ["derived", "printed"])
@pytest.mark.parametrize("overrides", [{}, {"environment.k_e": 3000.0, "environment.m_e": 0.5}])
def test_eq43_slave_tracking_from_the_hybrid_matrix(eq41, overrides):
    """Eq. (43) (corrected, MODEL.md) is v_s / v_m = -h21 / (1 + h22 Z_e) of the two-port; with converged
    estimates it is 1 (perfect tracking) whichever C_hat (eq. 41) is used."""
    cfg = uwteleop.get_scenario("contact").config().with_overrides(overrides)
    arch = architecture("paper" if eq41 == "derived" else "paper-printed", cfg)
    H = hybrid_matrix(arch)
    Z_e = environment_impedance(cfg)
    G_two_port = -_r(H.h21) / (1 + _r(H.h22) * _r(Z_e))
    G_43 = _r(asmc_converged(cfg, eq41=eq41)["G_sm"])
    assert np.allclose(G_two_port, G_43, rtol=1e-9)
    assert np.allclose(G_43, 1.0, rtol=1e-9)


def test_eq41_variants_differ_with_wrong_estimates():
    """With estimates that have not converged (k_hat = 0 in contact), the tracking depends on C_hat: the
    derived and printed eq. (41) give different closed loops."""
    cfg = uwteleop.get_scenario("contact").config()
    a = architecture("paper", cfg, which_estimates=(2.0, 0.2, 0.0))
    b = architecture("paper-printed", cfg, which_estimates=(2.0, 0.2, 0.0))
    # C_hat derived = 240 + 70 * 100.2 / s; printed = 270 + 100 * 70.2 / s (K_d = 100, Lambda = 70)
    assert np.allclose(_r(a.C_s), _r(240 + 7014 / s), rtol=1e-9)
    assert np.allclose(_r(b.C_s), _r(270 + 7020 / s), rtol=1e-9)
    assert np.allclose(_r(a.C1), _r(2 * s + 0.2 + 240 + 7014 / s), rtol=1e-9)      # eq. (36)


def test_master_impedance_is_the_dob_algebra():
    """Z_m s = (1 - Q)/M + Q Z_m^q: G_vq of eqs. (29)-(31) is 1 / (Z_h + s Z_m)."""
    from uwteleop.linear import dob_transfer_functions

    cfg = uwteleop.Config().with_overrides({"master.m_m": 3.0, "master.b_m": 1.0})
    Zm = master_impedance(cfg)
    Q = q_filter(cfg.dob.tau_c)
    ref = ((1 - Q) * (3 * s + 1.0) + Q * (2 * s + 0.2))
    assert np.allclose(_r(Zm), _r(ref), rtol=1e-9)
    Zh = operator_impedance(cfg)
    G_vq = dob_transfer_functions(cfg)["G_vq"]
    assert np.allclose(_r(G_vq), _r(1 / (s * (Zh + Zm))), rtol=1e-6)
    assert np.allclose(_r(master_impedance(cfg, dob=False)), _r(3 * s + 1.0))


# --------------------------------------------------------------------------------------------------
# linearised model vs the nonlinear sampled simulation, adaptation frozen
# --------------------------------------------------------------------------------------------------
FROZEN = {"slave.m_ad_amp": 0.0, "slave.d_amp": 0.0, "asmc.Gamma": [0.0] * 3, "asmc.Omega": [0.0] * 3,
          "asmc.eta_hat0": [0.0] * 3, "environment.unilateral": False, "environment.x_wall": 0.0,
          "operator.f_op_variant": "sine", "operator.f_op_amp": 10.0, "sim.t_final": 4.0}
CASES = {
    "contact, estimates wrong": {"asmc.alpha_hat0": [2.0, 0.2, 0.0]},
    "contact, estimates right": {"asmc.alpha_hat0": [2.0, 50.2, 1000.0]},
    "free motion": {"environment.enabled": False},
    "heavier master, DOB, viscous friction": {"asmc.alpha_hat0": [2.0, 0.2, 0.0], "master.m_m": 2.5,
                                              "master.F_v": 1.0},
    "heavier master, no DOB": {"asmc.alpha_hat0": [2.0, 0.2, 0.0], "master.m_m": 2.5,
                               "dob.enabled": False},
}


def _measured_response(tr, name, w, amp):
    """Complex gain of the sinusoidal steady state over the last whole periods (least squares)."""
    t = tr.t
    periods = max(1, int(w / (2 * np.pi)))
    sel = t >= t[-1] - periods * 2 * np.pi / w
    A = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel]), np.ones(sel.sum())])
    c, *_ = np.linalg.lstsq(A, tr[name][sel], rcond=None)
    return complex(c[0], c[1]) / amp


@pytest.mark.parametrize("case", list(CASES))
def test_linearised_closed_loop_matches_the_simulation(case):
    """x_m, x_s, f_h, f_s per f_op* at 0.5, 2, 8 Hz: the sampled loop (T = 1 ms, ZOH) agrees with the
    continuous linear model to within twice the phase of the half-sample delay of the zero-order hold,
    2 (w T / 2) = w T (0.3 % at 0.5 Hz, 5 % at 8 Hz; measured: at most 1.6 %)."""
    for f in (0.5, 2.0, 8.0):
        cfg = uwteleop.Config().with_overrides({**FROZEN, **CASES[case], "operator.f_op_freq": f})
        tol = 2 * np.pi * f * cfg.sim.T
        tr = uwteleop.simulate(cfg)
        w = 2 * np.pi * f
        cl = closed_loop(architecture("paper", cfg, which_estimates="initial"), operator_impedance(cfg),
                         environment_impedance(cfg))
        for sig, out in (("x_m", "x_m"), ("x_s", "x_s"), ("f_h", "f_h"), ("f_s", "f_e")):
            G = complex(cl.tf[out]["f_op"](1j * w))
            g = _measured_response(tr, sig, w, cfg.operator.f_op_amp)
            if G == 0:
                assert abs(g) < 1e-9
                continue
            assert abs(g - G) / abs(G) < tol, (case, f, sig, g, G)


def test_simulation_tells_the_derived_eq41_from_the_printed():
    """With wrong (frozen) estimates in contact, the derived eq. (41) predicts x_s several times better
    than the printed one (the print swaps Lambda and K_d, MODEL.md)."""
    errs = {}
    for f in (2.0, 8.0):
        cfg = uwteleop.Config().with_overrides({**FROZEN, **CASES["contact, estimates wrong"],
                                                "operator.f_op_freq": f})
        tr = uwteleop.simulate(cfg)
        w = 2 * np.pi * f
        g = _measured_response(tr, "x_s", w, cfg.operator.f_op_amp)
        for name in ("paper", "paper-printed"):
            cl = closed_loop(architecture(name, cfg, which_estimates="initial"), operator_impedance(cfg),
                             environment_impedance(cfg))
            G = complex(cl.tf["x_s"]["f_op"](1j * w))
            errs[(name, f)] = abs(g - G) / abs(G)
        assert errs[("paper", f)] * 3 < errs[("paper-printed", f)], errs


def test_dob_shapes_the_master_seen_in_simulation():
    """A 2.5 kg master with the DOB behaves as the 2 kg nominal one at 2 Hz: the model with the DOB's
    Z_m fits the simulation, the bare master's Z_m does not."""
    cfg = uwteleop.Config().with_overrides({**FROZEN, **CASES["heavier master, DOB, viscous friction"],
                                            "operator.f_op_freq": 8.0})
    tr = uwteleop.simulate(cfg)
    w = 2 * np.pi * 8.0
    g = _measured_response(tr, "x_m", w, cfg.operator.f_op_amp)
    errs = {}
    for dob in (True, False):
        arch = architecture("paper", cfg, which_estimates="initial", dob=dob)
        G = complex(closed_loop(arch, operator_impedance(cfg), environment_impedance(cfg))
                    .tf["x_m"]["f_op"](1j * w))
        errs[dob] = abs(g - G) / abs(G)
    assert errs[True] < 3e-2 < errs[False], errs

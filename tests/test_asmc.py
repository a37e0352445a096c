"""The slave's adaptive sliding mode controller, eqs. (16)-(27)."""

import numpy as np
import pytest

import uwteleop

# Constant, known-structure slave: no added-mass variation, no disturbance, a spring-damper that stays
# attached (bilateral), so alpha = [m_s, b_s + b_e, k_e] is exactly what eq. (17) can represent.
KNOWN = {"slave.m_ad_amp": 0.0, "slave.d_amp": 0.0, "environment.unilateral": False,
         "asmc.alpha_hat0": [1.0, 10.0, 300.0]}


def lyapunov(traj):
    """V of eq. (26) with eta_true = 0 (there is no uncertainty to bound) and M_0 = m_s + m_e."""
    cfg = traj.config
    alpha = np.array([cfg.slave.m_s, cfg.slave.b_s + cfg.environment.b_e, cfg.environment.k_e])
    a_tilde = np.column_stack([alpha[i] - traj[f"alpha_hat_{i}"] for i in range(3)])
    eta = np.column_stack([traj[f"eta_hat_{i}"] for i in range(3)])
    M0 = cfg.slave.m_s + cfg.environment.m_e
    return 0.5 * (M0 * traj["phi"] ** 2 + (a_tilde**2 / np.array(cfg.asmc.Gamma)).sum(1)
                  + (eta**2 / np.array(cfg.asmc.Omega)).sum(1))


def test_lyapunov_function_does_not_increase():
    """Eq. (27): dV/dt <= -K_d phi^2 - |W alpha_tilde|^2 <= 0 in continuous time.

    Sampled at T the controller is a forward-Euler discretisation, so V may rise by O(T^3) per step
    (local error of Euler on a quadratic form); measured: max step rise 1.3e-6 (8e-9 V0) at T = 1 ms and
    2e-8 at T = 0.25 ms, a factor 64 = 4^3.  We assert the rise is below 1e-7 V0 at 1 ms and shrinks by
    more than 4^2 when T is divided by 4 (so it is discretisation, not a wrong sign: a sign error in
    eq. (20) or (18) makes V grow by orders of magnitude), and that V falls to < 10 % of V0.
    """
    rises = []
    for T in (1e-3, 2.5e-4):
        traj = uwteleop.simulate("contact", **KNOWN, **{"sim.T": T})
        V = lyapunov(traj)
        rises.append(np.diff(V).max())
        assert V[-1] < 0.1 * V[0]
    V0 = V[0]
    assert rises[0] < 1e-7 * V0
    assert rises[1] < rises[0] / 16.0


def test_tracking_error_converges_with_known_structure():
    traj = uwteleop.simulate("contact", **KNOWN)
    e = np.abs(traj["e"])
    late = traj.t > 8.0
    # x_m moves by ~0.2 m; after the transient the error shrinks to 1e-4 of that (measured 7e-5 m)
    assert e[late].max() < 2e-4
    assert e[late].max() < 0.05 * e.max()


@pytest.mark.parametrize("scenario", ["free", "contact", "intermittent"])
def test_slave_tracks_master_under_time_varying_uncertainty(scenario):
    """The paper's claim (Sec. 6, Figs. 4-6): with m_ad(t) = 5 (1 - cos 2 pi t) (2..12 kg on a 2 kg arm) and
    d(t) = 30 cos 2 pi t N, the slave tracks the master.  Bounds: the master travels ~0.24 m; we ask for an
    RMS error below 1 mm and a max below 3 mm after the 1 s start-up (measured 0.44-0.57 mm and
    1.7-2.4 mm), and for a clear margin over PD with nominal feed-forward (Gamma = Omega = 0:
    measured 3-12 mm RMS)."""
    traj = uwteleop.simulate(scenario)
    m = traj.metrics
    assert m["rms_pos_error_steady"] < 1e-3
    assert m["max_pos_error_steady"] < 3e-3
    pd = uwteleop.simulate(scenario, **{"asmc.Gamma": [0.0] * 3, "asmc.Omega": [0.0] * 3}).metrics
    assert m["rms_pos_error_steady"] < 0.5 * pd["rms_pos_error_steady"]


def test_switching_gains_adapt_only_outside_the_boundary_layer():
    """Eqs. (21)-(23) with the dead zone: eta_hat is non-decreasing and stays put while |phi| <= eps."""
    traj = uwteleop.simulate("contact")
    eps = traj.config.asmc.eps
    for i in range(3):
        d_eta = np.diff(traj[f"eta_hat_{i}"])
        assert (d_eta >= 0.0).all()
        inside = np.abs(traj["phi"][:-1]) <= eps
        assert (d_eta[inside] == 0.0).all()
    assert traj["eta_hat_0"][-1] > 0.0        # the paper's disturbance does push phi out of the layer


def test_pd_special_case_keeps_estimates_fixed():
    """Gamma = 0, Omega = 0: alpha_hat and eta_hat stay at their initial values (PD with nominal
    feed-forward)."""
    traj = uwteleop.simulate("free", **{"asmc.Gamma": [0.0] * 3, "asmc.Omega": [0.0] * 3})
    for i, a0 in enumerate(traj.config.asmc.alpha_hat0):
        assert (traj[f"alpha_hat_{i}"] == a0).all()
        assert (traj[f"eta_hat_{i}"] == 0.0).all()

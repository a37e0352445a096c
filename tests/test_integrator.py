"""The plant integrator: classical RK4 in substeps converges at order 4 on a closed-form system."""

import math

import numpy as np

import uwteleop


def damped_oscillator(t, m, b, k, x0):
    """x(t) of m x'' + b x' + k x = 0, x(0) = x0, x'(0) = 0 (underdamped)."""
    sigma = b / (2.0 * m)
    wd = math.sqrt(k / m - sigma**2)
    return x0 * np.exp(-sigma * t) * (np.cos(wd * t) + sigma / wd * np.sin(wd * t))


def test_rk4_substeps_converge_at_order_four():
    """Operator + master as one body with no actuation (DOB and reflection off, f_op* = 0) is
    (m_op + m_m) x'' + (b_op + b_m) x' + k_op x = 0: compare x_m(t) with the closed form while the
    substep h = T / substeps halves.  The error ratio tends to 2^4 = 16.  The slave is switched off
    (tau_s = 0, d = 0): at this long period T its sampled controller would be unstable."""
    T, x0 = 0.02, 0.05
    errors = []
    for sub in (1, 2, 4, 8):
        traj = uwteleop.simulate("free", **{"operator.f_op_variant": "zero", "dob.enabled": False,
                                            "master.reflection": False, "master.x0": x0,
                                            "asmc.K_d": 0.0, "asmc.alpha_hat0": [0.0] * 3,
                                            "asmc.Gamma": [0.0] * 3, "asmc.Omega": [0.0] * 3,
                                            "slave.d_amp": 0.0,
                                            "sim.T": T, "sim.substeps": sub, "sim.t_final": 1.0})
        cfg = traj.config
        exact = damped_oscillator(traj.t, cfg.operator.m_op + cfg.master.m_m,
                                  cfg.operator.b_op + cfg.master.b_m, cfg.operator.k_op, x0)
        errors.append(np.abs(traj["x_m"] - exact).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    orders = np.log2(ratios)
    assert (orders > 3.7).all() and (orders < 4.3).all(), (errors, orders)


def test_default_substeps_are_accurate_enough():
    """sim.substeps = 1 at T = 1 ms (the default) against 16 substeps on the paper's contact scenario: the
    plant's own modes are below 50 rad/s, so one RK4 step per period is accurate to far below the
    tracking error the controller leaves (measured in benchmarks/RESULTS.md)."""
    a = uwteleop.simulate("contact")
    b = uwteleop.simulate("contact", **{"sim.substeps": 16})
    dx = np.abs(a["x_s"] - b["x_s"]).max()
    assert dx < 1e-3 * a.metrics["max_pos_error"]

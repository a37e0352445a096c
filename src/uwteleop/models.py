"""Continuous-time physics of the 1-DOF teleoperator (Sec. 6): operator + master as one body, slave,
environment.  Pure compiled functions of (state, held inputs, time-only signals, parameters).

Conventions (MODEL.md): positions x, velocities v; forces on the master: f_h from the hand, u_m from the
actuator; on the slave: tau_s from the actuator, -f_s from the environment (f_s = force the slave applies
to the object, eq. 1).
"""

from __future__ import annotations

import math

from ._jit import jit

from . import layout as L
from . import signals as S


@jit
def master_friction(v, p):
    """f_fric(v) = (F_c + (F_s - F_c) exp(-(v/v_st)^2)) tanh(v/v_eps) + F_v v   [N]  (ours, MODEL.md).

    Coulomb with a smooth sign, Stribeck hump when F_s > F_c, extra viscous part.
    """
    F_c = p[L.P_F_C]
    F_s = p[L.P_F_S]
    level = F_c
    if F_s > F_c:
        r = v / p[L.P_V_ST]
        level = F_c + (F_s - F_c) * math.exp(-r * r)
    if level == 0.0:
        return p[L.P_F_V] * v
    return level * math.tanh(v / p[L.P_V_EPS]) + p[L.P_F_V] * v


@jit
def master_body(x_m, v_m, u_m, f_op, tau_dist, p):
    """Operator hand + master device as one rigid body (MODEL.md, Sec. 6):

        (m_op + m_m) a_m = f_op* - b_op v_m - k_op x_m - b_m v_m - f_fric(v_m) + u_m + tau_dist
        f_h = f_op* - (m_op a_m + b_op v_m + k_op x_m)                      (hand force on the handle)

    Returns (a_m, f_h).
    """
    hand = p[L.P_B_OP] * v_m + p[L.P_K_OP] * x_m
    a_m = (f_op - hand - p[L.P_B_M] * v_m - master_friction(v_m, p) + u_m + tau_dist) / p[L.P_M_TOT]
    f_h = f_op - (p[L.P_M_OP] * a_m + hand)
    return a_m, f_h


@jit
def slave_body(x_s, v_s, tau_s, m_ad, m_ad_dot, d, p):
    """Slave (eq. 1, 1-DOF form, Sec. 6) against the environment (eq. 2, 1-DOF, unilateral):

        (m_s + m_ad) a_s + b_s v_s [+ m_ad_dot v_s] = tau_s + d - f_s        (d a force)
        (m_s + m_ad) a_s + (b_s - d) v_s [+ ...]   = tau_s - f_s             (d a damping)
        f_s = m_e a_s + b_e v_s + k_e (x_s - x_wall)  in contact, else 0 (f_s >= 0 if unilateral)

    Returns (a_s, f_s).
    """
    m = p[L.P_M_S] + m_ad
    if p[L.P_DIST_DAMPING] != 0.0:
        drive = tau_s - (p[L.P_B_S] - d) * v_s
    else:
        drive = tau_s + d - p[L.P_B_S] * v_s
    drive -= m_ad_dot * v_s
    if p[L.P_ENV_ON] == 0.0:
        return drive / m, 0.0
    delta = x_s - p[L.P_X_WALL]
    unilateral = p[L.P_UNILATERAL] != 0.0
    if unilateral and delta <= 0.0:
        return drive / m, 0.0
    f_spring = p[L.P_B_E] * v_s + p[L.P_K_E] * delta
    a_s = (drive - f_spring) / (m + p[L.P_M_E])
    f_s = p[L.P_M_E] * a_s + f_spring
    if unilateral and f_s < 0.0:          # the object would pull: contact opens
        return drive / m, 0.0
    return a_s, f_s


@jit
def plant_derivative(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j, p):
    """d/dt of the plant state (x_m, v_m, x_s, v_s) with held inputs u_m, tau_s at signal row j."""
    a_m, _ = master_body(x_m, v_m, u_m, sig[j, S.SIG_F_OP], sig[j, S.SIG_TAU_DIST], p)
    a_s, _ = slave_body(x_s, v_s, tau_s, sig[j, S.SIG_M_AD], sig[j, S.SIG_M_AD_DOT],
                        sig[j, S.SIG_D], p)
    return v_m, a_m, v_s, a_s


@jit
def rk4_period(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j0, substeps, p):
    """Integrate the plant over one control period with classical RK4 in ``substeps`` steps of h.

    Signal rows: step i starts at row j0 + 2 i (t), its midpoint is row j0 + 2 i + 1 (t + h/2).
    """
    h = p[L.P_H]
    for i in range(substeps):
        j = j0 + 2 * i
        k1 = plant_derivative(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j, p)
        k2 = plant_derivative(x_m + 0.5 * h * k1[0], v_m + 0.5 * h * k1[1],
                              x_s + 0.5 * h * k1[2], v_s + 0.5 * h * k1[3], u_m, tau_s, sig, j + 1, p)
        k3 = plant_derivative(x_m + 0.5 * h * k2[0], v_m + 0.5 * h * k2[1],
                              x_s + 0.5 * h * k2[2], v_s + 0.5 * h * k2[3], u_m, tau_s, sig, j + 1, p)
        k4 = plant_derivative(x_m + h * k3[0], v_m + h * k3[1],
                              x_s + h * k3[2], v_s + h * k3[3], u_m, tau_s, sig, j + 2, p)
        x_m += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v_m += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        x_s += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        v_s += h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    return x_m, v_m, x_s, v_s

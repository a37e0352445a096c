"""Discrete-time controllers at the control period T: the master's disturbance observer with force
reflection (Sec. 4-5, eqs. 28-35) and the slave's adaptive sliding mode controller (Sec. 3, eqs. 16-25).

Controller state (DOB filter state, alpha_hat, eta_hat, regressor filters) lives in one vector ``c``
(layout in :mod:`uwteleop.layout`), passed in and updated by the step functions; nothing is hidden.
"""

from __future__ import annotations

import functools

import numpy as np

from . import layout as L
from ._jit import jit

__all__ = ["dob_continuous", "dob_discrete", "master_control", "slave_control", "control_sample", "sat"]


# --------------------------------------------------------------------------------------------------
# Disturbance observer: design (Python, once per run)
# --------------------------------------------------------------------------------------------------
def dob_continuous(tau_c: float, m_n: float, b_n: float):
    """State space (A, B, C, D) of the observer, inputs [q_m, w], w = u_m + f_h, output d_hat:

        d_hat = Q(s) (m_n s^2 + b_n s) q_m - Q(s) w,   Q(s) = (3 tau_c s + 1) / (tau_c s + 1)^3   (eq. 32)

    This is the DOB of Fig. 2 with the handle force measured, the structure that reproduces
    eqs. (29)-(31) (MODEL.md).  Q Z_m^q is biproper (degree 3 over 3), so no differentiation is needed;
    Q is strictly proper on w, so u_m = tau_m - d_hat is no algebraic loop.  Observable canonical form
    of the common denominator (tau_c s + 1)^3.
    """
    t = tau_c
    # den = t^3 s^3 + 3 t^2 s^2 + 3 t s + 1, made monic
    a2, a1, a0 = 3.0 / t, 3.0 / t**2, 1.0 / t**3
    # numerators, monic-scaled:  N_q = (3 t s + 1)(m s^2 + b s) / t^3,  N_w = -(3 t s + 1) / t^3
    nq = np.array([3.0 * t * m_n, m_n + 3.0 * t * b_n, b_n, 0.0]) / t**3    # s^3 .. s^0
    nw = np.array([0.0, 0.0, -3.0 * t, -1.0]) / t**3
    A = np.array([[-a2, 1.0, 0.0], [-a1, 0.0, 1.0], [-a0, 0.0, 0.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    den = np.array([1.0, a2, a1, a0])
    B = np.zeros((3, 2))
    D = np.zeros((1, 2))
    for col, num in enumerate((nq, nw)):
        d0 = num[0]                       # direct feedthrough (leading coefficient, monic den)
        rem = num - d0 * den              # strictly proper remainder: rem[1:] over den
        B[:, col] = rem[1:]
        D[0, col] = d0
    return A, B, C, D


@functools.lru_cache(maxsize=64)
def dob_discrete(tau_c: float, m_n: float, b_n: float, T: float, method: str = "tustin"):
    """Discrete observer (Ad, Bd, Cd, Dd) at period T; columns of Bd, Dd: [q_m, w].

    Cached (a study of 10 000 runs with one observer designs it once); the arrays are read-only.

    ``"tustin"`` (default): bilinear transform on both paths; it gives the w path a direct term D_w, and
    :func:`master_control` solves the loop it closes.  ``"zoh"``: the w path step-invariant (exact for
    the held u_m) and the q_m path ramp-invariant (first-order hold, exact for a piecewise-linear q_m),
    both by the matrix exponential of an augmented matrix (Van Loan).  The q_m path is not
    step-invariant on purpose: Q Z_m^q is biproper with a high-frequency gain 3 m_n / tau_c^2
    (2.4e5 N/m at the defaults), and the half-sample delay of a step-invariant equivalent turns it into
    an error of ~T/2 * 2.4e5 ~ 120 N/(m rad/s) at low frequency, where the true value is ~2 N/m.
    Measured relative errors of the discrete frequency response at 1-10 rad/s (T = 1 ms): tustin
    2e-7..2e-5 (q) and 1e-11..1e-7 (w); zoh 1e-2 (q) and w T / 2 (w, the half-sample delay of the hold).
    """
    from scipy.linalg import expm  # scipy.signal costs a second of import time; linalg is enough

    A, B, C, D = dob_continuous(tau_c, m_n, b_n)
    n = A.shape[0]
    if method == "zoh":
        # exp of [[A T, B T, 0], [0, 0, I], [0, 0, 0]] gives the step (ms12) and ramp (ms13) integrals
        M = np.zeros((n + 4, n + 4))
        M[:n, :n] = A * T
        M[:n, n:n + 2] = B * T
        M[n:n + 2, n + 2:] = np.eye(2)
        E = expm(M)
        Ad, step, ramp = E[:n, :n], E[:n, n:n + 2], E[:n, n + 2:]
        Bd = step.copy()
        Dd = D.copy()
        Bd[:, 0] = step[:, 0] - ramp[:, 0] + Ad @ ramp[:, 0]        # first-order hold on q_m
        Dd[0, 0] = D[0, 0] + (C @ ramp[:, 0])[0]
        return _read_only(Ad.copy(), Bd, C.copy(), Dd)
    if method == "tustin":
        I = np.eye(n)
        left = I - 0.5 * T * A
        Ad = np.linalg.solve(left, I + 0.5 * T * A)
        Bd = np.linalg.solve(left, B) * T
        # output at the sample: y_k = C x_k + D u_k  with the standard bilinear realisation
        Cd = C @ np.linalg.inv(left)
        Dd = D + 0.5 * C @ Bd
        return _read_only(Ad, Bd, Cd, Dd)
    raise ValueError(f"dob.method = {method!r}: must be one of zoh, tustin")


def _read_only(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


# --------------------------------------------------------------------------------------------------
# Master: DOB + force reflection (compiled, every period)
# --------------------------------------------------------------------------------------------------
@jit
def master_control(x_m, v_m, f_h, f_s, c, p):
    """Master actuator command at one sample; updates the DOB state in ``c``.

        tau_m = Zhat_m q_m - f_s,   Zhat_m q_m = b_n v_m  (first-order estimate, no acceleration)   (34)
        d_hat = Q (Z_m^q q_m - u_m - f_h),   u_m = tau_m - d_hat                      (28)-(33), MODEL.md

    Returns (tau_m, u_m, d_hat).
    """
    tau_m = 0.0
    if p[L.P_REFLECT] != 0.0:
        tau_m = p[L.P_B_N] * v_m - f_s                                             # eq. (34)
    if p[L.P_DOB_ON] == 0.0:
        return tau_m, tau_m, 0.0
    z0, z1, z2 = c[L.C_Z0], c[L.C_Z1], c[L.C_Z2]
    dq, dw = p[L.P_DOB_DQ], p[L.P_DOB_DW]
    y0 = p[L.P_DOB_C0] * z0 + p[L.P_DOB_C1] * z1 + p[L.P_DOB_C2] * z2 + dq * x_m
    # d_hat = y0 + dw (u_m + f_h) with u_m = tau_m - d_hat  ->  solved for d_hat (dw = 0 under ZOH)
    d_hat = (y0 + dw * (tau_m + f_h)) / (1.0 + dw)
    u_m = tau_m - d_hat
    w = u_m + f_h
    c[L.C_Z0] = p[L.P_DOB_A00] * z0 + p[L.P_DOB_A01] * z1 + p[L.P_DOB_A02] * z2 \
        + p[L.P_DOB_BQ0] * x_m + p[L.P_DOB_BW0] * w
    c[L.C_Z1] = p[L.P_DOB_A10] * z0 + p[L.P_DOB_A11] * z1 + p[L.P_DOB_A12] * z2 \
        + p[L.P_DOB_BQ1] * x_m + p[L.P_DOB_BW1] * w
    c[L.C_Z2] = p[L.P_DOB_A20] * z0 + p[L.P_DOB_A21] * z1 + p[L.P_DOB_A22] * z2 \
        + p[L.P_DOB_BQ2] * x_m + p[L.P_DOB_BW2] * w
    return tau_m, u_m, d_hat


# --------------------------------------------------------------------------------------------------
# Slave: adaptive sliding mode control (compiled, every period)
# --------------------------------------------------------------------------------------------------
@jit
def sat(z):
    """Saturation, sat(z) = clip(z, -1, 1): the boundary layer that replaces sign(phi) (ours, MODEL.md)."""
    if z > 1.0:
        return 1.0
    if z < -1.0:
        return -1.0
    return z


@jit
def sliding_variable(e, e_dot, lam):
    """phi = e_dot + Lambda e   (eq. 16)."""
    return e_dot + lam * e


@jit
def slave_control(x_m, v_m, a_m, x_s, v_s, c, p):
    """Slave actuator torque at one sample; updates alpha_hat, eta_hat and the filters in ``c``.

    Signs of the stable convention (MODEL.md: the print has +K_d phi in eq. 18 and no minus in eq. 20).
    Returns (tau_s, e, phi).
    """
    lam = p[L.P_LAMBDA]
    T = p[L.P_T]
    # master acceleration for the reference: the plant's (exact) or a filtered derivative of v_m (ours)
    if p[L.P_A_M_FILTERED] != 0.0:
        a_m = p[L.P_LAMBDA_A] * (v_m - c[L.C_VMF])
        c[L.C_VMF] = p[L.P_AA] * c[L.C_VMF] + (1.0 - p[L.P_AA]) * v_m
    e = x_s - x_m
    e_dot = v_s - v_m
    phi = sliding_variable(e, e_dot, lam)                                          # eq. (16)
    v_r = v_m - lam * e                                                            # eq. (16)
    a_r = a_m - lam * e_dot
    al0, al1, al2 = c[L.C_ALPHA0], c[L.C_ALPHA1], c[L.C_ALPHA2]
    # Phi_r = [a_r, v_r, x_s],  alpha = [m_s + m_e, b_s + b_e, k_e]                  eq. (17)
    tau_eq = a_r * al0 + v_r * al1 + x_s * al2
    q_abs = abs(x_s)
    qd2 = v_s * v_s
    eta = c[L.C_ETA0] + c[L.C_ETA1] * q_abs + c[L.C_ETA2] * qd2
    tau_d = eta * sat(phi / p[L.P_EPS])                                            # eq. (19), sat for sign
    tau_s = tau_eq - p[L.P_K_D] * phi - tau_d                                      # eq. (18), -K_d phi
    # filtered regressor W = lambda_f/(s + lambda_f) [a_s, v_s, x_s]; filtered a_s = lambda_f (v_s - v_sf)
    w0 = p[L.P_LAMBDA_F] * (v_s - c[L.C_VSF])                                      # eq. (24)
    w1 = c[L.C_VSF]
    w2 = c[L.C_XSF]
    e_w = w0 * al0 + w1 * al1 + w2 * al2 - c[L.C_TAUF]                              # eq. (25)
    if p[L.P_COMPOSITE] == 0.0:
        e_w = 0.0
    # alpha_hat_dot = -Gamma (Phi_r^T phi + W^T E_w)                                  eq. (20), sign: MODEL.md
    c[L.C_ALPHA0] = al0 - T * p[L.P_GAMMA0] * (a_r * phi + w0 * e_w)
    c[L.C_ALPHA1] = al1 - T * p[L.P_GAMMA1] * (v_r * phi + w1 * e_w)
    c[L.C_ALPHA2] = al2 - T * p[L.P_GAMMA2] * (x_s * phi + w2 * e_w)
    abs_phi = abs(phi)
    if abs_phi > p[L.P_EPS]:                                                       # dead zone (ours)
        c[L.C_ETA0] += T * p[L.P_OMEGA0] * abs_phi                                  # eq. (21)
        c[L.C_ETA1] += T * p[L.P_OMEGA1] * q_abs * abs_phi                          # eq. (22)
        c[L.C_ETA2] += T * p[L.P_OMEGA2] * qd2 * abs_phi                            # eq. (23)
    # advance the first-order filters (exact for inputs held over the period)
    af = p[L.P_AF]
    c[L.C_VSF] = af * c[L.C_VSF] + (1.0 - af) * v_s
    c[L.C_XSF] = af * c[L.C_XSF] + (1.0 - af) * x_s
    c[L.C_TAUF] = af * c[L.C_TAUF] + (1.0 - af) * tau_s                             # tau_f of eq. (25)
    return tau_s, e, phi


@jit
def control_sample(x_m, v_m, a_m, f_h, x_s, v_s, f_s, c, p):
    """Both controllers at one sample, in the order of the block diagram: master (DOB + force
    reflection), then slave (ASMC).  Inputs are the measurements at t_k; ``c`` is updated.

    Returns (tau_m, u_m, d_hat, tau_s, e, phi).  The simulator and :mod:`uwteleop.realtime` both call
    this, so a controller in a user's own loop is the one that was simulated.
    """
    tau_m, u_m, d_hat = master_control(x_m, v_m, f_h, f_s, c, p)
    tau_s, e, phi = slave_control(x_m, v_m, a_m, x_s, v_s, c, p)
    return tau_m, u_m, d_hat, tau_s, e, phi

"""The n-DOF controllers' sample steps and the whole closed loop, compiled: one implementation of each
equation for the simulator, the deployed site controllers and the reference (Pinocchio) path.

Per control period k, in the order of the block diagram (DESIGN.md), :func:`run_loop` does

    sense (plant outputs at t_k, the inputs of the last period still held: plant.py; what the
           controllers read through the sensors of sensors.py)
      -> the channel, per task axis (blocks.channel)
      -> master: per-joint DOB + force reflection (eqs. 28-34), :func:`dob_step`, the actuators'
         limits with anti-windup (``blocks.master.limit_master``)
      -> slave: task-space ASMC (eqs. 16-25) on its nominal model and the actuators' limits with
         anti-windup, :func:`asmc_step_limited`
      -> log, divergence check -> hold u_m, tau_s -> RK4 over the period (plant.rk4_period)

The ASMC is split in three stages so that the reference path (its kinematics and regressor from
Pinocchio) runs the same laws: :func:`asmc_references` (eq. 16 and the reference joint rates of
eq. 3), the regressor (compiled ``rbd.py`` in :func:`asmc_step`, or Pinocchio in
``controller.Regressor``), :func:`asmc_law` (eqs. 18-25: control, adaptation, filters).

Packed ASMC parameters, :class:`AsmcPack`: ``k`` the scalars of :data:`KA_NAMES` in order, ``Gamma``,
``lower`` and ``upper`` (p,) the adaptation gains and the box the estimates of eq. (20) are projected
onto, ``pi_eps`` (one per body) the smallest eigenvalue allowed to each body's pseudo-inertia
(:func:`project_pseudo_inertia`), ``Omega`` (3,) the switching-gain rates of eqs. (21)-(23),
``normal`` and ``x_s0`` (n,) of the environment's columns, ``theta0`` (p,) the nominal estimates the
sigma-modification leaks toward and ``leak`` (p,) 1.0 on the columns it acts on (the arm's), 0.0 on the
others (the environment's, whose nominal is unknown); ``v_max`` (n,) the joint rates the reference-rate
governor holds the reference within (:func:`limit_rates`; inf: unlimited).
The ASMC state, in place: ``theta`` (p,), ``eta`` (3,), ``W`` (n, p), ``tau_f`` (n,), and the last
sample's ``q_prev``, ``v_prev``, ``x_prev`` (n,), ``J_prev`` (n, n), ``jdv_prev`` (n,), ``gate_prev`` (1,)
(what W's next input is built from, :func:`composite_input`).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .._jit import jit
from ..blocks.channel import (ZC_E_CHANNEL, account, master_pc, master_port, master_send, rx_index,
                              slave_port, slave_send)
from ..blocks.master import limit_master, master_control
from ..blocks.slave import (adapt_estimates, adapt_switching_gains, leak, low_pass_array, rate_scale,
                            restart_reference, shape_at, switching_direction, switching_gain)
from .small import inverse, mtv, mv, smallest_singular_value, symmetric_eigen
from .plant import _outputs_from, _plant_terms, _rk4_period_from, fluid_at, op_force, plant_fields
from .sensors import read_sensors, seed_sensors
from .rbd import _actual_regressor_columns, _regressor_columns, _task_motion, _tool_kinematics, chain_fields

__all__ = [
    "KA_NAMES",
    "AsmcPack",
    "damped_inverse_kernel",
    "asmc_references",
    "limit_rates",
    "environment_columns",
    "composite_input",
    "remember",
    "asmc_law",
    "pseudo_inertia",
    "project_pseudo_inertia",
    "limit_asmc",
    "shape_axes",
    "restart_axes",
    "asmc_step",
    "asmc_step_limited",
    "dob_step",
    "channel_axes",
    "run_loop",
    "LOG_PREFIXES",
    "LOG_SCALARS",
    "STATUS_DONE",
    "STATUS_ROW",
    "STATUS_STATE",
    "STATUS_OFF_GRID",
]

# -- ASMC parameter layout -------------------------------------------------------------------------
# K_D [N s/m], EPS [m/s] boundary layer, T [s], AF = exp(-lambda_f T) the pole of eqs. (24)-(25)'s
# filters, LAMBDA [1/s] of eq. (16), DAMPING [m] of the damped inverse, SIGMA_WARN [m] below which it
# is used, COMPOSITE 1.0: the W^T E_w term of eq. (20), E0 the environment's first column in Y,
# PHYSICAL 1.0: the rigid-body estimates projected onto positive-definite pseudo-inertias
# F_GATE [N]: |f_s| above which the tool counts as in contact (the environment's columns on); C_ACC the
# gain of W's acceleration, lambda_f T / (1 - AF) (:func:`composite_input`); DEAD_ZONE [m/s]: no update
# of theta_hat while |phi| < DEAD_ZONE (0: off); SIGMA [1/s]: the leakage of eq. (20)'s update toward
# theta_0 (0: off) (asmc.robust, :func:`asmc_law`), SIGMA_ETA that of eta_hat toward eta_hat0; REF_ON 1.0:
# the reference filter of each task axis (asmc.reference_filter, :func:`shape_axes`), REF_JUMP [m],
# REF_OMEGA [rad/s], REF_A_MAX [m/s^2] its parameters
KA_NAMES = ("K_D", "EPS", "T", "AF", "LAMBDA", "DAMPING", "SIGMA_WARN", "COMPOSITE", "E0", "PHYSICAL",
            "F_GATE", "C_ACC", "DEAD_ZONE", "SIGMA", "SIGMA_ETA", "REF_ON", "REF_JUMP", "REF_OMEGA",
            "REF_A_MAX")
(KA_K_D, KA_EPS, KA_T, KA_AF, KA_LAMBDA, KA_DAMPING, KA_SIGMA_WARN, KA_COMPOSITE, KA_E0,
 KA_PHYSICAL, KA_F_GATE, KA_C_ACC, KA_DEAD_ZONE, KA_SIGMA, KA_SIGMA_ETA, KA_REF_ON, KA_REF_JUMP,
 KA_REF_OMEGA, KA_REF_A_MAX) = range(19)
N_KA = 19
AsmcPack = namedtuple("AsmcPack", ["k", "Gamma", "lower", "upper", "pi_eps", "Omega", "normal", "x_s0",
                                   "theta0", "leak", "eta0", "eta_max", "v_max"])

# -- the log's columns: per axis/joint (prefix_i), then the scalars; the order run_loop writes ------
# (tau_s: the command as applied, after the limits; tau_a: the torque the slave's actuators deliver at
# the sample, the actuator state of plant.py with slave.actuator = "first_order", tau_s with torque sources)
LOG_PREFIXES = ("x_m", "x_d", "x_s", "f_op", "f_h", "f_s", "f_r", "tau_m", "u_m", "d_hat", "tau_s",
                "q_m", "q_s", "v_m", "v_s", "e", "phi", "tau_a")
# (sat_s, sat_m: 1.0 on a sample where a slave / master joint's command was clipped to its limit; sat_v:
# 1.0 where the slave's reference joint rates were scaled to the joints' velocity limits, limit_rates; the
# last two columns are diagnostics the divergence check leaves out)
LOG_SCALARS = ("eta_hat_0", "eta_hat_1", "eta_hat_2", "m_e_hat", "b_e_hat", "k_e_hat", "s_A", "sat_s",
               "sat_m", "sat_v", "sigma_min_J", "E_channel")

# run_loop's status: done; a logged signal left the plausible range (its column, or -1: theta_hat);
# the state after integration did; f_op* was needed off its table's grid (the caller runs the period)
STATUS_DONE, STATUS_ROW, STATUS_STATE, STATUS_OFF_GRID = 0, 1, 2, 3


@jit
def damped_inverse_kernel(J, damping, sigma_warn):
    """(J^-1 or its damped least-squares stand-in J^T (J J^T + d^2 I)^-1, sigma_min(J)).

    The exact inverse while sigma_min(J) >= sigma_warn; below it the damped one (bounded joint rates at
    the cost of a tracking error ~ d^2 / sigma^2; ours: the paper assumes J_s invertible, eq. 3)."""
    smin = smallest_singular_value(J)
    if smin >= sigma_warn:
        return inverse(J), smin
    n = J.shape[0]
    A = np.empty((n, n))      # J J^T + d^2 I
    for i in range(n):
        for j in range(n):
            s = damping * damping if i == j else 0.0
            for k in range(n):
                s += J[i, k] * J[j, k]
            A[i, j] = s
    B = inverse(A)
    out = np.empty((n, n))    # J^T B
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += J[k, i] * B[k, j]
            out[i, j] = s
    return out, smin


@jit
def asmc_references(x, J, Jd, v, x_d, xd_d, xdd_d, f_s, k):
    """Eq. (16) and the reference joint motion of eq. (3), Pi = J^-1 (joint part):

        e = x - x_d,  phi = e_dot + Lambda e,  x_dot_r = xd_d - Lambda e,  x_ddot_r = xdd_d - Lambda e_dot
        q_dot_r = J^-1 x_dot_r,  q_ddot_r = J^-1 (x_ddot_r - Jdot q_dot_r),  s = J^-1 phi

    ``k``: the ASMC's scalars (:data:`KA_NAMES`).

    Returns (e, phi, xd, xdd_r, qd_r, qdd_r, s, gate, sigma_min): gate 1.0 while the tool feels a force
    above F_GATE (the environment's columns are on)."""
    lam = k[KA_LAMBDA]
    Jinv, smin = damped_inverse_kernel(J, k[KA_DAMPING], k[KA_SIGMA_WARN])
    xd = mv(J, v)
    e = x - x_d
    e_dot = xd - xd_d
    phi = e_dot + lam * e                                  # eq. (16)
    xd_r = xd_d - lam * e                                  # eq. (16)
    xdd_r = xdd_d - lam * e_dot
    qd_r = mv(Jinv, xd_r)                                  # Pi x_dot_r, eq. (3)
    qdd_r = mv(Jinv, xdd_r - mv(Jd, qd_r))                 # d/dt (Pi x_dot_r)
    s = mv(Jinv, phi)                                      # Pi phi (joint part)
    gate = 1.0 if f_s @ f_s > k[KA_F_GATE] * k[KA_F_GATE] else 0.0
    return e, phi, xd, xdd_r, qd_r, qdd_r, s, gate, smin


@jit
def limit_rates(phi, xd, xdd_r, qd_r, qdd_r, s, v_max):
    """The reference-rate governor (ours, MODEL.md "Limits a real arm enforces"): the reference joint
    rates of eq. (3) scaled by kappa = ``blocks.slave.rate_scale`` (qd_r, v_max) <= 1, so that
    |qd_r,i| <= v_max,i (the joints' URDF velocity limits) with the direction kept, in place:

        qd_r <- kappa qd_r,  qdd_r <- kappa qdd_r,  xdd_r <- kappa xdd_r
        phi <- xd - kappa x_dot_r = kappa phi + (1 - kappa) xd,  s <- s + (1 - kappa) qd_r

    (x_dot_r = xd - phi; ``xd`` the task velocity in phi's coordinates; s = J^-1 phi keeps its
    relation to phi).  The sliding variable then measures the departure from a motion the arm can
    make: the ASMC drives the tool toward the command at the joints' rated speeds instead of winding
    up against them.  kappa's own rate is left out of qdd_r (the regressor's reference acceleration),
    so while the governor binds the caller holds the adaptation (as for an effort limit).  Returns
    True where it binds; where it does not, nothing is touched (bit for bit)."""
    kappa = rate_scale(qd_r, v_max)
    if kappa == 1.0:
        return False
    c = 1.0 - kappa
    for i in range(s.shape[0]):
        s[i] += c * qd_r[i]
        qd_r[i] *= kappa
        qdd_r[i] *= kappa
    for r in range(phi.shape[0]):
        phi[r] = kappa * phi[r] + c * xd[r]
        xdd_r[r] *= kappa
    return True


@jit
def composite_input(v, v_prev, J_prev, jdv_prev, k):
    """What W of eq. (24) filters at this sample: the regressor of the actual motion of the *previous*
    sample, Y(q_k-1, v_k-1, v_k-1, a), with a = c (v_k - v_k-1) / T, c = lambda_f T / (1 - af).

    This is the 1-DOF slave's discretisation (``blocks.slave.slave_control``: W = [lambda_f (v - v_f),
    v_f, x_f], its filters read before their update): lambda_f (1 - L(z)) v = L(z) [c (v_k+1 - v_k) / T]
    for L(z) = (1 - af) z^-1 / (1 - af z^-1), so a one-joint prismatic arm reproduces the 1-DOF run
    (tests/test_cross_1dof_ndof.py; MODEL.md "How uwteleop implements it (n-DOF)").  Returns (a, the
    task velocity J v and acceleration J a + Jdot v of that sample)."""
    acc = k[KA_C_ACC] * (v - v_prev) / k[KA_T]
    return acc, mv(J_prev, v_prev), mv(J_prev, acc) + jdv_prev


@jit
def remember(q, v, x, J, jdv, gate, q_prev, v_prev, x_prev, J_prev, jdv_prev, gate_prev):
    """Keep this sample's motion for the next sample's :func:`composite_input` (in place)."""
    q_prev[:] = q
    v_prev[:] = v
    x_prev[:] = x
    J_prev[:] = J
    jdv_prev[:] = jdv
    gate_prev[0] = gate


@jit
def environment_columns(Y, J, normal, x, xd, xdd, x_s0, e0, gate):
    """The environment's columns of Y (eq. 3 folded into eq. 17): J^T n [n . xdd, n . xd, n . (x - x_s0),
    -1] while in contact (gate 1.0; theta: m_e, b_e, k_e, k_e * distance, the normal n known), else 0."""
    n = Y.shape[0]
    if gate == 0.0:
        for i in range(n):
            for c in range(4):
                Y[i, e0 + c] = 0.0
        return
    jn = mtv(J, normal)
    a0 = normal @ xdd
    a1 = normal @ xd
    a2 = normal @ (x - x_s0)
    for i in range(n):
        Y[i, e0] = jn[i] * a0
        Y[i, e0 + 1] = jn[i] * a1
        Y[i, e0 + 2] = jn[i] * a2
        Y[i, e0 + 3] = -jn[i]


@jit
def pseudo_inertia(pi, out):
    """The 4x4 pseudo-inertia of one body's dynamic parameters pi = [m, h_x, h_y, h_z, I_xx, I_xy, I_yy,
    I_xz, I_yz, I_zz] (h = m c, I about the body frame's origin; Pinocchio's order) into ``out``:

        J = [[Sigma, h], [h^T, m]],   Sigma = tr(I)/2 * 1 - I  (the second moments of the mass)

    A mass distribution exists with these parameters iff J is positive definite (Wensing, Kim,
    Slotine, "Linear matrix inequalities for physically consistent inertial parameter identification",
    IEEE RA-L 3(1), 2018, Thm. 1)."""
    m, hx, hy, hz = pi[0], pi[1], pi[2], pi[3]
    ixx, ixy, iyy, ixz, iyz, izz = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    half = 0.5 * (ixx + iyy + izz)
    out[0, 0], out[1, 1], out[2, 2] = half - ixx, half - iyy, half - izz
    out[0, 1] = out[1, 0] = -ixy
    out[0, 2] = out[2, 0] = -ixz
    out[1, 2] = out[2, 1] = -iyz
    out[0, 3] = out[3, 0] = hx
    out[1, 3] = out[3, 1] = hy
    out[2, 3] = out[3, 2] = hz
    out[3, 3] = m


@jit
def _at_least(J, eps):
    """J - eps I positive semi-definite?  (Cholesky of the small symmetric J - eps I.)"""
    n = J.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = J[j, j] - eps
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if s < 0.0:
            return False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = J[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j] if L[j, j] > 0.0 else 0.0
    return True


@jit
def project_pseudo_inertia(theta, pi_eps):
    """Each body's 10 rigid-body estimates (the first 10 nb entries of theta) onto the set where its
    pseudo-inertia J >= pi_eps I: if it is not, J <- V max(Lambda, pi_eps) V^T (the nearest such matrix
    in the Frobenius norm of J), mapped back (m = J_33, h = J_{0:3,3}, I = tr(Sigma) 1 - Sigma).
    Returns the number of bodies projected.  A projection in the pseudo-inertia's metric, not in
    Gamma's: ours, MODEL.md "How uwteleop implements it"."""
    J = np.empty((4, 4))
    count = 0
    for b in range(pi_eps.shape[0]):
        pi = theta[10 * b : 10 * b + 10]
        pseudo_inertia(pi, J)
        # in the set up to rounding (a projected J has eps as its smallest eigenvalue, to rounding)
        if _at_least(J, pi_eps[b] * (1.0 - 1e-9) - 1e-15 * (J[0, 0] + J[1, 1] + J[2, 2] + J[3, 3])):
            continue
        lam, V = symmetric_eigen(J)
        for i in range(4):
            if lam[i] < pi_eps[b]:
                lam[i] = pi_eps[b]
        Jp = np.empty((4, 4))     # V diag(lam) V^T
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += V[i, k] * lam[k] * V[j, k]
                Jp[i, j] = s
        tr = Jp[0, 0] + Jp[1, 1] + Jp[2, 2]
        pi[0] = Jp[3, 3]
        pi[1], pi[2], pi[3] = Jp[0, 3], Jp[1, 3], Jp[2, 3]
        pi[4], pi[6], pi[9] = tr - Jp[0, 0], tr - Jp[1, 1], tr - Jp[2, 2]
        pi[5], pi[7], pi[8] = -Jp[0, 1], -Jp[0, 2], -Jp[1, 2]
        count += 1
    return count


@jit
def limit_asmc(tau_s, tau_max, theta, theta0, eta, eta0, tau_f, tau_f0, af):
    """tau_s clipped per joint to [-tau_max, tau_max] [N m], right after :func:`asmc_law`, given the
    estimates and tau_f from before it (anti-windup, the 1-DOF ``blocks.slave.limit_slave`` per joint):
    on a sample with a clipped joint no adaptation (theta, eta back to their values before eqs. 20-23)
    and tau_f of eq. (25) filters the applied torque.  Returns (tau, saturated)."""
    n = tau_s.shape[0]
    tau = np.empty(n)
    sat = False
    for i in range(n):
        tau[i] = min(max(tau_s[i], -tau_max[i]), tau_max[i])
        if tau[i] != tau_s[i]:
            sat = True
    if sat:
        theta[:] = theta0
        eta[:] = eta0
        for i in range(n):
            tau_f[i] = af * tau_f0[i] + (1.0 - af) * tau[i]
    return tau, sat


@jit
def asmc_law(Y, Ya, J, phi, s, q, v, theta, eta, W, tau_f, ka, adapt=True):
    """The ASMC's control and adaptation at one sample (eqs. 18-25, signs as MODEL.md corrects them),
    given the regressors Y = Y(q, v, q_dot_r, q_ddot_r) and Ya, the actual motion's (eq. 17,
    :func:`composite_input`); updates theta, eta, W, tau_f in place and returns tau_s [N m] (n,).
    ``adapt`` False: theta_hat and eta_hat are held at this sample (the reference-rate governor binds,
    :func:`limit_rates`); W and tau_f filter as always.

        tau_s = Y theta_hat - J^T (K_d phi + tau_d),  tau_d = eta sat(phi / eps)       (18), (19)
        theta_hat <- theta_hat - T Gamma (Y^T s + W^T E_w), projected                     (20)
        eta_hat_i <- eta_hat_i + T Omega_i r_i |phi| outside the boundary layer           (21)-(23)
        W = lambda_f / (s + lambda_f) [Ya],  E_w = W theta_hat - tau_f                    (24), (25)

    The laws are the 1-DOF slave's (:mod:`uwteleop.blocks.slave`), in their array forms.

    Robust modifications of eq. (20) against parameter drift under measurement noise (``asmc.robust``;
    ours to add, the remedies are the classical ones; off, ``DEAD_ZONE = SIGMA = 0``, the update is the
    paper's, bit for bit):

    - *dead zone* on the sliding variable (``k[KA_DEAD_ZONE]`` = d [m/s]): while |phi| < d, theta_hat
      is not updated at all (nor projected: it is where the last update left it); W and tau_f still
      filter.  Noise that keeps |phi| small cannot integrate into the estimates (Slotine & Li, Applied
      Nonlinear Control, 1991, Sec. 8.7, robustness of adaptive control: the dead zone; Ioannou & Sun,
      Robust Adaptive Control, 1996, Ch. 8, the dead-zone modification).
    - *sigma-modification* (fixed leakage; ``k[KA_SIGMA]`` = sigma [1/s]) toward the nominal estimate
      theta_0 (``ka.theta0``) on the columns with ``ka.leak = 1``:
      theta_hat_dot = -Gamma (Y^T s + W^T E_w) - sigma Gamma (theta_hat - theta_0), sampled as
      theta_hat <- theta_hat - T Gamma (Y^T s + W^T E_w + sigma (theta_hat - theta_0)).  Without
      excitation the estimates return to theta_0 as (1 - T sigma Gamma_i)^k; the price is a bias of
      order sigma |theta - theta_0| / (excitation) (Ioannou & Kokotovic, Adaptive Systems with Reduced
      Models, Springer LNCIS 47, 1983; Ioannou & Sun 1996, Ch. 8, leakage).  The e-modification
      (Narendra & Annaswamy, IEEE TAC 32(2), 1987), sigma scaled by |phi|, is not implemented."""
    k = ka.k
    T, eps, af = k[KA_T], k[KA_EPS], k[KA_AF]
    qn = np.sqrt(q @ q)
    vn2 = v @ v
    eta_s = switching_gain(eta[0], eta[1], eta[2], qn, vn2)            # eq. (19)
    nphi = np.sqrt(phi @ phi)
    tau_d = eta_s * switching_direction(phi, nphi, eps)               # eq. (19), boundary layer
    tau_s = mv(Y, theta) - mtv(J, k[KA_K_D] * phi + tau_d)             # eq. (18), -K_d: MODEL.md
    grad = mtv(Y, s)
    if k[KA_COMPOSITE] != 0.0:
        low_pass_array(W, Ya, af)                                      # eq. (24)
        e_w = mv(W, theta) - tau_f                                     # eq. (25), joint space
        grad = grad + mtv(W, e_w)
    if adapt and not nphi < k[KA_DEAD_ZONE]:                           # dead zone on |phi| (robust, ours)
        sigma = k[KA_SIGMA]
        for i in range(theta.shape[0]):                                # eq. (20) + sigma-modification
            grad[i] = leak(grad[i], sigma * ka.leak[i], theta[i], ka.theta0[i])
        adapt_estimates(theta, ka.Gamma, grad, T, ka.lower, ka.upper)  # eq. (20), projected onto the box
        if k[KA_PHYSICAL] != 0.0:
            project_pseudo_inertia(theta, ka.pi_eps)                   # ours, MODEL.md
    if adapt:
        adapt_switching_gains(eta, ka.Omega, qn, vn2, nphi, eps, T,    # eqs. (21)-(23), bounded, leaking
                              k[KA_SIGMA_ETA], ka.eta0, ka.eta_max)
    low_pass_array(tau_f, tau_s, af)                                   # tau_f of eq. (25)
    return tau_s


@jit
def shape_axes(x_d, xd_d, xdd_d, ref, k):
    """The commanded task motion after the reference filter (``blocks.slave.shape_at`` per axis, its
    state ``ref`` (3 n,) [x_r, v_r, locked] per axis, in place; ours, MODEL.md "Start and reset"): a jump
    of the command (a reset, a lost-packet gap, an acoustic update) reaches eq. (16) along a critically
    damped path; between jumps the command passes unchanged.  ``k``: the ASMC's scalars.  Returns
    (x, xd, xdd) (new arrays)."""
    n = x_d.shape[0]
    x, xd, xdd = x_d.copy(), xd_d.copy(), xdd_d.copy()
    if k[KA_REF_ON] != 0.0:
        for i in range(n):
            x[i], xd[i], xdd[i] = shape_at(x_d[i], xd_d[i], xdd_d[i], ref, 3 * i, k[KA_T], k[KA_REF_JUMP],
                                           k[KA_REF_OMEGA], k[KA_REF_A_MAX])
    return x, xd, xdd


@jit
def restart_axes(ref, x, xd, x_d, xd_d, k):
    """The reference filter's state at a (re)start with the tool at (x, xd) and the command at (x_d, xd_d)
    (``blocks.slave.restart_reference`` per axis)."""
    for i in range(x.shape[0]):
        restart_reference(ref, 3 * i, x[i], xd[i], x_d[i], xd_d[i], k[KA_REF_JUMP], k[KA_REF_ON] != 0.0)


@jit
def _asmc_step(m, ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev, v_prev, x_prev, J_prev,
               jdv_prev, gate_prev, ref, Y, Ya):
    """:func:`asmc_step` on the nominal chain's fields ``m``."""
    k = ka.k
    x, J, jdv, Jd = _task_motion(m, q, v)          # the tool's kinematics, one pass
    xs_d, xds_d, xdds_d = shape_axes(x_d, xd_d, xdd_d, ref, k)         # jumps shaped (ours)
    e, phi, xd, xdd_r, qd_r, qdd_r, s, gate, smin = asmc_references(x, J, Jd, v, xs_d, xds_d, xdds_d, f_s, k)
    governed = limit_rates(phi, xd, xdd_r, qd_r, qdd_r, s, ka.v_max)   # the joints' rated speeds (ours)
    e0 = int(k[KA_E0])
    Y[:] = 0.0
    _regressor_columns(m, q, v, qd_r, qdd_r, Y)                        # eq. (17)
    environment_columns(Y, J, ka.normal, x, xd, xdd_r, ka.x_s0, e0, gate)
    if k[KA_COMPOSITE] != 0.0:
        acc, xd_p, xdd_p = composite_input(v, v_prev, J_prev, jdv_prev, k)
        Ya[:] = 0.0
        _actual_regressor_columns(m, q_prev, v_prev, acc, Ya)
        environment_columns(Ya, J_prev, ka.normal, x_prev, xd_p, xdd_p, ka.x_s0, e0, gate_prev[0])
    tau_s = asmc_law(Y, Ya, J, phi, s, q, v, theta, eta, W, tau_f, ka, not governed)
    remember(q, v, x, J, jdv, gate, q_prev, v_prev, x_prev, J_prev, jdv_prev, gate_prev)
    return tau_s, phi, e + (xs_d - x_d), smin, governed   # e against the command x_d, as logged


@jit
def asmc_step(c, ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev, v_prev, x_prev, J_prev,
              jdv_prev, gate_prev, ref, Y, Ya):
    """The task-space ASMC at one sample on the nominal model's packed chain ``c`` (``rbd.pack_chain``):
    kinematics and regressor compiled, then :func:`asmc_references`, :func:`composite_input` and
    :func:`asmc_law`, the command first through :func:`shape_axes` (state ``ref``), the reference rates
    through :func:`limit_rates`.  ``Y``, ``Ya`` (n, p): work arrays.  Updates the state in place; returns
    (tau_s, phi, e = x - x_d, sigma_min(J), rate-limited)."""
    return _asmc_step(chain_fields(c), ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev, v_prev,
                      x_prev, J_prev, jdv_prev, gate_prev, ref, Y, Ya)


@jit
def _asmc_step_limited(m, ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev, v_prev, x_prev,
                       J_prev, jdv_prev, gate_prev, ref, Y, Ya, tau_lim):
    """:func:`_asmc_step` then the actuator limits with anti-windup (:func:`limit_asmc`): the slave's
    control sample as the simulator and the slave site run it.  Returns (tau_s applied, phi, e,
    sigma_min, saturated, rate-limited)."""
    theta0, eta0, tau_f0 = theta.copy(), eta.copy(), tau_f.copy()
    tau_c, phi, e, smin, gov = _asmc_step(m, ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev,
                                          v_prev, x_prev, J_prev, jdv_prev, gate_prev, ref, Y, Ya)
    tau, sat = limit_asmc(tau_c, tau_lim, theta, theta0, eta, eta0, tau_f, tau_f0, ka.k[KA_AF])
    return tau, phi, e, smin, sat, gov


@jit
def asmc_step_limited(c, ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev, v_prev, x_prev,
                      J_prev, jdv_prev, gate_prev, ref, Y, Ya, tau_lim):
    """:func:`asmc_step` with the actuator limits tau_lim (n,) [N m] and anti-windup, in one call (the
    slave site's).  Returns (tau_s applied, phi, e, sigma_min, saturated, rate-limited)."""
    return _asmc_step_limited(chain_fields(c), ka, q, v, x_d, xd_d, xdd_d, f_s, theta, eta, W, tau_f, q_prev,
                              v_prev, x_prev, J_prev, jdv_prev, gate_prev, ref, Y, Ya, tau_lim)


@jit
def dob_step(q, v, tau_h, tau_r, z, p):
    """Per-joint DOB + force reflection (eqs. 28-34), each joint the 1-DOF
    :func:`~uwteleop.blocks.master.master_control` on its rows of ``p`` (n, N_KM) and ``z`` (n, N_ZM,
    updated in place).  Returns (tau_m, u_m, d_hat), each (n,)."""
    n = q.shape[0]
    tau_m = np.empty(n)
    u_m = np.empty(n)
    d_hat = np.empty(n)
    for i in range(n):
        tau_m[i], u_m[i], d_hat[i] = master_control(q[i], v[i], tau_h[i], tau_r[i], z[i], p[i])
    return tau_m, u_m, d_hat


@jit
def channel_axes(k, j_f, j_b, x_m, xd_m, xdd_m, f_s, k_pos, zc, kc, ring_f, ring_b, x_rx, v_rx, a_rx, f_rx):
    """The channel at sample k, one per task axis (one packet carries every axis, so one schedule: the
    packets received are j_f forward, j_b backward): forward the master's task motion, backward
    k_pos f_s (power-conjugate to the master's velocity, since the slave moves k_pos times the master).
    Writes what each side receives into x_rx, v_rx, a_rx (slave) and f_rx (master)."""
    for i in range(x_m.shape[0]):
        f_c = k_pos * f_s[i]
        slave_send(k, f_c, zc[i], ring_b[i])
        f_rx[i] = master_pc(xd_m[i], master_port(k, j_b, x_m[i], xd_m[i], xdd_m[i], zc[i], kc, ring_f[i],
                                                 ring_b[i]), zc[i], kc)
        master_send(k, zc[i], ring_f[i])
        x_rx[i], v_rx[i], a_rx[i] = slave_port(k, j_f, f_c, zc[i], kc, ring_f[i], ring_b[i])
        account(f_rx[i], xd_m[i], f_c, v_rx[i], zc[i], kc)


@jit
def _put(row, j, a):
    for i in range(a.shape[0]):
        row[j + i] = a[i]
    return j + a.shape[0]


@jit
def run_loop(mc, sc, pp, cn, ka, kd, z_dob, kc, sched, nf, nb, ring_f, ring_b, zc, y, u_m, tau_s, theta,
             eta, W, tau_f, q_prev, v_prev, x_prev, J_prev, jdv_prev, gate_prev, ref, x_s0, x_m0, k_pos, k_f,
             wire, exact, lambda_a, aa, h, sub, N, limit,
             f_lim, tau_lim, sensors_on, seed, ks_m, ks_s, zs_m, zs_s, log):
    """The closed loop, samples 0..N (module docstring), logging each into ``log`` (N + 1, columns of
    :data:`LOG_PREFIXES` x n then :data:`LOG_SCALARS`).  mc, sc: the truth plants' packed chains, pp
    their parameters (plant.py), cn and ka the ASMC's nominal chain and parameters, kd (n, N_KM) and
    z_dob the DOB's, kc, sched, nf, nb, the rings and zc the channel's (blocks.channel; zc initialised
    at the master's start); f_lim, tau_lim (n,) the actuators' limits per joint [N m] (with anti-windup:
    ``blocks.master.limit_master`` per joint, :func:`limit_asmc`); sensors_on: the controllers read
    the sensors of ``ndof/sensors.py`` (ks_m, ks_s their parameters, zs_m, zs_s their states, seed
    their noise's), else the exact states.  The states (y, u_m, tau_s, the ASMC's, z_dob, zc, the
    rings, the sensors') are updated in place.  The log holds the plants' true signals (x_m, x_s, f_h,
    f_s, q, v) beside the controllers' (x_d, e, phi, the commands).

    Returns (status, k, column, value, sigma_min, k_singular): status :data:`STATUS_DONE` (k = N), or
    where it stopped (the row k not logged for STATUS_OFF_GRID; logged for STATUS_ROW; for STATUS_STATE
    the state after integrating from sample k - 1 left the range); sigma_min the smallest singular value
    of the slave's J seen; k_singular the first sample it was below asmc.sigma_warn (-1: never)."""
    n = u_m.shape[0]
    m_m, m_s, p, m_n = chain_fields(mc), chain_fields(sc), plant_fields(pp), chain_fields(cn)
    T = ka.k[KA_T]
    sigma_warn = ka.k[KA_SIGMA_WARN]
    p_cols = theta.shape[0]
    e0 = int(ka.k[KA_E0])
    Y = np.zeros((n, p_cols))
    Ya = np.zeros((n, p_cols))
    x_rx, v_rx, a_rx, f_rx = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    v_mf = np.zeros(n)
    n_cols = log.shape[1]
    sigma_min = np.inf
    k_sing = -1
    mt, st = _plant_terms(m_m, m_s, p, 0.0, y, n)     # the plants' terms at (t, y): reused by the RK4
    ok, a_m, f_h, x_m, xd_m, xdd_m, J_m, f_s = _outputs_from(mt, st, p, y, u_m, tau_s)
    if not ok:
        return STATUS_OFF_GRID, 0, -1, 0.0, sigma_min, k_sing
    if sensors_on:
        seed_sensors(seed)
    for k in range(N + 1):
        t = k * T
        q_m, v_m, q_s, v_s = y[:n], y[n : 2 * n], y[2 * n : 3 * n], y[3 * n : 4 * n]
        # -- sense: what the controllers read -----------------------------------------------------------
        if sensors_on:
            q_mr, v_mr, f_hr = read_sensors(q_m, v_m, f_h, zs_m, ks_m)
            q_sr, v_sr, f_sr = read_sensors(q_s, v_s, f_s, zs_s, ks_s)
            x_mr, J_mr, jdv_mr = _tool_kinematics(m_m, q_mr, v_mr)      # the master's task, as read
            xd_mr = mv(J_mr, v_mr)
            xdd_mr_ = mv(J_mr, a_m) + jdv_mr
            x_s_true = st[0]                                           # the slave's tool, true
        else:
            q_mr, v_mr, f_hr, q_sr, v_sr, f_sr = q_m, v_m, f_h, q_s, v_s, f_s
            x_mr, J_mr, xd_mr, xdd_mr_ = x_m, J_m, xd_m, xdd_m
            x_s_true = x_m      # (unused: x_s = x_d + e then)
        # -- the channel, per task axis ------------------------------------------------------------
        j_f, j_b = rx_index(k, sched, 0, nf), rx_index(k, sched, 1, nb)
        channel_axes(k, j_f, j_b, x_mr, xd_mr, xdd_mr_, f_sr, k_pos, zc, kc, ring_f, ring_b, x_rx, v_rx,
                     a_rx, f_rx)
        # -- master: per-joint DOB + force reflection (34) ------------------------------------------
        # (the perfect wire reflects k_f f_s itself: the same numbers as before the channel)
        if wire:
            f_r = k_f * f_sr
        else:
            f_r = (k_f / k_pos) * f_rx
        tau_m, u_new, d_hat = dob_step(q_mr, v_mr, mtv(J_mr, f_hr), mtv(J_mr, f_r), z_dob, kd)
        sat_m = 0.0
        for i in range(n):
            u_i = limit_master(u_new[i], f_lim[i], z_dob[i], kd[i])        # anti-windup of the DOB
            if u_i != u_new[i]:
                sat_m = 1.0
                u_new[i] = u_i
        # -- slave: ASMC on the command x_d = x_s0 + k_pos (x_m - x_m0) -----------------------------
        xdd_mr = a_rx.copy()                     # the master motion as received
        if not exact:
            xdd_mr = lambda_a * (v_rx - v_mf)
            v_mf = aa * v_mf + (1.0 - aa) * v_rx
        x_d = x_s0 + k_pos * (x_rx - x_m0)
        tau_new, phi, e, smin, sat, gov = _asmc_step_limited(
            m_n, ka, q_sr, v_sr, x_d, k_pos * v_rx, k_pos * xdd_mr, f_sr, theta, eta, W, tau_f, q_prev,
            v_prev, x_prev, J_prev, jdv_prev, gate_prev, ref, Y, Ya, tau_lim)
        if smin < sigma_min:
            sigma_min = smin
        if smin < sigma_warn and k_sing < 0:
            k_sing = k
        # -- log and check ---------------------------------------------------------------------------
        f_op, _ = op_force(p, t)
        s_A, _ = fluid_at(p, t)
        row = log[k]
        j = 0
        j = _put(row, j, x_m)                    # the order of LOG_PREFIXES
        j = _put(row, j, x_d)
        j = _put(row, j, x_s_true if sensors_on else x_d + e)
        j = _put(row, j, f_op)
        j = _put(row, j, f_h)
        j = _put(row, j, f_s)
        j = _put(row, j, f_r)
        j = _put(row, j, tau_m)
        j = _put(row, j, u_new)
        j = _put(row, j, d_hat)
        j = _put(row, j, tau_new)
        j = _put(row, j, q_m)
        j = _put(row, j, q_s)
        j = _put(row, j, v_m)
        j = _put(row, j, v_s)
        j = _put(row, j, e)
        j = _put(row, j, phi)
        if p.act_on != 0.0:                      # tau_a: the actuators' state, the last n entries of y
            j = _put(row, j, y[y.shape[0] - n :])
        else:
            j = _put(row, j, tau_new)
        j = _put(row, j, eta)
        row[j], row[j + 1], row[j + 2] = theta[e0], theta[e0 + 1], theta[e0 + 2]
        e_ch = 0.0
        for i in range(n):
            e_ch += zc[i, ZC_E_CHANNEL]
        row[j + 3], row[j + 4], row[j + 5], row[j + 6] = s_A, 1.0 if sat else 0.0, sat_m, 1.0 if gov else 0.0
        row[j + 7], row[j + 8] = sigma_min, e_ch
        for c in range(n_cols - 2):
            if not np.isfinite(row[c]) or abs(row[c]) > limit:
                return STATUS_ROW, k, c, row[c], sigma_min, k_sing
        for i in range(p_cols):
            if not np.isfinite(theta[i]):
                return STATUS_ROW, k, -1, theta[i], sigma_min, k_sing
        if k == N:
            break
        # -- hold and integrate ----------------------------------------------------------------------
        u_m[:] = u_new
        tau_s[:] = tau_new
        y_new, ok, a_m, f_h, x_m, xd_m, xdd_m, J_m, f_s, mt, st = _rk4_period_from(
            m_m, m_s, p, y, t, h, sub, u_m, tau_s, (k + 1) * T, mt, st)
        if not ok:
            return STATUS_OFF_GRID, k + 1, -1, 0.0, sigma_min, k_sing
        y[:] = y_new
        big = 0.0
        for i in range(y.shape[0]):
            if not np.isfinite(y[i]):
                return STATUS_STATE, k + 1, -1, np.inf, sigma_min, k_sing
            big = max(big, abs(y[i]))
        if big > limit:
            return STATUS_STATE, k + 1, -1, big, sigma_min, k_sing
    return STATUS_DONE, N, -1, 0.0, sigma_min, k_sing

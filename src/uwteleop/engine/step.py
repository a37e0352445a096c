"""One control period of the 1-DOF teleoperator: the one step every loop runs.

Per control period k, in the order of the block diagram (DESIGN.md):

    sense (x_m, v_m, a_m, f_h, x_s, v_s, f_s at t_k, the inputs of the last period still held)
      -> channel (both sites send; each takes the other's newest packet; passivity layer)
      -> master controller (DOB + force reflection)  -> slave controller (ASMC)
      -> hold u_m, tau_s -> integrate the plant over [t_k, t_k + T] by RK4 substeps -> log

The single run (:mod:`.single`) and the batch (:mod:`.batch`) call these functions, the deployed sites
(:mod:`uwteleop.deploy.site`) the same blocks; tests prove them equal bit for bit.

Arguments, everywhere the same: ``x`` (4,) plant state [x_m, v_m, x_s, v_s]; ``zm``, ``zs``, ``zc``
the controllers' and the channel's states; ``held`` (2,) [u_m, tau_s] of the last period; the blocks'
parameter vectors ``po, pm, ps, pe, km, ks, kc`` (:class:`uwteleop.system.Packed`); the channel's send
histories ``ring_f``, ``ring_b`` and schedule ``sched`` (:func:`uwteleop.system.link`); ``grid``
[T, h, state_limit]; ``sig`` the
time-only signal table (:func:`uwteleop.engine.signals.signal_table`); ``noise`` (n + 1, 6) scaled
measurement noise on [x_m, v_m, f_h, x_s, v_s, f_s], or (0, 6) for none; ``row`` (N_LOG,) the log row.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit_inline, jit_loop
from ..blocks import channel as C
from ..blocks.master import KM_F_MAX, PM_DIST_AMP, limit_master, master_body, master_control
from ..blocks.operator import f_op_at
from ..blocks.slave import (KS_TAU_MAX, PS_D_AMP, PS_M_AD_AMP, PS_M_AD_DOT_GAIN, ZS_ALPHA0, ZS_ALPHA1,
                            ZS_ALPHA2, ZS_ETA0, ZS_ETA1, ZS_ETA2, ZS_TAUF, limit_slave, scaled, slave_body,
                            slave_control)
from . import log as L
from . import signals as S
from ._grid import G_H, G_STATE_LIMIT, G_T, pack_grid

__all__ = ["pack_grid", "plant_derivative", "rk4_period", "control_sample", "sense_and_control",
           "step_period", "run_kernel", "G_T", "G_H", "G_STATE_LIMIT"]


# --------------------------------------------------------------------------------------------------
# The plant: operator + master (one body) and slave + environment, integrated over one period
# --------------------------------------------------------------------------------------------------
@jit_inline
def plant_derivative(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j, po, pm, ps, pe):
    """d/dt of the plant state (x_m, v_m, x_s, v_s) with held inputs u_m, tau_s at signal row j."""
    f_op, m_ad, m_ad_dot, d, tau_dist, wall = signals_at(sig, j, po, pm, ps)
    a_m, _ = master_body(x_m, v_m, u_m, f_op, tau_dist, po, pm)
    a_s, _ = slave_body(x_s, v_s, tau_s, m_ad, m_ad_dot, d, ps, pe, wall)
    return v_m, a_m, v_s, a_s


@jit_inline
def signals_at(sig, j, po, pm, ps):
    """The time-only signals at row j of the table: (f_op*, m_ad, m_ad_dot, d, tau_dist), each its
    block's amplitude times its tabulated shape, and the object's surface motion s(t) (its amplitude
    is the environment's, applied in blocks.environment.contact)."""
    return (f_op_at(sig[j, S.SIG_U1], sig[j, S.SIG_U2], po),
            scaled(ps[PS_M_AD_AMP], sig[j, S.SIG_M_AD]),
            scaled(ps[PS_M_AD_DOT_GAIN], sig[j, S.SIG_M_AD_DOT]),
            scaled(ps[PS_D_AMP], sig[j, S.SIG_D]),
            scaled(pm[PM_DIST_AMP], sig[j, S.SIG_TAU_DIST]), sig[j, S.SIG_WALL])


@jit_inline
def rk4_period(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j0, substeps, h, po, pm, ps, pe):
    """Integrate the plant over one control period with classical RK4 in ``substeps`` steps of h.

    Signal rows: step i starts at row j0 + 2 i (t), its midpoint is row j0 + 2 i + 1 (t + h/2).
    """
    for i in range(substeps):
        j = j0 + 2 * i
        k1 = plant_derivative(x_m, v_m, x_s, v_s, u_m, tau_s, sig, j, po, pm, ps, pe)
        k2 = plant_derivative(x_m + 0.5 * h * k1[0], v_m + 0.5 * h * k1[1],
                              x_s + 0.5 * h * k1[2], v_s + 0.5 * h * k1[3], u_m, tau_s, sig, j + 1,
                              po, pm, ps, pe)
        k3 = plant_derivative(x_m + 0.5 * h * k2[0], v_m + 0.5 * h * k2[1],
                              x_s + 0.5 * h * k2[2], v_s + 0.5 * h * k2[3], u_m, tau_s, sig, j + 1,
                              po, pm, ps, pe)
        k4 = plant_derivative(x_m + h * k3[0], v_m + h * k3[1],
                              x_s + h * k3[2], v_s + h * k3[3], u_m, tau_s, sig, j + 2, po, pm, ps, pe)
        x_m += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v_m += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        x_s += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        v_s += h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    return x_m, v_m, x_s, v_s


# --------------------------------------------------------------------------------------------------
# The controllers of one sample
# --------------------------------------------------------------------------------------------------
@jit_inline
def control_sample(k, j_f, j_b, x_m, v_m, a_m, f_h, x_s, v_s, f_s, zm, zs, zc, km, ks, kc, ring_f, ring_b):
    """The controllers and the channel at sample k, in the order of the block diagram:

        both sites send (slave: f_s; master: x_m, v_m, a_m) -> the master takes the slave's packet j_b,
        its passivity controller, its controller (DOB + force reflection) -> the slave takes the
        master's packet j_f, its passivity controller, its controller (ASMC)

    Inputs are the measurements at t_k; ``zm``, ``zs``, ``zc`` and the rings are updated.  With the
    ideal channel (j_f = j_b = k) the master reflects f_s[k] and the slave tracks x_m[k]: the paper's
    perfect wire.  Returns (tau_m, u_m, d_hat, tau_s, e, phi, f_s_rx, x_m_rx, v_m_rx, a_m_rx).

    The simulator calls this; the deployed sites (:mod:`uwteleop.deploy.site`) call the same blocks,
    so a controller in a user's own loop is the one that was simulated.
    """
    if kc[C.KC_WIRE] != 0.0:
        # the perfect wire: each site gets the other's sample as it is (the ports would copy it through
        # their rings; E_channel = T (f_s v_m - f_s v_m) = 0), so they are skipped
        f_s_rx, x_m_rx, v_m_rx, a_m_rx = f_s, x_m, v_m, a_m
    else:
        C.slave_send(k, f_s, zc, ring_b)
        if kc[C.KC_MODE] == 3.0:                                  # mmt: the estimate goes out instead
            C.mmt_estimate(k, x_s, v_s, f_s, zc, kc, ring_b)
        f_rx = C.master_port(k, j_b, x_m, v_m, a_m, zc, kc, ring_f, ring_b)
        f_s_rx = C.master_pc(v_m, f_rx, zc, kc)
        C.master_send(k, zc, ring_f)
        x_m_rx, v_m_rx, a_m_rx = C.slave_port(k, j_f, f_s, zc, kc, ring_f, ring_b)
        C.account(f_s_rx, v_m, f_s, v_m_rx, zc, kc)
    tau_m, u_m, d_hat = master_control(x_m, v_m, f_h, f_s_rx, zm, km)
    u_m = limit_master(u_m, km[KM_F_MAX], zm, km)                 # the actuator's limit (inf: off)
    al0, al1, al2 = zs[ZS_ALPHA0], zs[ZS_ALPHA1], zs[ZS_ALPHA2]
    et0, et1, et2, tauf = zs[ZS_ETA0], zs[ZS_ETA1], zs[ZS_ETA2], zs[ZS_TAUF]
    tau_s, e, phi = slave_control(x_m_rx, v_m_rx, a_m_rx, x_s, v_s, zs, ks)
    tau_s = limit_slave(tau_s, ks[KS_TAU_MAX], al0, al1, al2, et0, et1, et2, tauf, zs, ks)   # (inf: off)
    return tau_m, u_m, d_hat, tau_s, e, phi, f_s_rx, x_m_rx, v_m_rx, a_m_rx


@jit_inline
def sense_and_control(k, x, zm, zs, zc, held, po, pm, ps, pe, km, ks, kc, grid, sig, substeps, noise,
                      ring_f, ring_b, sched, row):
    """Sample k: sense at t_k, run the channel and the master and slave controllers, log the sample
    into ``row``.  ``sched`` is the link's schedule table ((0, 2) for a pure delay, blocks.channel).

    Returns 0 if the controller outputs are finite, else 1 + the index into ``log.WATCHED``.
    """
    j = 2 * substeps * k
    x_m, v_m, x_s, v_s = x[0], x[1], x[2], x[3]
    f_op, m_ad, m_ad_dot, d, tau_dist, wall = signals_at(sig, j, po, pm, ps)
    # sense at t_k (the inputs of the last period are still held: the sensors read t_k^-)
    a_m, f_h = master_body(x_m, v_m, held[0], f_op, tau_dist, po, pm)
    _, f_s = slave_body(x_s, v_s, held[1], m_ad, m_ad_dot, d, ps, pe, wall)
    # control: master (DOB + force reflection), then slave (ASMC), on the measured signals
    if noise.shape[0] > 0:
        n = noise[k]
        ym, yv, yfh, ys, yvs, yfs = x_m + n[0], v_m + n[1], f_h + n[2], x_s + n[3], v_s + n[4], f_s + n[5]
    else:
        ym, yv, yfh, ys, yvs, yfs = x_m, v_m, f_h, x_s, v_s, f_s
    row[L.L_ALPHA_HAT_0], row[L.L_ALPHA_HAT_1], row[L.L_ALPHA_HAT_2] = \
        zs[ZS_ALPHA0], zs[ZS_ALPHA1], zs[ZS_ALPHA2]          # the estimates used at t_k (before update)
    row[L.L_ETA_HAT_0], row[L.L_ETA_HAT_1], row[L.L_ETA_HAT_2] = zs[ZS_ETA0], zs[ZS_ETA1], zs[ZS_ETA2]
    j_f = C.rx_index(k, sched, 0, int(kc[C.KC_NF]))
    j_b = C.rx_index(k, sched, 1, int(kc[C.KC_NB]))
    tau_m, u_m, d_hat, tau_s, e, phi, f_s_rx, x_m_rx, v_m_rx, a_m_rx = control_sample(
        k, j_f, j_b, ym, yv, a_m, yfh, ys, yvs, yfs, zm, zs, zc, km, ks, kc, ring_f, ring_b)
    held[0] = u_m
    held[1] = tau_s
    row[L.L_T] = k * grid[G_T]
    row[L.L_X_M], row[L.L_V_M], row[L.L_A_M], row[L.L_X_S], row[L.L_V_S] = x_m, v_m, a_m, x_s, v_s
    row[L.L_F_OP], row[L.L_F_H], row[L.L_F_S] = f_op, f_h, f_s
    row[L.L_TAU_M], row[L.L_U_M], row[L.L_TAU_S], row[L.L_D_HAT] = tau_m, u_m, tau_s, d_hat
    row[L.L_E], row[L.L_PHI] = e, phi
    row[L.L_M_AD], row[L.L_D], row[L.L_TAU_DIST] = m_ad, d, tau_dist
    row[L.L_X_M_RX], row[L.L_V_M_RX], row[L.L_A_M_RX], row[L.L_F_S_RX] = x_m_rx, v_m_rx, a_m_rx, f_s_rx
    if kc[C.KC_WIRE] != 0.0:
        # the perfect wire's channel state stays zero (its ports are skipped): log the zeros without
        # reading zc (measured: those reads in the loop cost 1.3 ms of a 10 s run, more than half)
        for i in range(L.L_E_CHANNEL, L.L_X_HAT_WALL + 1):
            row[i] = 0.0
    else:
        row[L.L_E_CHANNEL], row[L.L_E_PC], row[L.L_DRIFT] = zc[C.ZC_E_CHANNEL], zc[C.ZC_E_PC], zc[C.ZC_DRIFT]
        row[L.L_E_IN_M], row[L.L_E_OUT_M] = zc[C.ZC_E_IN_M], zc[C.ZC_E_OUT_M]
        row[L.L_E_IN_S], row[L.L_E_OUT_S] = zc[C.ZC_E_IN_S], zc[C.ZC_E_OUT_S]
        row[L.L_PC_M], row[L.L_PC_S] = zc[C.ZC_PC_M], zc[C.ZC_PC_S]
        row[L.L_K_MODEL], row[L.L_B_MODEL], row[L.L_X_MODEL] = zc[C.ZC_K_A], zc[C.ZC_B_A], zc[C.ZC_X_A]
        row[L.L_E_MODEL], row[L.L_K_HAT_E] = zc[C.ZC_E_MODEL], zc[C.ZC_K_HAT]
        row[L.L_X_HAT_WALL] = zc[C.ZC_X_HAT]
    if not math.isfinite(u_m):
        return 5
    if not math.isfinite(tau_s):
        return 6
    if not (math.isfinite(zs[ZS_ALPHA0]) and math.isfinite(zs[ZS_ALPHA1])
            and math.isfinite(zs[ZS_ALPHA2])):
        return 7
    if not (math.isfinite(zs[ZS_ETA0]) and math.isfinite(zs[ZS_ETA1]) and math.isfinite(zs[ZS_ETA2])):
        return 8
    return 0


@jit_inline
def step_period(k, x, zm, zs, zc, held, po, pm, ps, pe, km, ks, kc, grid, sig, substeps, noise, ring_f,
                ring_b, sched, row):
    """One control period k of the loop: sense -> control -> hold -> integrate over [t_k, t_k + T].

    Returns 0 if all is finite and within sim.state_limit, else 1 + the index into ``log.WATCHED``.
    """
    code = sense_and_control(k, x, zm, zs, zc, held, po, pm, ps, pe, km, ks, kc, grid, sig, substeps, noise,
                             ring_f, ring_b, sched, row)
    if code != 0:
        return code
    x_m, v_m, x_s, v_s = rk4_period(x[0], x[1], x[2], x[3], held[0], held[1], sig,
                                    2 * substeps * k, substeps, grid[G_H], po, pm, ps, pe)
    x[0], x[1], x[2], x[3] = x_m, v_m, x_s, v_s
    lim = grid[G_STATE_LIMIT]
    for i in range(4):
        if not abs(x[i]) <= lim:          # catches NaN too
            return 1 + i
    return 0


@jit_loop
def run_kernel(x, zm, zs, zc, po, pm, ps, pe, km, ks, kc, grid, sig, n_samples, substeps, noise, ring_f,
               ring_b, sched, log):
    """Run samples 0 .. n_samples - 1 (integrating after each), then sense and control sample n_samples.

    ``log`` has n_samples + 1 rows.  Returns (n_logged, code): rows 0 .. n_logged - 1 are filled;
    code 0 = complete, else the WATCHED index + 1 of the signal that diverged: in the state reached
    after row n_logged - 1 (codes 1-4) or in the controller outputs of row n_logged - 1 (codes 5-8).
    """
    held = np.empty(2)
    held[0] = 0.0
    held[1] = 0.0
    for k in range(n_samples):
        code = step_period(k, x, zm, zs, zc, held, po, pm, ps, pe, km, ks, kc, grid, sig, substeps, noise,
                           ring_f, ring_b, sched, log[k])
        if code != 0:
            return k + 1, code
    code = sense_and_control(n_samples, x, zm, zs, zc, held, po, pm, ps, pe, km, ks, kc, grid, sig,
                             substeps, noise, ring_f, ring_b, sched, log[n_samples])
    return n_samples + 1, code

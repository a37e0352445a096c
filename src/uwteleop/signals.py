"""Signals that depend on time only (Sec. 6): the operator's intention force, the slave's added mass and
disturbance, the master's external disturbance.

They are computed once per run, vectorised, on the grid of every time the RK4 integrator evaluates the
plant (half-substeps, ``t_j = j h / 2``), so the compiled loop never calls ``sin``/``cos``.
"""

from __future__ import annotations

import functools

import numpy as np

from .params import Config, MasterParams, SlaveParams

__all__ = ["f_op_star", "m_ad", "m_ad_dot", "disturbance", "master_disturbance", "signal_table",
           "SIG_F_OP", "SIG_M_AD", "SIG_M_AD_DOT", "SIG_D", "SIG_TAU_DIST", "N_SIG"]

SIG_F_OP, SIG_M_AD, SIG_M_AD_DOT, SIG_D, SIG_TAU_DIST = range(5)
N_SIG = 5


def f_op_star(t, op) -> np.ndarray:
    """Operator intention force [N], Sec. 6:

        f_op*(t) = 200 (1 - cos(pi t / 2)) + 50 (sin(pi (pi/4) t) + sin(pi t / 8))

    The argument pi (pi/4) t is garbled in print: ``"literal"`` takes pi^2 t / 4, ``"pi_t_over_4"`` takes
    pi t / 4 (MODEL.md, "Operator hand").
    """
    t = np.asarray(t, dtype=float)
    if op.f_op_variant in ("literal", "pi_t_over_4"):
        w2 = np.pi * np.pi / 4.0 if op.f_op_variant == "literal" else np.pi / 4.0
        return (op.f_op_amp1 * (1.0 - np.cos(0.5 * np.pi * t))
                + op.f_op_amp2 * (np.sin(w2 * t) + np.sin(np.pi * t / 8.0)))
    if op.f_op_variant == "sine":
        return op.f_op_amp * np.sin(2.0 * np.pi * op.f_op_freq * t)
    return np.zeros_like(t)


def m_ad(t, sl) -> np.ndarray:
    """Added mass [kg], Sec. 6: m_ad(t) = 5 (1 - cos 2 pi t)."""
    return sl.m_ad_amp * (1.0 - np.cos(2.0 * np.pi * sl.m_ad_freq * np.asarray(t, dtype=float)))


def m_ad_dot(t, sl) -> np.ndarray:
    """Time derivative of m_ad(t) [kg/s]."""
    w = 2.0 * np.pi * sl.m_ad_freq
    return sl.m_ad_amp * w * np.sin(w * np.asarray(t, dtype=float))


def disturbance(t, sl) -> np.ndarray:
    """Slave disturbance d(t) = 30 cos 2 pi t, Sec. 6 (a force [N] or a damping [N s/m], MODEL.md)."""
    return sl.d_amp * np.cos(2.0 * np.pi * sl.d_freq * np.asarray(t, dtype=float))


def master_disturbance(t, ma) -> np.ndarray:
    """External disturbance force on the master [N], the tau_f input of eq. (28) (ours, a test input)."""
    t = np.asarray(t, dtype=float)
    if ma.dist_freq == 0.0:
        return np.full_like(t, ma.dist_amp)
    return ma.dist_amp * np.sin(2.0 * np.pi * ma.dist_freq * t)


def signal_table(cfg: Config, n_samples: int) -> np.ndarray:
    """All time-only signals on the half-substep grid, shape ``(2 * n_samples * substeps + 1, N_SIG)``.

    Row j is time ``t_j = j h / 2`` with ``h = T / substeps``; column order SIG_*.  Runs that share
    the signal parameters share one table (a small cache; the table is read-only), so a sweep over
    gains or plant parameters computes the signals once.
    """
    op, sl, ma = cfg.operator, cfg.slave, cfg.master
    return _table(op, sl.m_ad_amp, sl.m_ad_freq, sl.d_amp, sl.d_freq, sl.mass_rate,
                  ma.dist_amp, ma.dist_freq, cfg.sim.T, cfg.sim.substeps, n_samples)


@functools.lru_cache(maxsize=16)
def _table(op, m_ad_amp, m_ad_freq, d_amp, d_freq, mass_rate, dist_amp, dist_freq, T, sub, n_samples):
    sl = SlaveParams(m_ad_amp=m_ad_amp, m_ad_freq=m_ad_freq, d_amp=d_amp, d_freq=d_freq)
    ma = MasterParams(dist_amp=dist_amp, dist_freq=dist_freq)
    n_half = 2 * n_samples * sub + 1
    t = np.arange(n_half) * (T / (2.0 * sub))
    tab = np.empty((n_half, N_SIG))
    tab[:, SIG_F_OP] = f_op_star(t, op)
    tab[:, SIG_M_AD] = m_ad(t, sl)
    tab[:, SIG_M_AD_DOT] = m_ad_dot(t, sl) if mass_rate else 0.0
    tab[:, SIG_D] = disturbance(t, sl)
    tab[:, SIG_TAU_DIST] = master_disturbance(t, ma)
    tab.flags.writeable = False
    return tab

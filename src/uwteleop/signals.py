"""Signals that depend on time only (Sec. 6): the operator's intention force, the slave's added mass and
disturbance, the master's external disturbance.

They are computed once per run, vectorised, on the grid of every time the RK4 integrator evaluates the
plant (half-substeps, ``t_j = j h / 2``), so the compiled loop never calls ``sin``/``cos``.
"""

from __future__ import annotations

import collections

import numpy as np

from .params import Config

__all__ = ["f_op_star", "m_ad", "m_ad_dot", "disturbance", "master_disturbance", "signal_table",
           "signal_column", "column_key", "time_grid", "COLUMN_KEYS",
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


# The Config keys each column reads, besides the time grid (sim.T, sim.substeps, the run length).
# signal_table caches on them, and the batch engine shares columns between runs that agree on them.
COLUMN_KEYS = {
    SIG_F_OP: ("operator.f_op_variant", "operator.f_op_amp1", "operator.f_op_amp2",
               "operator.f_op_amp", "operator.f_op_freq"),
    SIG_M_AD: ("slave.m_ad_amp", "slave.m_ad_freq"),
    SIG_M_AD_DOT: ("slave.m_ad_amp", "slave.m_ad_freq", "slave.mass_rate"),
    SIG_D: ("slave.d_amp", "slave.d_freq"),
    SIG_TAU_DIST: ("master.dist_amp", "master.dist_freq"),
}
_COLUMN_FIELDS = {c: tuple(tuple(k.split(".")) for k in keys) for c, keys in COLUMN_KEYS.items()}


def column_key(col: int, cfg: Config) -> tuple:
    """The values of the keys column ``col`` reads (two runs that agree share the column)."""
    return tuple(getattr(getattr(cfg, s), f) for s, f in _COLUMN_FIELDS[col])


def time_grid(T: float, substeps: int, n_samples: int) -> np.ndarray:
    """The half-substep grid t_j = j h / 2, h = T / substeps, j = 0 .. 2 n_samples substeps."""
    return np.arange(2 * n_samples * substeps + 1) * (T / (2.0 * substeps))


def signal_column(col: int, cfg: Config, t: np.ndarray):
    """Column ``col`` (SIG_*) of the signal table on the grid ``t``."""
    if col == SIG_F_OP:
        return f_op_star(t, cfg.operator)
    if col == SIG_M_AD:
        return m_ad(t, cfg.slave)
    if col == SIG_M_AD_DOT:
        return m_ad_dot(t, cfg.slave) if cfg.slave.mass_rate else 0.0
    if col == SIG_D:
        return disturbance(t, cfg.slave)
    return master_disturbance(t, cfg.master)


_TABLES: collections.OrderedDict = collections.OrderedDict()
_TABLES_MAX = 16


def signal_table(cfg: Config, n_samples: int) -> np.ndarray:
    """All time-only signals on the half-substep grid, shape ``(2 * n_samples * substeps + 1, N_SIG)``.

    Row j is time ``t_j = j h / 2`` with ``h = T / substeps``; column order SIG_*.  Runs that share
    the signal parameters (COLUMN_KEYS) share one table (a small cache; the table is read-only), so a
    sweep over gains or plant parameters computes the signals once.
    """
    key = (cfg.sim.T, cfg.sim.substeps, n_samples) + tuple(column_key(c, cfg) for c in range(N_SIG))
    tab = _TABLES.get(key)
    if tab is not None:
        _TABLES.move_to_end(key)
        return tab
    t = time_grid(cfg.sim.T, cfg.sim.substeps, n_samples)
    tab = np.empty((t.size, N_SIG))
    for col in range(N_SIG):
        tab[:, col] = signal_column(col, cfg, t)
    tab.flags.writeable = False
    _TABLES[key] = tab
    if len(_TABLES) > _TABLES_MAX:
        _TABLES.popitem(last=False)
    return tab

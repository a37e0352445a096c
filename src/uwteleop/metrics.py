"""Metrics of transparency and stability of one run.

- position error |x_m - x_s| and force error |f_h - f_s|: RMS and max, over the whole run and after the
  start-up transient (``sim.t_transient``);
- contact intervals (f_s > 0), peak |tau_s| and |u_m|;
- chattering: RMS of the second difference of tau_s after the transient [N].  A smooth torque sampled
  at T has Delta^2 tau ~ tau'' T^2 (far below 1e-2 N here); switching at the sample rate gives the
  order of the switching amplitude.  ``chattering_ratio`` divides it by the RMS of tau_s;
- divergence flag and where;
- the largest gain inside the boundary layer, K_d + eta_hat_1/eps, against the discrete limit 2 m / T
  (MODEL.md).
"""

from __future__ import annotations

import numpy as np

from .params import Config

__all__ = ["compute_metrics", "contact_intervals", "METRIC_COLUMNS"]

METRIC_COLUMNS = (
    "rms_pos_error", "max_pos_error", "rms_pos_error_steady", "max_pos_error_steady",
    "rms_force_error", "max_force_error", "rms_force_error_steady", "max_force_error_steady",
    "peak_tau_s", "peak_u_m", "chattering_tau_s", "chattering_ratio", "n_contacts", "diverged",
)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def contact_intervals(t: np.ndarray, f_s: np.ndarray) -> list[list[float]]:
    """[[t_start, t_end], ...] of the maximal runs of samples with f_s > 0."""
    on = f_s > 0.0
    if not on.any():
        return []
    edges = np.diff(on.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1))
    if on[0]:
        starts.insert(0, 0)
    if on[-1]:
        ends.append(on.size - 1)
    return [[float(t[a]), float(t[b])] for a, b in zip(starts, ends)]


def compute_metrics(traj, cfg: Config) -> dict:
    """Metrics of a Trajectory (see the module docstring); plain floats, JSON-ready."""
    t = traj.t
    ex = traj["x_m"] - traj["x_s"]
    ef = traj["f_h"] - traj["f_s"]
    steady = t >= cfg.sim.t_transient
    tau = traj["tau_s"]
    d2 = np.diff(tau[steady], 2)
    chat = _rms(d2) if d2.size else float("nan")
    rms_tau = _rms(tau[steady])
    contacts = contact_intervals(t, traj["f_s"])
    gain = cfg.asmc.K_d + float(np.max(traj["eta_hat_0"])) / cfg.asmc.eps
    return dict(
        rms_pos_error=_rms(ex), max_pos_error=_max_abs(ex),
        rms_pos_error_steady=_rms(ex[steady]), max_pos_error_steady=_max_abs(ex[steady]),
        rms_force_error=_rms(ef), max_force_error=_max_abs(ef),
        rms_force_error_steady=_rms(ef[steady]), max_force_error_steady=_max_abs(ef[steady]),
        peak_tau_s=_max_abs(tau), peak_u_m=_max_abs(traj["u_m"]),
        chattering_tau_s=chat,
        chattering_ratio=chat / rms_tau if rms_tau > 0 else float("nan"),
        contact_intervals=contacts, n_contacts=len(contacts),
        boundary_layer_gain_max=gain, boundary_layer_gain_limit=cfg.boundary_layer_gain_limit(),
        final_alpha_hat=[float(traj[f"alpha_hat_{i}"][-1]) for i in range(3)],
        final_eta_hat=[float(traj[f"eta_hat_{i}"][-1]) for i in range(3)],
        t_end=float(t[-1]) if t.size else 0.0,
        diverged=traj.diverged is not None,
    )

"""The two kinds of study member: how the runs of one chunk are executed, and what each gives back.

``"1dof"``
    The chunk's runs are members of one call of the batched 1-DOF engine
    (:func:`uwteleop.engine.batch.run_batch`): B runs advanced together, time-major, on the numba
    threads of this process (or of the Dask worker); metrics accumulated on the fly
    (:data:`uwteleop.analysis.metrics.SCALAR_METRICS` and ``boundary_layer_gain_limit``).
``"ndof"``
    Each run of the chunk is one call of the compiled n-DOF closed loop
    (:func:`uwteleop.ndof.simulate_config`: the whole loop, sensing to RK4, is a single compiled call),
    one run after another in this process; a study's parallelism comes from Dask workers
    (``workers=N`` / ``scheduler``), each running its chunks' runs the same way.  A run that raises
    :class:`uwteleop.errors.SimulationDiverged` is recorded with its time, signal and value (NaN
    metrics) and the chunk goes on with the next run.

Both return the same result table (:func:`run_members`), so chunks, resume, Dask, the Dataset, the
figures and the summary are one implementation for both.

The n-DOF metrics (:func:`ndof_metrics`), per run:

- every scalar of :func:`uwteleop.ndof.engine.compute_metrics` under its own name (``rms_pos_error``,
  ``max_pos_error``, their ``_steady`` forms, the same four of the force error, ``peak_tau_s``,
  ``peak_f_s``, ``n_contacts``, ``min_sigma_J``): the very numbers ``simulate_config(...).metrics``
  gives, bit for bit;
- its per-joint lists as one variable per joint: ``peak_tau_s_per_joint`` -> ``peak_tau_s_joint_0``,
  ``peak_tau_s_joint_1``, ... (a list ``X`` not named ``*_per_joint`` would give ``X_0``, ...); the
  overall maximum stays in ``peak_tau_s``;  ``contact_intervals`` (a list of intervals) is left out,
  ``n_contacts`` counts them;
- chattering, by the 1-DOF definition (:func:`uwteleop.analysis.metrics.chattering`: RMS of the second
  difference of the actuator command after ``sim.t_transient`` over its RMS) applied to each slave
  joint's command ``tau_s_j`` as logged (the torque the ASMC applies, after the actuator limit): the
  same signal as the 1-DOF's ``tau_s`` (the slave's actuator command, sampled at T), one joint at a
  time, so that a light joint's switching is not hidden under a heavy joint's torque.
  ``chattering_tau_s_joint_j`` [N m], ``chattering_ratio_joint_j`` [1]; ``chattering_tau_s`` and
  ``chattering_ratio`` are their maxima over the joints (a joint whose ratio is undefined, zero torque
  after the transient, is skipped; NaN if every joint's is), so ``stability`` = 1 means "some joint's
  command switches at the sample rate";
- ``t_end`` [s], the last logged time;
- the stability verdict's numbers (:func:`uwteleop.analysis.verdict.ndof_verdict`): ``verdict_unstable``
  (0/1; the Dataset's ``verdict`` is made of it and ``diverged``), ``verdict_growth``, ``verdict_trend``,
  ``verdict_amplitude``, ``verdict_frequency``, ``verdict_windows``, ``velocity_limit_ratio`` /
  ``_joint`` / ``_fraction``, ``oscillation_limit_ratio`` / ``_joint`` (the strings ``verdict``,
  ``verdict_reason``, ``verdict_signal`` are left out);
- the final estimates of the adaptation (``traj.settings["estimates_final"]``) as
  ``final_<group>_hat_<i>``: ``added_mass``, ``buoyancy``, ``drag`` (scale factors of the files'
  values, per link; drag 2 per link), ``friction`` (the n viscous coefficients [N m s/rad], then the n
  Coulomb levels [N m]) and ``environment`` ([m_e, b_e, k_e, k_e distance]: kg, N s/m, N/m, N).  The
  rigid-body group (10 per link) is left out: rerun the run (:func:`uwteleop.study.run_config`) for it.

A diverged run has NaN in every metric (as in the 1-DOF engine).
"""

from __future__ import annotations

import math
import numbers
import warnings

import numpy as np

from ..engine import log as L

__all__ = ["MEMBER_KINDS", "run_members", "ndof_metrics", "metric_names", "metric_unit", "log_width",
           "metric_count", "run_bytes", "default_chunk_size", "NOISE_KEYS"]

MEMBER_KINDS = ("1dof", "ndof")

# measurement-noise keys per family (what can make chattering_ratio count sensor noise)
NOISE_KEYS = {
    "1dof": ("sim.noise_x", "sim.noise_v", "sim.noise_f"),
    "ndof": ("sensors.velocity_noise", "sensors.force_noise", "sensors.hand_force_noise",
             "sensors.encoder_slave", "sensors.encoder_master"),
}

# units of the n-DOF metrics (ndof.engine.compute_metrics; joint torques of the revolute presets)
_NDOF_UNITS = {
    "rms_pos_error": "m", "max_pos_error": "m", "rms_pos_error_steady": "m", "max_pos_error_steady": "m",
    "rms_force_error": "N", "max_force_error": "N", "rms_force_error_steady": "N",
    "max_force_error_steady": "N", "peak_tau_s": "N m", "peak_f_s": "N", "n_contacts": "count",
    "min_sigma_J": "m", "chattering_tau_s": "N m", "chattering_ratio": "1", "t_end": "s",
    "saturated_fraction": "1", "rate_limited_fraction": "1",
    # the stability verdict's numbers (uwteleop.analysis.verdict.ndof_verdict)
    "verdict_unstable": "code", "verdict_growth": "1", "verdict_trend": "1",
    "verdict_amplitude": "of verdict_signal", "verdict_frequency": "Hz", "verdict_windows": "count",
    "velocity_limit_ratio": "1", "velocity_limit_joint": "index", "velocity_limit_fraction": "1",
    "oscillation_limit_ratio": "1", "oscillation_limit_joint": "index",
}
_NDOF_PREFIX_UNITS = {
    "peak_tau_s_joint_": "N m", "chattering_tau_s_joint_": "N m", "chattering_ratio_joint_": "1",
    "final_added_mass_hat_": "1", "final_buoyancy_hat_": "1", "final_drag_hat_": "1",
}
_ENV_UNITS = ("kg", "N s/m", "N/m", "N")
_SKIPPED_GROUPS = ("rigid",)


def _per_joint_name(name: str, j: int) -> str:
    return f"{name[:-len('_per_joint')]}_joint_{j}" if name.endswith("_per_joint") else f"{name}_{j}"


def ndof_metrics(traj, cfg) -> dict[str, float]:
    """The study's metrics of one complete n-DOF run (see the module docstring): a flat
    ``{name: float}`` from ``traj.metrics`` (:func:`uwteleop.ndof.engine.compute_metrics`), the
    chattering of each joint's ``tau_s_j`` and the final estimates."""
    from ..analysis.metrics import chattering

    out: dict[str, float] = {}
    for name, v in traj.metrics.items():
        if isinstance(v, bool) or name == "diverged":
            continue
        if isinstance(v, numbers.Real):
            out[name] = float(v)
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, numbers.Real) and not isinstance(
                x, bool) for x in v):
            for j, x in enumerate(v):
                out[_per_joint_name(name, j)] = float(x)
    n = int(traj.settings["n_dof"])
    t_tr = float(cfg.sim.t_transient)
    chat, ratio = [], []
    for j in range(n):
        c, r = chattering(traj.t, traj[f"tau_s_{j}"], t_tr)
        out[f"chattering_tau_s_joint_{j}"], out[f"chattering_ratio_joint_{j}"] = c, r
        chat.append(c)
        ratio.append(r)
    out["chattering_tau_s"] = _nanmax(chat)
    out["chattering_ratio"] = _nanmax(ratio)
    out["t_end"] = float(traj.t[-1]) if traj.t.size else float("nan")
    for group, values in traj.settings.get("estimates_final", {}).items():
        if group in _SKIPPED_GROUPS:
            continue
        for i, x in enumerate(values):
            out[f"final_{group}_hat_{i}"] = float(x)
    return out


def _nanmax(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.max(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan")


def metric_unit(family: str, name: str, names=()) -> str:
    """Unit of a study metric of ``family`` ("" if this module does not know it); ``names``: all the
    study's metric names (the friction estimates' units depend on how many joints there are)."""
    if family == "1dof":
        from ..analysis.metrics import METRIC_UNITS

        return METRIC_UNITS[name]
    if name in _NDOF_UNITS:
        return _NDOF_UNITS[name]
    for prefix, unit in _NDOF_PREFIX_UNITS.items():
        if name.startswith(prefix):
            return unit
    if name.startswith("final_environment_hat_"):
        i = int(name.rsplit("_", 1)[1])
        return _ENV_UNITS[i] if i < len(_ENV_UNITS) else ""
    if name.startswith("final_friction_hat_"):      # [b_1..b_n, F_c,1..F_c,n]
        n2 = sum(1 for k in names if k.startswith("final_friction_hat_"))
        if n2 % 2 == 0 and n2:
            return "N m s/rad" if int(name.rsplit("_", 1)[1]) < n2 // 2 else "N m"
    return ""


def metric_names(family: str, chunks: list[dict]) -> list[str]:
    """The metric variables of a study's Dataset: the 1-DOF's fixed list; the n-DOF's, the union of its
    chunks' (in order of first appearance: every run of an arm has the same)."""
    if family == "1dof":
        from ..analysis.metrics import SCALAR_METRICS

        return list(SCALAR_METRICS) + ["boundary_layer_gain_limit"]
    names: dict[str, None] = {}
    for c in chunks:
        names.update(dict.fromkeys(c["metrics"]))
    return list(names)


def _n_axes(base) -> int:
    """Task axes of an n-DOF configuration (its per-axis arrays have one entry each: ``check_dof``)."""
    return len(base.operator.f_op_amp1)


def log_width(base) -> int:
    """Columns of one run's full log: the 1-DOF engine's; the n-DOF's, an upper estimate (about 20
    signals per axis and 16 scalars, with time) for the memory check before the study runs."""
    if type(base).__name__ != "NdofConfig":
        return L.N_LOG
    return 20 * _n_axes(base) + 16


def metric_count(base) -> int:
    """Metrics per run (for the memory estimate): the 1-DOF's; the n-DOF's, about 15 per axis + 16."""
    if type(base).__name__ != "NdofConfig":
        from ..analysis.metrics import SCALAR_METRICS

        return len(SCALAR_METRICS) + 1
    return 15 * _n_axes(base) + 16


def run_bytes(base) -> float:
    """Engine memory of one run [bytes]: the 1-DOF engine's arrays; an n-DOF run holds its log and the
    Trajectory's copy of it (x3 with the compiled loop's work arrays) and its set-up (~64 MB)."""
    from ..limits import engine_bytes

    if type(base).__name__ != "NdofConfig":
        return engine_bytes(base)
    rows = int(round(base.sim.t_final / base.sim.T)) + 1
    return 3.0 * rows * log_width(base) * 8 + 64e6


def default_chunk_size(family: str, n: int, parallel_workers: int | None) -> int:
    """Runs per chunk.  1-DOF: all in one (up to 2048) in this process, about four chunks per worker on
    Dask (at least 16).  n-DOF (about a second per 10 s run): 32 per chunk in this process (a resume
    loses at most one chunk), about four chunks per worker on Dask (at most 256)."""
    if family == "ndof":
        if parallel_workers:
            return int(min(256, max(1, math.ceil(n / (4 * parallel_workers)))))
        return int(max(1, min(n, 32)))
    if parallel_workers:
        return int(min(2048, max(16, math.ceil(n / (4 * parallel_workers)))))
    return int(min(n, 2048))


def run_members(family: str, cfgs: list, names: list[str], log: list[int], threads=None) -> dict:
    """Run the configurations of one chunk (``log``: indices into ``cfgs`` whose full logs to keep).

    Returns ``metrics`` ({name: ndarray (B,)}), ``diverged``, ``divergence_t`` [s],
    ``divergence_signal``, ``divergence_value``, ``n_logged`` (samples computed), ``logs``
    ({b: ndarray (n_logged, width)}) and ``log_names`` (the logs' columns).
    """
    if family == "1dof":
        return _run_batch(cfgs, names, log, threads)
    if family == "ndof":
        return _run_ndof(cfgs, names, log)
    raise ValueError(f"unknown member kind {family!r}; known: {', '.join(MEMBER_KINDS)}")


def _run_batch(cfgs, names, log, threads) -> dict:
    from ..engine.batch import run_batch

    res = run_batch(cfgs, log=log, names=names, threads=threads)
    return dict(metrics=dict(res.metrics), diverged=res.diverged, divergence_t=res.divergence_t,
                divergence_signal=np.asarray(res.divergence_signal, dtype=str),
                divergence_value=res.divergence_value, n_logged=res.n_logged, logs=res.logs,
                log_names=list(L.LOG_NAMES))


def _run_ndof(cfgs, names, log) -> dict:
    from ..errors import SimulationDiverged
    from ..ndof import simulate_config

    B = len(cfgs)
    keep = set(log)
    rows: list[dict[str, float]] = []
    diverged = np.zeros(B, dtype=bool)
    div_t, div_v = np.full(B, np.nan), np.full(B, np.nan)
    div_s = np.full(B, "", dtype=object)
    n_logged = np.zeros(B, dtype=np.int64)
    raw: dict[int, tuple[list[str], np.ndarray]] = {}
    for b, cfg in enumerate(cfgs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # gain warnings: the study reports chattering/divergence
            try:
                traj = simulate_config(cfg, names[b])
                rows.append(ndof_metrics(traj, cfg))
            except SimulationDiverged as exc:
                traj = exc.trajectory
                diverged[b] = True
                div_t[b], div_s[b], div_v[b] = exc.t, exc.signal, exc.value
                # the names a complete run of this arm has (from the partial trajectory), all NaN
                rows.append(dict.fromkeys(ndof_metrics(traj, cfg), float("nan")))
        n_logged[b] = traj.t.size
        if b in keep:
            raw[b] = (["t", *traj.signals], np.column_stack([traj.t, *traj.signals.values()]))
    # the logs' columns: the union over the logged runs (one arm: all the same), NaN where absent
    log_names = list(dict.fromkeys(c for cols, _ in raw.values() for c in cols))
    logs = {b: _reorder(arr, cols, log_names) for b, (cols, arr) in raw.items()}
    names_all: dict[str, None] = {}
    for r in rows:
        names_all.update(dict.fromkeys(r))
    metrics = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k in names_all}
    return dict(metrics=metrics, diverged=diverged, divergence_t=div_t,
                divergence_signal=np.asarray(div_s, dtype=str), divergence_value=div_v,
                n_logged=n_logged, logs=logs, log_names=log_names)


def _reorder(arr: np.ndarray, cols: list[str], names: list[str]) -> np.ndarray:
    """``arr`` (rows, len(cols)) as columns ``names`` (NaN where ``cols`` has none)."""
    if cols == names:
        return arr
    out = np.full((arr.shape[0], len(names)), np.nan)
    for i, c in enumerate(cols):
        out[:, names.index(c)] = arr[:, i]
    return out

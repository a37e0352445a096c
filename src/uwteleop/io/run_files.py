"""The folder of one run (``uwteleop run``, each scenario of ``uwteleop reproduce``).

    config.toml       the fully resolved configuration (``uwteleop run SCENARIO --config config.toml``
                      runs it again)
    trajectory.csv    every logged signal, a header row, 10 significant digits
    trajectory.npz    the same without loss, with parameters, settings and metrics (Trajectory.load)
    metrics.json      the run's metrics, its scenario and settings: strict JSON (RFC 8259), a metric
                      that is not a finite number is null and ``non_finite`` says why; ``versions``:
                      the libraries and the CPU that made it (:func:`uwteleop.provenance.versions`)
    <figure>.png      the family's figures (1-DOF: positions_forces, details)
"""

from __future__ import annotations

import json
from pathlib import Path

from .figures import save_figure
from .files import atomic_write_text

__all__ = ["write_run", "strict_json", "metrics_document"]

_STEADY = ("rms_pos_error_steady", "max_pos_error_steady", "rms_force_error_steady",
           "max_force_error_steady", "chattering_tau_s", "chattering_ratio")


def _reason(key: str, value: float, doc: dict) -> str:
    """Why the metric ``key`` is not a finite number in the run described by ``doc``."""
    settings, params = doc.get("settings") or {}, doc.get("params") or {}
    sim = params.get("sim", {}) if isinstance(params, dict) else {}
    t_f, t_tr = sim.get("t_final"), sim.get("t_transient")
    if doc.get("diverged"):
        return f"{value!r}: the run diverged (see divergence)"
    if key in _STEADY and t_f is not None and t_tr is not None and t_f <= t_tr:
        return f"undefined: no samples after sim.t_transient = {t_tr} s (sim.t_final = {t_f} s)"
    if key == "chattering_ratio":
        return "undefined: tau_s is zero after the transient (0 / 0)"
    return f"{value!r}: not a finite number" + (f" (scenario {settings.get('scenario')})"
                                               if settings.get("scenario") else "")


def strict_json(obj, doc: dict | None = None, where: str = "", reasons: dict | None = None):
    """``obj`` with every NaN or infinity replaced by None (numpy scalars and arrays as Python values);
    ``reasons[dotted path]`` says why each was replaced.  ``json.dumps(result, allow_nan=False)``
    succeeds."""
    import math

    import numpy as np

    reasons = {} if reasons is None else reasons
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, dict):
        return {str(k): strict_json(v, doc, f"{where}.{k}" if where else str(k), reasons)
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v, doc, f"{where}[{i}]", reasons) for i, v in enumerate(obj)]
    if isinstance(obj, float) and not math.isfinite(obj):
        reasons[where] = _reason(where.split(".")[-1], obj, doc or {})
        return None
    return obj


def portable_path(value: str, folder: Path | None = None) -> str:
    """An absolute path as ``metrics.json`` stores it: a file of the package (an arm preset) as
    ``uwteleop/<path inside the package>``, any other relative to ``folder`` (the run's folder), so a
    folder copied to another machine says nothing about this one's layout and still resolves."""
    import os

    import uwteleop

    pkg = Path(os.path.dirname(os.path.abspath(uwteleop.__file__)))
    p = Path(os.path.abspath(value))
    if p == pkg or pkg in p.parents:
        return str(Path("uwteleop") / p.relative_to(pkg))
    return os.path.relpath(p, os.path.abspath(folder)) if folder is not None else value


def metrics_document(traj, folder: Path | None = None) -> dict:
    """The content of ``metrics.json``: the metrics, scenario and settings as strict JSON, with
    ``non_finite`` = {metric: reason} for every metric written as null, paths relative
    (:func:`portable_path`, ``folder``: the run's folder) and ``versions``."""
    import os

    settings = {k: (portable_path(v, folder) if isinstance(v, str) and os.path.isabs(v) else v)
                for k, v in traj.settings.items()}
    doc = dict(traj.metrics, scenario=traj.settings.get("scenario"), settings=settings)
    ctx = dict(settings=traj.settings, params=traj.params, diverged=traj.diverged)
    reasons: dict = {}
    out = strict_json(doc, ctx, "", reasons)
    out["non_finite"] = reasons
    from ..provenance import versions

    out["versions"] = versions()
    return out


def write_run(out: Path, traj, cfg, family) -> None:
    """Write a run's files into the folder ``out`` (prepared by
    :func:`uwteleop.io.files.prepare_out_dir`); ``family.figures(traj)`` gives ``{name: Figure}``."""
    out = Path(out)
    atomic_write_text(out / "config.toml", cfg.to_toml())
    atomic_write_text(out / "trajectory.csv", traj.to_csv_text())
    traj.save(out / "trajectory.npz")
    atomic_write_text(out / "metrics.json",
                      json.dumps(metrics_document(traj, out), indent=2, allow_nan=False) + "\n")
    for name, fig in family.figures(traj).items():
        save_figure(out / f"{name}.png", fig)

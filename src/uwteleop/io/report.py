"""Tables of metrics over several runs (Markdown for people, CSV for programs).

The Markdown is written by ``tabulate`` (pipe tables, with alignment) and the CSV by the ``csv`` module, so
both parse back: no header or cell holds an unescaped ``|`` (the position error is "pos. error", the
magnitude of e = x_s - x_m, eq. 16), every numeric header carries its unit.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from ..analysis.metrics import METRIC_UNITS

__all__ = ["metrics_table_markdown", "metrics_table_csv", "markdown_table", "TABLE_COLUMNS",
           "CHANNEL_COLUMNS"]

# (metric key, column title with its unit, scale from SI to that unit or None for counts/flags)
TABLE_COLUMNS = (
    ("rms_pos_error", "RMS pos. error [mm]", 1e3),
    ("max_pos_error", "max pos. error [mm]", 1e3),
    ("rms_pos_error_steady", "RMS pos. error after transient [mm]", 1e3),
    ("rms_force_error", "RMS force error [N]", 1.0),
    ("max_force_error", "max force error [N]", 1.0),
    ("rms_force_error_steady", "RMS force error after transient [N]", 1.0),
    ("peak_tau_s", "peak abs(tau_s) [N]", 1.0),
    ("chattering_tau_s", "chattering [N]", 1.0),
    ("n_contacts", "contacts [count]", None),
    ("diverged", "diverged [yes/no]", None),
)


# the channel comparison (uwteleop reproduce --channel): transparency, passivity and its cost
CHANNEL_COLUMNS = (
    ("rms_pos_error_steady", "RMS pos. error after transient [mm]", 1e3),
    ("rms_force_error_steady", "RMS force error after transient [N]", 1.0),
    ("max_force_error", "max force error [N]", 1.0),
    ("min_E_channel", "min E_channel [J]", 1.0),
    ("E_passivity", "dissipated by the layer [J]", 1.0),
    ("passivity_active_fraction", "layer active [% of samples]", 100.0),
    ("max_drift", "max drift [mm]", 1e3),
    ("diverged", "diverged [yes/no]", None),
)


def _fmt(v, scale):
    if isinstance(v, bool):
        return "yes" if v else "no"
    if scale is None:
        return str(v)
    v = float(v) * scale
    return "nan" if math.isnan(v) else f"{v:.4g}"


def markdown_table(headers, rows, numeric=None) -> str:
    """A Markdown pipe table by ``tabulate``; a ``|`` inside a cell is escaped as ``\\|``.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequences of str (already formatted; tabulate does not re-parse numbers)
    numeric : sequence of bool, optional
        Right-align these columns (default: every column but the first).
    """
    from tabulate import tabulate

    def esc(x):
        return str(x).replace("|", "\\|")

    n = len(headers)
    numeric = [i > 0 for i in range(n)] if numeric is None else list(numeric)
    return tabulate([[esc(c) for c in r] for r in rows], headers=[esc(h) for h in headers],
                    tablefmt="pipe", disable_numparse=True,
                    colalign=["right" if x else "left" for x in numeric]) + "\n"


def metrics_table_markdown(trajs: dict, columns=TABLE_COLUMNS) -> str:
    """One row per run (``{name: Trajectory}``), the columns of TABLE_COLUMNS (or ``columns``)."""
    headers = ["run", *(c[1] for c in columns)]
    rows = [[name, *(_fmt(t.metrics.get(k, float("nan")), s) for k, _, s in columns)]
            for name, t in trajs.items()]
    return markdown_table(headers, rows)


def metrics_table_csv(trajs: dict, columns=TABLE_COLUMNS) -> str:
    """Same as :func:`metrics_table_markdown`, SI values as computed; headers ``key [unit]``; a flag
    (``diverged [yes/no]``) holds ``yes`` or ``no``, as its header says."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["run", *(f"{k} [{METRIC_UNITS[k]}]" for k, _, _ in columns)])

    def cell(v):
        return ("yes" if v else "no") if isinstance(v, (bool, np.bool_)) else v

    for name, t in trajs.items():
        w.writerow([name, *(cell(t.metrics.get(k, "")) for k, _, _ in columns)])
    return buf.getvalue()

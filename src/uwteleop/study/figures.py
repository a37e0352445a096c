"""Summary figures of a study (``matplotlib.figure.Figure``, Agg; no pyplot state): histograms of the
metrics, metrics against each swept or drawn key, a two-key sweep's stability map and a two- or
three-key sweep's verdict map."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io.figures import save_figure

__all__ = ["HEADLINE_METRICS", "histograms_figure", "metric_vs_parameter_figure", "stability_map_figure",
           "write_figures"]

HEADLINE_METRICS = ("rms_pos_error_steady", "max_pos_error_steady", "rms_force_error_steady",
                    "max_force_error_steady", "chattering_ratio", "peak_tau_s")


NOISE_KEYS = ("sim.noise_x", "sim.noise_v", "sim.noise_f")     # the 1-DOF ones (members.NOISE_KEYS)


def unit_of(ds, name: str) -> str:
    """Unit of a Dataset variable (its ``units`` attribute, from METRIC_UNITS or Config.describe)."""
    if name in ds and "units" in ds[name].attrs:
        return str(ds[name].attrs["units"])
    from ..analysis.metrics import METRIC_UNITS

    return METRIC_UNITS.get(name, "")


def label(ds, name: str) -> str:
    """``"name [unit]"`` for an axis or a table header ("-" for a quantity without a unit)."""
    return f"{name} [{unit_of(ds, name) or '-'}]"


def noise_keys(ds) -> tuple[str, ...]:
    """The measurement-noise keys of the study's family (1-DOF ``sim.noise_x/v/f``; n-DOF the
    ``sensors.*_noise`` and encoder resolutions): :data:`uwteleop.study.members.NOISE_KEYS`."""
    from .members import NOISE_KEYS

    return NOISE_KEYS.get(str(ds.attrs.get("family", "1dof")), NOISE_KEYS["1dof"])


def noise_per_run(ds) -> np.ndarray:
    """Largest measurement-noise setting of each run, over the family's noise keys (drawn, or the base
    config's): 1-DOF sim.noise_x/v/f, n-DOF sensors.velocity_noise, force_noise, hand_force_noise,
    encoder_slave, encoder_master.

    They have different units; only "> 0" is read from this."""
    import tomllib

    n = ds.sizes["run"]
    base = tomllib.loads(ds.attrs.get("base_config", ""))
    out = np.zeros(n)
    for k in noise_keys(ds):
        section, name = k.split(".")
        v = ds[k].values.astype(float) if k in ds else np.full(
            n, float(base.get(section, {}).get(name, 0.0)))
        out = np.maximum(out, v)
    return out


def chatter_and_noise(ds) -> dict:
    """How many runs count as chattering (``stability`` = 1), and how many of them have sensor noise.

    ``chattering_ratio`` (metrics.py) is the RMS of the second difference of tau_s over its RMS, after
    the transient: white measurement noise, passed to tau_s through the gains at every sample, raises it
    as switching does.  Returns counts and, when there are noise-free runs, their largest ratio.
    """
    chat = ds["stability"].values == 1
    noisy = noise_per_run(ds) > 0.0
    clean = ~noisy
    ratio = ds["chattering_ratio"].values.astype(float)
    clean_max = float(np.nanmax(ratio[clean])) if clean.any() and np.isfinite(ratio[clean]).any() else None
    return dict(n_chatter=int(chat.sum()), n_chatter_noisy=int((chat & noisy).sum()),
                n_noisy=int(noisy.sum()), n_clean=int(clean.sum()),
                n_chatter_clean=int((chat & clean).sum()), clean_max_ratio=clean_max,
                threshold=float(ds.attrs.get("chatter_threshold", float("nan"))))


def noise_note(ds) -> str:
    """One paragraph for a study summary when sensor noise is on: whether its chatter count is noise."""
    c = chatter_and_noise(ds)
    if c["n_noisy"] == 0 or c["n_chatter"] == 0:
        return ""
    what = (f"Sensor noise: {c['n_chatter_noisy']} of the {c['n_chatter']} runs counted as chatter have "
            f"measurement noise ({' / '.join(noise_keys(ds))} > 0; {c['n_noisy']} of "
            f"{ds.sizes['run']} runs do). ")
    if c["n_clean"]:
        what += (f"Of the {c['n_clean']} noise-free runs, {c['n_chatter_clean']} chatter (largest "
                 f"chattering_ratio {c['clean_max_ratio']:.3g}, threshold {c['threshold']:.3g}). ")
    if c["n_chatter_noisy"] == c["n_chatter"] and c["n_clean"]:
        what += ("So the chatter count here is entirely sensor noise, not switching: chattering_ratio "
                 "(RMS of the second difference of tau_s over RMS tau_s) counts white measurement noise "
                 "that the gains pass to tau_s at every sample.")
    else:
        what += ("chattering_ratio (RMS of the second difference of tau_s over RMS tau_s) counts white "
                 "measurement noise that the gains pass to tau_s as chattering too; rerun with "
                 + " ".join(f"--set {k}=0" for k in noise_keys(ds)) + " to tell switching from noise.")
    return what



def histograms_figure(ds, metrics=HEADLINE_METRICS):
    """Histograms of per-run metrics (diverged runs left out and counted in the title)."""
    from matplotlib.figure import Figure

    metrics = [m for m in metrics if m in ds]
    ncol = 3
    nrow = max(1, math.ceil(len(metrics) / ncol))
    fig = Figure(figsize=(4.0 * ncol, 3.0 * nrow), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    n_div = int(ds["diverged"].sum())
    n_chat = int((ds["stability"] == 1).sum())
    for ax, m in zip(axes, metrics, strict=False):
        v = ds[m].values.astype(float)
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=min(50, max(5, int(np.sqrt(v.size)))), color="C0", alpha=0.85)
        ax.set_xlabel(label(ds, m))
        ax.set_ylabel("runs [count]")
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    c = chatter_and_noise(ds)
    noise = ""
    if c["n_chatter"] and c["n_chatter_noisy"] == c["n_chatter"] and c["n_clean"]:
        noise = " (all with sensor noise; 0 of the noise-free runs)"
    elif c["n_chatter_noisy"]:
        noise = f" ({c['n_chatter_noisy']} with sensor noise)"
    fig.suptitle(f"{ds.attrs.get('kind', '')} of '{ds.attrs.get('scenario', '')}': {ds.sizes['run']} runs, "
                 f"{n_div} diverged, {n_chat} chatter{noise}")
    return fig, axes


def metric_vs_parameter_figure(ds, key, metrics=HEADLINE_METRICS[:4] + ("chattering_ratio",)):
    """Metrics against one swept or drawn parameter.  A sweep draws lines (one per value of a second
    grid key, if any); a Monte Carlo study draws a scatter.  Diverged runs: red marks on the x axis."""
    from matplotlib.figure import Figure

    metrics = [m for m in metrics if m in ds]
    fig = Figure(figsize=(4.0 * len(metrics), 3.3), layout="constrained")
    axes = fig.subplots(1, len(metrics), squeeze=False).ravel()
    x = ds[key].values
    numeric = np.issubdtype(x.dtype, np.number) and not np.issubdtype(x.dtype, np.bool_)
    xs = x.astype(float) if numeric else np.unique(x, return_inverse=True)[1].astype(float)
    params = json.loads(ds.attrs.get("parameters", "[]"))
    others = [p for p in params if p != key]
    div = ds["diverged"].values
    for ax, m in zip(axes, metrics, strict=False):
        y = ds[m].values.astype(float)
        if ds.attrs.get("kind") == "sweep" and len(others) == 1:
            other = ds[others[0]].values
            for ov in np.unique(other):
                sel = other == ov
                order = np.argsort(xs[sel])
                ax.plot(xs[sel][order], y[sel][order], "o-", ms=3, lw=1.2, label=f"{others[0]} = {ov}")
        elif ds.attrs.get("kind") == "sweep" and not others:
            order = np.argsort(xs)
            ax.plot(xs[order], y[order], "o-", ms=3, lw=1.2)
        else:
            ax.plot(xs, y, ".", ms=3, alpha=0.6)
        if div.any():
            ax.plot(xs[div], np.zeros(div.sum()), "x", color="C3", label="diverged")
        ax.set_xlabel(label(ds, key))
        ax.set_ylabel(label(ds, m))
        if numeric and np.all(xs > 0) and xs.max() / max(xs.min(), 1e-300) > 50:
            ax.set_xscale("log")
        if not numeric:
            labels = np.unique(x)
            ax.set_xticks(range(len(labels)), labels)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(fontsize=7)
    return fig, axes


def stability_map_figure(ds):
    """For a sweep over two keys: each grid cell smooth / chatters / diverges (``stability``),
    annotated with its chattering ratio."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    keys = json.loads(ds.attrs["parameters"])
    if ds.attrs.get("kind") != "sweep" or len(keys) != 2:
        raise ConfigError("a stability map needs a sweep over exactly two keys")
    kx, ky = keys[1], keys[0]
    xv, yv = list(dict.fromkeys(ds[kx].values.tolist())), list(dict.fromkeys(ds[ky].values.tolist()))
    grid = np.full((len(yv), len(xv)), np.nan)
    ratio = np.full_like(grid, np.nan)
    for r in range(ds.sizes["run"]):
        i, j = yv.index(ds[ky].values[r].item()), xv.index(ds[kx].values[r].item())
        grid[i, j] = ds["stability"].values[r]
        ratio[i, j] = ds["chattering_ratio"].values[r]
    fig = Figure(figsize=(1.0 + 0.9 * len(xv), 1.2 + 0.6 * len(yv)), layout="constrained")
    ax = fig.subplots()
    cmap = ListedColormap(["#4daf4a", "#ff9f1c", "#d62728", "#bdbdbd"])
    ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=3.5, origin="lower", aspect="auto")
    for i in range(len(yv)):
        for j in range(len(xv)):
            txt = ("div" if grid[i, j] == 2 else "?" if grid[i, j] == 3
                   else (f"{ratio[i, j]:.2g}" if np.isfinite(ratio[i, j]) else ""))
            ax.text(j, i, txt, ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(xv)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xv],
                  rotation=45)
    ax.set_yticks(range(len(yv)), [f"{v:g}" if isinstance(v, float) else str(v) for v in yv])
    ax.set_xlabel(label(ds, kx))
    ax.set_ylabel(label(ds, ky))
    thr = ds.attrs.get("chatter_threshold", float("nan"))
    ax.set_title(f"green smooth, orange chatters (chattering ratio > {thr:g}), red diverges, "
                 "grey unknown", fontsize=8)
    return fig, ax


VERDICT_COLOURS = ("#4daf4a", "#ff9f1c", "#d62728")      # stable, unstable, diverged (verdict 0, 1, 2)


def _tick(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def verdict_map_figure(ds, metrics: tuple[str, ...] = ("rms_pos_error_steady", "rms_force_error_steady")):
    """For a sweep over two or three keys: each grid cell's stability verdict (``verdict``: green
    stable, orange unstable -- a growing or sustained oscillation --, red diverged) annotated with the
    transparency numbers ``metrics`` (by default the RMS position error x_s - x_m [mm] over the RMS
    force error f_h - f_s [N], after the transient: a layer that keeps the loop stable by dissipating
    shows a small force error and a large position error), one panel per value of the first key when
    there are three (a passivity layer per panel, say)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    keys = json.loads(ds.attrs["parameters"])
    if ds.attrs.get("kind") != "sweep" or len(keys) not in (2, 3):
        raise ConfigError("a verdict map needs a sweep over two or three keys")
    missing = [v for v in ("verdict", *metrics) if v not in ds]
    if missing:
        raise ConfigError(f"a verdict map needs the study's {', '.join(map(repr, missing))} variables")
    panel_key = keys[0] if len(keys) == 3 else None
    ky, kx = keys[-2], keys[-1]
    values = {k: list(dict.fromkeys(ds[k].values.tolist())) for k in keys}
    panels = values[panel_key] if panel_key else [None]
    xv, yv = values[kx], values[ky]
    scales, shown = [], []
    for m in metrics:
        unit = unit_of(ds, m)
        scales.append(1e3 if unit == "m" else 1.0)
        shown.append(f"{m} [{'mm' if unit == 'm' else unit}]")
    fig = Figure(figsize=(0.6 + len(panels) * (0.75 + 0.8 * len(xv)), 1.7 + 0.5 * len(yv)),
                 layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharey=True, squeeze=False)[0])
    cmap = ListedColormap(VERDICT_COLOURS)
    for ax, pv in zip(axes, panels, strict=True):
        grid = np.full((len(yv), len(xv)), np.nan)
        val = np.full((len(metrics), len(yv), len(xv)), np.nan)
        for r in range(ds.sizes["run"]):
            if panel_key is not None and ds[panel_key].values[r].item() != pv:
                continue
            i, j = yv.index(ds[ky].values[r].item()), xv.index(ds[kx].values[r].item())
            grid[i, j] = ds["verdict"].values[r]
            for m, (name, sc) in enumerate(zip(metrics, scales, strict=True)):
                val[m, i, j] = ds[name].values[r] * sc
        ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=2.5, origin="lower", aspect="auto")
        for i in range(len(yv)):
            for j in range(len(xv)):
                txt = "div" if grid[i, j] == 2 else " / ".join(
                    "-" if not np.isfinite(v) else f"{v:.0f}" if abs(v) >= 10 else f"{v:.2g}"
                    for v in val[:, i, j])
                ax.text(j, i, txt, ha="center", va="center", fontsize=6)
        ax.set_xticks(range(len(xv)), [_tick(v) for v in xv], rotation=45)
        ax.set_yticks(range(len(yv)), [_tick(v) for v in yv])
        ax.set_xlabel(label(ds, kx))
        if panel_key is not None:
            ax.set_title(f"{panel_key.split('.')[-1]} = {_tick(pv)}", fontsize=9)
    axes[0].set_ylabel(label(ds, ky))
    fig.suptitle("green stable, orange unstable (oscillates), red diverged; in each cell: "
                 + " / ".join(shown), fontsize=8)
    return fig, axes


def write_figures(ds, out: Path) -> list[str]:
    """Write the summary figures of a study into ``out``; returns the file names."""
    names = []
    fig, _ = histograms_figure(ds)
    save_figure(out / "histograms.png", fig)
    names.append("histograms.png")
    for key in json.loads(ds.attrs.get("parameters", "[]")):
        if key == "sim.seed":
            continue
        fig, _ = metric_vs_parameter_figure(ds, key)
        fname = "metric_vs_" + "".join(c if c.isalnum() or c in "._-" else "_" for c in key) + ".png"
        save_figure(out / fname, fig)
        names.append(fname)
    n_keys = len(json.loads(ds.attrs["parameters"])) if ds.attrs.get("kind") == "sweep" else 0
    if n_keys == 2:
        fig, _ = stability_map_figure(ds)
        save_figure(out / "stability_map.png", fig)
        names.append("stability_map.png")
    if n_keys in (2, 3) and all(v in ds for v in ("verdict", "rms_pos_error_steady",
                                                  "rms_force_error_steady")):
        fig, _ = verdict_map_figure(ds)
        save_figure(out / "verdict_map.png", fig)
        names.append("verdict_map.png")
    return names

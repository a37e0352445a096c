"""``uwteleop sweep FILE.toml`` and ``uwteleop montecarlo FILE.toml``: study files, summary plots.

A study file is TOML (``examples/study-*.toml``; ``docs/studies.md``)::

    [study]
    scenario = "contact"        # base scenario (uwteleop scenarios; 1-DOF or n-DOF, "alpha3-contact")
    n = 1000                    # montecarlo: number of runs (> 0)
    seed = 1                    # montecarlo: seed of every draw (>= 0)
    log = 4                     # optional: keep trajectories of the first N runs (or a list, or true)
    chunk_size = 512            # optional: runs per chunk (one batched engine call, one Dask task)
    retries = 1                 # optional: extra attempts of a chunk that raised
    chatter_threshold = 0.025   # optional: chattering_ratio above it counts as chattering
    noise_seeds = true          # optional, montecarlo: one measurement-noise seed per run

    [config]                    # optional: fixed overrides of the scenario, for every run
    "sim.t_final" = 10.0        #   (dotted keys, or nested tables [config.sim])

    [grid]                      # sweep: values per key; several keys = their product
    "asmc.K_d" = [50, 100, 200]
    "asmc.Gamma[2]" = [1000, 2000]

    [distributions]             # montecarlo: one distribution per key
    "slave.m_ad_amp" = ["uniform", 2.5, 7.5]
    "environment.k_e" = ["loguniform", 300, 3000]
    "sim.noise_f" = ["normal", 0.5, 0.1]
    "slave.disturbance" = ["choice", ["force", "damping"]]

Keys need quotes when they hold a dot (``"asmc.K_d"``); an unquoted ``asmc.K_d`` is TOML for a nested
table and is read the same.  The output folder (``--out``, default ``studies/<file stem>``) gets
``study.nc`` (the Dataset), ``runs.csv`` (one row per run), ``study.json`` (the manifest),
``chunks/`` (for ``--resume``) and the figures: ``histograms.png``, ``metric_vs_<key>.png`` per
swept or drawn key, ``stability_map.png`` for a two-key sweep, ``verdict_map.png`` for a two- or three-key
sweep.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io.files import atomic_write_text
from ..config import parse_assignment, read_toml
from .api import montecarlo, sweep
from .dataset import save_study, study_table
from .errors import StudyError
from .figures import HEADLINE_METRICS, noise_note, unit_of, write_figures  # noqa: F401

__all__ = ["add_subcommands", "read_study_file"]

_STUDY_KEYS = {
    "sweep": {"kind", "scenario", "log", "chunk_size", "retries", "chatter_threshold", "name"},
    "montecarlo": {"kind", "scenario", "n", "seed", "log", "chunk_size", "retries",
                   "chatter_threshold", "noise_seeds", "name"},
}


# --------------------------------------------------------------------------------------------------
# Study files
# --------------------------------------------------------------------------------------------------
def _flatten(table: dict, where: str, leaf) -> dict:
    """{"asmc": {"K_d": v}} and {"asmc.K_d": v} -> {"asmc.K_d": v}; ``leaf(v)`` says what a value is."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and not leaf(v):
            for k2, v2 in v.items():
                if isinstance(v2, dict):
                    raise ConfigError(f"[{where}] {k}.{k2}: too deeply nested; write \"section.key\" = ...")
                out[f"{k}.{k2}"] = v2
        else:
            out[k] = v
    return out


def read_study_file(path, kind: str) -> dict:
    """Read a study TOML file into the keyword arguments of :func:`uwteleop.sweep` / ``montecarlo``.

    Returns a dict with ``base_scenario``, ``grid`` or ``distributions`` (and ``n``, ``seed``),
    ``overrides`` and the optional study settings.
    """
    path = Path(path)
    d = read_toml(path, "study file")
    allowed_tables = {"study", "config", "grid" if kind == "sweep" else "distributions"}
    for k in d:
        if k not in allowed_tables:
            raise ConfigError(f"study file {str(path)!r}: unknown table [{k}] for a {kind}; allowed: "
                              + ", ".join(f"[{t}]" for t in sorted(allowed_tables)))
    study = d.get("study", {})
    if not isinstance(study, dict):
        raise ConfigError(f"study file {str(path)!r}: [study] must be a table")
    for k in study:
        if k not in _STUDY_KEYS[kind]:
            raise ConfigError(f"study file {str(path)!r}: unknown key study.{k} for a {kind}; allowed: "
                              + ", ".join(sorted(_STUDY_KEYS[kind])))
    if study.get("kind", kind) != kind:
        raise ConfigError(f"study file {str(path)!r} is a {study['kind']!r} study; run it with "
                          f"`uwteleop {study['kind']}`")
    if "scenario" not in study:
        raise ConfigError(f"study file {str(path)!r}: [study] needs scenario = \"...\" "
                          "(see `uwteleop scenarios`)")
    out = dict(base_scenario=study["scenario"],
               overrides=_flatten(d.get("config", {}), "config", lambda v: False))
    for k in ("log", "chunk_size", "retries", "chatter_threshold"):
        if k in study:
            out[k] = study[k]
    if kind == "sweep":
        if "grid" not in d:
            raise ConfigError(f"study file {str(path)!r}: a sweep needs a [grid] table of key = [values]")
        out["grid"] = _flatten(d["grid"], "grid", lambda v: False)
    else:
        if "distributions" not in d:
            raise ConfigError(f"study file {str(path)!r}: a montecarlo study needs a [distributions] table")
        for k in ("n", "seed"):
            if k not in study:
                raise ConfigError(f"study file {str(path)!r}: [study] needs {k} = ... for a montecarlo study")
        out["n"], out["seed"] = study["n"], study["seed"]
        if "noise_seeds" in study:
            out["noise_seeds"] = study["noise_seeds"]
        out["distributions"] = _flatten(d["distributions"], "distributions", lambda v: False)
    return out


# --------------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------------
def _summary(ds) -> str:
    from ..io.report import markdown_table

    n = ds.sizes["run"]
    n_unknown = int((ds["stability"] == 3).sum())
    lines = [f"{n} runs: {int((ds['stability'] == 0).sum())} smooth, "
             f"{int((ds['stability'] == 1).sum())} chatter, {int(ds['diverged'].sum())} diverged"
             + (f", {n_unknown} unknown (chattering ratio undefined)" if n_unknown else "")
             + (f"; verdict: {int((ds['verdict'] == 1).sum())} unstable (growing oscillation)"
                if "verdict" in ds else ""), ""]
    note = noise_note(ds)
    if note:
        lines += [note, ""]
    rows = []
    for m in HEADLINE_METRICS:
        v = ds[m].values.astype(float)
        v = v[np.isfinite(v)]
        if v.size:
            q = np.quantile(v, [0.5, 0.05, 0.95])
            rows.append([m, unit_of(ds, m) or "-", *(f"{x:.4g}" for x in (*q, v.max()))])
    lines.append(markdown_table(["metric", "unit", "median", "5 %", "95 %", "max"], rows,
                                numeric=[False, False, True, True, True, True]).rstrip("\n"))
    return "\n".join(lines)


def _failure_line(exc: StudyError, out: Path) -> str:
    """One line for a study whose chunks failed; the details go to ``failures.json``."""
    import json

    from ..io.run_files import strict_json

    f0 = exc.failures[0]
    atomic_write_text(out / "failures.json", json.dumps(
        strict_json([{k: v for k, v in f.items()} for f in exc.failures]), indent=1) + "\n")
    from .errors import _short

    first = " ".join(str(f0["error"]).split())[:200]
    params = ", ".join(f"{k}={_short(v)}" for k, v in f0["parameters"].items())
    return (f"{len(exc.failures)} chunk(s) of the study failed (first: chunk {f0['chunk']}, runs "
            f"{f0['runs'][0]}..{f0['runs'][1]}; {params}: {first}); details in {out / 'failures.json'}")


def _handler(kind: str):
    def handler(args) -> int:
        from .._extras import require
        from ..cli.run import budget_of

        require("studies", f"uwteleop {kind}")
        spec = read_study_file(args.file, kind)
        for s in args.set or []:
            k, v = parse_assignment(s)
            spec["overrides"][k] = v
        if kind == "montecarlo":
            if args.n is not None:
                spec["n"] = args.n
            if args.seed is not None:
                spec["seed"] = args.seed
        if args.chunk_size is not None:
            spec["chunk_size"] = args.chunk_size
        out = Path(args.out) if args.out else Path("studies") / Path(args.file).stem
        fn = sweep if kind == "sweep" else montecarlo
        # nothing is deleted here: run_study validates everything first, then --force deletes only
        # what an earlier study command wrote (the folder's manifest)
        t0 = time.perf_counter()
        try:
            ds = fn(**spec, scheduler=args.scheduler, workers=args.workers, out=out,
                    resume=args.resume, force=args.force, progress=not args.quiet,
                    timeout=args.timeout, max_memory=budget_of(args))
        except StudyError as exc:
            line = _failure_line(exc, out)
            if exc.partial is not None and exc.partial.sizes["run"]:
                save_study(exc.partial, out / "partial.nc")
                line += (f"; the {exc.partial.sizes['run']} finished runs are in {out / 'partial.nc'}, "
                         "fix the cause and rerun with --resume")
            print(f"error: {line}", file=sys.stderr)
            return 1
        wall = time.perf_counter() - t0
        atomic_write_text(out / "runs.csv", study_table(ds).to_csv())
        figs = [] if args.no_plots else write_figures(ds, out)
        summary = _summary(ds)
        atomic_write_text(out / "summary.md", summary + "\n")
        print(summary)
        print(f"\n{ds.sizes['run']} runs in {wall:.1f} s -> {out / 'study.nc'}, runs.csv"
              + (", " + ", ".join(figs) if figs else ""))
        return 0

    return handler


class _DefaultsHelp(argparse.HelpFormatter):
    """Help that names an option's default where it has one worth saying: not for a flag (False),
    an option whose absence means "from the file" or "the usual" (None), or a help text that says its
    default itself."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.default in (None, False, argparse.SUPPRESS) or "default" in text
                or action.option_strings == []):
            return text
        return f"{text} (default: {action.default})"


def add_subcommands(subparsers) -> None:
    """Add ``sweep FILE.toml`` and ``montecarlo FILE.toml`` to an argparse subparsers object."""
    for kind, help_text in (("sweep", "parameter sweep from a study TOML file"),
                            ("montecarlo", "Monte Carlo study from a study TOML file")):
        if kind in getattr(subparsers, "choices", {}):
            continue
        p = subparsers.add_parser(kind, help=help_text, description=help_text + " (docs/studies.md)",
                                  formatter_class=_DefaultsHelp)
        p.add_argument("file", metavar="FILE.toml", help="the study file")
        p.add_argument("--scheduler", metavar="ADDR", default=None,
                       help="Dask scheduler address (tcp://host:8786), or 'local' for a LocalCluster")
        p.add_argument("--timeout", type=float, default=5.0, metavar="S",
                       help="seconds to wait for the scheduler at --scheduler")
        p.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run on a Dask LocalCluster of N worker processes (default: in this process)")
        p.add_argument("--out", metavar="DIR", default=None, help="output folder (default studies/STEM)")
        p.add_argument("--force", action="store_true",
                       help="start again in a non-empty output folder (deletes only the files uwteleop "
                            "wrote there, as its manifest lists them)")
        p.add_argument("--resume", action="store_true",
                       help="continue the same study in --out from the chunks already on disk")
        p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                       help="runs per chunk (default: the file's chunk_size, else chosen from n and "
                            "the workers)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="fixed config override for every run (repeatable)")
        if kind == "montecarlo":
            p.add_argument("--n", type=int, default=None, help="number of runs (default: the file's n)")
            p.add_argument("--seed", type=int, default=None, help="seed (default: the file's seed)")
        p.add_argument("--no-plots", action="store_true", help="skip the figures")
        p.add_argument("--max-memory", metavar="SIZE", default=None,
                       help="refuse a study whose estimated peak memory exceeds SIZE (8G, 512MiB; "
                            "default: half of this machine's memory)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.set_defaults(func=_handler(kind))

"""The study's dataset: chunks merged in run order into one labelled ``xarray.Dataset``; saved and
loaded as NetCDF; views of it (a table of runs, a sweep's grid, the Config of one run)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..engine import log as L
from .._version import __version__
from ..errors import ConfigError
from ..provenance import versions
from ..io.files import atomic_write_bytes, check_data_file
from .._extras import require
from ..config.kinds import config_class
from . import members
from .keys import config_for, parse_key

if TYPE_CHECKING:                  # specs imports chunks: the annotation only
    from .specs import StudySpec

__all__ = ["CHATTER_THRESHOLD", "RESULT_VARS", "merge_chunks", "save_study", "load_study", "study_table",
           "run_config", "grid_view"]

CHATTER_THRESHOLD = 0.025   # chattering_ratio above this counts as chattering (see docs/studies.md)
RESULT_VARS = ("diverged", "divergence_t", "divergence_signal", "divergence_value", "n_logged",
               "stability", "verdict")
# the ``verdict`` variable's codes (uwteleop.analysis.verdict.VERDICTS, in this order)
VERDICT_CODES_TEXT = ("0 stable, 1 unstable (a growing or sustained oscillation, or a joint oscillating "
                      "beyond its velocity limit), 2 diverged")


def merge_chunks(spec: StudySpec, chunks: list[dict], chatter_threshold: float):
    """The chunks' results (in run order) as the study's Dataset (see :mod:`uwteleop.study`), with
    ``stability`` classified by ``chatter_threshold``."""
    import xarray as xr



    if chunks:
        runs = np.concatenate([np.arange(c["start"], c["stop"]) for c in chunks])
    else:
        runs = np.zeros(0, dtype=np.int64)

    def cat(get):
        return np.concatenate([get(c) for c in chunks]) if chunks else np.zeros(0)

    data = {}
    for k, v in spec.params.items():
        data[k] = ("run", v[runs])
    metric_names = members.metric_names(spec.family, chunks)
    for k in metric_names:
        data[k] = ("run", cat(lambda c, k=k: c["metrics"].get(k, np.full(c["stop"] - c["start"], np.nan)))
                   .astype(float))
    diverged = cat(lambda c: c["diverged"]).astype(bool)
    data["diverged"] = ("run", diverged)
    data["divergence_t"] = ("run", cat(lambda c: c["divergence_t"]).astype(float))
    data["divergence_signal"] = ("run", cat(lambda c: c["divergence_signal"]).astype(str))
    data["divergence_value"] = ("run", cat(lambda c: c["divergence_value"]).astype(float))
    data["n_logged"] = ("run", cat(lambda c: c["n_logged"]).astype(np.int64))
    ratio = data["chattering_ratio"][1]
    with np.errstate(invalid="ignore"):
        chat = ratio > chatter_threshold
    # a run whose chattering indicator is undefined (NaN) is "unknown", never "smooth"
    data["stability"] = ("run", np.where(diverged, 2, np.where(~np.isfinite(ratio), 3,
                                                               np.where(chat, 1, 0))).astype(np.int8))
    # the stability verdict per run (uwteleop.analysis.verdict): diverged outranks a growing oscillation
    unstable = data["verdict_unstable"][1] if "verdict_unstable" in data else np.zeros(runs.size)
    data["verdict"] = ("run", np.where(diverged, 2, np.where(unstable >= 1.0, 1, 0)).astype(np.int8))
    coords = {"run": runs.astype(np.int64)}
    logged = [c for c in chunks if "logs" in c]
    if logged:
        rows = max(c["logs"].shape[1] for c in logged)
        # the signals: the union of the chunks' (in order; a 1-DOF study's are the engine's log)
        signals = list(dict.fromkeys(str(x) for c in logged for x in c.get("log_signals", L.LOG_NAMES)))
        arrs = []
        for c in logged:
            a = np.full((c["logs"].shape[0], rows, len(signals)), np.nan)
            cols = [signals.index(str(x)) for x in c.get("log_signals", L.LOG_NAMES)]
            a[:, :c["logs"].shape[1], cols] = c["logs"]
            arrs.append(a)
        data["trajectory"] = (("logged_run", "sample", "signal"), np.concatenate(arrs))
        coords["logged_run"] = np.concatenate([c["log_runs"] for c in logged])
        coords["sample"] = np.arange(rows)
        coords["signal"] = np.array(signals, dtype=str)
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        kind=spec.kind, family=spec.family, scenario=spec.scenario, base_config=spec.base.to_toml(),
        n_runs=spec.n_runs, seed=-1 if spec.seed is None else spec.seed,
        parameters=json.dumps(list(spec.params)), metric_names=json.dumps(metric_names),
        chatter_threshold=float(chatter_threshold), uwteleop_version=__version__,
        # the process that merged the chunks (a remote cluster's workers are not asked); the same keys
        # whatever this process imported before (installed versions), so a study's dataset is the same
        # computed in-process, on a LocalCluster or resumed
        versions=json.dumps(versions(optional=(), installed=(
            "xarray", "h5netcdf", "dask", "distributed",
            *(("pinocchio",) if spec.family == "ndof" else ())))),
        stability_codes="0 smooth, 1 chatters (chattering_ratio > chatter_threshold), 2 diverges, "
                        "3 unknown (chattering_ratio undefined)",
        verdict_codes=VERDICT_CODES_TEXT,
    )
    ds.attrs["grid" if spec.kind == "sweep" else "distributions"] = json.dumps(spec.description)
    cls = type(spec.base)
    units = {k: cls.describe(parse_key(k, cls)[0])["unit"] for k in spec.params}
    for k, u in units.items():
        ds[k].attrs["units"] = u
    for k in metric_names:
        ds[k].attrs["units"] = members.metric_unit(spec.family, k, metric_names)
    ds["divergence_t"].attrs["units"] = "s"
    return ds


def save_study(ds, path) -> Path:
    """Write a study Dataset to NetCDF (h5netcdf engine), atomically."""
    import dask

    path = Path(path)
    buf = io.BytesIO()
    # the data are in memory: no dask scheduler (an active distributed Client would make xarray ask
    # it for a write lock named after the buffer)
    with dask.config.set(scheduler="synchronous"):
        ds.to_netcdf(buf, engine="h5netcdf")
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_study(path, _source=None):
    """Read a study saved by :func:`save_study` (or by ``out=``) into memory.  ``_source``: its bytes
    as a binary file object, read already by the folder rules (``uwteleop report``); errors name
    ``path``."""
    require("studies", "uwteleop.study.load_study")
    import xarray as xr

    from ..errors import DataFileError

    path = Path(path)
    if _source is None:
        if path.is_dir():
            path = path / "study.nc"
        check_data_file(path)
    try:
        with xr.open_dataset(path if _source is None else _source, engine="h5netcdf") as ds:
            ds = ds.load()
    except Exception as exc:  # noqa: BLE001 - h5py/xarray raise many types for a bad file
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise DataFileError(path, f"not a readable study NetCDF file ({type(exc).__name__}: "
                                  f"{first[:200]})") from None
    need = {"kind", "parameters", "base_config"} - set(ds.attrs)
    if need or "run" not in ds.dims:
        raise DataFileError(path, "a NetCDF file, but not a uwteleop study (no "
                                  f"{', '.join(sorted(need)) or 'run dimension'})")
    return ds


def study_table(ds):
    """One row per run (pandas DataFrame): parameters, metrics, divergence; no trajectories."""
    keep = [v for v in ds.data_vars if "run" in ds[v].dims and ds[v].dims == ("run",)]
    return ds[keep].to_dataframe()


def run_config(ds, run: int):
    """The configuration of one run of a study Dataset (its base config and its parameters): a 1-DOF
    Config (re-simulate it with ``uwteleop.simulate(run_config(ds, r))``) or, for an n-DOF study
    (``attrs["family"] == "ndof"``), an NdofConfig (``uwteleop.ndof.simulate_config(run_config(ds, r))``)
    to get the full trajectory of an interesting run."""
    import tomllib

    family = str(ds.attrs.get("family", "1dof"))
    base = config_class(family).from_dict(tomllib.loads(ds.attrs["base_config"]))
    keys = json.loads(ds.attrs["parameters"])
    try:
        row = {k: ds[k].sel(run=run).values.item() for k in keys}
    except KeyError:
        raise ConfigError(f"run {run!r} is not in this study (runs {int(ds.run.min())} .. "
                          f"{int(ds.run.max())})") from None
    return config_for(base, row)


def grid_view(ds):
    """A sweep's Dataset with the grid keys as dimensions (``ds.sel({"asmc.K_d": 100})`` ...)."""
    if ds.attrs.get("kind") != "sweep":
        raise ConfigError("grid_view needs a sweep's dataset")
    keys = json.loads(ds.attrs["parameters"])
    table = ds[[v for v in ds.data_vars if ds[v].dims == ("run",)]]
    return table.set_index(run=keys).unstack("run")

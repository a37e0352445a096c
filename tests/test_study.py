"""Sweeps and Monte Carlo: the dataset, seeds, the Dask path, failures, resume, bad input."""

from __future__ import annotations

import json
import math
import time
import warnings

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import uwteleop
from uwteleop.analysis.metrics import SCALAR_METRICS
from uwteleop.scenarios import get_scenario
from uwteleop.study import (StudyError, grid_view, load_study, montecarlo, run_config, study_table,
                            sweep)

T_SHORT = {"sim.t_final": 1.5}          # short runs keep the suite fast; the engine is the same
# a Dask cluster on loopback (its scheduler and workers listen on sockets): bounded like the sites
pytestmark = pytest.mark.timeout(300)
DIST = {"slave.m_ad_amp": ("uniform", 2.5, 7.5), "environment.k_e": ("loguniform", 300.0, 3000.0),
        "sim.noise_x": ("choice", [0.0, 1e-4]), "slave.disturbance": ("choice", ["force", "damping"])}


@pytest.fixture(scope="module")
def client():
    """One 2-worker LocalCluster for the module (start-up costs seconds)."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    cl = distributed.Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture(scope="module")
def mc_local():
    return montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5,
                      log=[2, 17])


def test_montecarlo_dataset_layout(mc_local):
    ds = mc_local
    assert ds.sizes["run"] == 24
    assert list(ds.run.values) == list(range(24))
    for k in [*DIST, "sim.seed", *SCALAR_METRICS, "diverged", "divergence_t", "stability"]:
        assert k in ds and ds[k].dims == ("run",), k
    lo, hi = ds["slave.m_ad_amp"].min(), ds["slave.m_ad_amp"].max()
    assert 2.5 <= lo and hi <= 7.5
    assert set(ds["slave.disturbance"].values) <= {"force", "damping"}
    assert ds["trajectory"].dims == ("logged_run", "sample", "signal")
    assert list(ds.logged_run.values) == [2, 17]
    assert json.loads(ds.attrs["parameters"]) == [*DIST, "sim.seed"]
    assert len(np.unique(ds["sim.seed"].values)) == 24


def test_each_run_is_the_single_simulation_of_its_draws(mc_local):
    ds = mc_local
    base = get_scenario("intermittent").config().with_overrides(T_SHORT)
    for r in (0, 2, 17, 23):
        ov = {k: ds[k].values[r].item() for k in json.loads(ds.attrs["parameters"])}
        assert run_config(ds, r) == base.with_overrides(ov)
        traj = uwteleop.simulate(base.with_overrides(ov))
        for k in ("rms_pos_error", "max_force_error_steady", "chattering_tau_s", "peak_u_m"):
            assert ds[k].values[r] == traj.metrics[k], (r, k)
        if r in (2, 17):
            logged = ds["trajectory"].sel(logged_run=r)
            for name in ("x_m", "x_s", "f_s", "tau_s"):
                assert np.array_equal(logged.sel(signal=name).values, traj[name]), name


def test_seeds_reproduce_and_differ(mc_local):
    again = montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=11,
                       log=[2, 17])
    xr.testing.assert_identical(again, mc_local)           # any chunk size
    other = montecarlo("intermittent", DIST, n=24, seed=8, overrides=T_SHORT, chunk_size=5)
    assert not np.array_equal(other["slave.m_ad_amp"], mc_local["slave.m_ad_amp"])
    # adding a key does not change the draws of the others (one stream per key)
    more = montecarlo("intermittent", {**DIST, "asmc.K_d": ("normal", 100.0, 10.0)}, n=24, seed=7,
                      overrides=T_SHORT)
    assert np.array_equal(more["slave.m_ad_amp"], mc_local["slave.m_ad_amp"])


def test_dask_local_cluster_gives_the_same_dataset(mc_local, client):
    ds = montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5, log=[2, 17],
                    scheduler=client)
    xr.testing.assert_identical(ds, mc_local)


def test_sweep_over_one_key_changes_only_that_key():
    values = [2.5, 5.0, 7.5]
    ds = sweep("contact", {"slave.m_ad_amp": values}, overrides=T_SHORT, log=True)
    assert list(ds["slave.m_ad_amp"].values) == values
    assert json.loads(ds.attrs["parameters"]) == ["slave.m_ad_amp"]
    base = get_scenario("contact").config().with_overrides(T_SHORT)
    for r, v in enumerate(values):
        traj = uwteleop.simulate(base.with_overrides({"slave.m_ad_amp": v}))
        tr = ds["trajectory"].sel(logged_run=r)
        for name in traj.names[1:]:
            assert np.array_equal(tr.sel(signal=name).values, traj[name]), name
        # the logged added mass is the only time signal that moved
        assert np.array_equal(tr.sel(signal="d").values, ds["trajectory"].sel(logged_run=0,
                                                                                signal="d").values)


def test_grid_is_the_product_and_unstacks():
    grid = {"asmc.K_d": [50.0, 100.0, 200.0], "asmc.Gamma[2]": [1000.0, 2000.0]}
    ds = sweep("free", grid, overrides=T_SHORT)
    assert ds.sizes["run"] == 6
    assert list(ds["asmc.K_d"].values) == [50.0, 50.0, 100.0, 100.0, 200.0, 200.0]
    assert list(ds["asmc.Gamma[2]"].values) == [1000.0, 2000.0] * 3
    g = grid_view(ds)
    assert g["rms_pos_error"].shape == (3, 2)
    assert float(g["rms_pos_error"].sel({"asmc.K_d": 100.0, "asmc.Gamma[2]": 2000.0})) == \
        float(ds["rms_pos_error"][3])


def test_diverging_run_is_flagged_in_the_dataset():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = sweep("intermittent", {"asmc.K_d": [100.0, 5000.0, 150.0]}, overrides=T_SHORT)
    assert list(ds["diverged"].values) == [False, True, False]
    assert all(math.isnan(float(ds[k][1])) for k in SCALAR_METRICS)
    assert ds["divergence_signal"].values[1] in ("x_m", "v_m", "x_s", "v_s", "u_m", "tau_s")
    assert 0 < float(ds["divergence_t"][1]) < 1.5
    assert ds["stability"].values[1] == 2
    assert np.isfinite(ds["rms_pos_error"].values[[0, 2]]).all()
    with pytest.raises(uwteleop.SimulationDiverged) as err, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        uwteleop.simulate(get_scenario("intermittent").config().with_overrides(
            {**T_SHORT, "asmc.K_d": 5000.0}))
    assert float(ds["divergence_t"][1]) == err.value.t
    assert ds["divergence_signal"].values[1] == err.value.signal


# the combination T = 2.5 ms with tau_c = 4 ms breaks tau_c >= 2 T; each value alone is valid
BAD_COMBINATION = {"sim.T": [0.001, 0.0025], "dob.tau_c": [0.005, 0.004]}


def test_failing_chunk_is_reported_with_its_parameters():
    with pytest.raises(StudyError) as err:
        sweep("free", BAD_COMBINATION, overrides=T_SHORT, chunk_size=1)
    (f,) = err.value.failures
    assert f["chunk"] == 3 and f["runs"] == (3, 3)
    assert f["parameters"] == {"sim.T": [0.0025], "dob.tau_c": [0.004]}
    assert "dob.tau_c" in f["error"] and "sim.T=[0.0025]" in str(err.value)
    assert list(err.value.partial.run.values) == [0, 1, 2]       # the others are kept


def test_failing_chunk_on_dask_is_retried_and_reported(client):
    with pytest.raises(StudyError) as err:
        sweep("free", BAD_COMBINATION, overrides=T_SHORT, chunk_size=2, scheduler=client, retries=1)
    (f,) = err.value.failures
    assert f["runs"] == (2, 3)
    assert f["parameters"]["sim.T"] == [0.0025, 0.0025]
    assert list(err.value.partial.run.values) == [0, 1]


def test_netcdf_round_trip_pandas_and_resume(tmp_path, mc_local):
    out = tmp_path / "mc"
    ds = montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5,
                    log=[2, 17], out=out)
    back = load_study(out / "study.nc")
    xr.testing.assert_identical(back, mc_local)
    df = study_table(back)
    assert isinstance(df, pd.DataFrame) and len(df) == 24 and "rms_pos_error" in df
    # an existing study folder is not overwritten by accident
    with pytest.raises(uwteleop.ConfigError, match="not empty"):
        montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5, out=out)
    # resume: lose two chunks, keep the others untouched, get the same study
    chunks = sorted((out / "chunks").glob("chunk_*.npz"))
    assert len(chunks) == 5
    chunks[1].unlink()
    chunks[3].unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in chunks if p.exists()}
    time.sleep(0.01)
    again = montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5,
                       log=[2, 17], out=out, resume=True)
    xr.testing.assert_identical(again, ds)
    assert {p.name: p.stat().st_mtime_ns for p in chunks if p.name in kept} == kept
    # another study does not resume in the folder; force starts it again
    with pytest.raises(uwteleop.ConfigError, match="different study"):
        montecarlo("intermittent", DIST, n=24, seed=8, overrides=T_SHORT, out=out, resume=True)
    (out / "notes.txt").write_text("mine")
    montecarlo("intermittent", DIST, n=3, seed=8, overrides=T_SHORT, out=out, force=True)
    assert load_study(out).sizes["run"] == 3
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 1
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("call, match", [
    (lambda: sweep("free", {}), "grid is empty"),
    (lambda: sweep("free", {"asmc.K_d": []}), "is empty"),
    (lambda: sweep("free", {"asmc.K_dd": [1.0]}), "unknown key asmc.K_dd"),
    (lambda: sweep("free", {"nosuch.key": [1.0]}), "unknown section"),
    (lambda: sweep("free", {"asmc.K_d": [-1.0]}), "asmc.K_d = -1.0"),
    (lambda: sweep("free", {"asmc.Gamma": [1.0]}), r"asmc.Gamma\[0\]"),
    (lambda: sweep("free", {"asmc.Gamma[3]": [1.0]}), "component index"),
    (lambda: sweep("nosuch", {"asmc.K_d": [1.0]}), "unknown scenario"),
    (lambda: montecarlo("free", {"asmc.K_d": ("normal", 100.0, -1.0)}, 10, 0), "sigma"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 200.0, 100.0)}, 10, 0), "low = 200.0 > high"),
    (lambda: montecarlo("free", {"asmc.K_d": ("loguniform", 0.0, 100.0)}, 10, 0), "must be > 0"),
    (lambda: montecarlo("free", {"asmc.K_d": ("gamma", 1.0, 2.0)}, 10, 0), "unknown 'gamma'"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 1.0)}, 10, 0), "takes 2 numbers"),
    (lambda: montecarlo("free", {"asmc.K_d": ("choice", [])}, 10, 0), "at least one value"),
    (lambda: montecarlo("free", {"slave.disturbance": ("uniform", 0.0, 1.0)}, 10, 0), "choice"),
    (lambda: montecarlo("free", {"slave.disturbance": ("choice", ["force", "wind"])}, 10, 0),
     "must be one of"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 1.0, 2.0)}, 0, 0), "n = 0"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 1.0, 2.0)}, -5, 0), "n = -5"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 1.0, 2.0)}, 10, -1), "seed"),
    (lambda: montecarlo("free", {"slave.m_s": ("normal", 1.0, 5.0)}, 50, 0), "slave.m_s"),
    (lambda: montecarlo("free", {"asmc.K_d": ("uniform", 1.0, 2.0)}, 3000, 0, log=True), "GB"),
    (lambda: sweep("free", {"asmc.K_d": [1.0]}, log=[5]), "run indices"),
    (lambda: sweep("free", {"asmc.K_d": [1.0]}, resume=True), "resume needs out"),
])
def test_bad_input(call, match):
    with pytest.raises(uwteleop.ConfigError, match=match):
        call()


@pytest.mark.parametrize("address", ["notanaddress", "foo://bar:1", "tcp://"])
def test_malformed_scheduler_address(address):
    with pytest.raises(uwteleop.ConfigError, match="not a valid address"):
        sweep("free", {"asmc.K_d": [100.0]}, overrides=T_SHORT, scheduler=address, timeout=1.0)


def test_existing_cluster_by_address(client, mc_local):
    ds = montecarlo("intermittent", DIST, n=24, seed=7, overrides=T_SHORT, chunk_size=5, log=[2, 17],
                    scheduler=client.scheduler.address)
    xr.testing.assert_identical(ds, mc_local)


def test_unreachable_scheduler_fails_fast():
    t0 = time.perf_counter()
    with pytest.raises(uwteleop.ConfigError, match="cannot reach the Dask scheduler"):
        sweep("free", {"asmc.K_d": [100.0]}, overrides=T_SHORT, scheduler="tcp://127.0.0.1:9",
              timeout=1.0)
    assert time.perf_counter() - t0 < 30       # a clear error, not a hang


def test_run_configs_equal_with_overrides():
    """The study builds run configs section by section; they equal Config.with_overrides."""
    from uwteleop.study.keys import config_for as _config_for
    from uwteleop.study.keys import overrides_for as _overrides
    from uwteleop.study.keys import python_scalar as _python

    base = get_scenario("intermittent").config()
    rows = [{"asmc.K_d": 80.0, "asmc.Gamma[2]": 900.0, "asmc.Gamma[0]": 3.0,
             "slave.disturbance": "damping"},
            {"sim.seed": np.int64(5), "sim.noise_x": np.float64(1e-4),
             "environment.enabled": np.bool_(False)},
            {"dob.tau_c": 0.004}]
    for row in rows:
        plain = {k: _python(v) for k, v in row.items()}
        assert _config_for(base, row) == base.with_overrides(_overrides(base, plain))
    # the channel's shorthands too: a study over the acoustic range moves the delays (it did not:
    # every range of examples/study-link-map.toml gave one and the same run)
    acoustic = base.with_overrides({"channel.preset": "acoustic"})
    for row in ({"channel.range": 100.0}, {"channel.range": 300.0, "channel.loss": 0.3},
                {"channel.sound_speed": 1000.0, "channel.passivity": "mmt"}, {"channel.delay_fwd": 0.2}):
        cfg = _config_for(acoustic, row)
        assert cfg == acoustic.with_overrides(row)
    assert _config_for(acoustic, {"channel.range": 300.0}).channel.delay_bwd == 0.2
    with pytest.raises(uwteleop.ConfigError, match="asmc.K_d"):
        _config_for(base, {"asmc.K_d": -3.0})
    with pytest.raises(uwteleop.ConfigError, match="dob.tau_c"):
        _config_for(base, {"dob.tau_c": 0.001})


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_script_without_the_main_guard_is_told_why_its_workers_did_not_start(tmp_path):
    """``workers=2`` from a script that does not guard its study with ``if __name__ == "__main__":``:
    the spawned workers re-import the script and die, and Dask says only "Nanny failed to start";
    uwteleop's error names the cause and the fix (measured: a user's first Dask study script)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "study_script.py"
    script.write_text('import uwteleop\nuwteleop.sweep("free", {"asmc.K_d": [100.0, 200.0]}, '
                      'overrides={"sim.t_final": 1.0, "sim.t_transient": 0.5}, workers=2)\n')
    src = str(Path(uwteleop.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=240)
    assert r.returncode != 0
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("uwteleop.errors.UwteleopError: workers = 2: the local Dask worker processes did "
                           "not start"), last
    assert 'if __name__ == "__main__":' in last and "study_script.py" in last

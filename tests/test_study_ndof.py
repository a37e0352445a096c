"""Sweeps and Monte Carlo of n-DOF scenarios: each run is the single compiled run of its parameters (bit
for bit), seeds independent of chunking, divergence reported per run, resume, Dask, bad keys, the
command, and the chattering indicator's one definition for 1-DOF and per joint."""

from __future__ import annotations

import json
import re
import zlib

import numpy as np
import pytest
import xarray as xr

import uwteleop
from uwteleop import ndof
from uwteleop.analysis.metrics import chattering
from uwteleop.errors import ConfigError, SimulationDiverged
from uwteleop.ndof.config import EXACT_SENSORS
from uwteleop.study import load_study, montecarlo, run_config, sweep

pytest.importorskip("pinocchio")

SHORT = {"sim.t_final": 0.5, "sim.t_transient": 0.2}       # 500 samples a run: the engine is the same
GRID = {"asmc.K_d": [60.0, 120.0], "environment.k_e": [500.0, 2000.0]}
DIST = {"environment.k_e": ("loguniform", 300.0, 3000.0), "slave.drag_scale": ("uniform", 1.0, 2.0)}
SCALARS = ("rms_pos_error", "max_pos_error", "rms_pos_error_steady", "max_pos_error_steady",
           "rms_force_error", "max_force_error", "rms_force_error_steady", "max_force_error_steady",
           "peak_tau_s", "peak_f_s", "n_contacts", "min_sigma_J")


def single(name, row):
    """The single run of ``row`` over the scenario and SHORT, by the public n-DOF entry points."""
    over = dict(SHORT)
    for key, v in row.items():
        if key.endswith("]"):
            dotted, i = key[:-1].split("[")
            arr = list(over.get(dotted, ndof.resolve(name, overrides=SHORT).get(dotted)))
            arr[int(i)] = v
            over[dotted] = arr
        else:
            over[key] = v
    cfg = ndof.resolve(name, overrides=over)
    try:
        return cfg, ndof.simulate_config(cfg, name)
    except SimulationDiverged as exc:
        return cfg, exc


def chattering_oracle(t, tau, t_tr):
    """The 1-DOF definition written out with numpy: RMS of diff(diff(tau)) over RMS tau, after t_tr."""
    s = tau[t >= t_tr]
    d2 = np.diff(s, 2)
    return float(np.sqrt(np.mean(d2 ** 2))), float(np.sqrt(np.mean(d2 ** 2)) / np.sqrt(np.mean(s ** 2)))


@pytest.fixture(scope="module")
def grid_ds():
    return sweep("alpha3-contact", GRID, overrides=SHORT, chunk_size=3, log=[2])


@pytest.fixture(scope="module")
def mc_ds():
    return montecarlo("oberon3-contact", DIST, n=4, seed=11, overrides=SHORT, chunk_size=4)


def _assert_run_is_single(ds, r, name):
    row = {k: ds[k].values[r].item() for k in json.loads(ds.attrs["parameters"])}
    cfg, traj = single(name, row)
    assert run_config(ds, int(ds.run.values[r])) == cfg
    m = traj.metrics
    for k in SCALARS:
        assert float(ds[k].values[r]) == float(m[k]), k                  # bit for bit
    for j, v in enumerate(m["peak_tau_s_per_joint"]):
        assert float(ds[f"peak_tau_s_joint_{j}"].values[r]) == v
    assert float(ds["t_end"].values[r]) == float(traj.t[-1])
    for group, values in traj.settings["estimates_final"].items():
        for i, v in enumerate(values):
            name_i = f"final_{group}_hat_{i}"
            if group == "rigid":
                assert name_i not in ds
            else:
                assert float(ds[name_i].values[r]) == v
    ratios = []
    for j in range(traj.settings["n_dof"]):
        c, q = chattering_oracle(traj.t, traj[f"tau_s_{j}"], cfg.sim.t_transient)
        assert ds[f"chattering_tau_s_joint_{j}"].values[r] == pytest.approx(c, rel=1e-12)
        assert ds[f"chattering_ratio_joint_{j}"].values[r] == pytest.approx(q, rel=1e-12)
        ratios.append(float(ds[f"chattering_ratio_joint_{j}"].values[r]))
    assert float(ds["chattering_ratio"].values[r]) == max(ratios)
    return traj


def test_sweep_runs_are_the_single_runs(grid_ds):
    ds = grid_ds
    assert ds.sizes["run"] == 4 and ds.attrs["family"] == "ndof" and ds.attrs["kind"] == "sweep"
    # the grid's product, first key slowest
    assert ds["asmc.K_d"].values.tolist() == [60.0, 60.0, 120.0, 120.0]
    assert ds["environment.k_e"].values.tolist() == [500.0, 2000.0, 500.0, 2000.0]
    trajs = [_assert_run_is_single(ds, r, "alpha3-contact") for r in range(4)]
    # the runs differ where their parameters do (the grid reaches the engine)
    assert len({float(v) for v in ds["rms_force_error"].values}) == 4
    assert not ds["diverged"].values.any() and (ds["n_logged"].values == 501).all()
    stab = np.where(ds["chattering_ratio"].values > ds.attrs["chatter_threshold"], 1, 0)
    assert ds["stability"].values.tolist() == stab.tolist()
    # units: parameters from NdofConfig.describe, metrics per the n-DOF table
    assert ds["environment.k_e"].attrs["units"] == "N/m"
    assert ds["peak_tau_s_joint_1"].attrs["units"] == "N m"
    assert ds["rms_pos_error"].attrs["units"] == "m" and ds["divergence_t"].attrs["units"] == "s"
    assert ds["final_environment_hat_2"].attrs["units"] == "N/m"
    # the friction estimates: the 3 viscous coefficients, then the 3 Coulomb levels
    assert [ds[f"final_friction_hat_{i}"].attrs["units"] for i in range(6)] == ["N m s/rad"] * 3 + ["N m"] * 3
    assert all(ds[m].attrs["units"] for m in json.loads(ds.attrs["metric_names"]))      # every one known
    # the logged run's trajectory is the single run's log, column by column
    tr = trajs[2]
    sig = list(ds["signal"].values)
    assert sig[0] == "t" and set(sig[1:]) == set(tr.signals)
    got = ds["trajectory"].sel(logged_run=2)
    np.testing.assert_array_equal(got.sel(signal="t").values, tr.t)
    for name in ("x_s_2", "tau_s_0", "f_s_2", "k_e_hat"):
        np.testing.assert_array_equal(got.sel(signal=name).values, tr[name])


def test_montecarlo_runs_are_the_single_runs_and_draws_one_stream_per_key(mc_ds):
    ds = mc_ds
    assert ds.attrs["family"] == "ndof" and ds.sizes["run"] == 4
    for r in range(4):
        _assert_run_is_single(ds, r, "oberon3-contact")
    # one generator per key, seeded [seed, crc32(key)]: an independent draw of the same stream
    rng = np.random.default_rng([11, zlib.crc32(b"slave.drag_scale")])
    np.testing.assert_array_equal(ds["slave.drag_scale"].values, rng.uniform(1.0, 2.0, 4))
    rng = np.random.default_rng([11, zlib.crc32(b"environment.k_e")])
    np.testing.assert_array_equal(ds["environment.k_e"].values,
                                  np.exp(rng.uniform(np.log(300.0), np.log(3000.0), 4)))
    assert "sim.seed" in ds and len(set(ds["sim.seed"].values.tolist())) == 4


def test_seeds_and_results_independent_of_chunk_size(mc_ds):
    other = montecarlo("oberon3-contact", DIST, n=4, seed=11, overrides=SHORT, chunk_size=1)
    xr.testing.assert_identical(mc_ds, other)


def test_diverging_member_is_reported_and_the_others_complete():
    # the middle member's force-reflection loop is 250x beyond k_force k_pos k_e < k_op (docs/ndof.md);
    # the reference-rate governor off (with it the loop grows slower than these 0.5 s)
    over = {**SHORT, "sim.state_limit": 1e3, "asmc.v_limit_scale": 0.0}
    ds = sweep("alpha3-contact", {"master.k_force": [0.02, 50.0, 0.01]}, overrides=over, chunk_size=3)
    assert ds["diverged"].values.tolist() == [False, True, False]
    assert ds["stability"].values[1] == 2
    cfg = ndof.resolve("alpha3-contact", overrides={**over, "master.k_force": 50.0})
    with pytest.raises(SimulationDiverged) as err:
        ndof.simulate_config(cfg, "alpha3-contact")
    exc = err.value
    assert float(ds["divergence_t"].values[1]) == exc.t and ds["divergence_signal"].values[1] == exc.signal
    assert float(ds["divergence_value"].values[1]) == exc.value
    assert ds["n_logged"].values[1] == exc.trajectory.t.size < 501
    assert np.isnan(ds["rms_pos_error"].values[1]) and np.isnan(ds["peak_tau_s_joint_0"].values[1])
    for r, kf in ((0, 0.02), (2, 0.01)):
        c = ndof.resolve("alpha3-contact", overrides={**over, "master.k_force": kf})
        m = ndof.simulate_config(c, "alpha3-contact").metrics
        for k in SCALARS:
            assert float(ds[k].values[r]) == float(m[k]), k
        assert np.isnan(ds["divergence_t"].values[r]) and ds["divergence_signal"].values[r] == ""


def test_resume_recomputes_only_the_missing_chunk(tmp_path, monkeypatch, mc_ds):
    out = tmp_path / "mc"
    first = montecarlo("oberon3-contact", DIST, n=4, seed=11, overrides=SHORT, chunk_size=1, out=out)
    xr.testing.assert_identical(first.drop_attrs(), mc_ds.drop_attrs())
    (out / "chunks" / "chunk_000002.npz").unlink()
    import uwteleop.study.execution as ex

    calls = []
    real = ex.run_chunk

    def counting(task, threads=None):
        calls.append(task["index"])
        return real(task, threads)

    monkeypatch.setattr(ex, "run_chunk", counting)
    again = montecarlo("oberon3-contact", DIST, n=4, seed=11, overrides=SHORT, chunk_size=1, out=out,
                       resume=True)
    assert calls == [2]
    xr.testing.assert_identical(again, first)
    xr.testing.assert_identical(load_study(out), first)


@pytest.mark.slow
def test_dask_workers_give_the_same_dataset(grid_ds):
    pytest.importorskip("distributed")
    ds = sweep("alpha3-contact", GRID, overrides=SHORT, chunk_size=1, log=[2], workers=2)
    xr.testing.assert_identical(ds, grid_ds)


@pytest.mark.parametrize("call, match", [
    (lambda: sweep("alpha3-contact", {"asmc.K_x": [1.0]}, overrides=SHORT), r"asmc.*K_x"),
    (lambda: sweep("alpha3-contact", {"slave.m_ad_amp": [1.0]}, overrides=SHORT), r"m_ad_amp"),
    (lambda: sweep("alpha3-contact", {"environment.normal[3]": [1.0]}, overrides=SHORT),
     r"environment.normal\[3\].*0 \.\. 2"),
    (lambda: sweep("planar2-contact", {"environment.normal[2]": [1.0]}, overrides=SHORT),
     r"environment.normal\[2\].*0 \.\. 1"),
    (lambda: sweep("alpha3-contact", {"environment.normal": [1.0]}, overrides=SHORT),
     r"environment.normal.*one component"),
    (lambda: sweep("alpha3-contact", {"asmc.Gamma[5]": [1.0]}, overrides=SHORT), r"Gamma\[5\].*0 \.\. 4"),
    (lambda: sweep("alpha3-contact", {"asmc.K_d": [-1.0]}, overrides=SHORT), r"asmc.K_d.*-1"),
    (lambda: montecarlo("alpha3-contact", {"arm.slave": ("uniform", 0, 1)}, n=2, seed=0,
                        overrides=SHORT), r"arm.slave.*choice"),
    (lambda: sweep("alpha3-contact", {"asmc.K_d": [80.0]}, overrides={"sim.t_final": 0.5}),
     r"sim.t_transient"),
])
def test_bad_input(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_unknown_key_lists_the_allowed_ones():
    with pytest.raises(ConfigError) as err:
        sweep("alpha3-contact", {"asmc.K_x": [1.0]}, overrides=SHORT)
    assert "K_d" in str(err.value)         # the allowed keys of [asmc] are named


def test_run_config_equals_with_overrides():
    from uwteleop.study.keys import config_for, overrides_for

    base = ndof.resolve("alpha3-contact", overrides=SHORT)
    row = {"asmc.K_d": 90.0, "environment.normal[1]": 0.5, "slave.current[0]": 0.2, "asmc.Gamma[4]": 1.0}
    assert config_for(base, row) == base.with_overrides(overrides_for(base, row))


def test_chattering_is_the_one_definition():
    """The 1-DOF run's own chattering metrics are chattering() of its tau_s, bit for bit (one
    implementation), and chattering() is the numpy formula."""
    traj = uwteleop.simulate("contact", **{"sim.t_final": 1.0, "sim.t_transient": 0.3})
    c, r = chattering(traj.t, traj["tau_s"], 0.3)
    assert c == traj.metrics["chattering_tau_s"] and r == traj.metrics["chattering_ratio"]
    t = np.arange(1000) * 1e-3
    tau = np.sin(3 * t) + 0.01 * (-1.0) ** np.arange(1000)        # a switching component at the rate
    c, r = chattering(t, tau, 0.2)
    assert (c, r) == pytest.approx(chattering_oracle(t, tau, 0.2), rel=1e-12)
    assert c == pytest.approx(0.04, rel=1e-3)      # |diff(diff((-1)^k)) * 0.01| = 0.04, smooth part tiny
    assert np.isnan(chattering(t, np.zeros_like(t), 0.2)[1])     # undefined ratio: NaN, never smooth


@pytest.mark.slow
def test_study_command_on_an_ndof_scenario(tmp_path):
    from uwteleop.cli import main

    f = tmp_path / "nsweep.toml"
    # exact sensors: the chatter classification below is the controller's (with the realistic sensors'
    # noise every run counts as chatter, and the summary says it is the noise)
    exact = "".join(f'"{k}" = {json.dumps(v)}\n' for k, v in EXACT_SENSORS.items())
    f.write_text('[study]\nscenario = "alpha3-contact"\n\n[config]\n"sim.t_final" = 0.5\n'
                 '"sim.t_transient" = 0.2\n' + exact + '\n[grid]\n"asmc.K_d" = [60.0, 120.0]\n'
                 '"environment.k_e" = [500.0, 2000.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 0
    ds = load_study(out)
    assert ds.attrs["family"] == "ndof" and ds.sizes["run"] == 4
    for name in ("runs.csv", "summary.md", "histograms.png", "stability_map.png",
                 "metric_vs_asmc.K_d.png"):
        assert (out / name).is_file(), name
    summary = (out / "summary.md").read_text()
    assert summary.startswith("4 runs: 4 smooth, 0 chatter, 0 diverged")
    assert re.search(r"\| rms_pos_error_steady +\| m +\|", summary)
    assert re.search(r"\| peak_tau_s +\| N m +\|", summary)
    assert main(["report", str(out), "--out", str(tmp_path / "report.html")]) == 0
    page = (tmp_path / "report.html").read_text()
    assert "uwteleop.ndof.simulate_config(uwteleop.study.run_config(ds, run))" in page
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nscenario = "alpha3-contact"\n\n[grid]\n"environment.normal[7]" = [1.0]\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o2"), "--quiet"]) == 2


def test_chattering_per_joint_marks_the_boundary_layer_beyond_the_sampled_limit():
    """alpha3's smallest task-space inertia is 0.131 kg: 2 m / T = 262 N s/m bounds the loop gain inside
    the boundary layer, K_d + eta/eps (MODEL.md).  K_d = 330 is beyond (the command switches at the sample
    rate, stability 1), K_d = 130 within (smooth).  (The safe law keeps eta_hat_1 at half the room the
    limit leaves above K_d, so eta/eps can no longer take the loop beyond it: K_d does.)"""
    # exact sensors: the switching is the controller's, not the sensors' noise
    over = {**EXACT_SENSORS, "sim.t_final": 2.0, "sim.t_transient": 1.0, "asmc.eps": 0.002}
    ds = sweep("alpha3-contact", {"asmc.K_d": [330.0, 130.0]}, overrides=over)
    assert ds["stability"].values.tolist() == [1, 0]
    ratio = ds["chattering_ratio"].values
    assert ratio[0] > 10 * ds.attrs["chatter_threshold"] and ratio[1] < ds.attrs["chatter_threshold"] / 100
    # the switching shows on each joint's tau_s; the maximum is the run's ratio
    per_joint = [float(ds[f"chattering_ratio_joint_{j}"].values[0]) for j in range(3)]
    assert min(per_joint) > ds.attrs["chatter_threshold"] and max(per_joint) == ratio[0]

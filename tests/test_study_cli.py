"""`uwteleop sweep|montecarlo FILE.toml`: the study file format, outputs, errors (exit 2)."""

from __future__ import annotations

import json

import pytest

import uwteleop
from uwteleop.cli import main
from uwteleop.study import load_study
from uwteleop.study.cli import read_study_file

SWEEP = """
[study]
scenario = "contact"
log = 1

[config]
"sim.t_final" = 1.0
"sim.t_transient" = 0.5

[grid]
"asmc.K_d" = [50.0, 6400.0]
"asmc.eps" = [0.001, 0.05]
"""

MONTECARLO = """
[study]
scenario = "intermittent"
n = 6
seed = 3

[config.sim]
t_final = 1.0
t_transient = 0.5

[distributions]
"slave.m_ad_amp" = ["uniform", 2.5, 7.5]
slave.disturbance = ["choice", ["force", "damping"]]
"asmc.Gamma[2]" = ["loguniform", 500.0, 5000.0]
"""


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_sweep_command_writes_dataset_table_and_figures(tmp_path, capsys):
    f = _write(tmp_path, "gain.toml", SWEEP)
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 0
    for name in ("study.nc", "runs.csv", "summary.md", "histograms.png", "metric_vs_asmc.K_d.png",
                 "metric_vs_asmc.eps.png", "stability_map.png", "verdict_map.png"):
        assert (out / name).stat().st_size > 0, name
    ds = load_study(out)
    assert ds.sizes["run"] == 4 and list(ds.logged_run.values) == [0]
    assert list(ds["stability"].values[2:]) == [2, 2]          # K_d = 6400: beyond 2 m / T
    assert "4 runs" in capsys.readouterr().out
    # an existing study folder: refused without --force, rerun with it
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["sweep", str(f), "--out", str(out), "--quiet", "--force", "--no-plots",
                 "--set", "asmc.Lambda=60"]) == 0
    assert not (out / "histograms.png").exists()


def test_montecarlo_file_with_nested_tables(tmp_path):
    f = _write(tmp_path, "mc.toml", MONTECARLO)
    spec = read_study_file(f, "montecarlo")
    assert spec["overrides"] == {"sim.t_final": 1.0, "sim.t_transient": 0.5}
    assert spec["distributions"]["slave.disturbance"] == ["choice", ["force", "damping"]]
    out = tmp_path / "mc"
    assert main(["montecarlo", str(f), "--out", str(out), "--quiet", "--n", "4"]) == 0
    ds = load_study(out / "study.nc")
    assert ds.sizes["run"] == 4
    assert json.loads(ds.attrs["parameters"]) == ["slave.m_ad_amp", "slave.disturbance",
                                                 "asmc.Gamma[2]", "sim.seed"]
    direct = uwteleop.study.montecarlo("intermittent", spec["distributions"], 4, 3,
                                       overrides={"sim.t_final": 1.0, "sim.t_transient": 0.5})
    assert (direct["rms_pos_error"].values == ds["rms_pos_error"].values).all()


@pytest.mark.parametrize("text, kind, match", [
    ("[study]\nscenario = 'free'\n", "sweep", "needs a \\[grid\\]"),
    ("[grid]\n'asmc.K_d' = [1.0]\n", "sweep", "needs scenario"),
    ("[study]\nscenario = 'free'\n[grid]\n'asmc.K_d' = []\n", "sweep", "is empty"),
    ("[study]\nscenario = 'free'\n[grids]\n", "sweep", "unknown table \\[grids\\]"),
    ("[study]\nscenario = 'free'\nseed = 1\n[distributions]\n", "montecarlo", "needs n"),
    ("[study]\nscenario = 'free'\nn = 0\nseed = 1\n[distributions]\n'asmc.K_d' = ['uniform', 1, 2]\n",
     "montecarlo", "n = 0"),
    ("[study]\nscenario = 'free'\nn = 3\nseed = 1\n[distributions]\n'asmc.K_d' = ['normal', 1, -2]\n",
     "montecarlo", "sigma"),
    ("[study]\nscenario = 'free'\nn = 3\nseed = 1\nfoo = 2\n[distributions]\n", "montecarlo",
     "unknown key study.foo"),
    ("[study]\nkind = 'sweep'\nscenario = 'free'\nn = 3\nseed = 1\n[distributions]\n", "montecarlo",
     "uwteleop sweep"),
    ("not toml [", "sweep", "not valid TOML"),
])
def test_bad_study_files_exit_2(tmp_path, capsys, text, kind, match):
    f = _write(tmp_path, "bad.toml", text)
    assert main([kind, str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    import re
    assert re.search(match, err), err


def test_failed_chunk_exits_1_and_keeps_the_finished_runs(tmp_path, capsys):
    f = _write(tmp_path, "bad.toml", "[study]\nscenario = 'free'\nchunk_size = 1\n[config]\n"
               "'sim.t_final' = 0.5\n'sim.t_transient' = 0.25\n[grid]\n'sim.T' = [0.001, 0.0025]\n"
               "'dob.tau_c' = [0.005, 0.004]\n")
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "chunk 3" in err and "sim.T=[0.0025]" in err
    assert load_study(out / "partial.nc").sizes["run"] == 3


def test_a_three_key_sweep_gets_a_verdict_map_with_one_panel_per_value_of_its_first_key():
    """Each panel's cells are the runs' verdicts at their grid places (the image's array is the
    Dataset's verdict, reshaped in the sweep's order: first key slowest), a diverged cell says so and
    the others carry the two errors; one key, or a Monte Carlo, is refused in one line."""
    import numpy as np

    import uwteleop
    from uwteleop.study.figures import verdict_map_figure

    grid = {"asmc.K_d": [100.0, 6400.0], "channel.delay_fwd": [0.0, 0.02], "asmc.eps": [1e-3, 1e-2]}
    ds = uwteleop.sweep("free", grid, overrides={"sim.t_final": 1.0, "sim.t_transient": 0.5})
    fig, axes = verdict_map_figure(ds)
    assert len(axes) == 2
    verdict = ds["verdict"].values.reshape(2, 2, 2)
    assert (verdict[1] == 2).all() and (verdict[0] != 2).all()       # K_d = 6400: beyond 2 m / T
    for k, ax in enumerate(axes):
        np.testing.assert_array_equal(np.asarray(ax.images[0].get_array()), verdict[k])
        texts = [t.get_text() for t in ax.texts]
        assert len(texts) == 4
        assert all(t == "div" for t in texts) if k == 1 else all(" / " in t for t in texts)
        assert ax.get_title() == f"K_d = {grid['asmc.K_d'][k]:g}"
    e = ds["rms_pos_error_steady"].values[0] * 1e3
    assert axes[0].texts[0].get_text().split(" / ")[0] == (f"{e:.0f}" if e >= 10 else f"{e:.2g}")
    with pytest.raises(uwteleop.ConfigError, match="two or three keys"):
        verdict_map_figure(uwteleop.sweep("free", {"asmc.K_d": [100.0]},
                                          overrides={"sim.t_final": 1.0, "sim.t_transient": 0.5}))

"""One configuration resolver, one precedence (scenario defaults < --config file < --set), seen alike by
every command and every entry point: the same inputs give the same resolved configuration in ``run``,
``reproduce``, ``config``, ``analyze``, ``compare``, ``sweep``, ``montecarlo``, ``uwteleop.simulate``,
``uwteleop.sweep``, ``uwteleop.montecarlo`` and ``run_comparison`` (issue 8: ``analyze``, ``compare``
and ``simulate`` used to put the scenario over the file, so ``environment.x_wall = 0.05`` in a file was
lost for ``intermittent``)."""

from __future__ import annotations

import csv
import io
import json
import tomllib

import pytest

import uwteleop
from uwteleop import Config, ConfigError
from uwteleop.cli import main
from uwteleop.compare import run_comparison
from uwteleop.config.resolve import resolve, resolve_scenario
from uwteleop.scenarios import get_scenario
from uwteleop.study import run_config

SHORT = {"sim.t_final": 1.5}          # long enough for the slave to reach a wall at 0.05 m (t ~ 0.6 s)
FILE = "[environment]\nx_wall = 0.05\n\n[asmc]\nK_d = 90.0\n"


def _expected(sets: dict) -> Config:
    """The precedence written out by hand: the scenario's Config, the file's two keys, the sets."""
    return get_scenario("intermittent").config().with_overrides(
        {"environment.x_wall": 0.05, "asmc.K_d": 90.0, **SHORT, **sets})


def _set_args(sets: dict) -> list[str]:
    return [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]


def _cli(capsys, *args) -> str:
    code = main(list(args))
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


@pytest.mark.slow
@pytest.mark.parametrize("extra", [{}, {"environment.x_wall": 0.07}], ids=["file", "set-over-file"])
def test_every_command_and_function_resolves_the_same_configuration(tmp_path, capsys, extra):
    path = tmp_path / "it.toml"
    path.write_text(FILE)
    sets = {**SHORT, **extra}
    want = _expected(extra)
    assert want.environment.x_wall == extra.get("environment.x_wall", 0.05)   # not the scenario's 0.1
    seen = {}

    # the resolver itself, with the command line's form of --set
    seen["resolve"] = resolve("intermittent", str(path), [f"{k}={v}" for k, v in sets.items()])

    # uwteleop config: the TOML it prints
    text = _cli(capsys, "config", "intermittent", "--config", str(path), *_set_args(sets))
    seen["config"] = Config.from_dict(tomllib.loads(text))

    # uwteleop run: the config.toml it writes, and the run's own parameters
    _cli(capsys, "run", "intermittent", "--config", str(path), *_set_args(sets), "--out",
         str(tmp_path / "run"))
    seen["run"] = Config.from_toml(tmp_path / "run" / "config.toml")
    run_metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())

    # uwteleop reproduce: the config.toml of its intermittent run
    _cli(capsys, "reproduce", "--config", str(path), *_set_args(sets), "--out", str(tmp_path / "repro"))
    seen["reproduce"] = Config.from_toml(tmp_path / "repro" / "intermittent" / "config.toml")

    # uwteleop analyze: the config.toml it writes
    pytest.importorskip("control")
    _cli(capsys, "analyze", "dob", "--scenario", "intermittent", "--config", str(path), *_set_args(sets),
         "--out", str(tmp_path / "analysis"), "--points", "8")
    seen["analyze"] = Config.from_toml(tmp_path / "analysis" / "config.toml")

    # uwteleop.simulate, with the file as its config layer
    traj = uwteleop.simulate("intermittent", config=path, **sets)
    seen["simulate"] = traj.config

    # run_comparison; the paper's ASMC with the DOB master adds no keys of its own
    comp = run_comparison(["intermittent"], ["asmc"], ["dob"], base=str(path), overrides=sets)
    seen["run_comparison"] = comp.trajectories[("intermittent", "asmc", "dob")].config

    # uwteleop compare: same configuration, so the same simulation, so the same metrics as `run`
    _cli(capsys, "compare", "--scenarios", "intermittent", "--controllers", "asmc", "--masters", "dob",
         "--config", str(path), *_set_args(sets), "--no-plots", "--out", str(tmp_path / "compare"))
    row = next(csv.DictReader(io.StringIO((tmp_path / "compare" / "comparison.csv").read_text())))
    for k in ("rms_pos_error", "max_force_error", "rms_force_error"):
        assert float(row[k]) == pytest.approx(run_metrics[k], rel=1e-9), k

    # uwteleop.sweep / uwteleop.montecarlo: the base every run starts from (a one-value grid of a key
    # the file does not set, so run 0 is the base itself)
    grid = {"asmc.eps": [want.asmc.eps]}
    ds = uwteleop.sweep("intermittent", grid, config=path, overrides=sets)
    seen["sweep"] = run_config(ds, 0)
    ds = uwteleop.montecarlo("intermittent", {"asmc.eps": ["choice", [want.asmc.eps]]}, n=1, seed=0,
                             config=path, overrides=sets, noise_seeds=False)
    seen["montecarlo"] = run_config(ds, 0)

    # uwteleop sweep FILE.toml: the study file's [config] table is its configuration layer
    study = tmp_path / "study.toml"
    study.write_text('[study]\nscenario = "intermittent"\n\n[config]\n"environment.x_wall" = 0.05\n'
                     '"asmc.K_d" = 90.0\n\n[grid]\n"asmc.eps" = [' + repr(want.asmc.eps) + "]\n")
    _cli(capsys, "sweep", str(study), *_set_args(sets), "--out", str(tmp_path / "sweep"), "--no-plots",
         "--quiet")
    seen["sweep-cli"] = run_config(uwteleop.study.load_study(tmp_path / "sweep"), 0)

    for where, cfg in seen.items():
        assert cfg == want, where

    # and the wall matters: the scenario's own wall (0.1 m) gives another run, so the metric check of
    # `compare` above tells the two apart
    other = uwteleop.simulate("intermittent", **SHORT, **{"environment.x_wall": 0.1, "asmc.K_d": 90.0})
    assert other.metrics["rms_force_error"] != pytest.approx(run_metrics["rms_force_error"], rel=1e-6)


def test_a_config_object_is_a_layer_over_the_scenario():
    """A Config given as ``config`` sets the keys in which it differs from the defaults, over the
    scenario's (so ``intermittent`` keeps its contact and takes the wall of the Config)."""
    base = Config().with_overrides({"environment.x_wall": 0.05})
    got = resolve("intermittent", base, {"asmc.K_d": 70.0})
    assert got == get_scenario("intermittent").config().with_overrides(
        {"environment.x_wall": 0.05, "asmc.K_d": 70.0})
    # a Config as the scenario is taken whole, named "custom"
    res = resolve_scenario(base)
    assert res.config == base and res.name == "custom"
    # nested and dotted tables are the same layer
    assert resolve("contact", {"asmc": {"K_d": 70.0}}) == resolve("contact", {"asmc.K_d": 70.0})


def test_ndof_scenarios_resolve_with_the_same_precedence(tmp_path):
    ndof = pytest.importorskip("uwteleop.ndof")
    path = tmp_path / "n.toml"
    path.write_text("[environment]\ndistance = 0.02\n")
    got = resolve("planar2-intermittent", path, ["asmc.K_d=900"])
    assert type(got) is ndof.NdofConfig
    assert got.environment.distance == 0.02 and got.asmc.K_d == 900.0
    assert got == ndof.FAMILY.resolve("planar2-intermittent", str(path), {"asmc.K_d": 900.0})


def test_errors_name_what_is_wrong(tmp_path):
    with pytest.raises(ConfigError, match="unknown scenario 'nope'"):
        resolve("nope")
    with pytest.raises(ConfigError, match="planar2-free.*1dof"):
        resolve("planar2-free", kind="1dof")
    with pytest.raises(ConfigError, match="overrides must be a table"):
        resolve("free", None, 3)
    with pytest.raises(ConfigError, match="asmc.K_d"):
        resolve("free", None, {"asmc.K_d": -1.0})

"""``uwteleop report DIR``: the HTML holds the run's exact metrics, every config key and the plotted
samples, and needs no network (no external script, stylesheet or image)."""

from __future__ import annotations

import base64
import gzip
import json
import re
import tomllib
from html.parser import HTMLParser

import numpy as np
import pytest

pytest.importorskip("bokeh")

from uwteleop.cli import main  # noqa: E402
from uwteleop.io.trajectory import Trajectory  # noqa: E402


class _Page(HTMLParser):
    """Tables by id (rows of (text, data-value) cells) and every tag that could load something."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[tuple[str, str | None]]]] = {}
        self.external: list[tuple[str, dict]] = []
        self.scripts = 0
        self._table = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "script":
            self.scripts += 1
        for attr in ("src", "href"):
            if a.get(attr) and tag in ("script", "link", "img", "iframe", "source"):
                self.external.append((tag, a))
        if tag == "table":
            self._table = self.tables.setdefault(a.get("id", f"t{len(self.tables)}"), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = [a.get("data-value"), ""]
            self._row.append(self._cell)

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._cell = None
        elif tag == "table":
            self._table = None


def _parse(path) -> tuple[_Page, str]:
    text = path.read_text(encoding="utf-8")
    page = _Page()
    page.feed(text)
    return page, text


def _column(text: str, source: str, name: str) -> np.ndarray:
    """A column of a ColumnDataSource of the embedded Bokeh document (base64, gzip'd buffers)."""
    doc = json.loads(re.search(r"const docs_json = '(.*?)';\n", text, re.S).group(1))

    def walk(o):
        if isinstance(o, dict):
            if o.get("attributes", {}).get("name") == source:
                yield o
            for v in o.values():
                yield from walk(v)
        elif isinstance(o, list):
            for v in o:
                yield from walk(v)

    entries = dict(next(walk(doc))["attributes"]["data"]["entries"])
    arr = entries[name]
    raw = base64.b64decode(arr["array"]["data"])
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return np.frombuffer(raw, dtype=arr["dtype"])


def _same(a, b) -> bool:
    """Equal, with NaN equal to NaN (a metric with no samples to average is NaN)."""
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return a == b


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("r") / "run"
    assert main(["run", "contact", "--out", str(out), "--set", "sim.t_final=1.5",
                 "--set", "asmc.K_d=80"]) == 0
    return out


def test_run_report_has_metrics_config_plots_and_is_self_contained(run_dir, capsys):
    assert main(["report", str(run_dir)]) == 0
    path = run_dir / "report.html"
    assert str(path) in capsys.readouterr().out
    page, text = _parse(path)

    # nothing loads from anywhere: no src/href on a script, stylesheet, image or frame
    assert page.external == []
    assert page.scripts >= 2                           # BokehJS inline + the document
    assert not re.search(r"<script[^>]+src\s*=\s*['\"]?https?:", text, re.I)

    # every metric of metrics.json, exactly (data-value is its JSON), and formatted for reading
    metrics = json.loads((run_dir / "metrics.json").read_text())
    rows = {r[0][1]: r[1] for r in page.tables["metrics"][1:]}
    for key, value in metrics.items():
        if key in ("settings", "scenario", "versions"):       # versions: their own table
            continue
        exact, shown = rows[key]
        assert _same(json.loads(exact), value), key
    assert rows["rms_pos_error"][1] == f"{metrics['rms_pos_error']:.6g}"

    # every key of config.toml with its value, and its unit from the Config
    cfg = tomllib.loads((run_dir / "config.toml").read_text())
    crow = {r[0][1]: (r[1][0], r[2][1]) for r in page.tables["config"][1:]}
    for section, keys in cfg.items():
        for name, value in keys.items():
            exact, _unit = crow[f"{section}.{name}"]
            assert json.loads(exact) == value, f"{section}.{name}"
    assert crow["asmc.K_d"] == ("80.0", "N s/m")
    assert crow["dob.tau_c"][1] == "s"

    # the versions, recorded and of this environment
    import numba

    import platform

    import scipy

    from uwteleop.provenance import cpu_model

    vrows = {r[0][1]: (r[1][1], r[2][1]) for r in page.tables["versions"][1:]}
    assert vrows["uwteleop"][0] == metrics["settings"]["version"]
    for name, version in (("numpy", np.__version__), ("numba", numba.__version__),
                          ("scipy", scipy.__version__), ("python", platform.python_version()),
                          ("cpu", cpu_model()), ("machine", platform.machine())):
        assert vrows[name] == (version, version), name          # recorded by the run, and here
    assert metrics["versions"]["numpy"] == np.__version__ and metrics["versions"]["cpu"] == cpu_model()

    # the plots carry the run's samples (float32)
    traj = Trajectory.load(run_dir / "trajectory.npz")
    for name in ("t", "x_m", "x_s", "f_h", "f_s", "e"):
        np.testing.assert_array_equal(_column(text, "timeseries", name),
                                      np.asarray(traj[name], dtype=np.float32))


def test_report_out_option(run_dir, tmp_path):
    out = tmp_path / "mail-me.html"
    assert main(["report", str(run_dir), "--out", str(out)]) == 0
    assert out.read_text().startswith("<!DOCTYPE html>")


@pytest.mark.parametrize("make", ["missing", "empty", "file"])
def test_bad_dir_is_one_line_exit_2(tmp_path, capsys, make):
    d = tmp_path / "x"
    if make == "empty":
        d.mkdir()
    elif make == "file":
        d.write_text("not a folder")
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: report ") and err.count("\n") == 1 and str(d) in err


def test_study_report_quantiles_equal_the_dataset(tmp_path):
    pytest.importorskip("xarray")
    import uwteleop
    from uwteleop.study.figures import HEADLINE_METRICS

    out = tmp_path / "mc"
    ds = uwteleop.montecarlo("contact", {"slave.m_ad_amp": ("uniform", 2.5, 7.5)}, n=6, seed=3,
                             overrides={"sim.t_final": 1.5}, log=1, out=out)
    assert main(["report", str(out)]) == 0
    page, text = _parse(out / "report.html")
    assert page.external == []
    rows = {r[0][1]: r for r in page.tables["metrics"][1:]}
    for m in HEADLINE_METRICS:
        v = ds[m].values.astype(float)
        v = v[np.isfinite(v)]
        if not v.size:
            continue
        want = [*np.quantile(v, [0.5, 0.05, 0.95]), v.max()]
        assert [json.loads(c[0]) for c in rows[m][2:]] == [float(x) for x in want], m
    spec = {r[0][1]: json.loads(r[1][1]) for r in page.tables["spec"][1:]}
    assert spec == {"slave.m_ad_amp": ["uniform", 2.5, 7.5]}
    crow = {r[0][1]: r[1][0] for r in page.tables["config"][1:]}
    assert json.loads(crow["sim.t_final"]) == 1.5
    np.testing.assert_array_equal(_column(text, "runs", "slave.m_ad_amp"),
                                  ds["slave.m_ad_amp"].values.astype(float))
    logged = ds["trajectory"].sel(logged_run=0).values
    x_s = logged[:, list(ds["signal"].values).index("x_s")]
    np.testing.assert_array_equal(_column(text, "logged:0", "x_s"),
                                  x_s[np.isfinite(x_s)].astype(np.float32))


def test_a_diverged_run_is_marked(tmp_path, capsys):
    """K_d beyond the sampled loop's limit 2 m_s / T = 4000 N s/m: the run diverges; its report says
    when and in which signal, above the plots of the samples before it."""
    out = tmp_path / "bad"
    assert main(["run", "contact", "--out", str(out), "--set", "asmc.K_d=5000"]) == 1
    assert "discrete stability limit 2 m_min / T = 4000" in capsys.readouterr().err
    traj = Trajectory.load(out / "trajectory.npz")
    assert main(["report", str(out)]) == 0
    page, text = _parse(out / "report.html")
    assert page.external == []
    banner = re.search(r"<p class='diverged'>(.*?)</p>", text, re.S).group(1)
    assert f"t = {traj.diverged['t']:.6g} s" in banner and traj.diverged["signal"] in banner
    rows = {r[0][1]: r[1] for r in page.tables["metrics"][1:]}
    assert rows["diverged"][1] == "yes"
    np.testing.assert_array_equal(_column(text, "timeseries", "x_s"),
                                  np.asarray(traj["x_s"], dtype=np.float32))


def test_without_bokeh_report_and_app_name_the_app_extra(run_dir, monkeypatch, capsys):
    import uwteleop._extras as extras

    real = extras._importable
    monkeypatch.setattr(extras, "_importable", lambda m: m != "bokeh" and real(m))
    for argv in (["report", str(run_dir)], ["app", "--port", "5999"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "[app] extra" in err and "install it with:" in err, err


@pytest.fixture(scope="module")
def reproduce_dirs(tmp_path_factory):
    """``uwteleop reproduce`` and ``reproduce --channel tether`` folders of short runs."""
    root = tmp_path_factory.mktemp("rp")
    tiny = ["--set", "sim.t_final=0.3", "--set", "sim.t_transient=0.1"]
    assert main(["reproduce", "--out", str(root / "rp"), *tiny]) == 0
    assert main(["reproduce", "--channel", "tether", "--out", str(root / "rc"), *tiny]) == 0
    return root / "rp", root / "rc"


def _side_by_side_holds_each_run(text, page, folder, table, group, names):
    """The table ``table`` has one column per run of ``names`` holding that run's metrics.json exactly,
    and the plots carry each run's samples."""
    rows = page.tables[table]
    assert [c[1] for c in rows[0]] == ["metric", *names, "unit"]
    body = {r[0][1]: r for r in rows[1:]}
    for j, name in enumerate(names, start=1):
        metrics = json.loads((folder / name / "metrics.json").read_text())
        for key in ("rms_pos_error", "max_force_error", "peak_tau_s", "verdict"):
            assert _same(json.loads(body[key][j][0]), metrics[key]), (name, key)
        traj = Trajectory.load(folder / name / "trajectory.npz")
        for sig in ("t", "x_s", "f_s"):
            np.testing.assert_array_equal(_column(text, f"timeseries:{group}:{name}", sig),
                                          np.asarray(traj[sig], dtype=np.float32))


def test_reproduce_report_shows_the_three_scenarios_side_by_side(reproduce_dirs, capsys):
    rp, _ = reproduce_dirs
    assert main(["report", str(rp)]) == 0
    page, text = _parse(rp / "report.html")
    assert page.external == []
    _side_by_side_holds_each_run(text, page, rp, "metrics", "0", ["free", "contact", "intermittent"])
    # the positions panel of each scenario, in one row on one value axis
    doc = json.loads(re.search(r"const docs_json = '(.*?)';\n", text, re.S).group(1))
    names = re.findall(r'"name":"(side:0:[^"]+)"', json.dumps(doc, separators=(",", ":")))
    for scen in ("free", "contact", "intermittent"):
        assert any(n.startswith(f"side:0:{scen}:Positions") for n in names), scen
    # versions recorded by the runs (all three the same)
    vrows = {r[0][1]: r[1][1] for r in page.tables["versions"][1:]}
    assert vrows["numpy"] == np.__version__ and vrows["cpu"] != "not recorded"
    assert "recorded with the results (all 3 runs)" in page.tables["versions"][0][1][1]


def test_channel_report_shows_raw_wave_tdpa_side_by_side(reproduce_dirs):
    _, rc = reproduce_dirs
    assert main(["report", str(rc)]) == 0
    page, text = _parse(rc / "report.html")
    assert page.external == []
    for g, scen in enumerate(("free", "contact", "intermittent")):
        _side_by_side_holds_each_run(text, page, rc, f"metrics-{g}", str(g),
                                     [f"{scen}-none", f"{scen}-wave", f"{scen}-tdpa"])
    assert "E_channel" in text and "min_E_channel" in {r[0][1] for r in page.tables["metrics-1"][1:]}
    # above each group's plots, the headline rows of the channel comparison, the same values
    head = {r[0][1]: r for r in page.tables["headline-1"][1:]}
    assert list(head) == ["rms_pos_error_steady", "rms_force_error_steady", "max_force_error",
                          "min_E_channel", "E_passivity", "passivity_active_fraction", "max_drift", "verdict",
                          "diverged"]
    full = {r[0][1]: r for r in page.tables["metrics-1"][1:]}
    assert all(head[k] == full[k] for k in head)

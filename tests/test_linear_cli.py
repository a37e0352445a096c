"""``uwteleop analyze``: files, numbers, refusals."""

from __future__ import annotations

import argparse
import json

import pytest

from uwteleop.errors import ConfigError
from uwteleop.linear import ARCHITECTURES
from uwteleop.linear.cli import ARCHITECTURE_NAMES, add_subcommand


def _cli(argv):
    p = argparse.ArgumentParser()
    add_subcommand(p.add_subparsers())
    args = p.parse_args(argv)
    return args.func(args)


def test_names_agree():
    assert ARCHITECTURE_NAMES == ARCHITECTURES


def test_analyze_dob(tmp_path):
    out = tmp_path / "a"
    assert _cli(["analyze", "dob", "--out", str(out), "--set", "dob.tau_c=0.01"]) == 0
    res = json.loads((out / "dob.json").read_text())
    assert res["tau_c"] == 0.01
    assert res["dc_gain"]["G_fq"] == pytest.approx(0.0, abs=1e-12)
    assert res["dc_gain"]["G_hq"] == pytest.approx(1 / 2000.0)          # 1 / k_op
    assert res["dc_gain"]["Q"] == pytest.approx(1.0)
    assert (out / "dob_bode.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "dob.csv").read_text().startswith("w_rad_s,Q_mag,Q_phase_deg")
    assert "tau_c = 0.01" in (out / "config.toml").read_text()


@pytest.mark.slow
def test_analyze_transparency_and_stability(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["analyze", "transparency", "--architecture", "four-channel", "position-force",
            "--points", "60", "--out", str(out)]
    assert _cli(argv) == 0
    res = json.loads((out / "transparency.json").read_text())
    fc = res["architectures"]["four-channel"]
    assert fc["max_rel_transparency_error"] < 1e-9 and fc["z_width"] == "inf"
    assert fc["hybrid"]["h12"]["num"] == [1.0] and fc["hybrid"]["h11"]["num"] == [0.0]
    assert res["eq43_v_s_over_v_m"]["num"] == pytest.approx(res["eq43_v_s_over_v_m"]["den"])
    assert (out / "z_width.png").exists() and (out / "hybrid_position-force.png").exists()
    with pytest.raises(ConfigError, match="already holds an earlier run"):
        _cli(argv)
    out2 = tmp_path / "c"
    assert _cli(["analyze", "stability", "--architecture", "position-force", "position-position",
                 "--points", "60", "--out", str(out2)]) == 0
    st = json.loads((out2 / "stability.json").read_text())
    assert st["position-force"]["absolutely_stable"] is False
    assert st["position-position"]["absolutely_stable"] is True
    assert st["position-force"]["closed_loop_stable"] is True          # with the paper's hand and object
    assert len(st["position-force"]["statespace"]["A"]) > 0
    text = capsys.readouterr().out
    # the verdict follows the margin, printed with its tolerance
    assert ("stability position-force: Llewellyn not absolutely stable (margin -1.07, margin < -tol 1e-09)"
            in text)
    assert st["position-force"]["llewellyn_verdict"] == "not absolutely stable"


@pytest.mark.parametrize("argv, match", [
    (["--architecture", "bogus"], r"--architecture 'bogus': unknown; allowed: paper, paper-printed"),
    (["--w-min", "0"], r"--w-min = 0.0: frequencies must be finite and > 0"),
    (["--w-min", "10", "--w-max", "1"], r"--w-max = 1.0: must be > --w-min"),
    (["--set", "asmc.K_d=-1"], r"asmc.K_d = -1"),
    (["--config", "/nonexistent.toml"], r"cannot read config file"),
])
def test_analyze_bad_input(tmp_path, argv, match):
    with pytest.raises(ConfigError, match=match):
        _cli(["analyze", "dob", "--out", str(tmp_path / "o"), *argv])
    assert not (tmp_path / "o").exists()

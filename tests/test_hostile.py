"""The project's own hostile-input suite (issue 11): bad, hostile and special inputs across every command
and the public functions.  Each case asserts the exit code, that the message is one line naming the
cause, that no traceback is printed, and that no file outside the tool's manifest changed (the folder
is snapshotted before and after).

The CLI runs in-process (``uwteleop.cli.main``) with tiny runs; subprocesses only for signals and
hangs, always with a timeout.  Network cases use listeners on 127.0.0.1 only, on free ports, closed at
the end of each case.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import uwteleop
from uwteleop.cli import main
from uwteleop.errors import ConfigError, DataFileError
from uwteleop.io.files import LOCK, MANIFEST

SRC = str(Path(uwteleop.__file__).resolve().parents[1])
TINY = ["--set", "sim.t_final=0.05", "--set", "sim.t_transient=0.01"]
IS_ROOT = os.geteuid() == 0

STUDY = """[study]
scenario = "free"
chunk_size = 1
[config]
"sim.t_final" = 0.05
"sim.t_transient" = 0.01
[grid]
"asmc.K_d" = [50, 100]
"""
MC = """[study]
scenario = "free"
n = 2
seed = 1
chunk_size = 1
[config]
"sim.t_final" = 0.05
"sim.t_transient" = 0.01
[distributions]
"slave.m_ad_amp" = ["uniform", 2.5, 7.5]
"""


# --------------------------------------------------------------------------------------------------
# The checks every case makes
# --------------------------------------------------------------------------------------------------
def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root``: relative path -> sha256 of a regular file, or its kind."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            st = os.lstat(p)
            if stat.S_ISREG(st.st_mode):
                try:
                    out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
                except OSError:
                    out[rel] = "unreadable"
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = "dir"
            else:
                out[rel] = f"special {stat.S_IFMT(st.st_mode)}"
    return out


def manifest_paths(root: Path) -> set[str]:
    """Every path the manifests under ``root`` list (relative to ``root``), their folders, the
    manifests and locks themselves."""
    allowed = set()
    for m in root.rglob(MANIFEST):
        base = m.parent.relative_to(root)
        allowed.add(str(base / MANIFEST))
        allowed.add(str(base / LOCK))
        if str(base) != ".":
            allowed.add(str(base))
        doc = json.loads(m.read_text())
        for rel in doc["files"]:
            allowed.add(str(base / rel))
            parent = (base / rel).parent
            while str(parent) not in ("", "."):
                allowed.add(str(parent))
                parent = parent.parent
        for d in doc.get("dirs", []):
            allowed.add(str(base / d))
    return allowed


def check_outcome(code, err, expect_code, match, before, after, root):
    assert "Traceback" not in err, err
    assert code == expect_code, f"exit {code}, expected {expect_code}; stderr: {err}"
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("warning:")]
    if expect_code != 0:
        assert len(lines) == 1, f"expected one line, got {lines}"
        assert lines[0].startswith("error: "), lines
        if match:
            import re

            assert re.search(match, lines[0]), f"{match!r} not in {lines[0]!r}"
    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
    outside = changed - manifest_paths(root)
    assert not outside, f"changed outside the manifest: {sorted(outside)}"


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


# --------------------------------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------------------------------
@dataclass
class Case:
    id: str
    argv: list
    code: int = 2
    match: str = ""
    setup: object = None                       # setup(tmp) -> None, before the snapshot
    post: object = None                        # post(tmp, out, err) -> None, extra checks
    marks: list = field(default_factory=list)


def _write(name, text, mode="w"):
    def setup(tmp):
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if mode == "w":
            p.write_text(text)
        else:
            p.write_bytes(text)
    return setup


def _fifo(name):
    def setup(tmp):
        os.mkfifo(tmp / name)
    return setup


def _chain(*fs):
    def setup(tmp):
        for f in fs:
            f(tmp)
    return setup


CASES: list[Case] = []

# -- 1. configuration values by --set, through `config` (no folder) and `run` (no folder made) --------
BAD_VALUES = [
    ("sim.T", "nan", "finite"), ("sim.T", "inf", "finite"), ("sim.T", "-inf", "finite"),
    ("sim.T", "0", "must be > 0"), ("sim.T", "-1e-3", "must be > 0"), ("sim.T", "abc", "must be a number"),
    ("sim.T", "true", "must be a number"), ("sim.T", "[1, 2]", "must be a number"),
    ("sim.T", "1e-12", "sim.t_final / sim.T"), ("sim.t_final", "1e400", "finite"),
    ("sim.t_final", "-5", "must be > 0"), ("sim.t_final", "0.0001", "must be >= sim.T"),
    ("sim.substeps", "1e9", r"must be <= 1000 \("), ("sim.substeps", "0", "must be >= 1"),
    ("sim.substeps", "1.5", "whole number"), ("sim.substeps", "nan", "whole number"),
    ("sim.substeps", "100000000000000000000000000000", "must be <= 1000"),
    ("sim.seed", "-1", "must be >= 0"), ("sim.seed", "1e30", "must be <="),
    ("sim.state_limit", "0", "must be > 0"), ("sim.noise_f", "-0.1", "must be >= 0"),
    ("asmc.K_d", "nan", "finite"), ("asmc.K_d", "'fifty'", "must be a number"),
    ("asmc.K_d", "{a = 1}", "must be a number"), ("asmc.eta_hat0", "[1, 2]", "array of"),
    ("asmc.eta_hat0", "[1, 'x', 3]", r"eta_hat0\[1\]"), ("asmc.eta_hat0", "5", "array of"),
    ("asmc.eta_hat0", "[nan, 1, 1]", "finite"),
    ("dob.tau_c", "1e-9", "must be"), ("dob.enabled", "2", "true or false"),
    ("dob.enabled", "'yes'", "true or false"), ("slave.disturbance", "7", "must be one of"),
    ("slave.disturbance", "wind", "must be one of"), ("channel.delay_fwd", "1e6", "must be <= 60"),
    ("channel.delay_fwd", "-0.1", "must be >= 0"), ("channel.rate", "1e9", "channel.rate"),
    ("channel.loss", "1.0", r"\[0, 1\)"), ("channel.burst", "0.5", "must be >= 1"),
    ("channel.passivity", "magic", "must be one of"), ("channel.preset", "bogus", "must be one of"),
    ("channel.b_wave", "0", "must be > 0"), ("channel.timeout", "0", "must be > 0"),
    ("channel.resume", "sometimes", "must be one of"), ("channel.resume", "1", "must be one of"),
    ("channel.resume_max", "0", "must be > 0"), ("channel.resume_max", "nan", "finite"),
    ("channel.jitter", "nan", "finite"), ("master.f_max", "0", "must be > 0"),
    ("slave.tau_max", "-inf", "finite"), ("slave.safe_mode", "float", "must be one of"),
    ("nosuch.key", "1", "unknown section"), ("sim.nosuch", "1", "unknown key sim.nosuch"),
    ("sim", "1", "must be 'section.key'"), ("a.b.c", "1", "must be 'section.key'"),
    # the safe adaptation law (issue 19)
    ("asmc.projection", "all", "must be one of"), ("asmc.alpha_min", "[0, 0, 0]", r"alpha_min\[0\] = 0.0"),
    ("asmc.alpha_max", "[0.5, 1, 1]", r"alpha_min\[0\] = 1.0: must be < asmc.alpha_max\[0\]"),
    ("asmc.alpha_hat0", "[-92, 0.2, 0]", r"alpha_hat0\[0\] = -92.0: the initial m_hat must lie in"),
    ("asmc.eta_max", "[0, 1, 1]", r"eta_max\[0\] = 0.0: must be > 0"),
    ("asmc.robust", "leakage", "must be one of"),
    ("asmc.sigma", "0", "must be > 0"), ("asmc.sigma_eta", "nan", "finite"),
    ("asmc.reference_filter", "smooth", "must be one of"), ("asmc.ref_jump", "-1", "must be > 0"),
    ("slave.safe_ramp", "-0.1", "must be >= 0"),
    # issue 24: a packet interval beyond a machine integer was an internal error
    ("channel.rate", "1e-300", r"channel.rate = 1e-300: must be 0 \(every sample\) or between [0-9.e+-]+ and "
                               r"1 / sim.T = 1000 packets/s"),
    # model-mediated teleoperation (issue 22)
    ("channel.mmt_memory", "0", "must be > 0"), ("channel.mmt_f_max", "-5", "must be > 0"),
    ("channel.mmt_k_max", "nan", "finite"), ("channel.mmt_settle", "1e9", "must be <= 60"),
    ("channel.mmt_surface_rate", "0", "must be > 0"), ("channel.mmt_b_max", "-1", "must be >= 0"),
    # wave drift compensation and the smooth TDPA (issue 22)
    ("channel.wave_drift_gain", "-1", r"channel.wave_drift_gain = -1.0: must be >= 0"),
    ("channel.wave_drift_gain", "nan", "channel.wave_drift_gain = nan: must be a finite number"),
    ("channel.wave_drift_gain", "1e6", r"channel.wave_drift_gain = 1000000.0: must be <= 1000"),
    ("channel.wave_drift_gain", "'fast'", "channel.wave_drift_gain.*must be a number"),
    ("channel.tdpa_reserve", "-0.1", r"channel.tdpa_reserve = -0.1: must be >= 0"),
    ("channel.tdpa_reserve", "inf", "channel.tdpa_reserve = inf: must be a finite number"),
    ("channel.tdpa_reserve", "1e9", r"channel.tdpa_reserve = 1000000000.0: must be <= 1000"),
]
for key, value, why in BAD_VALUES:
    CASES.append(Case(f"config-set-{key}={value}", ["config", "free", "--set", f"{key}={value}"],
                      match=why))
# the n-DOF keys of issue 12 (limits, projection, sensors) on an n-DOF scenario
NDOF_BAD_VALUES = [
    ("channel.passivity", "mmt", r"channel.passivity = 'mmt': model-mediated teleoperation is built for the "
                                 r"1-DOF system"),
    ("channel.wave_drift_gain", "5", r"channel.wave_drift_gain = 5.0: built and tested for the 1-DOF system "
                                     r"only"),
    ("channel.tdpa_reserve", "0.2", r"channel.tdpa_reserve = 0.2: built and tested for the 1-DOF system "
                                    r"only"),
    ("slave.tau_max", "0", "must be > 0"), ("master.f_max", "nan", "finite"),
    ("asmc.projection", "all", "must be one of"), ("asmc.scale_max", "0", "must be > 0"),
    ("sensors.encoder_slave", "-1", "must be >= 0"), ("sensors.velocity", "magic", "must be one of"),
    ("sensors.velocity_cutoff", "600", "Nyquist"), ("sensors.force_noise", "inf", "finite"),
    ("sensors.master_velocity", "kalman", "must be one of"),
    ("sensors.master_velocity_cutoff", "500", "Nyquist"),
    ("sensors.master_velocity_cutoff", "0", "must be > 0"),
    ("sensors.contact_threshold", "-0.5", "must be >= 0"),
    ("slave.actuator", "hydraulic", "must be one of"), ("slave.actuator_bandwidth", "-5", "must be >= 0"),
    ("slave.actuator_bandwidth", "nan", "finite"),
    ("asmc.robust", "leakage", "must be one of"), ("asmc.dead_zone", "0", "must be > 0"),
    ("asmc.sigma", "-1", "must be > 0"), ("asmc.sigma", "5000", r"must be < 1 / \(sim.T max\(asmc.Gamma\)\)"),
    ("asmc.eta_max", "[1, 1]", "array of 3"), ("asmc.sigma_eta", "0", "must be > 0"),
    ("asmc.v_limit_scale", "-1", "must be >= 0"), ("asmc.v_limit_scale", "nan", "finite"),
    ("sensors.encoder_linear", "-1e-5", "must be >= 0"), ("sensors.encoder_linear", "nan", "finite"),
]
# the 6-D loop's keys (issue 12: master, mapping scales, clutch, adaptation scaling) on a 6-D scenario
POSE_BAD_VALUES = [
    ("pose.master", "joystick", "must be one of"), ("pose.k_rot", "0", "must be > 0"),
    ("pose.k_torque", "-1", "must be >= 0"), ("pose.clutch", "[2.0,1.0]", "non-decreasing"),
    ("pose.clutch", "[1.0]", "an even number of times"), ("pose.gamma_scaling", "mass", "must be one of"),
    ("slave.actuator", "hydraulic", "must be one of"), ("slave.actuator_bandwidth", "-5", "must be >= 0"),
    ("slave.actuator_bandwidth", "nan", "finite"), ("slave.actuator_bandwidth", "inf", "finite"),
]
for tag, scenario, table in (("ndof", "alpha3-free", NDOF_BAD_VALUES),
                             ("pose", "alpha5-free", POSE_BAD_VALUES)):
    for key, value, why in table:
        CASES.append(Case(f"{tag}-config-set-{key}={value}", ["config", scenario, "--set", f"{key}={value}"],
                          match=why))
# the 6-D loop's first-order actuators beyond RK4's stability at its step: refused before the run
CASES.append(Case("pose-run-actuator-bandwidth-beyond-rk4",
                  ["run", "alpha5-free", "--out", "r", "--set", "slave.actuator=first_order", "--set",
                   "slave.actuator_bandwidth=1e6", *TINY],
                  match=r"slave.actuator_bandwidth = 1e\+06 Hz: must be <="))
# the reference-rate governor is built for 3-axis tasks: a 6-D run refuses it before running
CASES.append(Case("pose-run-v-limit-scale-refused",
                  ["run", "alpha5-free", "--out", "r", "--set", "asmc.v_limit_scale=1", *TINY],
                  match=r"asmc.v_limit_scale = 1.0: .*3-axis position tasks only.*set it to 0"))
for key, value, why in BAD_VALUES[::3]:
    CASES.append(Case(f"run-set-{key}={value}", ["run", "free", "--out", "r/new", "--set", f"{key}={value}"],
                      match=why,
                      post=lambda tmp, o, e: not (tmp / "r").exists() or pytest.fail("folder made")))
CASES += [
    Case("set-no-equals", ["config", "free", "--set", "sim.T"], match="must be section.key=value"),
    Case("config-unknown-scenario", ["config", "nosuch"], match="nosuch"),
    Case("run-unknown-scenario", ["run", "nosuch", "--out", "x"], match="nosuch"),
    Case("run-no-scenario", ["run"], match="scenario"),
    Case("unknown-command", ["frobnicate"], match="invalid choice"),
    Case("unknown-option", ["run", "free", "--bogus"], match="unrecognized arguments: --bogus$"),
    # a mistyped --option: the command's nearest options (issue 24), nothing written
    Case("mistyped-option", ["run", "free", "--forse", "--out", "r"],
         match=r"unrecognized arguments: --forse \(did you mean '--force'\?\)$"),
    Case("mistyped-option-with-value", ["report", "x", "--outt=y.html"],
         match=r"--outt=y.html \(did you mean '--out'\?\)"),
    Case("scenarios-extra-arg", ["scenarios", "extra"], match="unrecognized arguments"),
    Case("scenarios-ok", ["scenarios"], code=0),
    Case("reproduce-unknown-channel", ["reproduce", "--channel", "carrier-pigeon", "--out", "rc"],
         match="invalid choice"),
    Case("reproduce-channel-bad-set", ["reproduce", "--channel", "tether", "--out", "rc", "--set",
                                       "channel.loss=2"], match="channel.loss",
         post=lambda tmp, o, e: not (tmp / "rc").exists() or pytest.fail("folder made")),
    Case("report-missing-folder", ["report", "no/such/run"], match="no/such/run"),
    Case("config-ok-numpy-like", ["config", "free", "--set", "sim.substeps=2.0"], code=0),
    Case("max-memory-zero", ["run", "free", "--out", "m", "--max-memory", "0", *TINY], match="max-memory"),
    Case("max-memory-junk", ["run", "free", "--out", "m", "--max-memory", "lots", *TINY],
         match="max-memory"),
    Case("max-memory-nan", ["run", "free", "--out", "m", "--max-memory", "nan", *TINY], match="max-memory"),
    Case("run-beyond-budget", ["run", "free", "--out", "m", "--max-memory", "1M", *TINY],
         match=r"needs about .* more than the budget"),
    Case("run-5e7-samples", ["run", "free", "--out", "m", "--set", "sim.t_final=49999"],
         match=r"needs about [0-9.]+ GiB of memory"),
    Case("reproduce-beyond-budget", ["reproduce", "--out", "m", "--max-memory", "10M", *TINY],
         match="budget"),
    Case("reproduce-bad-set", ["reproduce", "--out", "m", "--set", "sim.T=-1"], match="sim.T"),
    Case("compare-bad-controller", ["compare", "--controllers", "nosuch", "--out", "c"], match="nosuch"),
    Case("compare-bad-set", ["compare", "--set", "asmc.K_d=nan", "--out", "c"], match="asmc.K_d"),
    Case("compare-beyond-budget", ["compare", "--out", "c", "--max-memory", "1M", *TINY], match="budget"),
    Case("analyze-points-1e8", ["analyze", "dob", "--points", "100000000", "--out", "a"],
         match="--points"),
    Case("analyze-points-1", ["analyze", "dob", "--points", "1", "--out", "a"], match="--points"),
    Case("analyze-points-float", ["analyze", "dob", "--points", "1.5", "--out", "a"], match="points"),
    Case("analyze-w-nan", ["analyze", "dob", "--w-min", "nan", "--out", "a"], match="--w-min"),
    Case("analyze-w-order", ["analyze", "dob", "--w-min", "10", "--w-max", "1", "--out", "a"],
         match="--w-max"),
    Case("analyze-bad-arch", ["analyze", "transparency", "--architecture", "nosuch", "--out", "a"],
         match="nosuch"),
    Case("analyze-bad-set", ["analyze", "dob", "--set", "dob.tau_c=-1", "--out", "a"], match="dob.tau_c"),
    # a one-way delay of 1e6 s would build a 4e9-state sampled loop (22 GB before the bound)
    Case("analyze-delay-1e6", ["analyze", "stability", "--delay", "1e6", "--out", "a"],
         match=r"--delay = 1000000.0: must be a finite one-way delay in \[0, 60\] s"),
]

# -- 2. configuration files: through config, run, reproduce, compare, analyze ----------------------
BIG = "# " + "x" * (17 << 20) + "\n"
FILE_CASES = [
    ("missing", None, "cannot read config file"),
    ("folder", lambda tmp: (tmp / "cfg.toml").mkdir(), "a folder"),
    ("fifo", _fifo("cfg.toml"), "a FIFO"),
    ("binary", _write("cfg.toml", bytes(range(256)) * 4, "b"), "not UTF-8"),
    ("nul-bytes", _write("cfg.toml", "[sim]\nT = 0.001\x00\n"), "not valid TOML"),
    ("malformed", _write("cfg.toml", "[sim\nT = \n"), "not valid TOML"),
    ("duplicate-key", _write("cfg.toml", "[sim]\nT = 0.001\nT = 0.002\n"), "not valid TOML"),
    ("duplicate-table", _write("cfg.toml", "[sim]\nT = 0.001\n[sim]\nt_final = 1.0\n"), "not valid TOML"),
    ("unknown-section", _write("cfg.toml", "[nosuch]\nx = 1\n"), r"unknown section \[nosuch\]"),
    ("unknown-key", _write("cfg.toml", "[sim]\nnosuch = 1\n"), "unknown key sim.nosuch"),
    ("section-not-table", _write("cfg.toml", "sim = 3\n"), r"\[sim\] must be a table"),
    ("nan-value", _write("cfg.toml", "[sim]\nT = nan\n"), "finite"),
    ("inf-value", _write("cfg.toml", "[asmc]\nK_d = inf\n"), "finite"),
    ("too-big", _write("cfg.toml", BIG), "larger than 16 MiB"),
    ("deep-nesting", _write("cfg.toml", "x = " + "[" * 5000 + "]" * 5000 + "\n"), "TOML|unknown"),
]
for cmd in ("config", "run", "reproduce", "compare", "analyze"):
    for name, setup, why in FILE_CASES:
        if cmd in ("reproduce", "analyze") and name not in ("fifo", "malformed", "unknown-key", "missing"):
            continue
        argv = {"config": ["config", "free"], "run": ["run", "free", "--out", "o"],
                "reproduce": ["reproduce", "--out", "o"], "compare": ["compare", "--out", "o"],
                "analyze": ["analyze", "dob", "--out", "o"]}[cmd]
        CASES.append(Case(f"{cmd}-config-{name}", [*argv, "--config", "cfg.toml"], match=why, setup=setup))
CASES += [
    Case("config-dev-zero", ["config", "free", "--config", "/dev/zero"], match="a device"),
    Case("run-dev-zero", ["run", "free", "--config", "/dev/zero", "--out", "o"], match="a device"),
    Case("config-dev-null", ["config", "free", "--config", "/dev/null"], match="a device"),
    Case("config-empty-file-ok", ["config", "free", "--config", "cfg.toml"], code=0,
         setup=_write("cfg.toml", "")),
]


# -- 3. output folders ---------------------------------------------------------------------------
def _hold_lock(tmp):
    (tmp / "busy").mkdir()
    fd = os.open(tmp / "busy" / LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    _HELD_FDS.append(fd)


_HELD_FDS: list[int] = []


def _earlier_run(tmp):
    assert main(["run", "free", "--out", str(tmp / "prev"), *TINY]) == 0


def _post_user_file_intact(name, text):
    def post(tmp, out, err):
        assert (tmp / name).read_text() == text
    return post


CASES += [
    Case("out-is-a-file", ["run", "free", "--out", "f.txt", *TINY], match="not a folder",
         setup=_write("f.txt", "mine")),
    Case("out-under-a-file", ["run", "free", "--out", "f.txt/sub", *TINY], match="cannot create|not a folder",
         setup=_write("f.txt", "mine")),
    Case("out-in-proc", ["run", "free", "--out", "/proc/uwteleop-hostile/x", *TINY], match="cannot create"),
    Case("out-not-empty", ["run", "free", "--out", "u", *TINY], match="not empty",
         setup=_write("u/notes.txt", "mine")),
    Case("out-locked", ["run", "free", "--out", "busy", "--force", *TINY], match="another uwteleop command",
         setup=_hold_lock),
    Case("study-out-locked", ["sweep", "s.toml", "--out", "busy", "--force", "--quiet", "--no-plots"],
         match="another uwteleop command", setup=_chain(_write("s.toml", STUDY), _hold_lock)),
    Case("force-keeps-users-config", ["run", "free", "--out", "prev", "--config", "prev/config.toml",
                                      "--force", *TINY],
         match="'config.toml', which uwteleop did not write",
         setup=_chain(_earlier_run, _write("prev/config.toml", "# my comments\n[asmc]\nK_d = 60.0\n")),
         post=_post_user_file_intact("prev/config.toml", "# my comments\n[asmc]\nK_d = 60.0\n")),
    Case("force-keeps-edited-metrics", ["run", "free", "--out", "prev", "--force", *TINY],
         match="'metrics.json', which uwteleop did not write",
         setup=_chain(_earlier_run, _write("prev/metrics.json", "{\"mine\": 1}\n"))),
    Case("force-keeps-notes", ["run", "free", "--out", "prev", "--force", *TINY], code=0,
         setup=_chain(_earlier_run, _write("prev/notes.txt", "mine")),
         post=_post_user_file_intact("prev/notes.txt", "mine")),
    Case("force-symlink-to-users-file", ["run", "free", "--out", "u", "--force", *TINY],
         match="'trajectory.csv' is a symbolic link; uwteleop does not follow links",
         setup=_chain(_write("mine.csv", "a,b\n"), lambda tmp: (tmp / "u").mkdir(),
                      lambda tmp: os.symlink(tmp / "mine.csv", tmp / "u" / "trajectory.csv")),
         post=_post_user_file_intact("mine.csv", "a,b\n")),
    Case("typo-with-force-deletes-nothing", ["run", "free", "--out", "prev", "--force", "--set",
                                             "asmc.K_dd=1", *TINY], match="unknown key asmc.K_dd",
         setup=_earlier_run, post=lambda tmp, o, e: (tmp / "prev" / "metrics.json").is_file()
         or pytest.fail("an earlier result was deleted")),
    Case("compare-writes-only-its-manifest",
         ["compare", "--scenarios", "free", "--controllers", "asmc", "--masters", "dob", "--no-plots",
          "--out", "c", "--force", *TINY], code=0,
         setup=_write("c/mine.txt", "x"), post=_post_user_file_intact("c/mine.txt", "x")),
    Case("compare-not-empty", ["compare", "--scenarios", "free", "--out", "c", *TINY], match="not empty",
         setup=_write("c/mine.txt", "x")),
    Case("analyze-writes-only-its-manifest", ["analyze", "dob", "--points", "20", "--out", "a"], code=0),
    Case("analyze-locked", ["analyze", "dob", "--points", "20", "--out", "busy", "--force"],
         match="another uwteleop command", setup=_hold_lock),
    Case("reproduce-users-file-in-subfolder", ["reproduce", "--out", "rp", "--force", *TINY],
         match="'trajectory.npz', which uwteleop did not write",
         setup=_write("rp/intermittent/trajectory.npz", "mine"),
         post=lambda tmp, o, e: not (tmp / "rp" / "free" / "config.toml").exists() or pytest.fail("ran")),
    Case("reproduce-force-deletes-nothing-before-refusing", ["reproduce", "--out", "prev", "--force", *TINY],
         match="'trajectory.npz', which uwteleop did not write",
         setup=_chain(_earlier_run, _write("prev/intermittent/trajectory.npz", "mine")),
         post=lambda tmp, o, e: (tmp / "prev" / "metrics.json").is_file() or pytest.fail("deleted")),
    Case("failed-run-leaves-no-folder", ["run", "free", "--out", "deep/er/x", "--set", "sim.T=0", *TINY],
         match="sim.T", post=lambda tmp, o, e: not (tmp / "deep").exists() or pytest.fail("folder left")),
]

# -- 3b. issue 24's smaller list (each item one row; the API and subprocess ones further down) ---------
def _csv_flags_are_words(tmp, out, err):
    import csv
    import io

    for name in ("rp/metrics.csv", "rc/metrics.csv"):
        if not (tmp / name).exists():
            continue
        rows = list(csv.reader(io.StringIO((tmp / name).read_text())))
        col = rows[0].index("diverged [yes/no]")
        assert [r[col] for r in rows[1:]] and all(r[col] in ("yes", "no") for r in rows[1:]), rows


def _no_absolute_paths(tmp, out, err):
    doc = json.loads((tmp / "nd" / "metrics.json").read_text())

    def strings(o):
        if isinstance(o, dict):
            for v in o.values():
                yield from strings(v)
        elif isinstance(o, list):
            for v in o:
                yield from strings(v)
        elif isinstance(o, str):
            yield o

    assert not [x for x in strings(doc) if x.startswith("/")], doc["settings"]
    assert doc["settings"]["slave"] == "uwteleop/ndof/data/planar2"


def _help_says_no_none(tmp, out, err):
    assert "(default: None)" not in out and "(default: False)" not in out, out
    assert "--timeout" in out and "(default: 5.0)" in out


CASES += [
    Case("csv-diverged-holds-yes-no", ["reproduce", "--out", "rp", *TINY], code=0, post=_csv_flags_are_words),
    Case("message-names-the-flag-not-the-keyword", ["run", "free", "--out", "u", *TINY],
         match=r"pass --force to write over it$", setup=_write("u/notes.txt", "mine"),
         post=lambda tmp, o, e: "force=True" not in e or pytest.fail(e)),
    Case("did-you-mean-command", ["confg"], match=r"invalid choice: 'confg' \(did you mean 'config'\?\)"),
    Case("did-you-mean-choice", ["reproduce", "--channel", "tethr", "--out", "rc"],
         match=r"invalid choice: 'tethr' \(did you mean 'tether'\?\)"),
    Case("did-you-mean-key", ["config", "free", "--set", "asmc.K_dd=1"],
         match=r"unknown key asmc.K_dd \(did you mean 'K_d'\?\); allowed keys in \[asmc\]"),
    Case("did-you-mean-section", ["config", "free", "--set", "asm.K_d=1"],
         match=r"unknown section 'asm' \(did you mean 'asmc' or 'sim'\?\); allowed: operator"),
    Case("did-you-mean-scenario", ["run", "fre", "--out", "x"],
         match=r"unknown scenario 'fre' \(did you mean 'free'\?\); known: free"),
    Case("config-file-error-names-the-file", ["run", "free", "--out", "o", "--config", "cfg.toml", *TINY],
         match=r"config file '.*cfg.toml': sim.T = -1.0: must be > 0",
         setup=_write("cfg.toml", "[sim]\nT = -1\n"),
         post=lambda tmp, o, e: not (tmp / "o").exists() or pytest.fail("folder made")),
    Case("config-file-typo-names-the-file-and-the-section", ["config", "free", "--config", "cfg.toml"],
         match=r"config file '.*cfg.toml': unknown section \[asm\] \(did you mean 'asmc' or 'sim'\?\)",
         setup=_write("cfg.toml", "[asm]\nK_d = 1.0\n")),
    Case("montecarlo-help-no-default-none", ["montecarlo", "--help"], code=0, post=_help_says_no_none),
    Case("metrics-json-relative-paths", ["run", "planar2-free", "--out", "nd", *TINY], code=0,
         post=_no_absolute_paths),
]

# -- 4. studies -----------------------------------------------------------------------------------
STUDY_EDITS = [
    ("missing-file", None, "cannot read study file"),
    ("fifo", "FIFO", "a FIFO"),
    ("malformed", "[study\n", "not valid TOML"),
    ("unknown-table", STUDY + "[extra]\nx = 1\n", r"unknown table \[extra\]"),
    ("unknown-study-key", STUDY.replace("chunk_size = 1", "chunk_size = 1\nfrobs = 2"),
     "unknown key study.frobs"),
    ("kind-mismatch", STUDY.replace("[study]", "[study]\nkind = \"montecarlo\""), "montecarlo"),
    ("no-scenario", STUDY.replace('scenario = "free"', ""), "needs scenario"),
    ("bad-scenario", STUDY.replace('"free"', '"nosuch"'), "nosuch"),
    # an n-DOF scenario is a study's base too (docs/studies.md): its keys are NdofConfig's
    ("ndof-scenario-1dof-key", STUDY.replace('"free"', '"planar2-free"').replace(
        '"asmc.K_d" = [50, 100]', '"slave.m_ad_amp" = [1.0, 2.0]'), r"unknown key slave.m_ad_amp"),
    ("ndof-index-beyond-the-arm", STUDY.replace('"free"', '"planar2-free"').replace(
        '"asmc.K_d" = [50, 100]', '"environment.normal[2]" = [1.0]'), r"environment.normal\[2\].*0 \.\. 1"),
    ("no-grid", STUDY.split("[grid]")[0], r"needs a \[grid\]"),
    ("empty-grid", STUDY.split("[grid]")[0] + "[grid]\n", "grid is empty"),
    ("grid-not-list", STUDY.replace("[50, 100]", "50"), "must be a list"),
    ("grid-empty-list", STUDY.replace("[50, 100]", "[]"), "is empty"),
    ("grid-nan", STUDY.replace("[50, 100]", "[50, nan]"), "finite"),
    ("grid-inf", STUDY.replace("[50, 100]", "[inf]"), "finite"),
    ("grid-string", STUDY.replace("[50, 100]", "['a']"), "must be a number"),
    ("grid-negative", STUDY.replace("[50, 100]", "[-5]"), "asmc.K_d"),
    ("grid-unknown-key", STUDY.replace('"asmc.K_d"', '"asmc.K_dd"'), "unknown key asmc.K_dd"),
    ("grid-array-no-index", STUDY.replace('"asmc.K_d" = [50, 100]', '"asmc.Gamma" = [1, 2]'), r"\[0\]"),
    ("grid-index-range", STUDY.replace('"asmc.K_d" = [50, 100]', '"asmc.Gamma[7]" = [1, 2]'), "index"),
    ("grid-index-junk", STUDY.replace('"asmc.K_d" = [50, 100]', '"asmc.Gamma[x]" = [1, 2]'), "whole number"),
    ("grid-too-many", STUDY.replace('"asmc.K_d" = [50, 100]',
                                    '"asmc.K_d" = [' + ", ".join(str(50 + i) for i in range(4000)) + "]\n"
                                    '"asmc.eps" = ['
                                    + ", ".join(str(0.01 + i * 1e-6) for i in range(4000)) + "]"),
     "runs: at most"),
    ("chunk-zero", STUDY.replace("chunk_size = 1", "chunk_size = 0"), "chunk_size"),
    ("chunk-float", STUDY.replace("chunk_size = 1", "chunk_size = 1.5"), "chunk_size"),
    ("chunk-string", STUDY.replace("chunk_size = 1", "chunk_size = 'x'"), "chunk_size"),
    ("retries-negative", STUDY.replace("chunk_size = 1", "chunk_size = 1\nretries = -1"), "retries"),
    ("retries-huge", STUDY.replace("chunk_size = 1", "chunk_size = 1\nretries = 100000"), "retries"),
    ("threshold-nan", STUDY.replace("chunk_size = 1", "chunk_size = 1\nchatter_threshold = nan"),
     "chatter_threshold"),
    ("threshold-zero", STUDY.replace("chunk_size = 1", "chunk_size = 1\nchatter_threshold = 0"),
     "chatter_threshold"),
    ("threshold-inf", STUDY.replace("chunk_size = 1", "chunk_size = 1\nchatter_threshold = inf"),
     "chatter_threshold"),
    ("threshold-string", STUDY.replace("chunk_size = 1", "chunk_size = 1\nchatter_threshold = 'x'"),
     "chatter_threshold"),
    ("log-negative", STUDY.replace("chunk_size = 1", "chunk_size = 1\nlog = -1"), "log"),
    ("log-out-of-range", STUDY.replace("chunk_size = 1", "chunk_size = 1\nlog = [99]"), "log"),
    ("log-junk", STUDY.replace("chunk_size = 1", "chunk_size = 1\nlog = 'x'"), "log"),
    ("transient-after-final", STUDY.replace('"sim.t_transient" = 0.01', '"sim.t_transient" = 0.05'),
     "sim.t_transient"),
    ("transient-in-grid", STUDY.replace('"asmc.K_d" = [50, 100]', '"sim.t_transient" = [0.01, 0.5]'),
     "sim.t_transient"),
    ("config-nan", STUDY.replace('"sim.t_final" = 0.05', '"sim.t_final" = nan'), "finite"),
    ("config-too-deep", STUDY.replace("[config]", "[config.sim.x]\ny = 1\n[config]"), "too deeply nested"),
]
MC_EDITS = [
    ("n-zero", MC.replace("n = 2", "n = 0"), "n = 0"),
    ("n-negative", MC.replace("n = 2", "n = -3"), "n = -3"),
    ("n-float", MC.replace("n = 2", "n = 1.5"), "whole number"),
    ("n-1e12", MC.replace("n = 2", "n = 1000000000000"), "at most"),
    ("n-1e12-float", MC.replace("n = 2", "n = 1e12"), "whole number"),
    ("n-bool", MC.replace("n = 2", "n = true"), "n = True"),
    ("n-missing", MC.replace("n = 2\n", ""), "needs n"),
    ("seed-negative", MC.replace("seed = 1", "seed = -1"), "seed"),
    ("seed-huge", MC.replace("seed = 1", "seed = 99999999999999999999"), "seed"),
    ("seed-string", MC.replace("seed = 1", "seed = 'x'"), "seed"),
    ("no-distributions", MC.split("[distributions]")[0], "distributions"),
    ("dist-unknown", MC.replace('"uniform"', '"cauchy"'), "cauchy"),
    ("dist-arity", MC.replace('["uniform", 2.5, 7.5]', '["uniform", 2.5]'), "takes 2 numbers"),
    ("dist-nan", MC.replace('["uniform", 2.5, 7.5]', '["uniform", nan, 7.5]'), "finite"),
    ("dist-inf", MC.replace('["uniform", 2.5, 7.5]', '["normal", 1.0, inf]'), "finite"),
    ("dist-order", MC.replace('["uniform", 2.5, 7.5]', '["uniform", 7.5, 2.5]'), "low"),
    ("dist-sigma", MC.replace('["uniform", 2.5, 7.5]', '["normal", 1.0, -1.0]'), "sigma"),
    ("dist-loguniform-zero", MC.replace('["uniform", 2.5, 7.5]', '["loguniform", 0.0, 1.0]'), "low"),
    ("dist-choice-empty", MC.replace('["uniform", 2.5, 7.5]', '["choice", []]'), "at least one"),
    ("dist-table", MC.replace('["uniform", 2.5, 7.5]', '{a = 1}'), "section.key"),
    ("dist-string", MC.replace('["uniform", 2.5, 7.5]', '"uniform"'), "must be"),
    ("dist-on-bool", MC.replace('"slave.m_ad_amp" = ["uniform", 2.5, 7.5]',
                                '"dob.enabled" = ["uniform", 0, 1]'),
     "choice"),
    ("dist-out-of-range", MC.replace('["uniform", 2.5, 7.5]', '["uniform", -7.5, -2.5]'), "slave.m_ad_amp"),
    ("dist-unknown-key", MC.replace('"slave.m_ad_amp"', '"slave.nosuch"'), "unknown key"),
    # issue 24: draws beyond the float range were a raw OverflowError
    ("dist-uniform-span-beyond-float", MC.replace('["uniform", 2.5, 7.5]', '["uniform", -1e308, 1e308]'),
     r"uniform \[-1e\+308, 1e\+308\]: high - low = inf is beyond the float range"),
    ("dist-normal-beyond-float", MC.replace('["uniform", 2.5, 7.5]', '["normal", 1e308, 1e307]'),
     r"\|mean\| \+ 10 sigma must be <="),
]


def _study_setup(text):
    if text is None:
        return None
    if text == "FIFO":
        return _fifo("s.toml")
    return _write("s.toml", text)


for name, text, why in STUDY_EDITS:
    CASES.append(Case(f"sweep-{name}", ["sweep", "s.toml", "--out", "st", "--quiet", "--no-plots"],
                      match=why, setup=_study_setup(text),
                      post=lambda tmp, o, e: not (tmp / "st").exists() or pytest.fail("folder made")))
for name, text, why in MC_EDITS:
    CASES.append(Case(f"montecarlo-{name}", ["montecarlo", "s.toml", "--out", "st", "--quiet", "--no-plots"],
                      match=why, setup=_study_setup(text),
                      post=lambda tmp, o, e: not (tmp / "st").exists() or pytest.fail("folder made")))
STUDY_OPTS = [
    ("workers-zero", ["--workers", "0"], "workers"),
    ("workers-negative", ["--workers", "-2"], "workers"),
    ("workers-huge", ["--workers", "100000"], "workers"),
    ("workers-float", ["--workers", "1.5"], "invalid int value"),
    ("timeout-zero", ["--timeout", "0", "--scheduler", "tcp://127.0.0.1:1"], "timeout"),
    ("timeout-nan", ["--timeout", "nan", "--scheduler", "tcp://127.0.0.1:1"], "timeout"),
    ("timeout-negative", ["--timeout", "-1", "--scheduler", "tcp://127.0.0.1:1"], "timeout"),
    ("chunk-size-opt-zero", ["--chunk-size", "0"], "chunk_size"),
    ("scheduler-bad-port", ["--scheduler", "tcp://127.0.0.1:99999", "--timeout", "2"], "port|address"),
    ("scheduler-no-port", ["--scheduler", "tcp://127.0.0.1", "--timeout", "2"], "address|port"),
    ("scheduler-bad-scheme", ["--scheduler", "ucx://127.0.0.1:1", "--timeout", "2"], "tcp://"),
    ("scheduler-tcp-no-host", ["--scheduler", "tcp://:8786", "--timeout", "2"], "address"),
    ("max-memory-tiny", ["--max-memory", "1K"], r"needs about .* budget"),
    ("set-bad", ["--set", "asmc.K_d=nan"], "asmc.K_d"),
    ("set-no-equals", ["--set", "asmc.K_d"], "section.key=value"),
    ("resume-other-study", ["--resume"], "cannot resume"),
    # issue 24: an in-process address with no scheduler: one line now, no Client left to time out
    ("scheduler-inproc-none", ["--scheduler", "inproc://x", "--timeout", "2"],
     "no scheduler listens at this in-process address"),
]
for name, opts, why in STUDY_OPTS:
    setup = _write("s.toml", STUDY)
    if name == "resume-other-study":
        setup = _chain(setup, _write("st/study.json", "{\"fingerprint\": \"other\"}"))
    CASES.append(Case(f"sweep-{name}", ["sweep", "s.toml", "--out", "st", "--quiet", "--no-plots", *opts],
                      match=why, setup=setup))
CASES += [
    Case("montecarlo-cli-n-zero", ["montecarlo", "s.toml", "--n", "0", "--out", "st", "--quiet"],
         match="n = 0",
         setup=_write("s.toml", MC)),
    Case("montecarlo-cli-n-huge", ["montecarlo", "s.toml", "--n", "100000000000", "--out", "st", "--quiet"],
         match="at most", setup=_write("s.toml", MC)),
    Case("montecarlo-cli-seed-neg", ["montecarlo", "s.toml", "--seed", "-4", "--out", "st", "--quiet"],
         match="seed", setup=_write("s.toml", MC)),
]

# -- sessions and authentication (issue 21): serve --key FILE ------------------------------------------
CASES += [
    Case("serve-key-missing-file", ["serve", "slave", "--listen", "127.0.0.1:1", "--key", "no.key"],
         match=r"--key 'no.key': cannot read it"),
    Case("serve-key-too-short", ["serve", "master", "--connect", "127.0.0.1:1", "--key", "k"],
         match=r"--key 'k': 5 bytes; a pre-shared key needs at least 16", setup=_write("k", "short")),
    Case("serve-key-empty", ["serve", "slave", "--listen", "127.0.0.1:1", "--key", "k"],
         match=r"--key 'k': 0 bytes", setup=_write("k", "")),
    Case("serve-key-is-a-folder", ["serve", "slave", "--listen", "127.0.0.1:1", "--key", "."],
         match=r"--key '\.': cannot read it"),
    Case("serve-resume-bad", ["serve", "slave", "--listen", "127.0.0.1:1", "--set", "channel.resume=maybe"],
         match="channel.resume"),
    Case("serve-rt-priority-0", ["serve", "slave", "--listen", "127.0.0.1:1", "--rt-priority", "0"],
         match=r"--rt-priority 0: must be 1 \.\. 99"),
    Case("serve-rt-priority-100", ["serve", "master", "--connect", "127.0.0.1:1", "--rt-priority", "100"],
         match=r"--rt-priority 100: must be 1 \.\. 99"),
    Case("serve-rt-priority-text", ["serve", "slave", "--listen", "127.0.0.1:1", "--rt-priority", "high"],
         match="invalid int value: 'high'"),
    Case("serve-cpu-absent", ["serve", "slave", "--listen", "127.0.0.1:1", "--cpu", "4096"],
         match="--cpu 4096: not a CPU this process may use"),
    Case("serve-cpu-negative", ["serve", "slave", "--listen", "127.0.0.1:1", "--cpu=-1"],
         match="--cpu -1: not a CPU"),
]

# -- the Reach Alpha 5 (issue 21): serve slave --plant alpha5 --arm, uwteleop emulate alpha5 -----------
_SLAVE = ["serve", "slave", "--listen", "127.0.0.1:1"]
_A5 = [*_SLAVE, "--plant", "alpha5", "--scenario", "alpha3-free"]
CASES += [
    Case("serve-arm-not-udp", [*_A5, "--arm", "tcp://127.0.0.1:6789"],
         match=r"--arm 'tcp://127.0.0.1:6789': must be udp://HOST\[:PORT\]"),
    Case("serve-arm-serial", [*_A5, "--arm", "serial:///dev/ttyUSB0"],
         match="serial interface is not supported"),
    Case("serve-arm-no-scheme", [*_A5, "--arm", "127.0.0.1:6789"], match="must be udp://HOST"),
    Case("serve-arm-port-0", [*_A5, "--arm", "udp://127.0.0.1:0"], match="port '0'.*1..65535"),
    Case("serve-arm-port-huge", [*_A5, "--arm", "udp://127.0.0.1:99999"], match="port '99999'"),
    Case("serve-arm-port-junk", [*_A5, "--arm", "udp://127.0.0.1:-1"], match="port '-1'"),
    Case("serve-arm-empty-host", [*_A5, "--arm", "udp://:6789"], match="must be udp://HOST"),
    Case("serve-arm-path", [*_A5, "--arm", "udp://h:6789/x"], match="must be udp://HOST"),
    Case("serve-alpha5-without-arm", _A5, match=r"--plant alpha5 needs --arm udp://HOST\[:PORT\]"),
    Case("serve-arm-with-plant-sim", [*_SLAVE, "--scenario", "alpha3-free", "--arm", "udp://127.0.0.1"],
         match=r"--arm 'udp://127.0.0.1': only for --plant alpha5"),
    Case("serve-arm-on-the-master", ["serve", "master", "--connect", "127.0.0.1:1", "--arm", "udp://h"],
         match="unrecognized arguments: --arm"),
    Case("serve-alpha5-preset-refused", [*_SLAVE, "--plant", "alpha5", "--scenario", "alpha5-free", "--arm",
                                         "udp://127.0.0.1"], match="wrist pitch joint is ours.*alpha3-"),
    Case("serve-alpha5-other-arm", [*_SLAVE, "--plant", "alpha5", "--scenario", "oberon3-free", "--arm",
                                    "udp://127.0.0.1"], match="arm.slave = 'oberon3'"),
    Case("serve-alpha5-1dof", [*_SLAVE, "--plant", "alpha5", "--scenario", "contact", "--arm",
                               "udp://127.0.0.1"], match="not a device for a 1-DOF scenario"),
    Case("serve-alpha5-bad-set", [*_A5, "--arm", "udp://127.0.0.1", "--set", "sim.T=-1"], match="sim.T"),
    Case("emulate-unknown-arm", ["emulate", "bravo7"], match="invalid choice: 'bravo7'"),
    Case("emulate-no-arm", ["emulate"], match="required: ARM|arguments are required"),
    Case("emulate-bad-listen", ["emulate", "alpha5", "--listen", "nohost"], match="--listen 'nohost'"),
    Case("emulate-listen-port-0", ["emulate", "alpha5", "--listen", "127.0.0.1:0"], match="PORT in 1..65535"),
    Case("emulate-1dof", ["emulate", "alpha5", "--scenario", "contact"], match="a 1dof scenario"),
    Case("emulate-alpha5-preset", ["emulate", "alpha5", "--scenario", "alpha5-free"],
         match="emulate alpha5 with arm.slave = 'alpha5'"),
    Case("emulate-unknown-scenario", ["emulate", "alpha5", "--scenario", "nosuch"], match="nosuch"),
    Case("emulate-bad-inject", ["emulate", "alpha5", "--inject", "gremlins"], match="invalid choice"),
    Case("emulate-every-0", ["emulate", "alpha5", "--every", "0"],
         match="--every 0: must be an integer >= 1"),
    Case("emulate-every-float", ["emulate", "alpha5", "--every", "1.5"], match="invalid int value"),
    Case("emulate-duration-nan", ["emulate", "alpha5", "--duration", "nan"], match=r"--duration nan"),
    Case("emulate-duration-huge", ["emulate", "alpha5", "--duration", "1e9"], match=r"\(0, 3600\] s"),
    Case("emulate-bad-set", ["emulate", "alpha5", "--set", "asmc.K_d=nan"], match="asmc.K_d"),
    Case("emulate-cpu-absent", ["emulate", "alpha5", "--cpu", "4096"],
         match="--cpu 4096: not a CPU this process may use"),
    Case("emulate-cpu-word", ["emulate", "alpha5", "--cpu", "one"], match="invalid int value"),
]


def _reach_packets():
    """Hostile datagrams for the Reach Alpha 5's driver and emulator: (id, datagram, the reasons
    counted).  ``good`` is a valid POSITION of the base joint: 1.0 rad on the arm."""
    from uwteleop.deploy import reach as R

    good = R.encode_packet(0x05, R.POSITION, R.encode_floats([1.0]))
    huge_len = R.cobs_encode(b"\x01" * 300) + b"\x00"
    return [
        ("empty", b"", {}),
        ("only-delimiters", b"\x00" * 500, {}),
        ("random", bytes(np.random.default_rng(7).integers(1, 256, 2000, dtype=np.uint8)),
         {"no delimiter": 1}),
        ("ff-run", b"\xff" * 4096 + b"\x00", {"COBS error": 1}),
        ("oversized-frame", huge_len, {"bad length": 1}),
        ("cut-good", good[:-1], {"no delimiter": 1}),
        ("bad-crc-then-good", R.malformed("bad-crc") + good, {"bad CRC": 1}),
        ("every-kind", b"".join(R.malformed(k) for k in sorted(R.INJECT) if k != "truncated"),
         {R.INJECT[k]: 1 for k in R.INJECT if k != "truncated"}),
        ("wrong-float-size", R.encode_packet(0x05, R.POSITION, b"\x00" * 5), {"bad payload size": 1}),
        ("two-floats-for-one", R.encode_packet(0x04, R.VELOCITY, R.encode_floats([1, 2])),
         {"bad payload size": 1}),
        ("other-packets", R.encode_packet(0x05, 0x66, R.encode_floats([20.0]))
         + R.encode_packet(0x05, R.MODE, b"\x02"), {}),
    ]


@pytest.mark.parametrize("name,datagram,reasons", _reach_packets(), ids=[c[0] for c in _reach_packets()])
def test_reach_driver_and_emulator_take_hostile_packets(name, datagram, reasons):
    """A hostile datagram from the arm: counted by reason (or ignored), never used, never a crash -- a
    valid packet among bad ones is used; the same datagram to the emulator: no period, no answer."""
    from uwteleop import ndof
    from uwteleop.deploy import reach as R

    cfg = ndof.resolve("alpha3-free", None, {})
    emu = R.Alpha5Emulator(cfg, 10)
    drv = R.ReachAlpha5(cfg, transport=R.DirectTransport(emu))
    drv.start()
    q, v, _ = drv.read()
    drv._take(datagram)
    q2, v2, _ = drv.read()
    if name == "bad-crc-then-good":                      # the valid one, in the model's angle
        q[0] = 1.0 - R.JOINTS["alpha3"][0].offset
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(v2, v)
    assert {k: n for k, n in drv.rejected.items() if n} == reasons
    assert emu.handle(datagram) == b"" and emu.periods == 0
    assert not [k for k, n in emu.rejected.items() if n and k not in reasons]


def _listener(mode: str):
    """A loopback listener on a free port: "silent" accepts and never answers, "junk" sends bytes that
    are not Dask's framing, "closed" is a port nobody listens on.  Returns (port, close())."""
    if mode == "closed":
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        return port, lambda: None
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    srv.settimeout(0.2)
    stop = threading.Event()
    conns = []

    def serve():
        deadline = time.monotonic() + 60          # bounded: the listener stops by itself
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                c, _ = srv.accept()
            except (TimeoutError, OSError):
                continue
            conns.append(c)
            if mode == "junk":
                with contextlib.suppress(OSError):
                    c.sendall(b"\xff" * 64 + b"HTTP/1.0 400 junk\r\n\r\n")

    th = threading.Thread(target=serve, daemon=True)
    th.start()

    def close():
        stop.set()
        th.join(2)
        for c in conns:
            c.close()
        srv.close()

    return srv.getsockname()[1], close


NET_CASES = [("closed", "cannot reach"), ("silent", "did not answer"), ("junk", "not a Dask handshake")]


# --------------------------------------------------------------------------------------------------
# Running the table
# --------------------------------------------------------------------------------------------------
@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    while _HELD_FDS:
        os.close(_HELD_FDS.pop())


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_cli_case(case, in_tmp, capsys):
    if case.setup is not None:
        case.setup(in_tmp)
    capsys.readouterr()
    before = snapshot(in_tmp)
    code, out, err = run_cli(case.argv, capsys)
    check_outcome(code, err, case.code, case.match, before, snapshot(in_tmp), in_tmp)
    if case.post is not None:
        case.post(in_tmp, out, err)


@pytest.mark.parametrize("mode,why", NET_CASES, ids=[m for m, _ in NET_CASES])
def test_network_listener(mode, why, in_tmp, capsys):
    """A study against a closed port, a silent and a junk-sending listener on 127.0.0.1 fails within
    --timeout (+ import slack) with one line, and writes nothing."""
    (in_tmp / "s.toml").write_text(STUDY)
    port, close = _listener(mode)
    try:
        before = snapshot(in_tmp)
        t0 = time.monotonic()
        code, out, err = run_cli(["sweep", "s.toml", "--out", "st", "--quiet", "--scheduler",
                                  f"tcp://127.0.0.1:{port}", "--timeout", "2"], capsys)
        elapsed = time.monotonic() - t0
    finally:
        close()
    check_outcome(code, err, 2, why, before, snapshot(in_tmp), in_tmp)
    assert elapsed < 2 + 15, elapsed
    assert not (in_tmp / "st").exists()


# -- full disk: a 1 MiB tmpfs -----------------------------------------------------------------------
@pytest.fixture
def small_tmpfs(tmp_path):
    mnt = tmp_path / "full"
    mnt.mkdir()
    if not IS_ROOT or shutil.which("mount") is None:
        pytest.skip("mounting a 1 MiB tmpfs needs root (mount -t tmpfs)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True,
                       timeout=20)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=20)


def test_full_disk_refused_up_front(small_tmpfs, capsys):
    before = snapshot(small_tmpfs)
    code, out, err = run_cli(["run", "free", "--out", small_tmpfs / "r", *TINY, "--set", "sim.t_final=2"],
                             capsys)
    check_outcome(code, err, 2, r"needs about .* of disk", before, snapshot(small_tmpfs), small_tmpfs)
    assert not (small_tmpfs / "r").exists()


def test_full_disk_while_writing(small_tmpfs, capsys, monkeypatch):
    """The disk fills while the run writes (the up-front estimate is bypassed, as if another program
    filled it meanwhile): one line, no temporary file left, every file on disk in the manifest."""
    import uwteleop.cli.run as run_cli_module

    monkeypatch.setattr(run_cli_module, "check_disk", lambda *a, **k: None)
    (small_tmpfs / "filler").write_bytes(b"\0" * (1024 * 1024 - 200 * 1024))
    before = snapshot(small_tmpfs)
    code, out, err = run_cli(["run", "free", "--out", small_tmpfs / "r", "--set", "sim.t_final=0.02"],
                             capsys)
    check_outcome(code, err, 2, "No space left", before, snapshot(small_tmpfs), small_tmpfs)
    assert not [p for p in small_tmpfs.rglob("*") if p.name.endswith(".tmp")]


# --------------------------------------------------------------------------------------------------
# Resume trusts nothing
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    (root / "s.toml").write_text(STUDY)
    assert main(["sweep", str(root / "s.toml"), "--out", str(root / "st"), "--quiet", "--no-plots"]) == 0
    return root


def _corrupt(kind):
    def f(chunk: Path, other: Path | None):
        data = chunk.read_bytes()
        if kind == "truncated":
            chunk.write_bytes(data[: len(data) // 2])
        elif kind == "empty":
            chunk.write_bytes(b"")
        elif kind == "edited-byte":
            b = bytearray(data)
            b[len(b) // 2] ^= 0xFF
            chunk.write_bytes(bytes(b))
        elif kind == "random":
            chunk.write_bytes(os.urandom(len(data)))
        elif kind == "foreign":
            chunk.write_bytes(other.read_bytes())
        elif kind == "removed-from-manifest":
            m = chunk.parents[1] / MANIFEST
            doc = json.loads(m.read_text())
            doc["files"].pop("chunks/" + chunk.name)
            m.write_text(json.dumps(doc))
        elif kind == "re-signed-edit":          # edited and its manifest hash fixed: the checksum catches it
            import io

            with np.load(chunk) as z:
                arrs = {k: z[k] for k in z.files}
            arrs["metric__rms_pos_error"] = arrs["metric__rms_pos_error"] * 2
            buf = io.BytesIO()
            np.savez(buf, **arrs)
            chunk.write_bytes(buf.getvalue())
            m = chunk.parents[1] / MANIFEST
            doc = json.loads(m.read_text())
            doc["files"]["chunks/" + chunk.name]["sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()
            m.write_text(json.dumps(doc))
        elif kind == "fifo":
            chunk.unlink()
            os.mkfifo(chunk)
        elif kind == "folder":
            chunk.unlink()
            chunk.mkdir()
    return f


RESUME = ["truncated", "empty", "edited-byte", "random", "foreign", "removed-from-manifest",
          "re-signed-edit", "fifo"]


@pytest.mark.parametrize("kind", RESUME)
def test_resume_recomputes_bad_chunk(kind, finished_study, tmp_path, capsys):
    import xarray as xr

    src = finished_study / "st"
    st = tmp_path / "st"
    shutil.copytree(src, st, symlinks=True)
    other = tmp_path / "other"
    (tmp_path / "o.toml").write_text(STUDY.replace("[50, 100]", "[70, 90]"))
    other_chunk = None
    if kind == "foreign":
        assert main(["sweep", str(tmp_path / "o.toml"), "--out", str(other), "--quiet", "--no-plots"]) == 0
        other_chunk = other / "chunks" / "chunk_000001.npz"
    capsys.readouterr()
    _corrupt(kind)(st / "chunks" / "chunk_000001.npz", other_chunk)
    code, out, err = run_cli(["sweep", finished_study / "s.toml", "--out", st,
                              "--resume", "--quiet", "--no-plots"], capsys)
    assert "Traceback" not in err, err
    assert code == 0, err
    warn = [ln for ln in err.splitlines() if "chunk_000001" in ln]
    assert len(warn) == 1 and warn[0].startswith("warning:") and "computing it again" in warn[0], err
    with xr.open_dataset(src / "study.nc", engine="h5netcdf") as a, \
            xr.open_dataset(st / "study.nc", engine="h5netcdf") as b:
        np.testing.assert_array_equal(a["rms_pos_error"].values, b["rms_pos_error"].values)


def test_resume_keeps_good_chunks_and_force_keeps_user_chunks(finished_study, tmp_path, capsys):
    st = tmp_path / "st"
    shutil.copytree(finished_study / "st", st)
    (st / "chunks" / "mine.txt").write_text("my notes")
    (st / "mine.csv").write_text("mine")
    before = snapshot(tmp_path)
    code, out, err = run_cli(["sweep", finished_study / "s.toml", "--out", st, "--force", "--quiet",
                              "--no-plots"], capsys)
    check_outcome(code, err, 0, "", before, snapshot(tmp_path), tmp_path)
    assert (st / "chunks" / "mine.txt").read_text() == "my notes"
    assert (st / "mine.csv").read_text() == "mine"


def test_force_refuses_users_chunk_file(finished_study, tmp_path, capsys):
    st = tmp_path / "st"
    st.mkdir()
    (st / "chunks").mkdir()
    (st / "chunks" / "chunk_000000.npz").write_bytes(b"my own data")
    before = snapshot(tmp_path)
    code, out, err = run_cli(["sweep", finished_study / "s.toml", "--out", st, "--force", "--quiet",
                              "--no-plots"], capsys)
    check_outcome(code, err, 2, "chunk_000000.npz', which uwteleop did not write", before,
                  snapshot(tmp_path), tmp_path)
    assert (st / "chunks" / "chunk_000000.npz").read_bytes() == b"my own data"


def test_study_fingerprint_has_the_version(finished_study, monkeypatch):
    from uwteleop.study import specs

    spec = specs.sweep_spec("free", {"asmc.K_d": [50.0]})
    a = spec.fingerprint(1, [])
    monkeypatch.setattr(specs, "__version__", "9.9.9")
    assert spec.fingerprint(1, []) != a


# --------------------------------------------------------------------------------------------------
# Concurrency and signals (subprocesses, each with a timeout)
# --------------------------------------------------------------------------------------------------
def _popen(args, cwd):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "uwteleop", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


LONG_MC = MC.replace("n = 2", "n = 400").replace('"sim.t_final" = 0.05', '"sim.t_final" = 1.0') \
    .replace("chunk_size = 1", "chunk_size = 8")


def _wait_for(pred, timeout):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_a_signal_that_lands_in_a_finalizer_is_delivered_again():
    """Python can only print "Exception ignored" for a KeyboardInterrupt raised inside an object's
    __del__ (seen in CI: a ZipFile closed by the garbage collector as Ctrl-C came); the commands'
    unraisable hook delivers the signal again instead, and passes anything else on."""
    from types import SimpleNamespace

    from uwteleop.cli import _redeliver_unraisable

    seen = []
    hook = _redeliver_unraisable(seen.append)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            hook(SimpleNamespace(exc_value=KeyboardInterrupt()))
            assert seen == []                      # not printed
            time.sleep(5.0)                        # the signal, delivered again, interrupts this
        other = SimpleNamespace(exc_value=ValueError("not a signal"))
        hook(other)
        assert seen == [other]
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_study_and_keeps_chunks(sig, code, tmp_path):
    (tmp_path / "s.toml").write_text(LONG_MC)
    p = _popen(["montecarlo", "s.toml", "--out", "st", "--quiet", "--no-plots"], tmp_path)
    try:
        assert _wait_for(lambda: len(list((tmp_path / "st" / "chunks").glob("chunk_*.npz"))) >= 1, 120), \
            p.communicate(timeout=5)
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert "Traceback" not in err, err
    assert p.returncode == code, err
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("warning:")]
    assert len(lines) == 1 and f"interrupted by {signal.Signals(sig).name}" in lines[0], err
    kept = sorted((tmp_path / "st" / "chunks").glob("chunk_*.npz"))
    assert kept
    doc = json.loads((tmp_path / "st" / MANIFEST).read_text())
    for c in kept:                         # every kept chunk is whole and listed
        assert doc["files"]["chunks/" + c.name]["sha256"] == hashlib.sha256(c.read_bytes()).hexdigest()
    assert not list((tmp_path / "st").rglob("*.tmp"))


def test_two_concurrent_force_studies_one_fails_at_once(tmp_path):
    (tmp_path / "s.toml").write_text(LONG_MC)
    a = _popen(["montecarlo", "s.toml", "--out", "st", "--quiet", "--no-plots", "--force"], tmp_path)
    try:
        assert _wait_for(lambda: (tmp_path / "st" / LOCK).exists(), 60)
        t0 = time.monotonic()
        b = _popen(["montecarlo", "s.toml", "--out", "st", "--quiet", "--no-plots", "--force"], tmp_path)
        out, err = b.communicate(timeout=60)
        assert time.monotonic() - t0 < 30
    finally:
        a.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            a.communicate(timeout=60)
        if a.poll() is None:
            a.kill()
            a.communicate()
    assert b.returncode == 2 and "Traceback" not in err, err
    assert "another uwteleop command" in err and len(err.strip().splitlines()) == 1, err


def test_sigterm_during_run_leaves_no_partial_file(tmp_path):
    p = _popen(["run", "free", "--out", "r", "--set", "sim.t_final=300"], tmp_path)
    try:
        assert _wait_for(lambda: (tmp_path / "r" / LOCK).exists(), 60)
        time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 143 and "Traceback" not in err, err
    left = list((tmp_path / "r").iterdir()) if (tmp_path / "r").exists() else []
    assert not [x for x in left if x.name.endswith(".tmp")], left


# --------------------------------------------------------------------------------------------------
# The Python API
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    root = tmp_path_factory.mktemp("traj")
    traj = uwteleop.simulate("free", **{"sim.t_final": 0.05})
    path = traj.save(root / "t.npz")
    return traj, path


def _npz(path, **arrays):
    np.savez(path, **arrays)


def _bad_traj(kind, good: Path, tmp: Path) -> Path:
    p = tmp / "bad.npz"
    data = good.read_bytes()
    with np.load(good) as z:
        arrs = {k: z[k] for k in z.files}
    meta = json.loads(str(arrs["meta"]))
    if kind == "missing":
        return tmp / "nosuch.npz"
    if kind == "folder":
        p.mkdir()
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "truncated":
        p.write_bytes(data[: len(data) // 3])
    elif kind == "random":
        p.write_bytes(os.urandom(4096))
    elif kind == "text":
        p.write_text("t,x_m\n0,1\n")
    elif kind == "npy":
        np.save(p.with_suffix(".npy"), np.zeros(3))
        p = p.with_suffix(".npy")
    elif kind == "no-meta":
        arrs.pop("meta")
        _npz(p, **arrs)
    elif kind == "meta-not-json":
        arrs["meta"] = np.array("{not json")
        _npz(p, **arrs)
    elif kind == "meta-list":
        arrs["meta"] = np.array("[1, 2]")
        _npz(p, **arrs)
    elif kind == "wrong-format":
        meta["format"] = 99
        arrs["meta"] = np.array(json.dumps(meta))
        _npz(p, **arrs)
    elif kind == "signal-absent":
        arrs.pop("sig_x_m")
        _npz(p, **arrs)
    elif kind == "different-lengths":
        arrs["sig_x_m"] = arrs["sig_x_m"][:-3]
        _npz(p, **arrs)
    elif kind == "2d-signal":
        arrs["sig_x_m"] = np.zeros((2, arrs["t"].size))
        _npz(p, **arrs)
    elif kind == "string-signal":
        arrs["sig_x_m"] = np.array(["a"] * arrs["t"].size)
        _npz(p, **arrs)
    elif kind == "object-pickle":
        np.savez(p, **{**arrs, "sig_x_m": np.array([object()] * 3, dtype=object)})
    elif kind == "names-not-list":
        meta["names"] = "x_m"
        arrs["meta"] = np.array(json.dumps(meta))
        _npz(p, **arrs)
    elif kind == "params-missing":
        meta.pop("params")
        arrs["meta"] = np.array(json.dumps(meta))
        _npz(p, **arrs)
    return p


TRAJ_BAD = ["missing", "folder", "fifo", "empty", "truncated", "random", "text", "npy", "no-meta",
            "meta-not-json", "meta-list", "wrong-format", "signal-absent", "different-lengths", "2d-signal",
            "string-signal", "object-pickle", "names-not-list", "params-missing"]


@pytest.mark.parametrize("kind", TRAJ_BAD)
def test_trajectory_load_raises_one_type(kind, saved, tmp_path):
    p = _bad_traj(kind, saved[1], tmp_path)
    with pytest.raises(DataFileError) as info:
        uwteleop.Trajectory.load(p)
    msg = str(info.value)
    assert str(p) in msg and "\n" not in msg and info.value.reason


def test_trajectory_load_good_file_equal(saved):
    assert uwteleop.Trajectory.load(saved[1]) == saved[0]


STUDY_BAD = ["missing", "empty", "random", "folder-without-study", "text", "trajectory-npz"]


@pytest.mark.parametrize("kind", STUDY_BAD)
def test_load_study_raises_one_type(kind, saved, tmp_path):
    from uwteleop.study import load_study

    p = tmp_path / "study.nc"
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "random":
        p.write_bytes(os.urandom(2048))
    elif kind == "folder-without-study":
        p = tmp_path / "d"
        p.mkdir()
    elif kind == "text":
        p.write_text("not netcdf")
    elif kind == "trajectory-npz":
        shutil.copy(saved[1], p)
    with pytest.raises(DataFileError) as info:
        load_study(p)
    assert "\n" not in str(info.value) and "cannot load" in str(info.value)


def test_load_study_foreign_netcdf(tmp_path):
    import xarray as xr

    from uwteleop.study import load_study

    p = tmp_path / "x.nc"
    xr.Dataset({"a": ("x", np.zeros(3))}).to_netcdf(p, engine="h5netcdf")
    with pytest.raises(DataFileError, match="not a uwteleop study"):
        load_study(p)


NUMPY_OK = [("sim.T", np.float32(0.001)), ("sim.T", np.float64(0.001)), ("asmc.K_d", np.int64(50)),
            ("asmc.K_d", np.int32(50)), ("sim.substeps", np.int64(2)), ("sim.substeps", np.uint8(2)),
            ("sim.seed", np.int64(3)), ("dob.enabled", np.bool_(False)),
            ("asmc.eta_hat0", np.array([1.0, 0.5, 0.1])), ("asmc.eta_hat0", [np.float32(1), 0.5, 0.1]),
            ("slave.disturbance", np.str_("damping"))]


@pytest.mark.parametrize("key,value", NUMPY_OK, ids=[f"{k}-{type(v).__name__}" for k, v in NUMPY_OK])
def test_numpy_scalars_are_numbers(key, value):
    cfg = uwteleop.Config().with_overrides({key: value})
    got = cfg.get(key)
    want = value.tolist() if isinstance(value, np.ndarray) else value
    if isinstance(got, tuple):
        assert list(got) == pytest.approx([float(x) for x in want])
    else:
        assert got == want and type(got) in (int, float, bool, str)


NUMPY_BAD = [("sim.substeps", np.float32(1.5), "whole number"), ("dob.enabled", np.int64(1), "true or false"),
             ("sim.T", np.float32("nan"), "finite"), ("asmc.K_d", np.bool_(True), "must be a number"),
             ("sim.substeps", 1.5, "whole number"), ("sim.T", 10**400, "finite"),
             ("asmc.eta_hat0", np.zeros((3, 1)), "array of")]


@pytest.mark.parametrize("key,value,why", NUMPY_BAD, ids=[f"{k}-{v!r}" for k, v, _ in NUMPY_BAD])
def test_config_rejects(key, value, why):
    with pytest.raises(ConfigError, match=why):
        uwteleop.Config().with_overrides({key: value})


@pytest.mark.parametrize("workers,ok", [(1.5, False), (0, False), (True, False), (np.int64(1), True),
                                        ("2", False), (10**6, False)])
def test_study_workers_checked(workers, ok):
    from uwteleop.study.execution import check_study_settings

    if ok:
        assert check_study_settings(workers=workers)[0] == 1
    else:
        with pytest.raises(ConfigError, match="workers"):
            check_study_settings(workers=workers)


def test_sweep_api_rejects_fractional_workers_before_anything(tmp_path):
    with pytest.raises(ConfigError, match="workers = 1.5"):
        uwteleop.sweep("free", {"asmc.K_d": [np.int64(50)]}, workers=1.5, out=tmp_path / "s",
                       overrides={"sim.t_final": 0.05, "sim.t_transient": 0.01})
    assert not (tmp_path / "s").exists()


def test_metrics_json_is_strict_with_reasons(in_tmp, capsys):
    """t_final below t_transient: the steady metrics are undefined, written as null with the reason."""
    assert main(["run", "free", "--out", "r", "--set", "sim.t_final=0.05"]) == 0
    text = (in_tmp / "r" / "metrics.json").read_text()

    def refuse(c):
        raise AssertionError(f"non-standard JSON constant {c}")

    doc = json.loads(text, parse_constant=refuse)
    assert doc["rms_pos_error_steady"] is None
    assert "sim.t_transient" in doc["non_finite"]["rms_pos_error_steady"]
    assert math.isfinite(doc["rms_pos_error"])
    json.dumps(doc, allow_nan=False)


def test_unknown_stability_is_not_smooth():
    """A run whose chattering ratio is NaN is stability 3 (unknown), not 0 (smooth)."""
    from uwteleop.analysis.metrics import SCALAR_METRICS
    from uwteleop.study.dataset import merge_chunks
    from uwteleop.study.specs import sweep_spec

    spec = sweep_spec("free", {"asmc.K_d": [50.0, 60.0, 70.0]})
    metrics = {k: np.zeros(3) for k in [*SCALAR_METRICS, "boundary_layer_gain_limit"]}
    metrics["chattering_ratio"] = np.array([np.nan, 0.001, 0.5])
    chunk = dict(start=0, stop=3, metrics=metrics, diverged=np.zeros(3, bool),
                 divergence_t=np.full(3, np.nan),
                 divergence_signal=np.array(["", "", ""]), divergence_value=np.full(3, np.nan),
                 n_logged=np.full(3, 10), log_runs=np.zeros(0, np.int64))
    ds = merge_chunks(spec, [chunk], 0.025)
    assert list(ds["stability"].values) == [3, 0, 1]


def test_api_study_threshold_checked_up_front(tmp_path):
    with pytest.raises(ConfigError, match="chatter_threshold"):
        uwteleop.sweep("free", {"asmc.K_d": [50.0]}, chatter_threshold=float("nan"), out=tmp_path / "s")
    assert not (tmp_path / "s").exists()


def test_api_simulate_refuses_beyond_budget():
    with pytest.raises(ConfigError, match="needs about"):
        uwteleop.simulate("free", **{"sim.t_final": 49999.0})


def test_read_toml_does_not_block_on_fifo(tmp_path):
    from uwteleop.config import read_toml

    os.mkfifo(tmp_path / "f.toml")
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="FIFO"):
        read_toml(tmp_path / "f.toml")
    assert time.monotonic() - t0 < 5


# -- issue 24's smaller list: the API rows --------------------------------------------------------
def _config_sim_none():
    return uwteleop.Config(sim=None)


def _config_nosuch():
    return uwteleop.Config(nosuch=1)


def _master_of_a_scenario_name():
    from uwteleop.deploy import MasterController

    return MasterController("contact")


def _slave_limits_junk():
    from uwteleop.deploy import SlaveController

    return SlaveController(limits=3)


API_BAD = [
    ("Config(sim=None)", _config_sim_none,
     r"Config\(sim=None\): must be a SimParams \(the \[sim\] section\)"),
    ("Config(nosuch=1)", _config_nosuch,
     r"Config\(nosuch=...\): unknown section 'nosuch'; allowed: operator"),
    ("MasterController('contact')", _master_of_a_scenario_name,
     r"MasterController\('contact'\): the first argument must be a Config, not a scenario name"),
    ("SlaveController(limits=3)", _slave_limits_junk, r"limits=3\): must be a SiteLimits"),
]


@pytest.mark.parametrize("make,why", [(m, w) for _, m, w in API_BAD], ids=[i for i, _, _ in API_BAD])
def test_api_constructors_raise_config_error(make, why):
    with pytest.raises(ConfigError, match=why) as info:
        make()
    assert "\n" not in str(info.value)


SITE_BIG_INT = [("master", "x_m", 1), ("master", "t", 0), ("slave", "v_s", 2), ("slave", "f_s", 3)]


@pytest.mark.parametrize("site,field,i", SITE_BIG_INT, ids=[f"{s}-{f}" for s, f, _ in SITE_BIG_INT])
def test_site_update_with_an_int_beyond_float_faults(site, field, i):
    """A Python int beyond the float range (10**400) in a deployed site's update: the site enters the
    fault state naming the input and why (it raised ValueError before); the command is the safe one."""
    from uwteleop.deploy import MasterController, SlaveController

    ctl = (MasterController if site == "master" else SlaveController)()
    ctl.activate()
    args = [0.0, 0.0, 0.0, 0.0]
    args[i] = 10**400
    u, msg = ctl.update(*args)
    assert u == 0.0 and isinstance(msg, bytes)
    assert ctl.fault.startswith(f"wrong input type: {field} = int of 1329 bits"), ctl.fault
    assert "beyond the float range" in ctl.fault


def test_ndof_site_update_with_an_int_time_beyond_float_faults():
    from uwteleop.config.resolve import resolve_scenario
    from uwteleop.deploy import NdofMasterController

    ctl = NdofMasterController(resolve_scenario("planar2-free").config)
    ctl.activate()
    z = np.zeros(ctl.n)
    ctl.update(10**400, z.copy(), z.copy(), np.zeros(len(ctl.cfg.operator.f_amp))
               if hasattr(ctl.cfg.operator, "f_amp") else z.copy())
    assert ctl.fault is not None and "beyond the float range" in ctl.fault, ctl.fault


def test_trajectory_repr_is_a_summary():
    traj = uwteleop.simulate("free", **{"sim.t_final": 0.05, "sim.t_transient": 0.01})
    r = repr(traj)
    assert len(r) < 400 and "\n" not in r, r
    assert r.startswith("Trajectory(scenario 'free'; 51 samples, t = 0 .. 0.05 s; signals [")
    assert f"rms_pos_error {traj.metrics['rms_pos_error']:.4g} m" in r


# -- issue 24's smaller list: the subprocess rows ---------------------------------------------------
def test_a_closed_stdout_ends_quietly_with_141(tmp_path):
    """``uwteleop config free --describe | head -0``: the reader is gone before the first line; the
    command ends with 141 (128 + SIGPIPE), no message, instead of exit 2 "cannot write"."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r, w = os.pipe()
    os.close(r)                                   # nobody reads
    try:
        p = subprocess.run([sys.executable, "-m", "uwteleop", "config", "free", "--describe"], cwd=tmp_path,
                           env=env, stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(w)
    assert p.returncode == 141, p.stderr
    assert p.stderr == "", p.stderr


def test_an_inproc_scheduler_error_prints_once_and_exits(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)
    t0 = time.monotonic()
    p = _popen(["sweep", "s.toml", "--out", "st", "--quiet", "--scheduler", "inproc://x", "--timeout", "2"],
               tmp_path)
    out, err = p.communicate(timeout=120)
    elapsed = time.monotonic() - t0
    assert p.returncode == 2 and "Traceback" not in err and "Exception ignored" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no scheduler listens" in lines[0], err
    assert elapsed < 60, elapsed                   # no Client left to time out at exit
    assert not (tmp_path / "st").exists()


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_app_port_0_prints_the_bound_url_and_stops_with_the_signals_code(sig, code, tmp_path):
    pytest.importorskip("bokeh")
    import re
    import urllib.request

    p = _popen(["app", "--port", "0"], tmp_path)
    try:
        line = ""
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and "http://" not in line:
            line = p.stdout.readline()
            if not line and p.poll() is not None:
                pytest.fail(f"the app exited: {p.communicate()[1]}")
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m and int(m.group(1)) != 0, line
        with urllib.request.urlopen(m.group(0), timeout=60) as resp:     # the printed URL serves the page
            assert resp.status == 200 and b"bokeh" in resp.read().lower()
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == code, err
    assert "Traceback" not in err and f"stopped by {signal.Signals(sig).name}" in err, err


def test_the_table_is_big_enough():
    n = len(CASES) + len(NET_CASES) + len(RESUME) + len(TRAJ_BAD) + len(STUDY_BAD) + len(NUMPY_OK) \
        + len(NUMPY_BAD) + 6 + 2 + 12
    assert n >= 150, n

"""The output-folder rules (issue 24): every command that takes ``--force`` succeeds with it, twice in a
row, replacing its own results and keeping the user's files; no write, read or delete leaves the
folder through a symbolic link (planted ones); ``uwteleop report`` follows the same rules.

The CLI runs in-process (``uwteleop.cli.main``) with tiny runs; ``serve`` (two sites over loopback UDP)
in subprocesses with timeouts.  Every case snapshots a folder *outside* the output folder, which a
planted link points at, and asserts it is byte for byte unchanged.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import uwteleop
from uwteleop.cli import main
from uwteleop.io.files import LOCK, MANIFEST

TINY = ["--set", "sim.t_final=0.05", "--set", "sim.t_transient=0.01"]
TINY2 = ["--set", "sim.t_final=0.06", "--set", "sim.t_transient=0.01"]     # the second run differs
SRC = str(Path(uwteleop.__file__).resolve().parents[1])

STUDY = """[study]
scenario = "free"
chunk_size = 1
[config]
"sim.t_final" = {t}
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
"sim.t_final" = {t}
"sim.t_transient" = 0.01
[distributions]
"slave.m_ad_amp" = ["uniform", 2.5, 7.5]
"""


def tree(root: Path) -> dict[str, str]:
    """Every entry under ``root`` (links not followed): relative path -> sha256, "dir" or "link"."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "link -> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def manifest(root: Path) -> dict:
    return json.loads((root / MANIFEST).read_text())


def on_disk_is_listed(root: Path, user: set[str]) -> None:
    """Every regular file under ``root`` is in its manifest with its hash, or one of the user's."""
    files = manifest(root)["files"]
    for rel, h in tree(root).items():
        if h == "dir" or rel in (MANIFEST, LOCK) or rel in user:
            continue
        assert rel in files, f"{rel} on disk but not in the manifest"
        assert files[rel]["sha256"] == h, rel
    for rel in files:
        assert (root / rel).is_file(), f"{rel} listed but absent"


def cli(argv, capsys):
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, cap.err
    return code, cap.out, cap.err


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --------------------------------------------------------------------------------------------------
# Every --force command, twice in a row
# --------------------------------------------------------------------------------------------------
def _study(kind, t):
    def make(tmp):
        (tmp / f"{kind}-{t}.toml").write_text((STUDY if kind == "sweep" else MC).format(t=t))
        return [kind, f"{kind}-{t}.toml", "--quiet", "--no-plots"]
    return make


# command id -> (argv of the first run, argv of the second run (a different input), the folder, a
# file whose content must change between the runs, the text it must hold after the second run)
FORCE = {
    "run": (["run", "free", *TINY], ["run", "free", *TINY2], "config.toml", "t_final = 0.06"),
    "reproduce": (["reproduce", *TINY], ["reproduce", *TINY2], "free/config.toml", "t_final = 0.06"),
    "reproduce-channel": (["reproduce", "--channel", "tether", *TINY],
                          ["reproduce", "--channel", "tether", *TINY2], "contact-tdpa/config.toml",
                          "t_final = 0.06"),
    "compare": (["compare", "--scenarios", "free", "--controllers", "asmc", "--masters", "dob",
                 "--no-plots", *TINY],
                ["compare", "--scenarios", "free", "--controllers", "asmc", "--masters", "dob",
                 "--no-plots", *TINY2], "comparison.md", "free"),
    "analyze": (["analyze", "dob", "--points", "20"], ["analyze", "dob", "--points", "30"],
                "dob.csv", None),
}


@pytest.mark.parametrize("name", list(FORCE), ids=list(FORCE))
def test_force_twice_replaces_the_results_and_keeps_the_users_files(name, in_tmp, capsys):
    first, second, changed, holds = FORCE[name]
    out = in_tmp / "o"
    code, _, err = cli([*first, "--out", out], capsys)
    assert code == 0, err
    before = (out / changed).read_bytes()
    (out / "notes.txt").write_text("mine")
    sub = (out / changed).parent
    if sub != out:
        (sub / "my-notes.txt").write_text("mine too")
    code, _, err = cli([*second, "--out", out], capsys)              # no --force: refused, nothing changes
    assert code == 2 and "not empty" in err and "--force" in err and "force=True" not in err, err
    assert (out / changed).read_bytes() == before
    for attempt in (1, 2):                                            # --force twice in a row
        code, _, err = cli([*second, "--out", out, "--force"], capsys)
        assert code == 0, f"--force run {attempt}: {err}"
        after = (out / changed).read_bytes()
        assert after != before, changed
        if holds:
            assert holds in after.decode()
        assert (out / "notes.txt").read_text() == "mine"
        if sub != out:
            assert (sub / "my-notes.txt").read_text() == "mine too"
        on_disk_is_listed(out, {"notes.txt", os.path.relpath(sub / "my-notes.txt", out)})
        assert not list(out.rglob("*.tmp"))
    if name == "analyze":      # 30 points the second time: the csv has 30 rows, not 20
        assert (out / "dob.csv").read_text().count("\n") == 31


def test_reproduce_force_replaces_every_scenarios_results(in_tmp, capsys):
    """The issue's case: reproduce, then reproduce --force: every scenario's files are the second
    run's (t_final 0.06: 61 samples in each trajectory.csv), the tables too."""
    out = in_tmp / "rpf"
    assert cli(["reproduce", "--out", out, *TINY], capsys)[0] == 0
    code, stdout, err = cli(["reproduce", "--out", out, "--force", *TINY2], capsys)
    assert code == 0, err
    for scen in ("free", "contact", "intermittent"):
        assert (out / scen / "trajectory.csv").read_text().count("\n") == 1 + 61, scen
        assert "t_final = 0.06" in (out / scen / "config.toml").read_text()
    assert (out / "metrics.md").read_text() in stdout
    assert set(manifest(out)["files"]) == {
        "metrics.md", "metrics.csv", "figures.png",
        *(f"{s}/{f}" for s in ("free", "contact", "intermittent")
          for f in ("config.toml", "trajectory.csv", "trajectory.npz", "metrics.json",
                    "positions_forces.png", "details.png"))}


@pytest.mark.parametrize("kind", ["sweep", "montecarlo"])
def test_study_force_twice(kind, in_tmp, capsys):
    out = in_tmp / "st"
    code, _, err = cli([*_study(kind, 0.05)(in_tmp), "--out", out], capsys)
    assert code == 0, err
    (out / "notes.txt").write_text("mine")
    (out / "chunks" / "mine.txt").write_text("mine")
    for _ in (1, 2):
        code, _, err = cli([*_study(kind, 0.06)(in_tmp), "--out", out, "--force"], capsys)
        assert code == 0, err
        assert (out / "notes.txt").read_text() == "mine"
        assert (out / "chunks" / "mine.txt").read_text() == "mine"
        on_disk_is_listed(out, {"notes.txt", "chunks/mine.txt"})
    import xarray as xr

    with xr.open_dataset(out / "study.nc", engine="h5netcdf") as ds:
        assert 't_final = 0.06' in ds.attrs["base_config"]


def test_report_force_twice(in_tmp, capsys):
    pytest.importorskip("bokeh")
    out = in_tmp / "r"
    assert cli(["run", "free", "--out", out, *TINY], capsys)[0] == 0
    for _ in (1, 2):                       # its own report.html: replaced without --force
        code, stdout, err = cli(["report", out], capsys)
        assert code == 0, err
        on_disk_is_listed(out, set())
    assert "report.html" in manifest(out)["files"]
    code, stdout, err = cli(["report", out, "--force"], capsys)
    assert code == 0, err


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve_pair(cwd: Path, out_m: str, out_s: str, force: bool) -> tuple[int, int, str]:
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    port = _free_udp_port()
    flag = ["--force"] if force else []
    common = ["--scenario", "free", "--duration", "0.2", "--wait", "120", *flag]
    slave = subprocess.Popen([sys.executable, "-m", "uwteleop", "serve", "slave", "--listen",
                              f"127.0.0.1:{port}", "--out", out_s, *common], cwd=cwd, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    master = subprocess.Popen([sys.executable, "-m", "uwteleop", "serve", "master", "--connect",
                               f"127.0.0.1:{port}", "--out", out_m, *common], cwd=cwd, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, err_m = master.communicate(timeout=300)
        _, err_s = slave.communicate(timeout=300)
    finally:
        for p in (master, slave):
            if p.poll() is None:
                p.kill()
                p.communicate()
    return master.returncode, slave.returncode, err_m + err_s


def test_serve_force_twice(tmp_path):
    """``serve master|slave --out DIR --force``: the second pair of sites replaces the first's files."""
    code_m, code_s, err = _serve_pair(tmp_path, "m", "s", force=False)
    assert (code_m, code_s) == (0, 0), err
    first = (tmp_path / "s" / "trajectory.csv").read_bytes()
    (tmp_path / "s" / "notes.txt").write_text("mine")
    code_m, code_s, err = _serve_pair(tmp_path, "m", "s", force=True)
    assert (code_m, code_s) == (0, 0), err
    assert (tmp_path / "s" / "notes.txt").read_text() == "mine"
    assert (tmp_path / "s" / "trajectory.csv").read_bytes() != first      # the second run's log
    for d in ("m", "s"):
        on_disk_is_listed(tmp_path / d, {"notes.txt"} if d == "s" else set())
        assert "versions" in json.loads((tmp_path / d / "metrics.json").read_text())


# --------------------------------------------------------------------------------------------------
# Planted symbolic links: nothing leaves the folder
# --------------------------------------------------------------------------------------------------
@pytest.fixture
def outside(tmp_path):
    """A folder outside every output folder, with a file a link will point at."""
    o = tmp_path / "outside"
    o.mkdir()
    (o / "important.txt").write_text("do not touch\n")
    (o / "secret.txt").write_text("SECRET-CONTENT-1234\n")
    return o


def _plant_manifest_entry(folder: Path, rel: str, content: bytes) -> None:
    doc = manifest(folder)
    doc["files"][rel] = {"sha256": hashlib.sha256(content).hexdigest(), "bytes": len(content)}
    (folder / MANIFEST).write_text(json.dumps(doc))


def test_force_does_not_delete_through_a_symlinked_directory(in_tmp, outside, capsys):
    """The issue's case: a manifest entry link/important.txt, link -> outside, the hash matching the
    outside file: --force must not delete it (it did)."""
    out = in_tmp / "r"
    assert cli(["run", "free", "--out", out, *TINY], capsys)[0] == 0
    os.symlink(outside, out / "link")
    _plant_manifest_entry(out, "link/important.txt", b"do not touch\n")
    before = tree(outside)
    code, _, err = cli(["run", "free", "--out", out, "--force", *TINY], capsys)
    assert code == 0, err
    assert tree(outside) == before
    warn = [ln for ln in err.splitlines() if "link/important.txt" in ln]
    assert len(warn) == 1 and warn[0].startswith("warning:") and "symbolic link" in warn[0], err
    assert "link/important.txt" not in manifest(out)["files"]        # not the tool's any more
    assert (out / "link").is_symlink()                                # the user's link stays


def test_a_symlinked_subfolder_is_refused_not_written_through(in_tmp, outside, capsys):
    out = in_tmp / "rp"
    assert cli(["reproduce", "--out", out, *TINY], capsys)[0] == 0
    import shutil

    shutil.rmtree(out / "free")
    os.symlink(outside, out / "free")                 # reproduce's sub-folder now points outside
    before, inside = tree(outside), tree(out)
    code, _, err = cli(["reproduce", "--out", out, "--force", *TINY], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "'free' is a symbolic link" in lines[0], err
    assert tree(outside) == before
    assert tree(out) == inside                         # refused before anything was deleted


def test_a_symlinked_chunks_folder_is_refused(in_tmp, outside, capsys):
    (in_tmp / "s.toml").write_text(STUDY.format(t=0.05))
    out = in_tmp / "st"
    out.mkdir()
    os.symlink(outside, out / "chunks")
    before = tree(outside)
    code, _, err = cli(["sweep", "s.toml", "--out", out, "--force", "--quiet", "--no-plots"], capsys)
    assert code == 2 and "'chunks' is a symbolic link" in err and len(err.strip().splitlines()) == 1, err
    assert tree(outside) == before


def test_a_symlinked_file_in_the_manifest_is_not_followed(in_tmp, outside, capsys):
    """metrics.json replaced by a link to an outside file with the same content: it is not the tool's
    (the link is not followed), so --force neither deletes nor writes through it."""
    out = in_tmp / "r"
    assert cli(["run", "free", "--out", out, *TINY], capsys)[0] == 0
    (outside / "metrics.json").write_bytes((out / "metrics.json").read_bytes())
    (out / "metrics.json").unlink()
    os.symlink(outside / "metrics.json", out / "metrics.json")
    before = tree(outside)
    code, _, err = cli(["run", "free", "--out", out, "--force", *TINY], capsys)
    assert code == 2 and "'metrics.json' is a symbolic link" in err, err
    assert tree(outside) == before


def test_writes_through_a_symlinked_parent_are_refused_by_the_api(tmp_path, outside):
    """atomic_write_text into a held folder, at a path under a planted link: refused, one line."""
    from uwteleop.errors import ConfigError
    from uwteleop.io.files import atomic_write_text, output_scope, prepare_out_dir

    out = tmp_path / "o"
    before = tree(outside)
    with output_scope():
        prepare_out_dir(out)
        os.symlink(outside, out / "sub")
        with pytest.raises(ConfigError, match="'sub' is a symbolic link") as info:
            atomic_write_text(out / "sub" / "important.txt", "overwritten")
        assert "\n" not in str(info.value)
        with pytest.raises(ConfigError, match="symbolic link"):
            atomic_write_text(out / "sub" / "new.txt", "new")
    assert tree(outside) == before


def test_a_hand_edited_manifest_cannot_point_outside(in_tmp, outside, capsys):
    out = in_tmp / "r"
    assert cli(["run", "free", "--out", out, *TINY], capsys)[0] == 0
    doc = manifest(out)
    for rel in ("../outside/important.txt", str(outside / "important.txt"), ".", ""):
        doc["files"][rel] = {"sha256": hashlib.sha256(b"do not touch\n").hexdigest(), "bytes": 13}
    doc["dirs"] += ["../outside", str(outside)]
    (out / MANIFEST).write_text(json.dumps(doc))
    before = tree(outside)
    code, _, err = cli(["run", "free", "--out", out, "--force", *TINY], capsys)
    assert code == 0, err
    assert tree(outside) == before and outside.is_dir()


# --------------------------------------------------------------------------------------------------
# report follows the same rules
# --------------------------------------------------------------------------------------------------
@pytest.fixture
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("rr") / "run"
    assert main(["run", "free", "--out", str(out), *TINY]) == 0
    return out


def _copy(run_dir: Path, tmp: Path) -> Path:
    import shutil

    dst = tmp / "run"
    shutil.copytree(run_dir, dst, symlinks=True)
    return dst


@pytest.fixture
def bokeh():
    return pytest.importorskip("bokeh")


def test_report_refuses_a_users_report_html_unless_force(bokeh, run_dir, tmp_path, capsys):
    d = _copy(run_dir, tmp_path)
    (d / "report.html").write_text("my own page")
    code, _, err = cli(["report", d], capsys)
    assert code == 2 and "uwteleop did not write it" in err and "--force" in err, err
    assert (d / "report.html").read_text() == "my own page"
    code, _, err = cli(["report", d, "--force"], capsys)
    assert code == 0, err
    assert (d / "report.html").read_text().startswith("<!DOCTYPE html>")
    on_disk_is_listed(d, set())


def test_report_refuses_an_existing_out_file_unless_force(bokeh, run_dir, tmp_path, capsys):
    target = tmp_path / "mine.html"
    target.write_text("mine")
    code, _, err = cli(["report", run_dir, "--out", target], capsys)
    assert code == 2 and "--out" in err and "exists" in err and "--force" in err, err
    assert target.read_text() == "mine"
    assert cli(["report", run_dir, "--out", target, "--force"], capsys)[0] == 0
    assert target.read_text().startswith("<!DOCTYPE html>")


def test_report_takes_the_lock(bokeh, run_dir, tmp_path, capsys):
    d = _copy(run_dir, tmp_path)
    fd = os.open(d / LOCK, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, _, err = cli(["report", d], capsys)
    finally:
        os.close(fd)
    assert code == 2 and "another uwteleop command" in err, err
    assert not (d / "report.html").exists()


@pytest.mark.parametrize("name", ["metrics.json", "config.toml", "trajectory.npz"])
def test_report_does_not_follow_a_symlinked_input(bokeh, run_dir, tmp_path, outside, capsys, name):
    d = _copy(run_dir, tmp_path)
    (d / name).unlink()
    os.symlink(outside / "secret.txt", d / name)
    code, _, err = cli(["report", d], capsys)
    assert code == 2 and f"'{name}' is a symbolic link" in err and len(err.strip().splitlines()) == 1, err
    assert not (d / "report.html").exists()
    assert not any("SECRET" in p.read_text(errors="replace") for p in d.rglob("*.html"))


@pytest.mark.parametrize("name,cap", [("metrics.json", "16 MiB"), ("config.toml", "16 MiB")])
def test_report_refuses_a_huge_input(bokeh, run_dir, tmp_path, capsys, name, cap):
    """A 1 GiB (sparse) file is refused from its size, unread: one line, exit 2."""
    d = _copy(run_dir, tmp_path)
    with open(d / name, "r+b") as fh:
        fh.truncate(1 << 30)
    code, _, err = cli(["report", d], capsys)
    assert code == 2 and name in err and f"more than the {cap}" in err, err


def test_report_truncates_a_huge_summary_with_a_note(bokeh, tmp_path, capsys):
    pytest.importorskip("xarray")
    import resource

    (tmp_path / "s.toml").write_text(STUDY.format(t=0.05))
    out = tmp_path / "st"
    assert cli(["sweep", tmp_path / "s.toml", "--out", out, "--quiet", "--no-plots"], capsys)[0] == 0
    with open(out / "summary.md", "ab") as fh:                    # 1 GiB, sparse: nothing on disk
        fh.truncate(1 << 30)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code, stdout, err = cli(["report", out, "--force"], capsys)
    assert code == 0, err
    page = (out / "report.html").read_text()
    assert "summary.md is 1024.0 MiB; its first 1 MiB are shown" in page
    assert (out / "report.html").stat().st_size < 8 << 20
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 512 << 10     # KiB: < 512 MiB


@pytest.mark.parametrize("name", ["metrics.json", "config.toml"])
def test_report_a_non_utf8_byte_is_one_line_exit_2(bokeh, run_dir, tmp_path, capsys, name):
    d = _copy(run_dir, tmp_path)
    data = (d / name).read_bytes()
    (d / name).write_bytes(data[:10] + b"\xff" + data[10:])
    code, _, err = cli(["report", d], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert name in lines[0] and "not UTF-8 text (byte 0xff at offset 10)" in lines[0]


def test_report_of_a_sub_run_uses_the_reproduce_folders_lock_and_manifest(bokeh, in_tmp, capsys):
    """reproduce/free is written through reproduce/'s manifest: its report joins that manifest (so a
    later reproduce --force replaces it), and is refused while reproduce/ is locked."""
    out = in_tmp / "rp"
    assert cli(["reproduce", "--out", out, *TINY], capsys)[0] == 0
    assert cli(["report", out / "free"], capsys)[0] == 0
    assert "free/report.html" in manifest(out)["files"]
    assert not (out / "free" / MANIFEST).exists()
    assert cli(["reproduce", "--out", out, "--force", *TINY2], capsys)[0] == 0
    assert not (out / "free" / "report.html").exists()          # the tool's, so --force removed it


def test_a_signal_during_a_write_waits_until_the_file_and_its_entry_agree(tmp_path, monkeypatch):
    """SIGTERM arriving while a file is written (here: from inside the write itself) stops the command
    only after the file is whole, renamed and listed: no .tmp left, no file without its entry."""
    import signal

    from uwteleop.errors import Interrupted
    from uwteleop.io import files as F

    real = F._write_at_now

    def write_and_get_a_signal(dir_fd, name, data, shown):
        if name == "big.bin":
            os.kill(os.getpid(), signal.SIGTERM)          # held back: delivered after the with block
        return real(dir_fd, name, data, shown)

    from uwteleop._signals import handler

    monkeypatch.setattr(F, "_write_at_now", write_and_get_a_signal)
    old = signal.signal(signal.SIGTERM, handler)              # the command line's handler
    out = tmp_path / "o"
    try:
        with F.output_scope():
            F.prepare_out_dir(out)
            with pytest.raises(Interrupted):
                F.atomic_write_bytes(out / "big.bin", b"x" * (1 << 20))
                pytest.fail("the signal was not delivered after the write")
            doc = manifest(out)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert (out / "big.bin").read_bytes() == b"x" * (1 << 20)
    assert doc["files"]["big.bin"]["sha256"] == hashlib.sha256(b"x" * (1 << 20)).hexdigest()
    assert not list(out.rglob("*.tmp"))

"""``uwteleop serve``'s trajectory is streamed to disk while the loop runs (issue 21): a crash or a
``kill -9`` leaves every second up to the last, whole lines only; a clean end replaces the streamed file
with the complete log, the same lines; a crashed run's log is nobody's file, so ``--force`` leaves it
alone and says so."""

from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uwteleop.cli import main
from uwteleop.deploy import bridge as B
from uwteleop.io.files import output_scope, prepare_out_dir

SRC = str(Path(__file__).resolve().parents[1] / "src")


class _Fam:
    """The part of a site family the stream uses: its columns, the fault column, and the rows it
    completes on demand (here: column 1 = 2 x column 0, filled only when asked, as the n-DOF family
    fills its kinematics)."""

    columns = ("t", "y", "fault", "period", "compute")
    fault_col = 2

    def __init__(self):
        self.filled = []

    def fill_rows(self, log, start, stop):
        self.filled.append((start, stop))
        log[start:stop, 1] = 2.0 * log[start:stop, 0]


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_the_stream_writes_each_second_what_the_loop_finished_and_the_whole_log_at_close(tmp_path,
                                                                                         monkeypatch):
    """While the loop runs: within a few of the writer's periods the file holds exactly the rows the
    loop has finished (whole lines, completed by the family first); at close every row, and the file is
    the complete log's CSV (what ``_write`` writes at a clean end)."""
    monkeypatch.setattr(B, "STREAM_EVERY", 0.05)
    fam = _Fam()
    log = np.zeros((500, 5))
    log[:, 0] = np.arange(500) * 1e-3 + 0.1
    log[:, 2] = np.arange(500) % 7 == 0
    with output_scope():
        out = prepare_out_dir(tmp_path / "out")
        st = B._Stream(out / "trajectory.csv", fam, log, "slave")
        try:
            assert _lines(out / "trajectory.csv") == [",".join(fam.columns)]
            st.done = 123
            deadline = time.monotonic() + 30.0
            while st.written < 123:
                assert time.monotonic() < deadline, "the writer did not append within 30 s"
                time.sleep(0.01)
            lines = _lines(out / "trajectory.csv")
            assert len(lines) == 1 + 123
            assert lines[1:] == B._csv_rows(log[:123], 2).splitlines()
            # completed in contiguous chunks of at most STREAM_CHUNK rows, each row once
            assert fam.filled[0][0] == 0 and fam.filled[-1][1] == 123
            assert all(a == b for (_, a), (b, _) in zip(fam.filled, fam.filled[1:], strict=False))
            assert max(b - a for a, b in fam.filled) <= B.STREAM_CHUNK
        finally:
            st.done = 500
            st.close()
        text = (out / "trajectory.csv").read_text()
        assert text == ",".join(fam.columns) + "\n" + B._csv_rows(log, 2)
        rows = list(csv.reader(text.splitlines()))
        np.testing.assert_array_equal(np.array(rows[1:], float)[:, 1], 2.0 * log[:, 0])   # filled
        assert [r[2] for r in rows[1:8]] == ["1", "0", "0", "0", "0", "0", "0"]            # an integer


def test_a_file_that_is_not_the_tools_is_never_streamed_over(tmp_path):
    """The stream opens its file exclusively: a user's file (or a crashed run's log, which the manifest
    does not list) at that name is refused, not overwritten or appended to."""
    from uwteleop.errors import ConfigError

    with output_scope():
        out = prepare_out_dir(tmp_path / "out")
        (out / "trajectory.csv").write_text("mine\n")
        with pytest.raises(ConfigError, match="'trajectory.csv' is not a file uwteleop wrote"):
            B._Stream(out / "trajectory.csv", _Fam(), np.zeros((3, 5)), "slave")
    assert (out / "trajectory.csv").read_text() == "mine\n"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(tmp: Path, name: str, *args) -> tuple[subprocess.Popen, Path]:
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    err = tmp / f"{name}.err"
    with open(err, "w") as fh:
        p = subprocess.Popen([sys.executable, "-m", "uwteleop.cli", "serve", *args], env=env,
                             stdout=subprocess.DEVNULL, stderr=fh)
    return p, err


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(600)
@pytest.mark.parametrize("scenario", ["contact", "alpha3-contact"])
def test_kill_9_of_both_sites_after_3_s_leaves_at_least_2_s_of_whole_rows(tmp_path, scenario, capsys):
    """The issue's check: the two sites over loopback with ``--out``, both killed with SIGKILL 3 s into
    their loops: each trajectory.csv holds >= 2 s of rows, every line whole, the times increasing by the
    period; and a new run with ``--force`` into the same folder refuses to touch the crashed log."""
    port = _free_port()
    common = ["--scenario", scenario, "--duration", "30", "--wait", "240", "--timeout", "1.0"]
    procs = []
    try:
        slave, s_err = _start(tmp_path, "slave", "slave", "--listen", f"127.0.0.1:{port}", "--out",
                              str(tmp_path / "s"), *common)
        procs.append(slave)
        master, m_err = _start(tmp_path, "master", "master", "--connect", f"127.0.0.1:{port}", "--out",
                               str(tmp_path / "m"), *common)
        procs.append(master)
        deadline = time.monotonic() + 420
        while "running" not in s_err.read_text() or "running" not in m_err.read_text():
            assert time.monotonic() < deadline and slave.poll() is None and master.poll() is None, \
                s_err.read_text() + m_err.read_text()
            time.sleep(0.02)
        time.sleep(3.0)
        slave.send_signal(signal.SIGKILL)
        master.send_signal(signal.SIGKILL)
        slave.wait(timeout=30)
        master.wait(timeout=30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    kept = {}
    for site in ("s", "m"):
        path = tmp_path / site / "trajectory.csv"
        kept[site] = path.read_bytes()
        lines = path.read_text().split("\n")
        assert lines[-1] == ""                               # ends with a newline: whole lines only
        rows = list(csv.reader(lines[:-1]))
        width = len(rows[0])
        assert all(len(r) == width for r in rows), site
        data = np.array(rows[1:], dtype=float)
        t = data[:, rows[0].index("t")]
        # >= 2 s of rows (the writer appends every STREAM_EVERY = 0.5 s); on a loaded machine the loop
        # skips deadlines (1681 rows in 2.28 s for alpha3 here, a helper compiling beside it), so the
        # number of rows is only bounded loosely
        assert t[-1] - t[0] >= 2.0 and data.shape[0] >= 500, (site, t[-1], data.shape)
        assert np.all(np.diff(t) > 0)
        assert not (tmp_path / site / "metrics.json").exists()     # the run did not end
    # the crashed log is nobody's file: a new run with --force refuses it before it starts, in one line
    code = main(["serve", "slave", "--listen", f"127.0.0.1:{_free_port()}", "--scenario", scenario,
                 "--out", str(tmp_path / "s"), "--force", "--wait", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "trajectory.csv" in err and "left alone" in err, err
    assert (tmp_path / "s" / "trajectory.csv").read_bytes() == kept["s"]


class _Flood:
    """A socket that always has another datagram: a master of another family (an n-DOF hello with 3
    joints) flooding a 1-DOF slave.  Counts the receives and the answers."""

    def __init__(self, packet: bytes):
        self.packet, self.recvs, self.sent = packet, 0, []

    def recvfrom(self, size):
        self.recvs += 1
        return self.packet, ("127.0.0.1", 40000)

    def sendto(self, data, addr):
        self.sent.append((data, addr))


def test_a_flood_cannot_stall_the_loop():
    """An endless flood: every period takes exactly RECV_MAX datagrams and goes on (before, the loop
    drained until the socket was empty, which an endless flood never is; 2000 queued packets stalled it
    for 105 ms), the capped periods are counted, and the flooding master is answered once (its hello
    3 times, as at start-up) once per ANSWER_EVERY = 0.5 s (once in the 0.1 s run), not per packet."""
    from uwteleop import Config
    from uwteleop.deploy import wire as W
    from uwteleop.deploy.safety import SiteLimits

    cfg = Config()
    n = 100
    fam = B._family("slave", cfg, SiteLimits.from_config(cfg), "sim", n, "free")
    ctl, plant = fam.build()
    ctl.activate()
    step, log_row = fam.bind(ctl, plant)
    codec = W.Codec(W.KIND_M2S, 3)
    flood = _Flood(codec.encode(0, 0.0, W.FLAG_NDOF, *([0.0] * codec.n_values)))
    log = np.zeros((n, len(fam.columns)))
    t0 = time.monotonic()
    done, missed, events, capped = B._loop(fam, ctl, step, log_row, flood, None, n, 1e-3, 2e-4,
                                           B._Signals(), log)
    elapsed = time.monotonic() - t0             # 0.1 s on time; longer on a loaded machine
    assert done == n and capped == n
    assert flood.recvs == n * B.RECV_MAX
    answers = len(flood.sent) / 3
    assert answers == int(answers) and 1 <= answers <= 1 + elapsed / B.ANSWER_EVERY
    assert all(a == ("127.0.0.1", 40000) for _, a in flood.sent)
    assert flood.sent[0][0] == fam.hello()
    assert ctl.stats["received"] == 0 and ctl.stats["rejected"] == n * B.RECV_MAX

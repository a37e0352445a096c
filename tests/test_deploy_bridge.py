"""``uwteleop serve``: the two sites as two processes over UDP on loopback, the link dropping and
coming back after a reset, and the start-up errors (one line, exit code 2, bounded in time)."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from machine_load import Load, reference_loop
from uwteleop.cli import main
from uwteleop.deploy import wire as W

SRC = str(Path(__file__).resolve().parents[1] / "src")

# processes on loopback sockets: a listener whose peer never comes must fail in minutes (the longest
# test took 39 s at load 5 on 2 cores), not hold the suite; the two-site runs carry their own marks
pytestmark = [pytest.mark.timeout(300), pytest.mark.serial]   # wall-clock checks: run alone


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Processes:
    """Started ``uwteleop serve`` processes (``uwteleop COMMAND`` with ``command=()``: the args name it),
    each with its stderr in a file; all killed at the end."""

    def __init__(self, tmp: Path, command: tuple = ("serve",)):
        self.tmp = tmp
        self.command = command
        self.procs = []

    def start(self, name: str, *args) -> subprocess.Popen:
        env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
        err = open(self.tmp / f"{name}.err", "w")          # noqa: SIM115 (closed in stop_all)
        p = subprocess.Popen([sys.executable, "-m", "uwteleop.cli", *self.command, *args], env=env,
                             stdout=subprocess.DEVNULL, stderr=err)
        self.procs.append((p, err))
        return p

    def stderr(self, name: str) -> str:
        return (self.tmp / f"{name}.err").read_text()

    def stop_all(self) -> None:
        for p, err in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
            err.close()


@pytest.fixture(scope="module", autouse=True)
def compiled():
    """Compile the sites' kernels here first: the processes below then load them from numba's cache
    instead of each compiling them (tens of seconds on a cold cache and a loaded machine)."""
    from uwteleop import Config
    from uwteleop.deploy.bridge import _warm_up
    from uwteleop.deploy.devices import SimMasterDevice, SimSlavePlant
    from uwteleop.deploy.safety import SiteLimits

    _warm_up("master", Config(), SiteLimits(), SimMasterDevice, 2)
    _warm_up("slave", Config(), SiteLimits(), SimSlavePlant, 2)


@pytest.fixture
def procs(tmp_path):
    ps = Processes(tmp_path)
    try:
        yield ps
    finally:
        ps.stop_all()


def read_csv(path: Path) -> dict:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def wall_clock_checks(ms: dict, ss: dict, sim: dict, s: dict) -> list[str]:
    """What the two sites over loopback do on time: no fault (a 1 s watchdog), the 1 ms period (the
    median period of the loop and of the logged trajectory), every message but UDP's rare losses, and
    the errors within 2x of the simulator's for the same scenario and duration.  The failures."""
    bad = []
    for name, m in (("master", ms), ("slave", ss)):
        if m["faults"] or m["fault"] is not None:
            bad.append(f"{name}: faults {m['faults']}, fault {m['fault']}")
        if m["period_p50"] != pytest.approx(1e-3, rel=0.02):
            bad.append(f"{name}: period_p50 {m['period_p50']}")
        # every message of the peer's run arrives but the ones sent after this site's run ended (the
        # two runs end apart by the deadlines each skipped) and UDP's rare losses
        if m["messages"]["lost"] > 0.01 * m["samples"] or m["messages"]["received"] <= 0.5 * m["samples"]:
            bad.append(f"{name}: messages {m['messages']}")
    if ss["rms_pos_error"] > 2.0 * sim["rms_pos_error"]:
        bad.append(f"slave rms_pos_error {ss['rms_pos_error']} > 2 x {sim['rms_pos_error']}")
    if ms["rms_force_error"] > 2.0 * sim["rms_force_error"]:
        bad.append(f"master rms_force_error {ms['rms_force_error']} > 2 x {sim['rms_force_error']}")
    if not np.all(s["fault"] == 0):
        bad.append("slave trajectory: fault flags")
    if np.median(s["period"]) != pytest.approx(1e-3, rel=0.02):
        bad.append(f"slave trajectory: median period {np.median(s['period'])}")
    return bad


def assert_on_time_or_skip_if_loaded(load: Load, ms: dict, ss: dict, bad: list[str]) -> None:
    """On a quiet machine (measured before the run, and by the sites' own missed deadlines during it)
    the wall-clock checks must hold; on a loaded one a failed check is the machine's, not the code's:
    the test skips with the measurements (the run's other assertions have passed by then)."""
    missed = max(ms["missed_deadlines"], ss["missed_deadlines"])
    samples = min(ms["samples"], ss["samples"])
    if bad and load.loaded(missed, samples):
        pytest.skip(f"machine loaded ({load.describe(missed, samples)}): not asserted: {'; '.join(bad)}")
    assert not bad, f"on a quiet machine ({load.describe(missed, samples)}): {'; '.join(bad)}"


def realtime_options() -> tuple[list, list]:
    """The real-time options for the two sites where the machine allows them: each pinned to its own CPU
    (``--cpu``) if there are two, SCHED_FIFO priority 10 and locked memory if this process may set them
    (tried here and put back)."""
    import ctypes

    cpus = sorted(os.sched_getaffinity(0))
    s, m = ([f"--cpu={cpus[0]}"], [f"--cpu={cpus[1]}"]) if len(cpus) >= 2 else ([], [])
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        s, m = s + ["--rt-priority", "10"], m + ["--rt-priority", "10"]
    except (PermissionError, OSError, AttributeError):
        pass
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(1) == 0:                   # MCL_CURRENT, then undone: may this user lock memory?
        libc.munlockall()
        s, m = s + ["--mlockall"], m + ["--mlockall"]
    return s, m


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_two_processes_on_loopback_keep_the_period_and_track_like_the_simulator(procs, tmp_path):
    port = free_port()
    load = reference_loop()
    # a shared CI machine can stall a process for ~0.1 s (seen at load 7 on 2 cores): a watchdog of 1 s
    # here, since this test is about the period and the errors; the next test is about the watchdog
    common = ["--scenario", "contact", "--duration", "3", "--wait", "120", "--timeout", "1.0"]
    rt_s, rt_m = realtime_options()
    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--out", str(tmp_path / "s"),
                        *common, *rt_s)
    master = procs.start("master", "master", "--connect", f"127.0.0.1:{port}", "--out",
                         str(tmp_path / "m"), *common, *rt_m)
    assert master.wait(timeout=180) == 0, procs.stderr("master")
    assert slave.wait(timeout=60) == 0, procs.stderr("slave")
    if "--rt-priority" in rt_s:
        assert "slave: SCHED_FIFO priority 10" in procs.stderr("slave")
    ms = json.loads((tmp_path / "m" / "metrics.json").read_text())
    ss = json.loads((tmp_path / "s" / "metrics.json").read_text())
    for m in (ms, ss):
        assert m["samples"] == 3000 and m["messages"]["rejected"] == 0
        # the loop keeps its period: deadlines on the grid t0 + i T (an overrun skips to the next one
        # ahead); how many it missed depends on the machine's load and is reported
        # (metrics.json "missed_deadlines"), not asserted
    traj = read_csv(tmp_path / "s" / "trajectory.csv")
    assert set(traj) >= {"t", "x_s", "tau_s", "fault", "period"}
    assert np.all(np.diff(traj["t"]) > 0)
    # the operator-to-arm error aligned by device sample, against the two logs read independently: the
    # master's row k holds the x_m it sent from its sample k, the slave's row k its x_s at its sample k
    op = ss["operator_to_arm"]
    m_traj = read_csv(tmp_path / "m" / "trajectory.csv")
    e = m_traj["x_m"] - traj["x_s"]
    assert op["samples"] > 0.9 * 3000
    assert op["rms"] == pytest.approx(np.sqrt(np.mean(e * e)), rel=0.02)
    assert op["vs_simulated"] == pytest.approx(op["rms"] / ss["simulated"]["rms_pos_error"])
    bad = wall_clock_checks(ms, ss, {"rms_pos_error": ss["simulated"]["rms_pos_error"],
                                     "rms_force_error": ms["simulated"]["rms_force_error"]}, traj)
    assert_on_time_or_skip_if_loaded(load, ms, ss, bad)


@pytest.mark.slow
def test_master_killed_slave_holds_then_resynchronises_after_an_explicit_reset(procs, tmp_path):
    port = free_port()
    timeout = 1.0                         # channel.timeout: above the stalls of a loaded CI machine
    common = ["--scenario", "free", "--wait", "120", "--timeout", str(timeout)]
    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--duration", "12",
                        "--out", str(tmp_path / "s"), *common)
    m1 = procs.start("m1", "master", "--connect", f"127.0.0.1:{port}", "--duration", "20", *common)
    deadline = time.monotonic() + 150
    while "running" not in procs.stderr("m1"):
        assert time.monotonic() < deadline and m1.poll() is None, procs.stderr("m1")
        time.sleep(0.05)
    time.sleep(1.0)
    m1.kill()
    m2 = procs.start("m2", "master", "--connect", f"127.0.0.1:{port}", "--duration", "1",
                     "--out", str(tmp_path / "m2"), *common)
    deadline = time.monotonic() + 150
    while "listening" not in procs.stderr("slave") or "link lost" not in procs.stderr("slave"):
        assert time.monotonic() < deadline, procs.stderr("slave")
        time.sleep(0.05)
    while "waiting for a ready slave" not in procs.stderr("m2"):
        assert time.monotonic() < deadline and m2.poll() is None, procs.stderr("m2")
        time.sleep(0.05)
    time.sleep(1.0)                       # m2 is up and sending hellos: it must not start on its own
    assert "running" not in procs.stderr("m2") and m2.poll() is None, procs.stderr("m2")
    slave.send_signal(signal.SIGUSR1)     # the explicit reset
    assert m2.wait(timeout=150) == 0, procs.stderr("m2")
    assert slave.wait(timeout=60) == 0, procs.stderr("slave")

    s = json.loads((tmp_path / "s" / "metrics.json").read_text())
    causes = [e["fault"] for e in s["faults"]]
    assert causes[0].startswith("link lost") and causes[1] is None           # lost, then reset
    t_lost, t_reset = s["faults"][0]["t"], s["faults"][1]["t"]
    traj = read_csv(tmp_path / "s" / "trajectory.csv")
    t = traj["t"]
    # within channel.timeout: the last change of the master's x_m the slave used, before the fault
    changed = np.flatnonzero(np.diff(traj["x_m"]) != 0.0) + 1
    t_last = t[changed[t[changed] < t_lost][-1]]
    i_lost = np.flatnonzero(t >= t_lost)[0]
    # the watchdog: the first period past the timeout (the new master's hellos are of another session:
    # a linked slave obeys none of them, since a packet of another session could be anyone's replay)
    assert t[i_lost - 1] - t_last <= timeout < t_lost - t_last
    # holds: x_s stays at the position of the fault, the torque within its limit
    held = (t >= t_lost) & (t < t_reset)
    x_hold = traj["x_s"][np.flatnonzero(t < t_lost)[-1]]
    assert np.abs(traj["x_s"][held] - x_hold).max() < 0.01
    assert np.abs(traj["tau_s"]).max() <= 1000.0
    assert np.all(traj["fault"][held] == 5)                                   # F_LINK
    # after the reset the new master runs without a fault and the slave tracks it
    m2m = json.loads((tmp_path / "m2" / "metrics.json").read_text())
    assert m2m["faults"] == [] and m2m["messages"]["received"] > 0.5 * m2m["samples"]
    after = (t > t_reset + 0.2) & (traj["fault"] == 0)
    assert after.sum() > 300


# ------------------------------------------------------------------------------------------------
# bad input: one line, exit code 2, within its timeout
# ------------------------------------------------------------------------------------------------
def run_cli(capsys, *args, limit=15.0):
    """(exit code, the error lines, seconds): progress lines (``master: ...``) are not errors; each
    failure must be exactly one ``error:`` line."""
    t0 = time.monotonic()
    code = main(["serve", *args])
    elapsed = time.monotonic() - t0
    lines = capsys.readouterr().err.strip().splitlines()
    err = [line for line in lines if not line.startswith(("master: ", "slave: "))]
    return code, err, elapsed


def test_port_in_use(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        code, err, _ = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--wait", "1")
    assert code == 2 and err == [f"error: --listen 127.0.0.1:{port}: address already in use"]


def test_unreachable_peer(capsys):
    port = free_port()
    code, err, elapsed = run_cli(capsys, "master", "--connect", f"127.0.0.1:{port}", "--wait", "3")
    assert code == 2 and elapsed < 3.0 + 5.0
    assert err == [f"error: cannot reach the slave at 127.0.0.1:{port}: connection refused "
                   "(is `uwteleop serve slave` running there?)"]


def test_silent_peer_times_out(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        code, err, elapsed = run_cli(capsys, "master", "--connect", f"127.0.0.1:{port}", "--wait", "0.5")
    assert code == 2 and elapsed < 0.5 + 5.0
    assert err == [f"error: no answer from a ready slave at 127.0.0.1:{port} within --wait 0.5 s"]


def _sender(port: int, packet: bytes, stop: threading.Event):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while not stop.is_set():
            s.sendto(packet, ("127.0.0.1", port))
            time.sleep(0.01)


@pytest.mark.parametrize("packet,expect", [
    (b"hello, is this the slave?", "packets that are not uwteleop master messages (last: wrong length)"),
    (None, "speaks wire-format version 3; this site speaks version 2")])
def test_a_peer_that_sends_junk_or_another_version(capsys, packet, expect):
    if packet is None:                        # a well-formed message of wire version 3
        body = bytearray(W.Codec(W.KIND_M2S).encode(0, 0.0, 0, 0.0, 0.0, 0.0, 0.0, 0.0)[:-4])
        body[4] = 3
        import struct
        import zlib
        packet = bytes(body) + struct.pack("<I", zlib.crc32(body))
    port = free_port()
    stop = threading.Event()
    th = threading.Thread(target=_sender, args=(port, packet, stop), daemon=True)
    th.start()
    try:
        code, err, elapsed = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--wait", "1.5")
    finally:
        stop.set()
        th.join()
    assert code == 2 and elapsed < 1.5 + 5.0
    assert len([e for e in err if e.startswith("error:")]) == 1 and expect in err[-1], err


def test_master_facing_a_junk_slave(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        fake.settimeout(0.05)
        port = fake.getsockname()[1]
        stop = threading.Event()

        def answer():
            while not stop.is_set():
                try:
                    _, addr = fake.recvfrom(2048)
                except OSError:
                    continue
                fake.sendto(b"\x00" * W.message_length(W.KIND_S2M, 1), addr)
        th = threading.Thread(target=answer, daemon=True)
        th.start()
        try:
            code, err, _ = run_cli(capsys, "master", "--connect", f"127.0.0.1:{port}", "--wait", "1")
        finally:
            stop.set()
            th.join()
    assert code == 2 and "packets that are not uwteleop slave messages (last: CRC mismatch)" in err[-1]


@pytest.mark.parametrize("args,expect", [
    (["--tau-max", "0"], "error: slave.tau_max = 0.0: must be a finite number > 0"),
    (["--f-max", "-5"], "error: master.f_max = -5.0: must be a finite number > 0"),
    (["--timeout", "nan"], "error: channel.timeout = nan: must be a finite number > 0"),
    (["--duration", "0"], "error: --duration 0.0: must be a finite number > 0")])
def test_limits_and_settings_must_be_positive(capsys, args, expect):
    code, err, _ = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{free_port()}", *args)
    assert code == 2 and err == [expect]


@pytest.mark.parametrize("addr", ["localhost", "127.0.0.1:0", "127.0.0.1:70000", ":80"])
def test_bad_address(capsys, addr):
    code, err, _ = run_cli(capsys, "master", "--connect", addr)
    assert code == 2 and err == [f"error: --connect {addr!r}: must be HOST:PORT with PORT in 1..65535"]


# ------------------------------------------------------------------------------------------------
# n DOF: the same bridge with the n-DOF sites and devices (a 3-DOF arm)
# ------------------------------------------------------------------------------------------------
NDOF = "alpha3-contact"


@pytest.fixture(scope="module")
def ndof_compiled():
    """The n-DOF sites', devices' and kinematics' kernels compiled here first (see ``compiled``)."""
    from uwteleop import ndof
    from uwteleop.deploy.bridge import _family
    from uwteleop.deploy.safety import SiteLimits

    cfg = ndof.resolve(NDOF, None, {})
    for site in ("master", "slave"):
        _family(site, cfg, SiteLimits.from_config(cfg), "sim", 2, NDOF).warm_up()
    return cfg


def block(traj: dict, name: str, n: int = 3) -> np.ndarray:
    return np.column_stack([traj[f"{name}_{i}"] for i in range(n)])


@pytest.mark.slow
@pytest.mark.timeout(540)
def test_ndof_two_processes_on_loopback_keep_the_period_and_track_like_the_ndof_simulator(
        procs, tmp_path, ndof_compiled):
    from uwteleop import ndof
    from uwteleop.ndof.engine import simulate_config

    port = free_port()
    load = reference_loop()
    common = ["--scenario", NDOF, "--duration", "3", "--wait", "120", "--timeout", "1.0"]
    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--out", str(tmp_path / "s"),
                        *common)
    master = procs.start("master", "master", "--connect", f"127.0.0.1:{port}", "--out",
                         str(tmp_path / "m"), *common)
    assert master.wait(timeout=240) == 0, procs.stderr("master")
    assert slave.wait(timeout=120) == 0, procs.stderr("slave")
    ms = json.loads((tmp_path / "m" / "metrics.json").read_text())
    ss = json.loads((tmp_path / "s" / "metrics.json").read_text())
    for m in (ms, ss):
        assert m["family"] == "ndof" and m["n_dof"] == 3
        assert m["samples"] == 3000 and m["messages"]["rejected"] == 0
    # the yardstick: the n-DOF simulator's run of the same scenario and duration, run here
    sim = simulate_config(ndof.resolve(NDOF, None, {"sim.t_final": 3.0})).metrics
    for m in (ms, ss):
        for key in ("rms_pos_error", "rms_force_error"):
            assert m["simulated"][key] == sim[key]
    s = read_csv(tmp_path / "s" / "trajectory.csv")
    m = read_csv(tmp_path / "m" / "trajectory.csv")
    assert np.all(np.diff(s["t"]) > 0)
    # the logged errors are the metrics' (task-space norms, as the n-DOF simulator's)
    e = np.linalg.norm(block(s, "x_d") - block(s, "x_s"), axis=1)
    assert ss["rms_pos_error"] == pytest.approx(np.sqrt(np.mean(e * e)), rel=1e-12)
    k_force = ndof.resolve(NDOF, None, {}).master.k_force
    ef = np.linalg.norm(block(m, "f_h") - k_force * block(m, "f_s"), axis=1)
    assert ms["rms_force_error"] == pytest.approx(np.sqrt(np.mean(ef * ef)), rel=1e-12)
    # commands within their limits, per joint; the contact force along the surface normal (eq. 2)
    assert np.abs(block(s, "tau_s")).max() <= 1000.0 and np.abs(block(m, "u_m")).max() <= 500.0
    f_s = block(s, "f_s")
    nrm = np.array(ndof.resolve(NDOF, None, {}).environment.normal, float)
    nrm /= np.linalg.norm(nrm)
    np.testing.assert_allclose(f_s - np.outer(f_s @ nrm, nrm), 0.0, atol=1e-12)
    assert (f_s @ nrm).max() > 0.0
    assert_on_time_or_skip_if_loaded(load, ms, ss, wall_clock_checks(ms, ss, sim, s))


@pytest.mark.slow
def test_ndof_master_killed_slave_holds_then_resynchronises_after_an_explicit_reset(procs, tmp_path,
                                                                                   ndof_compiled):
    port = free_port()
    timeout = 1.0
    # the defaults (LuGre in the simulated slave).  After the reset the ASMC restarts on the pose held
    # since the fault and saturates the light alpha3's joints for a few periods (the elbow at 2-9 rad/s):
    # beyond the bristles' RK4 stability bound at 1 ms (~1.9 rad/s) until their relaxation was capped
    # (friction.lugre_rate; the uncapped plant blew up 10 ms after the reset)
    common = ["--scenario", NDOF, "--wait", "120", "--timeout", str(timeout)]
    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--duration", "12",
                        "--out", str(tmp_path / "s"), *common)
    m1 = procs.start("m1", "master", "--connect", f"127.0.0.1:{port}", "--duration", "20", *common)
    deadline = time.monotonic() + 200
    while "running" not in procs.stderr("m1"):
        assert time.monotonic() < deadline and m1.poll() is None, procs.stderr("m1")
        time.sleep(0.05)
    time.sleep(1.0)
    m1.kill()
    m2 = procs.start("m2", "master", "--connect", f"127.0.0.1:{port}", "--duration", "1",
                     "--out", str(tmp_path / "m2"), *common)
    deadline = time.monotonic() + 200
    while "link lost" not in procs.stderr("slave"):
        assert time.monotonic() < deadline and slave.poll() is None, procs.stderr("slave")
        time.sleep(0.05)
    while "waiting for a ready slave" not in procs.stderr("m2"):
        assert time.monotonic() < deadline and m2.poll() is None, procs.stderr("m2")
        time.sleep(0.05)
    time.sleep(1.0)                       # m2 is up and sending hellos: it must not start on its own
    assert "running" not in procs.stderr("m2") and m2.poll() is None, procs.stderr("m2")
    # a 1-DOF master's hello meanwhile: the running slave answers with its own hello and runs on
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.settimeout(5.0)
        fake.sendto(_hello(W.KIND_M2S, 1, False), ("127.0.0.1", port))
        assert W.header(fake.recv(2048)) == W.header(_hello(W.KIND_S2M, 3, True))   # its hello (its session)
    slave.send_signal(signal.SIGUSR1)     # the explicit reset
    assert m2.wait(timeout=200) == 0, procs.stderr("m2")
    assert slave.wait(timeout=120) == 0, procs.stderr("slave")
    assert "slave: refused the master at 127.0.0.1:" in procs.stderr("slave")
    assert "it runs a 1-DOF scenario" in procs.stderr("slave")

    s = json.loads((tmp_path / "s" / "metrics.json").read_text())
    causes = [e["fault"] for e in s["faults"]]
    assert causes[0].startswith("link lost") and causes[1] is None           # lost, then reset
    t_lost, t_reset = s["faults"][0]["t"], s["faults"][1]["t"]
    traj = read_csv(tmp_path / "s" / "trajectory.csv")
    t = traj["t"]
    # within channel.timeout: the last change of the reference x_d the slave used, before the fault
    x_d = block(traj, "x_d")
    changed = np.flatnonzero(np.any(np.diff(x_d, axis=0) != 0.0, axis=1)) + 1
    t_last = t[changed[t[changed] < t_lost][-1]]
    i_lost = np.flatnonzero(t >= t_lost)[0]
    # the watchdog: the first period past the timeout (the new master's hellos are of another session:
    # a linked slave obeys none of them, since a packet of another session could be anyone's replay)
    assert t[i_lost - 1] - t_last <= timeout < t_lost - t_last
    # holds: the tool stays at its position at the fault (task space), the torques within the limit
    held = (t >= t_lost) & (t < t_reset)
    x_s = block(traj, "x_s")
    x_hold = x_s[np.flatnonzero(t < t_lost)[-1]]
    assert np.linalg.norm(x_s[held] - x_hold, axis=1).max() < 0.01
    assert np.abs(block(traj, "tau_s")).max() <= 1000.0
    assert np.all(traj["fault"][held] == 5)                                   # F_LINK
    m2m = json.loads((tmp_path / "m2" / "metrics.json").read_text())
    assert m2m["faults"] == [] and m2m["messages"]["received"] > 0.5 * m2m["samples"]
    after = (t > t_reset + 0.2) & (traj["fault"] == 0)
    assert after.sum() > 300


@pytest.mark.slow
def test_ndof_master_and_1dof_slave_refuse_each_other_at_the_hello(procs, tmp_path, ndof_compiled):
    """A scenario family mismatch, two processes: each says so in one line, exit code 2, at once."""
    port = free_port()
    t0 = time.monotonic()
    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--scenario", "contact",
                        "--wait", "120")
    deadline = time.monotonic() + 120
    while "listening" not in procs.stderr("slave"):
        assert time.monotonic() < deadline and slave.poll() is None, procs.stderr("slave")
        time.sleep(0.05)
    master = procs.start("master", "master", "--connect", f"127.0.0.1:{port}", "--scenario", NDOF,
                         "--wait", "120")
    assert slave.wait(timeout=120) == 2 and master.wait(timeout=120) == 2
    assert time.monotonic() - t0 < 120                        # not the --wait: the hello decides
    for name, me, peer in (("slave", "this slave a 1-DOF scenario (--scenario contact)",
                            "the master at 127.0.0.1:"), ("master", "", f"the slave at 127.0.0.1:{port}")):
        err = [x for x in procs.stderr(name).splitlines() if not x.startswith(("master: ", "slave: "))]
        assert len(err) == 1 and err[0].startswith(f"error: scenario family mismatch: {peer}"), err
        assert me in err[0]
    assert "runs an n-DOF scenario with 3 joints, this slave a 1-DOF scenario" in procs.stderr("slave")
    assert (f"the slave at 127.0.0.1:{port} runs a 1-DOF scenario, this master an n-DOF scenario with 3 "
            f"joints (--scenario {NDOF})") in procs.stderr("master")


def _hello(kind: int, n: int, ndof: bool) -> bytes:
    codec = W.Codec(kind, n)
    return codec.encode(0, 0.0, W.FLAG_NDOF if ndof else 0, *([0.0] * codec.n_values))


@pytest.mark.parametrize("scenario,n,ndof,text", [
    (NDOF, 2, True, "an n-DOF scenario with 2 joints"),         # planar2 against alpha3
    (NDOF, 1, False, "a 1-DOF scenario"),
    ("contact", 1, True, "an n-DOF scenario with 1 joint")])    # same length: only the hello's flag
def test_a_slave_refuses_a_master_of_another_family_and_tells_it(capsys, scenario, n, ndof, text):
    port = free_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        fake.settimeout(0.05)
        addr = fake.getsockname()
        stop = threading.Event()
        answers = []

        def master():
            while not stop.is_set():
                fake.sendto(_hello(W.KIND_M2S, n, ndof), ("127.0.0.1", port))
                try:
                    answers.append(fake.recv(2048))
                except OSError:
                    pass
        th = threading.Thread(target=master, daemon=True)
        th.start()
        try:
            code, err, elapsed = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--scenario",
                                         scenario, "--wait", "60")
        finally:
            stop.set()
            th.join()
        while True:                           # what arrived after the thread's last read
            try:
                answers.append(fake.recv(2048))
            except OSError:
                break
    me = "an n-DOF scenario with 3 joints" if scenario == NDOF else "a 1-DOF scenario"
    assert code == 2 and elapsed < 60 and err == [
        f"error: scenario family mismatch: the master at {addr[0]}:{addr[1]} runs {text}, this slave {me} "
        f"(--scenario {scenario}); both sites need the same family and number of joints"]
    # the slave answered with its own hello, so that the master can name the mismatch too
    n_me = 3 if scenario == NDOF else 1
    assert W.header(_hello(W.KIND_S2M, n_me, scenario == NDOF)) in [W.header(a) for a in answers]


@pytest.mark.parametrize("n,ndof,text", [(1, False, "a 1-DOF scenario"),
                                         (2, True, "an n-DOF scenario with 2 joints")])
def test_an_ndof_master_names_a_slave_of_another_family(capsys, n, ndof, text):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        fake.settimeout(0.05)
        port = fake.getsockname()[1]
        stop = threading.Event()

        def slave():
            while not stop.is_set():
                try:
                    _, addr = fake.recvfrom(2048)
                except OSError:
                    continue
                fake.sendto(_hello(W.KIND_S2M, n, ndof), addr)
        th = threading.Thread(target=slave, daemon=True)
        th.start()
        try:
            code, err, elapsed = run_cli(capsys, "master", "--connect", f"127.0.0.1:{port}", "--scenario",
                                         NDOF, "--wait", "60")
        finally:
            stop.set()
            th.join()
    assert code == 2 and elapsed < 60 and err == [
        f"error: scenario family mismatch: the slave at 127.0.0.1:{port} runs {text}, this master an "
        f"n-DOF scenario with 3 joints (--scenario {NDOF}); both sites need the same family and number "
        "of joints"]


@pytest.mark.parametrize("args,expect", [
    (["--tau-max", "0"], "error: slave.tau_max = 0.0: must be a finite number > 0"),
    (["--timeout", "-1"], "error: channel.timeout = -1.0: must be a finite number > 0")])
def test_ndof_limits_must_be_positive(capsys, args, expect):
    code, err, _ = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{free_port()}", "--scenario", NDOF,
                           *args)
    assert code == 2 and err == [expect]


def test_ndof_port_in_use_and_a_peer_of_another_wire_version(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        code, err, _ = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--scenario", NDOF,
                               "--wait", "1")
    assert code == 2 and err == [f"error: --listen 127.0.0.1:{port}: address already in use"]
    body = bytearray(_hello(W.KIND_M2S, 3, True)[:-4])
    body[4] = 3
    import struct
    import zlib
    packet = bytes(body) + struct.pack("<I", zlib.crc32(body))
    port = free_port()
    stop = threading.Event()
    th = threading.Thread(target=_sender, args=(port, packet, stop), daemon=True)
    th.start()
    try:
        code, err, elapsed = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--scenario", NDOF,
                                     "--wait", "30")
    finally:
        stop.set()
        th.join()
    assert code == 2 and elapsed < 30 and len(err) == 1
    assert "speaks wire-format version 3; this site speaks version 2" in err[0]


def test_ndof_unreachable_peer_and_junk(capsys):
    port = free_port()
    code, err, elapsed = run_cli(capsys, "master", "--connect", f"127.0.0.1:{port}", "--scenario", NDOF,
                                 "--wait", "3")
    assert code == 2 and elapsed < 60
    assert err == [f"error: cannot reach the slave at 127.0.0.1:{port}: connection refused "
                   "(is `uwteleop serve slave` running there?)"]
    port = free_port()
    stop = threading.Event()
    th = threading.Thread(target=_sender, args=(port, b"hello, is this the slave?", stop), daemon=True)
    th.start()
    try:
        code, err, elapsed = run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--scenario", NDOF,
                                     "--wait", "1.5")
    finally:
        stop.set()
        th.join()
    assert code == 2 and elapsed < 60 and len(err) == 1
    assert "packets that are not uwteleop master messages (last: wrong length)" in err[0]

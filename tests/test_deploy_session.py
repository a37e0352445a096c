"""The session protocol and authentication of the two sites (issue 21, :mod:`uwteleop.deploy.session`).

The sites run in process against the simulated devices over a link with a delay (messages in flight),
as a deployment's would be.  What is asserted is what a rig needs: a reset of both sites with messages
in flight resumes (before: each site faulted on the other's old fault flags for ever), forged,
replayed and unauthenticated packets never change a command (compared bit for bit with the run without
them), one forged packet never stops the pair, and mismatched keys never link.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest

import uwteleop
from uwteleop.deploy import MasterController, SiteLimits, SlaveController
from uwteleop.deploy import session as SN
from uwteleop.deploy import wire as W
from uwteleop.deploy.devices import SimMasterDevice, SimSlavePlant
from uwteleop.errors import ConfigError

T = 1e-3
KEY = bytes(range(7, 39))                  # 32 bytes


class DelayedLoop:
    """The two sites, the simulated devices and a link of ``delay`` samples each way (a FIFO per
    direction: what was sent at k arrives at k + delay).  ``inject(k) -> (to_slave, to_master)``: extra
    datagrams that arrive at k before the genuine ones (an attacker); ``before(k, loop)``: e.g. resets."""

    def __init__(self, cfg, n, delay=5, key_m=None, key_s=None, limits=None):
        self.dev, self.plant = SimMasterDevice(cfg, n), SimSlavePlant(cfg, n)
        self.lim = limits or SiteLimits.from_config(cfg)
        self.m = MasterController(cfg, self.lim, key=key_m).activate()
        self.s = SlaveController(cfg, self.lim, key=key_s).activate()
        self.delay = delay
        self.fwd = collections.deque([None] * delay)
        self.bwd = collections.deque([None] * delay)
        self.sent_m, self.sent_s = [], []
        self.k = 0
        self.log = collections.defaultdict(list)

    def run(self, n, inject=None, before=None, drop=None):
        for _ in range(n):
            k = self.k
            if before is not None:
                before(k, self)
            t = k * T
            extra_s, extra_m = inject(k, self) if inject is not None else ((), ())
            for msg in extra_m:
                self.m.receive(msg)
            for msg in extra_s:
                self.s.receive(msg)
            x_m, v_m, f_h, a_m = self.dev.read()
            x_s, v_s, f_s = self.plant.read()
            lost = drop is not None and drop(k)           # an outage: nothing arrives at k
            got_m, got_s = self.bwd.popleft(), self.fwd.popleft()
            u, to_slave = self.m.update(t, x_m, v_m, f_h, None if lost else got_m, a_m)
            tau, to_master = self.s.update(t, x_s, v_s, f_s, None if lost else got_s)
            self.fwd.append(to_slave)
            self.bwd.append(to_master)
            self.sent_m.append(to_slave)
            self.sent_s.append(to_master)
            for key, val in (("t", t), ("x_m", x_m), ("x_s", x_s), ("u", u), ("tau", tau),
                             ("sat_s", self.s.saturated), ("sat_m", self.m.saturated),
                             ("fault_m", self.m.fault is not None), ("fault_s", self.s.fault is not None),
                             ("rx_m", self.m.stats["received"]), ("rx_s", self.s.stats["received"])):
                self.log[key].append(val)
            self.dev.write(u)
            self.plant.write(tau)
            self.k += 1
        return {key: np.array(val) for key, val in self.log.items()}


def longest_run(flags) -> int:
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


@pytest.mark.parametrize("key", [None, KEY], ids=["insecure", "authenticated"])
@pytest.mark.parametrize("scenario", ["free", "contact"])
def test_a_reset_of_both_sites_with_messages_in_flight_resumes_within_200_ms(scenario, key):
    """Both sites reset at the same sample with 5 samples in flight each way (issue 21: before, each
    received the other's pre-reset messages with the fault flag first and faulted on them for ever):
    the messages of the old sessions are dropped, each site obeys the other's new session within
    200 ms, no command saturates, and the arm tracks the master again."""
    n, k_reset = 3000, 1200
    cfg = uwteleop.simulate(scenario, **{"sim.t_final": n * T}).config

    def reset(k, lp):
        if k == k_reset:
            lp.m.reset()
            lp.s.reset()
    loop = DelayedLoop(cfg, n + 1, key_m=key, key_s=key)
    log = loop.run(n, before=reset)
    assert loop.m.fault is None and loop.s.fault is None
    assert not log["fault_m"].any() and not log["fault_s"].any()
    assert log["sat_s"].sum() == 0 and log["sat_m"].sum() == 0
    for side in ("rx_m", "rx_s"):          # the first message obeyed after the reset
        after = np.flatnonzero(log[side][k_reset:] > log[side][k_reset - 1])
        assert after.size and after[0] * T <= 0.2, (side, after[:1])
    dropped = loop.s.dropped_by_reason
    assert dropped["does not echo this session"] + dropped["peer not yet resumed"] > 0   # in flight
    sel = log["t"] > k_reset * T + 0.5
    assert np.abs(log["x_s"][sel] - log["x_m"][sel]).max() < 5e-3


def test_authenticated_sites_track_as_the_insecure_ones_after_their_handshake():
    """With a key the first message each site obeys is the peer's echo of its own fresh session (a round
    trip: 2 x 5 samples here), so the start differs; after it the run tracks as without a key."""
    n = 2000
    cfg = uwteleop.simulate("contact", **{"sim.t_final": n * T}).config
    plain = DelayedLoop(cfg, n + 1).run(n)
    keyed_loop = DelayedLoop(cfg, n + 1, key_m=KEY, key_s=KEY)
    keyed = keyed_loop.run(n)
    assert keyed_loop.m.fault is None and keyed_loop.s.fault is None
    assert keyed_loop.m.stats["rejected"] == keyed_loop.s.stats["rejected"] == 0
    first = np.flatnonzero(keyed["rx_s"] > 0)[0]
    assert first <= 2 * 5 + 2                     # a round trip of the 5-sample link, and a sample
    e_plain = np.abs(plain["x_s"] - plain["x_m"])[500:]
    e_keyed = np.abs(keyed["x_s"] - keyed["x_m"])[500:]
    assert e_keyed.max() < 2.0 * e_plain.max() + 1e-4


def _forgeries(k, loop):
    """What an attacker on the network sends at sample k: messages built with the project's codec but
    without the key (plain, and with a wrong key), recorded authentic messages replayed (an old one of
    this session, and one from before the reset of k = 600), a far-future sequence number, a NaN
    payload, a fake hello of a new session."""
    m2s, s2m = W.Codec(W.KIND_M2S, 1), W.Codec(W.KIND_S2M, 1)
    m2s_t, s2m_t = W.Codec(W.KIND_M2S, 1, tag=True), W.Codec(W.KIND_S2M, 1, tag=True)
    wrong = b"w" * 32
    to_s = [m2s.encode(k + 1, k * T, 0, 0.3, 5.0, 0.0, 0.0, 0.0, session=loop.m.session, echo=loop.s.session),
            m2s_t.encode(2**60, k * T, 0, 0.3, 5.0, 0.0, 0.0, 0.0, session=loop.m.session,
                         echo=loop.s.session, key=wrong),
            m2s_t.encode(k + 1, k * T, 0, float("nan"), 0.0, 0.0, 0.0, 0.0, session=loop.m.session,
                         echo=loop.s.session, key=wrong),
            m2s_t.encode(0, 0.0, W.FLAG_FAULT, *[0.0] * 5, session=12345, key=wrong)]
    to_m = [s2m.encode(k + 1, k * T, 0, -900.0, 0.0, 0.0, session=loop.s.session, echo=loop.m.session),
            s2m_t.encode(k + 1, k * T, W.FLAG_FAULT, 0.0, 0.0, 0.0, session=loop.s.session,
                         echo=loop.m.session, key=wrong)]
    if k > 50:                                      # replays of what the link carried
        to_s += [loop.sent_m[k - 50], loop.sent_m[10]]
        to_m += [loop.sent_s[k - 50], loop.sent_s[10]]
    return to_s, to_m


def test_forged_replayed_and_unauthenticated_packets_never_change_a_command():
    """Authenticated sites with an attacker injecting, every sample, forged packets (no key, a wrong
    key: a far-future sequence number, a NaN, a fake hello with the fault flag, -900 N) and replays of
    recorded authentic messages (stale ones of this session, and ones from before a reset of both
    sites): every command is bit for bit the command of the same run without the attacker, no site
    faults, and each forgery is counted by its reason."""
    n = 1500

    def reset(k, lp):
        if k == 600:
            lp.m.reset()
            lp.s.reset()
    cfg = uwteleop.simulate("contact", **{"sim.t_final": n * T}).config
    clean = DelayedLoop(cfg, n + 1, key_m=KEY, key_s=KEY).run(n, before=reset)
    attacked_loop = DelayedLoop(cfg, n + 1, key_m=KEY, key_s=KEY)
    attacked = attacked_loop.run(n, inject=_forgeries, before=reset)
    # the sessions are random: both runs resume after the reset at the same sample all the same
    np.testing.assert_array_equal(attacked["u"], clean["u"])
    np.testing.assert_array_equal(attacked["tau"], clean["tau"])
    m, s = attacked_loop.m, attacked_loop.s
    assert m.fault is None and s.fault is None and not attacked["fault_s"].any()
    assert s.rejected_by_reason["not authenticated"] == n
    assert s.rejected_by_reason["wrong authentication tag"] == 3 * n
    assert m.rejected_by_reason["not authenticated"] == n
    assert m.rejected_by_reason["wrong authentication tag"] == n
    assert s.dropped_by_reason["duplicate or stale"] > 0          # this session's replays
    assert s.dropped_by_reason["does not echo this session"] > 0 or \
        s.dropped_by_reason["another session"] > 0                # the ones from before the reset
    assert s.stats["lost"] == 0 and m.stats["lost"] == 0          # no forged sequence number counted


def test_one_forged_packet_never_stops_the_pair_even_without_a_key():
    """The insecure mode cannot refuse a forgery (anyone can compute a CRC), but one packet no longer
    stops the pair: a far-future sequence number is dropped as a jump (before: every later genuine
    message was "stale", the watchdog stopped both sites, and ``lost`` read 9.2e18)."""
    n = 600
    cfg = uwteleop.simulate("free", **{"sim.t_final": n * T}).config

    def inject(k, lp):
        if k != 300:
            return (), ()
        c = W.Codec(W.KIND_M2S, 1)
        return [c.encode(2**63, k * T, 0, 0.0, 0.0, 0.0, 0.0, 0.0, session=lp.m.session,
                         echo=lp.s.session)], ()
    loop = DelayedLoop(cfg, n + 1)
    loop.run(n, inject=inject)
    assert loop.m.fault is None and loop.s.fault is None
    assert loop.s.dropped_by_reason["sequence number jump"] == 1
    assert loop.s.stats["lost"] == 0


def test_sites_with_different_keys_never_link():
    """Each rejects every message of the other by its tag, obeys none, and the watchdog stops both with
    "link lost" (the safe command), never a command driven by the other."""
    n = 400
    cfg = uwteleop.simulate("free", **{"sim.t_final": n * T}).config
    loop = DelayedLoop(cfg, n + 1, key_m=KEY, key_s=b"another key of 32 bytes, not it!")
    log = loop.run(n)
    assert loop.m.stats["received"] == loop.s.stats["received"] == 0
    assert loop.s.rejected_by_reason["wrong authentication tag"] == n - loop.delay
    assert loop.s.fault.startswith("link lost") and loop.m.fault.startswith("link lost")
    assert np.abs(log["tau"]).max() <= loop.lim.tau_max and np.all(np.isfinite(log["u"]))


@pytest.mark.parametrize("key,match", [
    (b"short", "5 bytes; a pre-shared key needs at least 16"),
    ("a text key of 20 b", "must be bytes"),
    (12345, "must be bytes")])
def test_bad_keys_are_refused_with_what_is_allowed(key, match):
    with pytest.raises(ConfigError, match=match):
        SlaveController(uwteleop.Config(), key=key)


def test_load_key_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match="--key .*nothing.key.*cannot read it"):
        SN.load_key(tmp_path / "nothing.key")
    (tmp_path / "short.key").write_bytes(b"0123456789")
    with pytest.raises(ConfigError, match="short.key.*10 bytes"):
        SN.load_key(tmp_path / "short.key")
    (tmp_path / "ok.key").write_bytes(KEY)
    assert SN.load_key(tmp_path / "ok.key") == KEY


def test_sessions_are_fresh_and_never_zero():
    s = SlaveController(uwteleop.Config()).activate()
    seen = {s.session}
    for _ in range(50):
        s.reset()
        assert s.session != 0 and s.session not in seen
        seen.add(s.session)


# ------------------------------------------------------------------------------------------------
# over the bridge: two processes on loopback
# ------------------------------------------------------------------------------------------------
def _bridge():
    import test_deploy_bridge as TB      # its process helpers (the tests directory is on sys.path)
    return TB


def _start_running(procs, tmp_path, slave_port: int, master_port: int, common: list):
    """``serve slave`` listening on ``slave_port`` and ``serve master`` connecting to ``master_port``
    (the slave's, or a relay's), outputs in tmp_path/s and tmp_path/m; returns both processes once both
    say they are running."""
    import time

    slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{slave_port}", "--out", str(tmp_path / "s"),
                        *common)
    master = procs.start("master", "master", "--connect", f"127.0.0.1:{master_port}", "--out",
                         str(tmp_path / "m"), *common)
    deadline = time.monotonic() + 200
    while "running" not in procs.stderr("slave") or "running" not in procs.stderr("master"):
        assert time.monotonic() < deadline and slave.poll() is None and master.poll() is None, \
            procs.stderr("slave") + procs.stderr("master")
        time.sleep(0.02)
    return slave, master


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(420)
def test_authenticated_sites_over_loopback_ride_through_forgeries_and_a_reset_of_both(tmp_path):
    """``serve --key`` on both sites, 6 s of contact on loopback, with a forger sending packets built
    with the project's codec (without the key, and with a wrong one) to the slave's port every 2 ms,
    and both sites reset by SIGUSR1 at ~3 s: no fault on either site, every forgery rejected by its
    reason, the slave obeys the master's new session within 200 ms of its reset (its logged x_m moves
    again), and no torque beyond its limit."""
    import json
    import signal
    import socket
    import threading
    import time

    TB = _bridge()
    key_file = tmp_path / "link.key"
    key_file.write_bytes(KEY)
    port = TB.free_port()
    procs = TB.Processes(tmp_path)
    stop = threading.Event()

    def forge():
        m2s, tagged = W.Codec(W.KIND_M2S, 1), W.Codec(W.KIND_M2S, 1, tag=True)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            k = 1
            while not stop.is_set():
                for msg in (m2s.encode(k, 0.0, 0, 0.5, 9.0, 0.0, 0.0, 0.0, session=k),
                            tagged.encode(k, 0.0, 0, 0.5, 9.0, 0.0, 0.0, 0.0, session=k, key=b"x" * 32)):
                    sock.sendto(msg, ("127.0.0.1", port))
                k += 1
                time.sleep(0.002)
    common = ["--scenario", "contact", "--duration", "6", "--wait", "120", "--timeout", "1.0",
              "--key", str(key_file)]
    try:
        slave, master = _start_running(procs, tmp_path, port, port, common)
        th = threading.Thread(target=forge, daemon=True)
        th.start()
        time.sleep(3.0)
        slave.send_signal(signal.SIGUSR1)
        master.send_signal(signal.SIGUSR1)
        assert master.wait(timeout=120) == 0, procs.stderr("master")
        assert slave.wait(timeout=60) == 0, procs.stderr("slave")
    finally:
        stop.set()
        procs.stop_all()
    assert "insecure mode" not in procs.stderr("slave")
    ss = json.loads((tmp_path / "s" / "metrics.json").read_text())
    ms = json.loads((tmp_path / "m" / "metrics.json").read_text())
    assert ss["authenticated"] and ms["authenticated"]
    # no fault, but the one a site that ran longer has when its peer's run ended: on a loaded machine
    # a site that missed more deadlines runs its 6000 periods later (seen in CI: the slave's "link
    # lost" at t = 9.78 s, 1 s after the master's last message)
    ends = {"s": TB.read_csv(tmp_path / "m" / "trajectory.csv")["t"][-1],
            "m": TB.read_csv(tmp_path / "s" / "trajectory.csv")["t"][-1]}
    for site, metrics in (("s", ss), ("m", ms)):
        during = [e for e in metrics["faults"] if e["t"] < ends[site] + 0.9]
        assert during == [], (site, metrics["faults"], ends[site])
    assert ss["rejected_by_reason"]["not authenticated"] > 100
    assert ss["rejected_by_reason"]["wrong authentication tag"] > 100
    traj = TB.read_csv(tmp_path / "s" / "trajectory.csv")
    t = traj["t"]
    reset_line = [ln for ln in procs.stderr("slave").splitlines() if "reset at t =" in ln]
    t_reset = float(reset_line[0].split("t = ")[1].split(" s")[0])
    moved = np.flatnonzero((t > t_reset) & (np.r_[0.0, np.abs(np.diff(traj["x_m"]))] > 0.0))
    assert moved.size and t[moved[0]] - t_reset <= 0.2, (t_reset, t[moved[:1]])
    assert np.abs(traj["tau_s"]).max() <= 1000.0


@pytest.mark.serial
def test_a_master_with_another_key_is_refused_at_the_hello_by_reason(capsys, tmp_path):
    """A keyed slave given hellos with a wrong tag waits for a valid one, then stops with one line that
    names the reason (exit code 2); it never starts its loop for them."""
    import threading

    TB = _bridge()
    key_file = tmp_path / "link.key"
    key_file.write_bytes(KEY)
    hello = W.Codec(W.KIND_M2S, 1, tag=True).encode(0, 0.0, 0, *[0.0] * 5, session=5, key=b"y" * 32)
    port = TB.free_port()
    stop = threading.Event()
    th = threading.Thread(target=TB._sender, args=(port, hello, stop), daemon=True)
    th.start()
    try:
        code, err, elapsed = TB.run_cli(capsys, "slave", "--listen", f"127.0.0.1:{port}", "--wait", "1.5",
                                        "--key", str(key_file))
    finally:
        stop.set()
        th.join()
    assert code == 2 and elapsed < 1.5 + 5.0
    assert len([e for e in err if e.startswith("error:")]) == 1
    assert "(last: wrong authentication tag)" in err[-1], err


# ------------------------------------------------------------------------------------------------
# settings agreed at the hello
# ------------------------------------------------------------------------------------------------
def test_the_settings_datagram_round_trips_and_refuses_tampering():
    settings = {"sim.T": 0.001, "channel.passivity": "wave", "n": 3, "pose.tip": [0.0, 0.1, 0.0]}
    for key in (None, KEY):
        msg = SN.settings_message(settings, 77, key)
        assert SN.parse_settings(msg, key) == settings
        assert SN.parse_settings(msg, b"z" * 32 if key else KEY) is None        # other key / no key
        bad = bytearray(msg)
        bad[50] ^= 1
        assert SN.parse_settings(bytes(bad), key) is None                       # CRC
    assert W.header(SN.settings_message(settings, 77, None)) is None          # not a control message
    line = SN.settings_mismatch({"sim.T": 0.001, "channel.passivity": "none", "n": 3},
                                {"sim.T": 0.002, "channel.passivity": "none", "n": 3, "extra": 1},
                                "this slave", "the master at 1.2.3.4:5")
    assert line == ("settings mismatch: extra = 1 (the master at 1.2.3.4:5) / '(none)' (this slave); "
                    "sim.T = 0.002 (the master at 1.2.3.4:5) / 0.001 (this slave); both sites need the "
                    "same (docs/deployment.md)")
    assert SN.settings_mismatch(settings, dict(settings), "a", "b") is None


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(420)
@pytest.mark.parametrize("slave_set,master_set,key", [
    (["--set", "channel.passivity=wave", "--set", "channel.delay_fwd=0.01",
      "--set", "channel.delay_bwd=0.01"], [], "channel.passivity = 'none' (the master at 127.0.0.1:"),
    ([], ["--set", "sim.T=0.002"], "sim.T = 0.002 (the master at 127.0.0.1:")])
def test_sites_with_other_settings_refuse_each_other_at_the_hello_naming_the_keys(tmp_path, slave_set,
                                                                                 master_set, key):
    """The issue's two cases: a wave slave and a master without a passivity layer, and a 500 Hz master
    against a 1 kHz slave. Each site stops before its loop with one line naming the differing keys
    (exit code 2); neither runs a sample."""
    import time

    TB = _bridge()
    port = TB.free_port()
    procs = TB.Processes(tmp_path)
    try:
        slave = procs.start("slave", "slave", "--listen", f"127.0.0.1:{port}", "--scenario", "contact",
                            "--wait", "120", *slave_set)
        deadline = time.monotonic() + 200
        while "listening" not in procs.stderr("slave"):
            assert time.monotonic() < deadline and slave.poll() is None, procs.stderr("slave")
            time.sleep(0.02)
        master = procs.start("master", "master", "--connect", f"127.0.0.1:{port}", "--scenario", "contact",
                             "--wait", "60", *master_set)
        assert slave.wait(timeout=120) == 2, procs.stderr("slave")
        assert master.wait(timeout=120) == 2, procs.stderr("master")
    finally:
        procs.stop_all()
    err_s = [ln for ln in procs.stderr("slave").splitlines() if ln.startswith("error:")]
    err_m = [ln for ln in procs.stderr("master").splitlines() if ln.startswith("error:")]
    assert len(err_s) == 1 and "settings mismatch: " in err_s[0] and key in err_s[0], err_s
    assert len(err_m) == 1 and "settings mismatch: " in err_m[0] and "(the slave at 127.0.0.1:" in err_m[0]
    assert "running" not in procs.stderr("slave") + procs.stderr("master")


def _warming_pair(slow_master: float, slow_slave: float, wait: float, slave_set=None):
    """The bridge's start-up of both sites in this process, on loopback sockets, each site's warm-up
    replaced by a sleep of the given length (a cold compile cache): the slave warms up, waits for the
    hello and answers with its loop's first messages; the master warms up and waits for it.  Returns
    ({site: what its start-up returned or raised}, {site: seconds it took})."""
    import threading
    import time

    from uwteleop import Config
    from uwteleop.deploy import bridge as B

    cfg = Config()
    sock_s = B._open_socket(bind=("127.0.0.1", 0))
    peer = sock_s.getsockname()
    sock_m = B._open_socket(connect=peer)
    out, took = {}, {}

    def family(site, c, slow):
        fam = B._family(site, c, SiteLimits.from_config(c), "sim", 10, "free")
        fam.warm_up = lambda: time.sleep(slow)
        return fam

    def slave():
        t0 = time.monotonic()
        try:
            c = cfg.with_overrides(slave_set) if slave_set else cfg
            fam = family("slave", c, slow_slave)
            ctl, plant = B._build_announced(sock_s, fam)
            addr, hello = B._wait_for_hello(sock_s, ctl._link, wait, B._Signals(), fam)
            ctl.receive(hello)
            ctl.activate()
            step, _ = fam.bind(ctl, plant)
            for k in range(3):               # its loop's first messages (the first may be seq 0)
                sock_s.sendto(step(k * cfg.sim.T), addr)
            out["slave"] = addr
        except Exception as exc:             # noqa: BLE001 (the test asserts what it was)
            out["slave"] = exc
        took["slave"] = time.monotonic() - t0

    def master():
        t0 = time.monotonic()
        try:
            fam = family("master", cfg, slow_master)
            ctl, device = B._build_announced(sock_m, fam, peer)
            out["master"] = B._wait_for_slave(sock_m, peer, ctl._link, fam.master_hello(device), wait,
                                              B._Signals(), fam)
        except Exception as exc:             # noqa: BLE001
            out["master"] = exc
        took["master"] = time.monotonic() - t0

    threads = [threading.Thread(target=f) for f in (slave, master)]
    try:
        for th in threads:
            th.start()
        for th in threads:
            th.join(timeout=60)
    finally:
        sock_s.close()
        sock_m.close()
    return out, took


@pytest.mark.parametrize("slow_master, slow_slave", [(0.0, 2.0), (2.0, 0.0), (2.0, 2.0)],
                         ids=["slave-compiles", "master-compiles", "both-compile"])
def test_a_peer_still_warming_up_is_waited_for_not_given_up_on(slow_master, slow_slave):
    """Issue 21's start-up: on a cold compile cache a site needs minutes before its loop; the peer's
    --wait (here 0.5 s) counts silence only, and a warming site is not silent (its settings every
    0.25 s): a 2 s warm-up of either site or of both, 4x the wait, and they find each other."""
    out, took = _warming_pair(slow_master, slow_slave, wait=0.5)
    assert isinstance(out["master"], bytes), out
    flags, seq = W.Codec(W.KIND_S2M, 1).decode(out["master"])[:2]
    assert seq > 0 and not flags & W.FLAG_FAULT
    assert isinstance(out["slave"], tuple), out
    assert min(took.values()) >= max(slow_master, slow_slave)


def test_settings_that_differ_are_found_while_the_sites_warm_up():
    """A wave slave and a master without a passivity layer, the slave warming up for 1 s: each site
    stops with the one line naming channel.passivity, the master without waiting for the slave's
    warm-up to end, the slave as soon as its own ends."""
    from uwteleop.errors import UwteleopError

    out, took = _warming_pair(0.0, 1.0, wait=0.3, slave_set={"channel.passivity": "wave"})
    for site in ("master", "slave"):
        assert isinstance(out[site], UwteleopError), out
        assert str(out[site]).startswith("settings mismatch: ") and "channel.passivity" in str(out[site])
    assert took["master"] < 1.0 <= took["slave"]


def test_a_peer_that_goes_silent_is_given_up_on_after_wait():
    """A slave that says it is warming up for 1 s and then goes silent: the master's --wait (0.3 s)
    counts from the slave's last word, and it gives up with the usual line."""
    import threading
    import time

    from uwteleop import Config
    from uwteleop.deploy import bridge as B
    from uwteleop.errors import UwteleopError

    cfg = Config()
    sock_s = B._open_socket(bind=("127.0.0.1", 0))
    peer = sock_s.getsockname()
    sock_m = B._open_socket(connect=peer)
    fam_s = B._family("slave", cfg, SiteLimits.from_config(cfg), "sim", 10, "free")
    fam_s.warm_up = lambda: time.sleep(1.0)
    fam_m = B._family("master", cfg, SiteLimits.from_config(cfg), "sim", 10, "free")
    ctl, device = fam_m.build()
    th = threading.Thread(target=B._build_announced, args=(sock_s, fam_s))
    t0 = time.monotonic()
    th.start()
    try:
        with pytest.raises(UwteleopError, match=r"no answer from a ready slave at .* within --wait 0.3 s"):
            B._wait_for_slave(sock_m, peer, ctl._link, fam_m.master_hello(device), 0.3, B._Signals(), fam_m)
        took = time.monotonic() - t0
    finally:
        th.join()
        sock_s.close()
        sock_m.close()
    assert 1.0 + 0.3 - B.ANNOUNCE_EVERY <= took < 1.0 + 0.3 + 2.0


# ------------------------------------------------------------------------------------------------
# resume = "auto"
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", [None, KEY], ids=["insecure", "authenticated"])
@pytest.mark.parametrize("scenario", ["free", "contact"])
def test_a_150_ms_outage_rides_through_with_resume_auto(scenario, key):
    """Both directions lost for 150 ms (both watchdogs of 0.1 s fire): with ``channel.resume = "auto"``
    each site starts a new session at its fault and both resume by themselves, bumplessly, within a
    round trip of the link's return; no command saturates longer than the safe ramp, and the arm
    tracks again within a second. With the default "latched" the same outage leaves both in their fault
    state."""
    n, k0, k1 = 3000, 1200, 1350
    cfg = uwteleop.simulate(scenario, **{"sim.t_final": n * T, "channel.resume": "auto"}).config
    loop = DelayedLoop(cfg, n + 1, key_m=key, key_s=key)
    log = loop.run(n, drop=lambda k: k0 <= k < k1)
    assert log["fault_s"][k1 - 1] and log["fault_m"][k1 - 1]                 # both lost the link
    assert loop.m.fault is None and loop.s.fault is None                       # and resumed
    assert loop.m.stats["resumed"] == loop.s.stats["resumed"] == 1
    for side in ("fault_m", "fault_s"):
        back = np.flatnonzero(~log[side][k1:])[0]
        assert back * T <= 0.05, (side, back)          # a round trip of the 5-sample link and a few
    assert longest_run(log["sat_s"]) <= 50 and longest_run(log["sat_m"]) <= 50
    # tracking as the run without the outage within 1 s (in contact the wall keeps x_s from x_m in both
    # runs; the hand, without force feedback during the outage, pushed the master 49 mm past the clean
    # run's, and the slave's reference filter brings the arm there along a critically damped path:
    # 7 mm off at 0.5 s, 1 mm at 0.8 s, measured)
    clean = DelayedLoop(cfg, n + 1, key_m=key, key_s=key).run(n)
    sel = log["t"] > k1 * T + 1.0
    e, e_clean = (np.abs(r["x_s"][sel] - r["x_m"][sel]).max() for r in (log, clean))
    assert e < 1.5 * e_clean + 1e-3, (e, e_clean)
    latched = DelayedLoop(uwteleop.simulate(scenario, **{"sim.t_final": n * T}).config, n + 1, key_m=key,
                          key_s=key)
    latched.run(n, drop=lambda k: k0 <= k < k1)
    assert latched.m.fault.startswith(("link lost", "peer fault"))
    assert latched.s.fault.startswith(("link lost", "peer fault"))
    assert latched.s.stats["resumed"] == 0


def test_an_outage_longer_than_resume_max_latches():
    """resume_max = 0.2 s and a 0.5 s outage: the handshake comes too late, both stay in their fault
    state until reset(), then resume as after any reset."""
    n, k0, k1 = 2500, 800, 1300
    cfg = uwteleop.simulate("free", **{"sim.t_final": n * T, "channel.resume": "auto",
                                       "channel.resume_max": 0.2}).config
    loop = DelayedLoop(cfg, n + 1)
    log = loop.run(1800, drop=lambda k: k0 <= k < k1)
    assert loop.m.fault is not None and loop.s.fault is not None
    assert loop.s.stats["resumed"] == 0 and log["fault_s"][-1]
    loop.m.reset()
    loop.s.reset()
    log = loop.run(n - 1800)
    assert loop.m.fault is None and loop.s.fault is None


def test_resume_keys_are_checked():
    with pytest.raises(ConfigError, match="channel.resume"):
        uwteleop.simulate("free", **{"channel.resume": "sometimes"})
    with pytest.raises(ConfigError, match="channel.resume_max"):
        SiteLimits(resume_max=0.0)
    with pytest.raises(ConfigError, match="channel.resume = 'x': must be one of latched, auto"):
        SiteLimits(resume="x")


class _Proxy:
    """A UDP relay between a master and a slave on loopback (the master connects to :attr:`port`), that
    drops every datagram in both directions while :attr:`cut` is set: a tether unplugged for a while."""

    def __init__(self, slave_port: int):
        import socket
        import threading

        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.front.settimeout(0.001)
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.connect(("127.0.0.1", slave_port))
        self.back.settimeout(0.001)
        self.cut = threading.Event()
        self.dropped = 0
        self._stop = threading.Event()
        self._master = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for sock, forward in ((self.front, self._to_slave), (self.back, self._to_master)):
                try:
                    data, addr = sock.recvfrom(4096)
                except (TimeoutError, BlockingIOError, ConnectionRefusedError):
                    continue
                if self.cut.is_set():
                    self.dropped += 1
                    continue
                forward(data, addr)

    def _to_slave(self, data, addr) -> None:
        self._master = addr
        self.back.send(data)

    def _to_master(self, data, addr) -> None:
        if self._master is not None:
            self.front.sendto(data, self._master)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.front.close()
        self.back.close()


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(420)
def test_a_150_ms_tether_outage_between_two_processes_rides_through_with_resume_auto(tmp_path):
    """Issue 21 over the bridge: ``serve`` master and slave with ``channel.resume = auto``, a relay
    between them that drops everything both ways for 150 ms at ~3 s of a 6 s contact run: both
    watchdogs (0.1 s) fire, both sites resume by themselves (each counts one resumption), no command saturates
    beyond the safe ramp, and the fault code is back to 0 within 200 ms of the link's return."""
    import json
    import time

    TB = _bridge()
    port = TB.free_port()
    proxy = _Proxy(port)
    procs = TB.Processes(tmp_path)
    common = ["--scenario", "contact", "--duration", "6", "--wait", "120", "--timeout", "0.1",
              "--set", "channel.resume=auto"]
    try:
        slave, master = _start_running(procs, tmp_path, port, proxy.port, common)
        time.sleep(3.0)
        proxy.cut.set()
        time.sleep(0.15)
        proxy.cut.clear()
        assert master.wait(timeout=120) == 0, procs.stderr("master")
        assert slave.wait(timeout=60) == 0, procs.stderr("slave")
    finally:
        proxy.close()
        procs.stop_all()
    assert proxy.dropped > 100                     # ~150 each way at 1 kHz
    ss = json.loads((tmp_path / "s" / "metrics.json").read_text())
    ms = json.loads((tmp_path / "m" / "metrics.json").read_text())
    assert ss["messages"]["resumed"] >= 1 and ms["messages"]["resumed"] >= 1, (ss["messages"], ms["messages"])
    assert ss["fault"] is None and ms["fault"] is None, (ss["fault"], ms["fault"])
    causes = [e["fault"] for e in ss["faults"] + ms["faults"] if e["fault"] is not None]
    assert causes and all(c.startswith(("link lost", "peer fault")) for c in causes), causes
    for site, limit in (("s", 1000.0), ("m", None)):
        traj = TB.read_csv(tmp_path / site / "trajectory.csv")
        bad = traj["fault"] != 0
        assert bad.any()                           # the watchdog fired
        runs = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
        longest = max((runs[1::2] - runs[::2]) * 1e-3) if runs.size else 0.0
        # the outage (0.15 s) + the watchdog's 0.1 s are not in the fault state; the fault lasts from
        # the watchdog's firing to the first clean message of the new session: at most the outage's
        # rest + 0.2 s (a loaded machine's late periods included)
        assert longest <= 0.15 + 0.2, (site, longest)
        if limit is not None:
            sat = np.abs(traj["tau_s"]) >= limit
            assert longest_run(sat) <= 50, longest_run(sat)

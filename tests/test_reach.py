"""The Reach Alpha 5 path (issue 21): the protocol's codec against published vectors, COBS against the
paper's examples, every malformed frame rejected by its reason, the torque -> current map and its
limit, the driver against the emulator in process (identical to the simulated plant to float32
rounding) and over UDP, and the whole path -- emulator + ``serve slave --plant alpha5 --arm udp://`` +
``serve master`` -- over loopback, tracking like the simulator."""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import struct
import threading

import numpy as np
import pytest

from uwteleop.deploy import reach as R
from uwteleop.errors import ConfigError, UwteleopError

SCENARIO = "alpha3-free"


# -- CRC8 ---------------------------------------------------------------------------------------------
def crc8_by_definition(data: bytes) -> int:
    """CRC-8, polynomial x^8 + x^6 + x^3 + x^2 + 1 (0x4D), reflected: the MSB-first long division of the
    bit-reversed message, bit-reversed, XOR 0xFF -- independent of the module's LSB-first shift."""
    def rev(b):
        return int(f"{b:08b}"[::-1], 2)
    reg = 0
    for b in data:
        reg ^= rev(b)
        for _ in range(8):
            reg = ((reg << 1) ^ 0x4D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return rev(reg) ^ 0xFF


def test_crc8_published_vectors():
    # Robotic-Decision-Making-Lab/alpha, alpha_driver/test/test_crc.cpp
    assert R.crc8(bytes([0xFF, 0x12, 0xAD, 0x23, 0x56])) == 0xF3
    # the CRC bytes of the two packets of alpha_driver/test/test_packet.cpp
    assert R.crc8(bytes([0x03, 0x60, 0x01, 0x05])) == 0x52
    assert R.crc8(bytes([0x01, 0x02, 0x03, 0x04, 0x01, 0xFF, 0x08])) == 0x5D


def test_crc8_table_bitwise_and_definition_agree():
    rng = np.random.default_rng(1)
    msgs = [bytes([b]) for b in range(256)] + [rng.bytes(int(k)) for k in rng.integers(0, 64, 300)]
    for m in msgs:
        assert R.crc8(m) == R.crc8_bitwise(m) == crc8_by_definition(m)
    # a CRC detects every single-bit error
    m = bytearray(rng.bytes(20))
    c = R.crc8(bytes(m))
    for i in range(len(m) * 8):
        m[i // 8] ^= 1 << (i % 8)
        assert R.crc8(bytes(m)) != c
        m[i // 8] ^= 1 << (i % 8)


# -- COBS ---------------------------------------------------------------------------------------------
R254 = bytes(range(1, 255))
COBS_EXAMPLES = [          # Cheshire & Baker's scheme; the worked examples as Wikipedia lists them
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (R254, b"\xff" + R254),                                          # a full run ends the frame
    (b"\x00" + R254, b"\x01\xff" + R254),
    (R254 + b"\xff", b"\xff" + R254 + b"\x02\xff"),
    (bytes(range(2, 256)) + b"\x00", b"\xff" + bytes(range(2, 256)) + b"\x01\x01"),
    (bytes(range(3, 256)) + b"\x00\x01", b"\xfe" + bytes(range(3, 256)) + b"\x02\x01"),
    (b"", b"\x01"),
]


@pytest.mark.parametrize("raw,enc", COBS_EXAMPLES, ids=[str(i) for i in range(len(COBS_EXAMPLES))])
def test_cobs_examples(raw, enc):
    assert R.cobs_encode(raw) == enc
    assert R.cobs_decode(enc) == raw


def test_cobs_round_trips_zeros_and_long_runs():
    rng = np.random.default_rng(2)
    cases = [bytes(n) for n in (1, 2, 253, 254, 255, 600)] + [b"\x01" * n for n in (253, 254, 255, 508, 509)]
    cases += [rng.bytes(int(n)) for n in rng.integers(0, 800, 200)]
    cases += [bytes(rng.choice([0, 1], size=int(n)).astype(np.uint8)) for n in rng.integers(0, 600, 100)]
    for raw in cases:
        enc = R.cobs_encode(raw)
        assert 0 not in enc
        assert len(enc) <= len(raw) + 1 + len(raw) // 254       # the paper's worst-case overhead
        assert R.cobs_decode(enc) == raw


@pytest.mark.parametrize("enc,why", [(b"", "empty"), (b"\x03\x11\x00\x22", "zero byte"),
                                     (b"\x05\x11\x22", "runs past"), (b"\x00", "zero byte at 0")])
def test_cobs_decode_errors(enc, why):
    with pytest.raises(R.FrameError, match=why) as e:
        R.cobs_decode(enc)
    assert e.value.reason == "COBS error"


# -- packets ------------------------------------------------------------------------------------------
def test_packet_published_vectors():
    # alpha_driver/test/test_packet.cpp: REQUEST (0x60) of POSITION (0x03) to the jaws (0x01)
    assert R.encode_packet(0x01, R.REQUEST, bytes([R.POSITION])) == bytes([0x06, 0x03, 0x60, 0x01, 0x05,
                                                                           0x52, 0x00])
    p = R.decode_packet(bytes([0x09, 0x01, 0x02, 0x03, 0x04, 0x01, 0xFF, 0x08, 0x5D]))
    assert (p.device_id, p.packet_id, p.data) == (0xFF, R.MODE, bytes([1, 2, 3, 4]))


def test_packet_round_trip_every_known_id_and_device():
    rng = np.random.default_rng(3)
    for pid in R.PACKET_IDS:
        for did in R.DEVICE_IDS:
            vals = rng.normal(size=int(rng.integers(1, 7))) * 1e3
            frames, tail = R.split_frames(R.encode_packet(did, pid, R.encode_floats(vals)) * 2)
            assert not tail and len(frames) == 2
            p = R.decode_packet(frames[0])
            assert (p.device_id, p.packet_id) == (did, pid)
            np.testing.assert_array_equal(R.decode_floats(p.data), vals.astype(np.float32))
    # little-endian float32, as the SDK's struct.pack("f") on the arm's processors
    assert R.encode_floats([1.0]) == struct.pack("<f", 1.0) == b"\x00\x00\x80\x3f"


def _relength(frame: bytes, length: int) -> bytes:
    raw = bytearray(R.cobs_decode(frame))
    raw[-2] = length
    raw[-1] = R.crc8(bytes(raw[:-1]))
    return R.cobs_encode(bytes(raw))


@pytest.mark.parametrize("kind", sorted(R.INJECT))
def test_every_malformed_frame_is_rejected_by_its_reason(kind):
    frames, tail = R.split_frames(R.malformed(kind))
    if kind == "truncated":
        assert tail and not frames
        return
    assert len(frames) == 1
    with pytest.raises(R.FrameError) as e:
        p = R.decode_packet(frames[0], {0x05: 0})
        R.decode_floats(p.data, 1)
    assert e.value.reason == R.INJECT[kind]
    assert e.value.reason in str(e.value)


def test_bad_length_and_payload_size():
    good = R.encode_packet(0x05, R.POSITION, R.encode_floats([1.0]))[:-1]
    for wrong in (0, 3, 7, 9, 255):
        with pytest.raises(R.FrameError) as e:
            R.decode_packet(_relength(good, wrong))
        assert e.value.reason == "bad length"
    for short in (b"", b"\x01", b"\x01\x02", b"\x01\x02\x03"):       # fewer than the 4 trailing bytes
        with pytest.raises(R.FrameError) as e:
            R.decode_packet(R.cobs_encode(short))
        assert e.value.reason == "bad length"
    for data, count in ((b"\x00" * 3, 1), (b"\x00" * 8, 1), (b"", None), (b"\x00" * 5, None)):
        with pytest.raises(R.FrameError) as e:
            R.decode_floats(data, count)
        assert e.value.reason == "bad payload size"
    for bad in (np.inf, -np.inf):
        with pytest.raises(R.FrameError, match="non-finite"):
            R.decode_floats(struct.pack("<f", bad), 1)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 1e39])
def test_a_non_finite_or_too_large_float_is_never_encoded(value):
    with pytest.raises(UwteleopError, match="not a finite float32"):
        R.encode_floats([1.0, value])


@pytest.mark.parametrize("url,addr", [("udp://192.168.2.3", ("192.168.2.3", 6789)),
                                      ("udp://127.0.0.1:7000", ("127.0.0.1", 7000)),
                                      ("udp://arm.local:65535", ("arm.local", 65535))])
def test_arm_url(url, addr):
    assert R.parse_arm_url(url) == addr


@pytest.mark.parametrize("url,why", [("127.0.0.1:6789", "udp://HOST"), ("tcp://h:1", "udp://HOST"),
                                     ("serial:///dev/ttyUSB0", "serial interface is not supported"),
                                     ("udp://", "udp://HOST"), ("udp://h:0", "port '0'"),
                                     ("udp://h:70000", "port '70000'"), ("udp://h:x", "port 'x'"),
                                     ("udp://h:1/x", "udp://HOST"), ("udp://h :1", "udp://HOST")])
def test_bad_arm_url(url, why):
    with pytest.raises(ConfigError, match=why):
        R.parse_arm_url(url)


# -- the joints and the torque -> current map ------------------------------------------------------
@pytest.fixture(scope="module")
def cfg():
    from uwteleop.config.resolve import resolve_scenario

    return resolve_scenario(SCENARIO, None, []).config


def test_joint_map_of_the_presets(cfg):
    from uwteleop.config.resolve import resolve_scenario

    j = R.joints_for(cfg)
    assert [x.device_id for x in j] == [0x05, 0x04, 0x03]              # E, D, C: the model's joints 0, 1, 2
    assert [x.name for x in j] == ["axis_e", "axis_d", "axis_c"]
    for name, why in (("alpha5-free", "wrist pitch joint is ours"), ("oberon3-free", "'oberon3'")):
        with pytest.raises(ConfigError, match=why):
            R.joints_for(resolve_scenario(name, None, []).config)


def test_torque_to_current_and_its_limit():
    joints = R.JOINTS["alpha3"]
    tau = np.array([0.45, -4.5, 2.25])
    np.testing.assert_allclose(R.currents(joints, tau), tau / R.K_TAU)          # I = tau / (k_t N)
    big = np.array([100.0, -1e6, 8.9])
    np.testing.assert_allclose(R.currents(joints, big), [R.I_MAX, -R.I_MAX, 8.9 / R.K_TAU])
    assert R.K_TAU * R.I_MAX == pytest.approx(9.0)               # the alpha_5.urdf.xacro's effort limit
    flipped = (dataclasses.replace(joints[0], sign=-1.0, k_tau=2.0), *joints[1:])
    assert R.currents(flipped, [1.0, 0.0, 0.0])[0] == -0.5
    for bad in ([np.nan, 0, 0], [0, np.inf, 0], [0, 0], None, "x"):
        with pytest.raises(UwteleopError, match="not sent"):
            R.currents(joints, bad)


class Spy:
    """A transport in front of the emulator that keeps what the driver sent and can go silent."""

    def __init__(self, emu):
        self.inner = R.DirectTransport(emu)
        self.where = "spy"
        self.sent: list[bytes] = []
        self.silent = False

    def send(self, data):
        self.sent.append(data)
        if not self.silent:
            self.inner.send(data)

    def recv(self, timeout):
        return self.inner.recv(timeout)

    def close(self):
        pass

    def packets(self, pid, since=0):
        out = []
        for d in self.sent[since:]:
            for fr in R.split_frames(d)[0]:
                p = R.decode_packet(fr)
                if p.packet_id == pid:
                    out.append((p.device_id, R.decode_floats(p.data)[0] if pid != R.REQUEST else p.data))
        return out


def test_the_driver_never_sends_more_than_the_limit_and_takes_the_arms_tighter_one(cfg):
    emu = R.Alpha5Emulator(cfg, 50)
    emu.joints = tuple(dataclasses.replace(j, i_max=1.5) for j in emu.joints)    # the arm says 1.5 A
    spy = Spy(emu)
    drv = R.ReachAlpha5(cfg, transport=spy)
    drv.start()
    assert drv.stats()["current_limits_A"] == [1.5, 1.5, 1.5]
    for tau in ([1e3, -1e3, 0.0], [4.5, -2.25, 1e-3]):
        drv.read()
        k = len(spy.sent)
        drv.write(np.array(tau))
        ma = dict(spy.packets(R.CURRENT, k))
        assert sorted(ma) == [0x03, 0x04, 0x05]
        assert max(abs(v) for v in ma.values()) <= 1500.0
    assert [ma[d] for d in (0x05, 0x04, 0x03)] == pytest.approx([1000.0, -500.0, 1e-3 / 4.5 * 1e3], rel=1e-6)


def test_a_non_finite_command_holds_the_arm_and_raises(cfg):
    spy = Spy(R.Alpha5Emulator(cfg, 50))
    drv = R.ReachAlpha5(cfg, transport=spy)
    drv.start()
    drv.read()
    k = len(spy.sent)
    with pytest.raises(UwteleopError, match="not sent, the arm holds"):
        drv.write(np.array([0.0, np.nan, 0.0]))
    assert spy.packets(R.CURRENT, k) == []
    assert sorted(spy.packets(R.VELOCITY, k)) == [(0x03, 0.0), (0x04, 0.0), (0x05, 0.0)]
    with pytest.raises(UwteleopError, match="not sent"):          # stays faulted
        drv.read()


def test_a_silent_arm_is_a_fault_naming_the_joints_once_its_answers_are_older_than_the_timeout(cfg):
    import time

    spy = Spy(R.Alpha5Emulator(cfg, 50))
    drv = R.ReachAlpha5(cfg, transport=spy, timeout=0.02)
    drv.start()
    drv.read()
    drv.write(np.zeros(3))
    q, v, _ = drv.read()
    spy.silent = True
    t0 = time.monotonic()
    with pytest.raises(UwteleopError, match=r"no reply within 20 ms from axis_e \(device 0x05: no "
                                            r"POSITION\), axis_d .*axis_c"):
        for _ in range(100000):
            k = len(spy.sent)
            drv.write(np.zeros(3))
            q2, v2, _ = drv.read()                 # until then: the newest answers, counted late
            np.testing.assert_array_equal(q2, q)
    assert time.monotonic() - t0 >= 0.02 and drv.late >= 1
    assert sorted(spy.packets(R.VELOCITY, k)) == [(0x03, 0.0), (0x04, 0.0), (0x05, 0.0)]   # held


def test_one_silent_joint_is_named_alone(cfg):
    """The shoulder's answers lost, the other joints' coming: the fault names the shoulder only."""
    def drop_shoulder(datagram):
        keep = [fr for fr in R.split_frames(datagram)[0] if R.decode_packet(fr).device_id != 0x04]
        return b"".join(fr + b"\x00" for fr in keep)

    emu = R.Alpha5Emulator(cfg, 100000)
    drv = R.ReachAlpha5(cfg, transport=R.DirectTransport(emu), timeout=0.02)
    drv.start()
    drv.transport = R.DirectTransport(emu, tamper=drop_shoulder)
    with pytest.raises(UwteleopError) as e:
        for _ in range(100000):
            drv.read()
            drv.write(np.zeros(3))
    assert str(e.value).endswith("no reply within 20 ms from axis_d (device 0x04: no POSITION)")


def test_an_arm_that_never_answers_is_named_at_start(cfg):
    spy = Spy(R.Alpha5Emulator(cfg, 50))
    spy.silent = True
    with pytest.raises(UwteleopError, match=r"no reply within 100 ms .* is the arm .* running there"):
        R.ReachAlpha5(cfg, transport=spy, timeout=0.01).start()


class Lagging(R.DirectTransport):
    """The emulator's answers one period late: each arrives with the driver's next send."""

    def __init__(self, emulator):
        super().__init__(emulator)
        self._held: list[bytes] = []

    def send(self, data):
        self._queue += self._held                  # the previous datagram's answer arrives now
        out = self.emulator.handle(data)
        self._held = [out] if out else []


def test_a_late_answer_gives_the_newest_state_without_blocking_or_a_fault(cfg):
    """Every answer a period late: ``read`` never waits past ``wait``, returns the newest state (the
    lockstep run's, one period older), counts the period that had no new answer, and does not fault
    while the newest answer is younger than the timeout."""
    taus = [np.array([0.3, -0.2, 0.1]) * np.sin(k / 20.0) for k in range(60)]    # open loop
    d0 = R.ReachAlpha5(cfg, transport=R.DirectTransport(R.Alpha5Emulator(cfg, N)))
    d0.start()
    Q0 = []
    for tau in taus:
        Q0.append(d0.read()[0])
        d0.write(tau)
    emu = R.Alpha5Emulator(cfg, N)
    drv = R.ReachAlpha5(cfg, transport=R.DirectTransport(emu), timeout=5.0, wait=0.0)
    drv.start()
    drv.transport = Lagging(emu)
    Q = []
    for tau in taus:
        Q.append(drv.read()[0])
        drv.write(tau)
    assert drv.late == 1 and drv.faulted is None      # read 1 found nothing new; then one a period
    np.testing.assert_array_equal(np.array(Q[1:]), np.array(Q0[:-1]))
    assert np.abs(np.diff(np.array(Q0), axis=0)).min(axis=0).max() > 0.0   # the shift is visible


# -- the driver and the emulator in process: the simulated plant, to float32 rounding ---------------
N = 400


def pd_run(read, write, q_ref, n=N):
    """A joint PD loop read -> tau -> write; the states (n, 3) it read."""
    Q = np.empty((n, 3))
    for k in range(n):
        q, v, f = read()
        assert f.shape == (3,) and not f.any()
        Q[k] = q
        write(2.0 * (q_ref(k) - q) - 0.2 * v)
    return Q


def q_ref(k):
    return np.array([0.0, -0.6, 1.8]) + 0.2 * np.sin(2 * np.pi * k / 200.0) * np.array([1.0, 1.0, -1.0])


def test_driver_and_emulator_are_the_simulated_plant_to_float32(cfg):
    from uwteleop.deploy.devices import SimNdofSlavePlant

    sim = SimNdofSlavePlant(cfg, N)
    Q_sim = pd_run(sim.read, sim.write, q_ref)
    emu = R.Alpha5Emulator(cfg, N)
    drv = R.ReachAlpha5(cfg, transport=R.DirectTransport(emu))
    drv.start()
    Q = pd_run(drv.read, drv.write, q_ref)
    assert emu.periods == N
    assert np.abs(Q_sim - Q_sim[0]).max() > 0.1                         # it moved
    # float32 angles on the wire: ~2e-7 rad at the offsets' size; the loop does not amplify it
    np.testing.assert_allclose(Q, Q_sim, atol=2e-6)
    assert drv.stats()["rejected_by_reason"] == {} and drv.ignored == 0


@pytest.mark.parametrize("kind", sorted(R.INJECT))
def test_injected_malformed_frames_are_counted_by_reason_and_never_used(cfg, kind):
    clean = R.Alpha5Emulator(cfg, N)
    d0 = R.ReachAlpha5(cfg, transport=R.DirectTransport(clean))
    d0.start()
    Q0 = pd_run(d0.read, d0.write, q_ref, 120)
    emu = R.Alpha5Emulator(cfg, N, inject=kind, every=7)
    drv = R.ReachAlpha5(cfg, transport=R.DirectTransport(emu))
    drv.start()
    Q = pd_run(drv.read, drv.write, q_ref, 120)
    np.testing.assert_array_equal(Q, Q0)
    # every 7th answer carried one; the last answer (to the last write) is never read
    assert drv.stats()["rejected_by_reason"] == {R.INJECT[kind]: (emu.answers - 1) // 7}


def test_emulator_rejects_the_drivers_bad_frames_and_holds_on_zero_velocity(cfg):
    emu = R.Alpha5Emulator(cfg, 20)
    bad = R.malformed("bad-crc") + R.malformed("bad-cobs") + R.malformed("truncated")
    assert emu.handle(bad) == b"" and emu.periods == 0
    assert {k: v for k, v in emu.rejected.items() if v} == {"bad CRC": 1, "COBS error": 1, "no delimiter": 1}
    # a period per complete set of demands; a CURRENT request answers the last period's demand in mA
    cmd = b"".join(R.encode_packet(d, R.CURRENT, R.encode_floats([ma])) for d, ma in ((5, 250.0), (4, -9e9)))
    assert emu.handle(cmd) == b"" and emu.periods == 0                       # axis_c's demand missing
    out = emu.handle(R.encode_packet(3, R.CURRENT, R.encode_floats([1.0]))
                     + R.encode_packet(0xFF, R.REQUEST, bytes([R.CURRENT])))
    assert emu.periods == 1
    got = {p.device_id: R.decode_floats(p.data)[0] for p in map(R.decode_packet, R.split_frames(out)[0])}
    assert got == {5: 250.0, 4: -2000.0, 3: 1.0}                             # clipped at I_MAX = 2 A
    hold = b"".join(R.encode_packet(d, R.VELOCITY, R.encode_floats([0.0])) for d in (3, 4, 5))
    q0 = emu.plant.q.copy()
    emu.handle(hold)
    assert emu.periods == 2
    np.testing.assert_array_equal(emu.plant.q, q0)
    np.testing.assert_array_equal(emu.plant.v, 0.0)


# -- over UDP -------------------------------------------------------------------------------------------
def test_driver_and_emulator_over_udp_loopback(cfg):
    emu = R.Alpha5Emulator(cfg, N)
    sock = R.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    stop = threading.Event()
    th = threading.Thread(target=R.serve_emulator, args=(emu, sock, stop, False), daemon=True)
    th.start()
    try:
        # lockstep (wait = timeout): over a thread in this process the answer may take longer than a
        # quarter period, and a late one would shift the trajectory this test compares
        drv = R.ReachAlpha5(cfg, arm=f"udp://127.0.0.1:{port}", timeout=2.0, wait=2.0)
        drv.start()
        Q = pd_run(drv.read, drv.write, q_ref, 200)
        drv.stop()
        for _ in range(1000):                         # the hold of stop() on its way
            if emu.periods == 201:
                break
            threading.Event().wait(0.01)
    finally:
        stop.set()
        th.join(timeout=10)
    from uwteleop.deploy.devices import SimNdofSlavePlant

    sim = SimNdofSlavePlant(cfg, N)
    np.testing.assert_allclose(Q, pd_run(sim.read, sim.write, q_ref, 200), atol=2e-6)
    assert emu.periods == 201                         # 200 commands and the hold of stop()
    assert drv.sent == 200 and drv.stats()["rejected_by_reason"] == {}


def test_emulate_port_in_use(capsys):
    from uwteleop.cli import main

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert main(["emulate", "alpha5", "--listen", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --listen 127.0.0.1:{port}: address already in use"]


# -- the whole path over loopback ------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bridge_tests():
    import test_deploy_bridge as TB      # its process helpers (the tests directory is on sys.path)
    return TB


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(600)
def test_emulator_slave_and_master_over_loopback_track_like_the_simulator(tmp_path, cfg):
    """5 s: ``uwteleop emulate alpha5`` (malformed frames injected), ``serve slave --plant alpha5 --arm
    udp://...`` and ``serve master``, three processes; the slave's tracking within 2x of the n-DOF
    simulator's for the same scenario and duration (asserted on a quiet machine: machine_load).
    ``--spin 0``: three processes on two cores, the sites' busy-wait would take the emulator's CPU; with
    two CPUs or more the slave (site and driver) has one to itself, the master and the emulator share
    another (``--cpu``: 1.4-2.5x the simulator's error against 2.9-3.5x unpinned, alternated,
    docs/deployment.md)."""
    from machine_load import reference_loop
    from test_deploy_bridge import assert_on_time_or_skip_if_loaded, wall_clock_checks

    from uwteleop.ndof.engine import simulate_config

    arm, port = free_port(), free_port()
    load = reference_loop()
    procs = _bridge_tests().Processes(tmp_path, command=())
    start, stderr = procs.start, procs.stderr

    common = ["--scenario", SCENARIO, "--duration", "5", "--wait", "120", "--timeout", "1.0", "--spin", "0"]
    cpus = sorted(os.sched_getaffinity(0))
    pin_s, pin_m = ([f"--cpu={cpus[0]}"], [f"--cpu={cpus[1]}"]) if len(cpus) >= 2 else ([], [])
    try:
        emu = start("emu", "emulate", "alpha5", "--listen", f"127.0.0.1:{arm}", "--scenario", SCENARIO,
                    "--duration", "60", "--inject", "bad-crc", "--every", "50", *pin_m)
        slave = start("slave", "serve", "slave", "--listen", f"127.0.0.1:{port}", "--plant", "alpha5",
                      "--arm", f"udp://127.0.0.1:{arm}", "--out", str(tmp_path / "s"), *common, *pin_s)
        master = start("master", "serve", "master", "--connect", f"127.0.0.1:{port}", "--out",
                       str(tmp_path / "m"), *common, *pin_m)
        assert master.wait(timeout=400) == 0, stderr("master")
        assert slave.wait(timeout=120) == 0, stderr("slave")
        assert emu.poll() is None, stderr("emu")                   # still serving
    finally:
        procs.stop_all()
    assert "error" not in stderr("slave") and "Traceback" not in stderr("emu")
    ms = json.loads((tmp_path / "m" / "metrics.json").read_text())
    ss = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert ss["samples"] == ms["samples"] == 5000 and ss["n_dof"] == 3
    dev = ss["device"]
    assert dev["device"] == "reach-alpha5" and dev["sent"] == 5000 and dev["fault"] is None
    # every 50th answer carried a frame with a bad CRC: each one rejected by its reason, no other (of
    # the 5002 answers -- 2 at start, one per period -- the last is not read; UDP may lose one)
    assert set(dev["rejected_by_reason"]) == {"bad CRC"}, dev
    assert 95 <= dev["rejected_by_reason"]["bad CRC"] <= 5001 // 50, dev
    sim = simulate_config(cfg.with_overrides({"sim.t_final": 5.0})).metrics
    assert ss["simulated"]["rms_pos_error"] == sim["rms_pos_error"]
    import csv

    with open(tmp_path / "s" / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    s = {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}
    # the site's torques within the arm's current limit: the driver's clip did not act, so the run is
    # of the simulator's plant (the comparison below is fair)
    for i in range(3):
        assert np.abs(s[f"tau_s_{i}"]).max() <= R.K_TAU * R.I_MAX
    print(f"emulator path: slave rms_pos_error {ss['rms_pos_error']:.3g} m, simulator "
          f"{sim['rms_pos_error']:.3g} m, missed {ss['missed_deadlines']} / {ms['missed_deadlines']}")
    assert_on_time_or_skip_if_loaded(load, ms, ss, wall_clock_checks(ms, ss, sim, s))


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.timeout(600)
def test_an_arm_that_goes_silent_stops_the_slave_within_its_timeout_holding(tmp_path):
    """The arm's cable pulled (the emulator killed) mid-run: the slave stops within --timeout (+ the
    machine's slack) with one line naming the joints, code 2; the master runs on into "link lost"."""
    import time

    arm, port = free_port(), free_port()
    procs = _bridge_tests().Processes(tmp_path, command=())
    start, stderr = procs.start, procs.stderr

    common = ["--scenario", SCENARIO, "--duration", "6", "--wait", "120", "--timeout", "0.5", "--spin", "0"]
    try:
        emu = start("emu", "emulate", "alpha5", "--listen", f"127.0.0.1:{arm}", "--scenario", SCENARIO)
        slave = start("slave", "serve", "slave", "--listen", f"127.0.0.1:{port}", "--plant", "alpha5",
                      "--arm", f"udp://127.0.0.1:{arm}", "--out", str(tmp_path / "s"), *common)
        master = start("master", "serve", "master", "--connect", f"127.0.0.1:{port}", *common)
        deadline = time.monotonic() + 300
        while "running 6 s" not in stderr("slave"):
            assert time.monotonic() < deadline and slave.poll() is None, stderr("slave")
            time.sleep(0.05)
        time.sleep(1.0)
        emu.kill()                                    # the arm goes silent
        t_kill = time.monotonic()
        while "device fault at t" not in stderr("slave"):
            assert time.monotonic() - t_kill < 60, stderr("slave")
            time.sleep(0.01)
        took = time.monotonic() - t_kill              # its loop ended (the outputs are written next)
        assert slave.wait(timeout=120) == 2
        assert master.wait(timeout=120) == 0, stderr("master")
    finally:
        procs.stop_all()
    err = [ln for ln in stderr("slave").splitlines() if ln.startswith("error:")]
    assert err == [f"error: Reach Alpha 5 at udp://127.0.0.1:{arm}: no reply within 500 ms from axis_e "
                   "(device 0x05: no POSITION), axis_d (device 0x04: no POSITION), axis_c (device 0x03: no "
                   "POSITION)"], stderr("slave")
    assert "Traceback" not in stderr("slave")
    assert 0.5 <= took < 0.5 + 2.0, took              # the timeout, and a loaded machine's slack
    assert "link lost" in stderr("master")
    # the periods it ran are written, the device's fault among the faults, the slave's last
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert 100 < m["samples"] < 6000 and m["device"]["fault"] == err[0][len("error: "):]
    assert m["faults"][-1]["fault"] == "device: " + err[0][len("error: "):]

"""A real arm: the Reach Robotics (Blueprint Lab) Alpha 5 over its serial/UDP packet protocol, and an
emulator of it (``uwteleop emulate alpha5``).

The protocol (Reach System Serial Protocol, "BPL protocol"), as published in these sources; our own
code, written from them:

- Reach-Robotics/reach_robotics_sdk, ``bplprotocol/bplprotocol/__init__.py`` (packet layout, CRC8
  parameters, float encoding) and ``bplprotocol/bplprotocol/packetID.py`` (packet ids and units);
- Robotic-Decision-Making-Lab/alpha (evan-palmer), ``alpha_driver``: ``device_id.hpp`` (device ids),
  ``mode.hpp`` (modes) and the published test vectors of ``test/test_crc.cpp``, ``test/test_packet.cpp``
  (reproduced in tests/test_reach.py);
- S. Cheshire, M. Baker, "Consistent Overhead Byte Stuffing", IEEE/ACM Trans. Networking 7(2), 1999
  (COBS; its examples are in the tests).

A packet on the wire::

    COBS( data[0..m-1] | packet_id | device_id | length = m + 4 | crc8(all before) ) | 0x00

CRC8: polynomial 0x4D, reflected in and out, register starting at 0x00, final XOR 0xFF (the SDK's
``crcmod.mkCrcFun(0x14D, initCrc=0xFF, xorOut=0xFF)``: crcmod's initCrc is the start value XORed with
xorOut).  Floats are IEEE-754 float32, little-endian, one or more per packet.  Several packets may
share one UDP datagram (each ends with its 0x00); the arm listens on UDP port 6789 by default.

Packet ids used here (units of the packetID document): MODE 0x01 (1 byte), VELOCITY 0x02 [rad/s],
POSITION 0x03 [rad], CURRENT 0x05 [mA], REQUEST 0x60 (the ids wanted, one byte each: the device
answers with those packets), CURRENT_LIMITS 0x12 (max, min [mA]).  Device ids (alpha_driver): 0x01
jaws (axis A), 0x02 wrist rotate (B), 0x03 elbow (C), 0x04 shoulder (D), 0x05 base rotate (E), 0xFF
all.

The joints.  The model of a Reach Alpha 5's positioning joints is the ``alpha3`` preset (base rotate E,
shoulder D, elbow C: ``ndof/data/alpha3/arm.urdf``, whose limits are those of the alpha_5.urdf.xacro):
model joint 0 -> device 0x05 (E), 1 -> 0x04 (D), 2 -> 0x03 (C).  The wrist rotate B (0x02) and the
jaws A (0x01) are not commanded: they keep the mode they are in (put them in position hold before a
run).  The ``alpha5`` preset is refused: its wrist pitch joint (between C and B) is ours, the arm has
none (its arm.urdf says so), so its five model joints cannot be driven on the four rotary joints.
Angles: q_arm = sign q_model + offset per joint; the offsets (3.15, 1.9, 0) rad are those by which
the alpha3 URDF centred the published ranges (0..6.3, 0..3.8, 0..3.5 rad) on 0 -- an estimate, to be
checked on the arm (``JOINTS``).

Torque -> current.  The model's joint torque tau [N m] is sent as a current demand
I = sign tau / K [A] (x 1000 on the wire: mA), K = k_t N [N m/A] the motor's torque constant times the
gear ratio.  Reach publishes neither for the Alpha 5's actuators: K = 4.5 N m/A is an estimate (ours:
the effort limit 9 N m of the alpha_5.urdf.xacro reached at the current limit I_max = 2.0 A, also an
estimate), the same for E, D and C.  The limit is enforced here, whatever the site sends: |I| <= I_max,
and at start the driver asks each joint for its CURRENT_LIMITS and uses the tighter of the two if the
arm answers.  A non-finite command is never sent: the driver holds the arm and raises.  Expect on the
real arm: the actuators' own current loop, friction and the gearheads' backlash between the demand
and the joint torque; K needs identifying (e.g. the current that holds the arm's weight at a known
pose), and the sites' tracking will be worse than over the emulator.

Sensing, once per period (the bridge's ``read()`` -> controller -> ``write(tau)``): ``write`` sends, in
one datagram, the CURRENT demand of each joint and a REQUEST for its POSITION and VELOCITY; ``read``
takes the answers (arrived during the period) and returns them.  If they have not all come, ``read``
waits at most ``wait`` (a quarter period) and then returns the newest ones, a period older (counted:
``late``): a slow answer never costs the loop its deadline.  A joint whose newest answer is older than
``timeout`` [s] (``serve``: the watchdog's ``--timeout``) is a fault: the driver sends every joint a
zero VELOCITY demand (the arm's own velocity loop holds it) and raises
:class:`~uwteleop.errors.UwteleopError` naming the joint; ``serve`` then ends its loop, writes the
outputs of the periods it ran and exits with that line (code 2).  Frames that fail to decode are
dropped and counted by reason (:attr:`ReachAlpha5.rejected`); they are never used.

The contact force f_s: the Alpha 5 has no force/torque sensor.  ``f_s_source`` (a callable returning
the task-space force, shape (n,) [N]) may supply one; by default f_s = 0, so the master reflects no
contact force (exact in free motion, where the simulator's f_s is 0 too).

The emulator (:class:`Alpha5Emulator`, ``uwteleop emulate alpha5 --listen HOST:PORT``) is the
simulated arm of a scenario (:class:`~uwteleop.deploy.devices.SimNdofSlavePlant`) behind the same
protocol, in lockstep: one control period of the simulated arm per complete set of current demands
(one for each joint), then it answers the requests of that datagram with the new state -- so that the
driver's ``read`` at t_k sees the state at t_k with the last period's command held, exactly as the
simulated plant, whenever the answer comes within the driver's ``wait`` (always in process; over UDP
on a loaded machine not always: then the newest state, one period older).  A zero VELOCITY demand
freezes a joint (the arm's hold, idealised).

Modes: the driver sends no MODE packet; it relies on a demand switching the joint to that demand's
mode (a CURRENT demand to current control, a VELOCITY demand to velocity control), as we read the
protocol document and the SDK's examples, which send demands alone -- to be checked on the arm.

``uwteleop emulate alpha5 --inject KIND --every K`` adds one malformed frame (bad CRC, truncated,
wrong device id, bad COBS, non-finite float, unknown packet id) to every K-th answer, for tests.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, UwteleopError
from .devices import NdofSlavePlant, SimNdofSlavePlant

__all__ = ["PACKET_IDS", "DEVICE_IDS", "REASONS", "FrameError", "crc8", "cobs_encode", "cobs_decode",
           "encode_packet", "decode_packet", "split_frames", "decode_floats", "encode_floats",
           "parse_arm_url", "Joint", "JOINTS", "K_TAU", "I_MAX", "ReachAlpha5", "Alpha5Emulator",
           "UdpTransport", "DirectTransport", "add_subcommand"]

# -- the protocol --------------------------------------------------------------------------------------
MODE, VELOCITY, POSITION, CURRENT, CURRENT_LIMITS, REQUEST = 0x01, 0x02, 0x03, 0x05, 0x12, 0x60
PACKET_IDS = {0x01: "MODE", 0x02: "VELOCITY", 0x03: "POSITION", 0x05: "CURRENT", 0x0D: "INDEXED_POSITION",
              0x0E: "RELATIVE_POSITION", 0x10: "POSITION_LIMITS", 0x11: "VELOCITY_LIMITS",
              0x12: "CURRENT_LIMITS", 0x50: "SAVE", 0x60: "REQUEST", 0x61: "SERIAL_NUMBER",
              0x62: "MODEL_NUMBER", 0x66: "TEMPERATURE", 0x6C: "SOFTWARE_VERSION", 0x90: "VOLTAGE",
              0x91: "HEARTBEAT_SET", 0x92: "HEARTBEAT_FREQUENCY"}
DEVICE_IDS = {0x01: "jaws (A)", 0x02: "wrist rotate (B)", 0x03: "elbow (C)", 0x04: "shoulder (D)",
              0x05: "base rotate (E)", 0xFF: "all"}
MODE_STANDBY, MODE_DISABLE, MODE_POSITION, MODE_VELOCITY, MODE_CURRENT = 0x00, 0x01, 0x02, 0x03, 0x04
DEFAULT_PORT = 6789
MAX_PACKET = 254            # COBS of at most 254 bytes needs one code byte: the SDK's packets are < 64
# the reasons a frame is rejected (ReachAlpha5.rejected counts them)
REASONS = ("COBS error", "bad length", "bad CRC", "unknown packet id", "unknown device id",
           "bad payload size", "non-finite float", "no delimiter")


class FrameError(UwteleopError):
    """A frame that is not a valid packet; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"Reach packet rejected: {reason}{': ' + detail if detail else ''}")


def crc8_bitwise(data: bytes) -> int:
    """The protocol's CRC8, bit by bit: polynomial 0x4D reflected (0xB2), start 0x00, final XOR 0xFF."""
    crc = 0
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xB2 if crc & 1 else crc >> 1
    return crc ^ 0xFF


# one byte at a time (the driver encodes and decodes ~10 packets a period): the bitwise CRC of each byte
_CRC_TABLE = tuple(crc8_bitwise(bytes([b])) ^ 0xFF for b in range(256))


def crc8(data: bytes) -> int:
    """:func:`crc8_bitwise` by table (the tests check that the two agree on every byte)."""
    crc = 0
    table = _CRC_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ 0xFF


def cobs_encode(data: bytes) -> bytes:
    """COBS (Cheshire and Baker 1999): ``data`` without zero bytes, one code byte per run of at most
    254 non-zero bytes (the delimiter 0x00 is not added)."""
    out = bytearray()
    runs = bytes(data).split(b"\x00")           # each run ends with a zero (the last: with the frame)
    for k, run in enumerate(runs):
        full = False
        while len(run) >= 254:                  # a full run: code 0xFF, no zero implied after it
            out.append(0xFF)
            out += run[:254]
            run, full = run[254:], True
        if run or not full or k < len(runs) - 1:   # (a frame that ends with a full run ends there)
            out.append(len(run) + 1)
            out += run
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """The inverse of :func:`cobs_encode`; :class:`FrameError` ("COBS error") on a zero byte or a code
    that points past the end."""
    out = bytearray()
    i, n = 0, len(data)
    if n == 0:
        raise FrameError("COBS error", "empty frame")
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError("COBS error", f"a zero byte at {i}")
        end = i + code
        if end > n:
            raise FrameError("COBS error", f"code {code} at {i} runs past the frame's {n} bytes")
        block = data[i + 1 : end]
        if 0 in block:
            raise FrameError("COBS error", f"a zero byte inside the run at {i}")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


_F1 = struct.Struct("<f")


def encode_floats(values) -> bytes:
    """float32 little-endian; refuses a non-finite value or one beyond float32 (never on the wire)."""
    vals = [float(v) for v in values]
    for v in vals:
        if not -3.4e38 < v < 3.4e38:                     # False for NaN too
            raise UwteleopError(f"Reach packet: {v!r} is not a finite float32; not sent")
    return _F1.pack(vals[0]) if len(vals) == 1 else struct.pack(f"<{len(vals)}f", *vals)


def decode_floats(data: bytes, count: int | None = None) -> list[float]:
    """The float32s of a packet's data; :class:`FrameError` on a size that is not ``4 count`` (or a
    multiple of 4) or a non-finite value."""
    n = len(data)
    if n % 4 or not n or (count is not None and n != 4 * count):
        want = f"{4 * count}" if count is not None else "a multiple of 4"
        raise FrameError("bad payload size", f"{n} data bytes, {want} expected")
    vals = [_F1.unpack(data)[0]] if n == 4 else list(struct.unpack(f"<{n // 4}f", data))
    for v in vals:
        if not -math.inf < v < math.inf:                 # False for NaN too
            raise FrameError("non-finite float", repr(vals))
    return vals


def encode_packet(device_id: int, packet_id: int, data: bytes) -> bytes:
    """One packet, COBS-framed with its 0x00 delimiter."""
    data = bytes(data)
    if not (0 <= device_id <= 0xFF and 0 <= packet_id <= 0xFF):
        raise UwteleopError(f"Reach packet: device id {device_id!r} / packet id {packet_id!r} not a byte")
    if len(data) + 4 > MAX_PACKET:
        raise UwteleopError(f"Reach packet: {len(data)} data bytes; at most {MAX_PACKET - 4}")
    raw = data + bytes([packet_id, device_id, len(data) + 4])
    return cobs_encode(raw + bytes([crc8(raw)])) + b"\x00"


class Packet(NamedTuple):
    """A decoded packet: its device id, packet id and data bytes."""

    device_id: int
    packet_id: int
    data: bytes


def decode_packet(frame: bytes, devices=None) -> Packet:
    """One frame (without its 0x00) -> :class:`Packet`; :class:`FrameError` naming the reason (COBS
    error, bad length, bad CRC, unknown packet id, unknown device id: not in ``devices`` if given)."""
    raw = cobs_decode(frame)
    if len(raw) < 4 or raw[-2] != len(raw):
        raise FrameError("bad length", f"length byte {raw[-2] if len(raw) >= 2 else None} for a "
                                       f"{len(raw)}-byte packet")
    if crc8(raw[:-1]) != raw[-1]:
        raise FrameError("bad CRC", f"0x{raw[-1]:02x}, computed 0x{crc8(raw[:-1]):02x}")
    pid, did = raw[-4], raw[-3]
    if pid not in PACKET_IDS:
        raise FrameError("unknown packet id", f"0x{pid:02x}")
    if devices is not None and did not in devices:
        raise FrameError("unknown device id", f"0x{did:02x}")
    return Packet(did, pid, bytes(raw[:-4]))


def split_frames(datagram: bytes) -> tuple[list[bytes], bool]:
    """The frames of a datagram (empty ones skipped) and whether it ended with an unterminated one
    (dropped: a datagram holds whole packets)."""
    parts = bytes(datagram).split(b"\x00")
    tail = parts.pop()
    return [p for p in parts if p], bool(tail)


def parse_arm_url(text) -> tuple[str, int]:
    """``"udp://192.168.2.3:6789"`` -> (host, port); the port defaults to 6789.  ConfigError otherwise."""
    s = str(text)
    scheme, sep, rest = s.partition("://")
    allowed = "must be udp://HOST[:PORT] with PORT in 1..65535 (the arm's default port: 6789)"
    if not sep or scheme != "udp":
        extra = "; the serial interface is not supported: use the arm's UDP (Ethernet) one" \
            if scheme.startswith("serial") else ""
        raise ConfigError(f"--arm {s!r}: {allowed}{extra}")
    host, colon, port = rest.rpartition(":") if ":" in rest else (rest, "", "")
    if not host or "/" in rest or any(c.isspace() for c in rest):
        raise ConfigError(f"--arm {s!r}: {allowed}")
    if colon:
        if not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError(f"--arm {s!r}: port {port!r}; {allowed}")
        return host, int(port)
    return host, DEFAULT_PORT


# -- the joints and the torque -> current map ------------------------------------------------------------
K_TAU = 4.5        # [N m/A] k_t x gear ratio per joint -- an estimate (module docstring), not published
I_MAX = 2.0        # [A] current limit per joint -- an estimate; the arm's CURRENT_LIMITS tighten it


@dataclass(frozen=True)
class Joint:
    """One model joint on the arm: q_arm = sign q + offset [rad]; I = sign tau / k_tau [A], |I| <= i_max."""

    name: str
    device_id: int
    sign: float = 1.0
    offset: float = 0.0     # [rad]
    k_tau: float = K_TAU    # [N m/A]
    i_max: float = I_MAX    # [A]


# the alpha3 preset's joints on the Reach Alpha 5 (module docstring; offsets and K estimates)
JOINTS = {"alpha3": (Joint("axis_e", 0x05, 1.0, 3.15), Joint("axis_d", 0x04, 1.0, 1.9),
                     Joint("axis_c", 0x03, 1.0, 0.0))}


def joints_for(cfg, who: str = "--plant alpha5") -> tuple[Joint, ...]:
    """The joint map of the scenario's slave arm; ConfigError (from ``who``) for an arm the driver
    cannot drive."""
    arm = getattr(getattr(cfg, "arm", None), "slave", None)
    if arm in JOINTS:
        return JOINTS[arm]
    if arm == "alpha5":
        raise ConfigError(f"{who} with arm.slave = 'alpha5': that preset's wrist pitch joint is "
                          "ours, the Reach Alpha 5 has none, so its 5 model joints cannot be driven on the "
                          "arm; run an alpha3-* scenario (the arm's joints E, D, C)")
    raise ConfigError(f"{who} with arm.slave = {arm!r}: the Reach Alpha 5 driver drives the "
                      f"{', '.join(JOINTS)} preset (its joints E, D, C); run an alpha3-* scenario")


def currents(joints, tau) -> np.ndarray:
    """I = sign tau / k_tau [A] per joint, clipped to +-i_max.  UwteleopError for a non-finite tau or one
    of another shape (never sent)."""
    try:
        t = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        t = np.full(0, np.nan)
    if t.shape != (len(joints),) or not np.all(np.isfinite(t)):
        raise UwteleopError(f"Reach Alpha 5: torque command {tau!r}: must be {len(joints)} finite values "
                            "[N m]; not sent, the arm holds")
    i = np.array([j.sign * tk / j.k_tau for j, tk in zip(joints, t, strict=True)])
    lim = np.array([j.i_max for j in joints])
    return np.clip(i, -lim, lim)


# -- transports ------------------------------------------------------------------------------------------
class UdpTransport:
    """The arm's UDP interface: a connected datagram socket."""

    def __init__(self, host: str, port: int):
        self.where = f"udp://{host}:{port}"
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.connect((host, port))
        except OSError as exc:
            self.sock.close()
            raise UwteleopError(f"--arm {self.where}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except (BlockingIOError, ConnectionRefusedError):
            pass                    # the freshness timeout decides
        except OSError as exc:
            raise UwteleopError(f"Reach Alpha 5 at {self.where}: cannot send: "
                                f"{exc.strerror or exc}") from None

    def recv(self, timeout: float) -> bytes | None:
        """One datagram, waiting at most ``timeout`` s; None if none came."""
        while True:
            try:
                return self.sock.recv(4096)
            except BlockingIOError:
                if timeout <= 0.0:
                    return None
                r, _, _ = select.select([self.sock], [], [], timeout)
                if not r:
                    return None
                timeout = 0.0
            except ConnectionRefusedError:       # ICMP: nothing listens there (yet)
                if timeout <= 0.0:
                    return None
                time.sleep(min(timeout, 1e-3))
                timeout -= 1e-3

    def close(self) -> None:
        self.sock.close()


class DirectTransport:
    """In process: the emulator answers each datagram at once (tests, no sockets)."""

    def __init__(self, emulator: Alpha5Emulator, tamper=None):
        self.where = "in-process emulator"
        self.emulator, self.tamper = emulator, tamper
        self._queue: list[bytes] = []

    def send(self, data: bytes) -> None:
        out = self.emulator.handle(data)
        if self.tamper is not None:
            out = self.tamper(out)
        if out:
            self._queue.append(out)

    def recv(self, timeout: float) -> bytes | None:
        return self._queue.pop(0) if self._queue else None

    def close(self) -> None:
        return None


# -- the driver ------------------------------------------------------------------------------------------
class ReachAlpha5(NdofSlavePlant):
    """The Reach Alpha 5 as the slave plant of an n-DOF site (``--plant alpha5 --arm udp://...``).

    Parameters
    ----------
    cfg : NdofConfig
        The scenario (its ``arm.slave`` chooses the joint map, :data:`JOINTS`).
    n_samples : int
        Unused (the bridge's device signature): the arm runs as long as it is commanded.
    arm : str
        ``udp://HOST[:PORT]``, the arm's address (port 6789 by default).
    timeout : float
        [s] the oldest a joint's newest POSITION or VELOCITY may be before it is a fault; ``serve``
        passes the watchdog's ``channel.timeout`` (``--timeout``, default 0.1 s).
    wait : float, optional
        [s] how long ``read`` waits for the answer to the last request before it returns the newest
        measurement (one period older; counted in ``stats()["late"]``): default a quarter of the
        control period ``sim.T``, so that a slow answer costs the loop no deadline; ``wait = timeout``
        makes the loop lockstep with the arm.
    joints : tuple of Joint, optional
        The joint map (default: :func:`joints_for` the scenario).
    f_s_source : callable, optional
        ``f_s_source() -> (n,)`` the task-space contact force [N] (the arm has no force sensor): zeros.
    transport : optional
        Instead of the UDP socket (tests: :class:`DirectTransport`).
    """

    hardware = True          # the bridge warms its kernels up without commanding the arm

    def __init__(self, cfg, n_samples: int = 0, arm: str | None = None, timeout: float = 0.1,
                 joints=None, f_s_source=None, transport=None, wait: float | None = None):
        self.joints = tuple(joints) if joints is not None else joints_for(cfg)
        self.n = len(self.joints)
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and 0.0 < timeout <= 10.0):
            raise ConfigError(f"Reach Alpha 5: timeout {timeout!r}: must be in (0, 10] s")
        self.timeout = float(timeout)
        if wait is None:
            wait = 0.25 * cfg.sim.T
        if not (isinstance(wait, (int, float)) and math.isfinite(wait) and 0.0 <= wait <= self.timeout):
            raise ConfigError(f"Reach Alpha 5: wait {wait!r}: must be in [0, timeout = {self.timeout:g}] s")
        self.wait = float(wait)
        if transport is None:
            if arm is None:
                raise ConfigError("--plant alpha5 needs --arm udp://HOST[:PORT] (the arm's address; its "
                                  "default port is 6789)")
            transport = UdpTransport(*parse_arm_url(arm))
        self.transport = transport
        self.f_s_source = f_s_source
        self._index = {j.device_id: i for i, j in enumerate(self.joints)}
        self._i_max = np.array([j.i_max for j in self.joints])
        self.q = np.full(self.n, np.nan)
        self.v = np.full(self.n, np.nan)
        self._fresh = np.zeros((2, self.n), dtype=bool)     # POSITION, VELOCITY since the last request
        self._seen = np.full((2, self.n), -math.inf)        # when each last came (time.monotonic)
        self._asked = -math.inf                             # when the last request went out
        self.late = 0                                       # reads that used the previous answer
        self.rejected = dict.fromkeys(REASONS, 0)
        self.ignored = 0                                    # valid packets this driver does not use
        self.sent = 0
        self.faulted: str | None = None
        self._requests = b"".join(encode_packet(j.device_id, REQUEST, bytes([POSITION, VELOCITY]))
                                  for j in self.joints)

    # -- the interface -------------------------------------------------------------------------------
    def start(self) -> None:
        """Ask every joint for its current limits (optional: kept if answered) and its state
        (required: a joint that does not answer within 10 timeouts is an error naming it)."""
        self.transport.send(b"".join(encode_packet(j.device_id, REQUEST, bytes([CURRENT_LIMITS]))
                                     for j in self.joints))
        self._ask()
        if not self._collect(10.0 * self.timeout):
            self._stale(10.0 * self.timeout, start=True)

    def read(self):
        if self.faulted:
            raise UwteleopError(self.faulted)
        if not self._collect(self.wait):
            if time.monotonic() - self._seen.min() > self.timeout:
                self._stale(self.timeout)
            self.late += 1
        f = np.zeros(self.n) if self.f_s_source is None else self._f_s()
        return self.q.copy(), self.v.copy(), f

    def write(self, tau_s) -> None:
        if self.faulted:
            raise UwteleopError(self.faulted)
        try:
            i = currents(self.joints, tau_s)
        except UwteleopError as exc:
            self._fault(str(exc))
        i = np.clip(i, -self._i_max, self._i_max)          # the tighter limit, after start
        cmd = b"".join(encode_packet(j.device_id, CURRENT, encode_floats([1000.0 * ij]))
                       for j, ij in zip(self.joints, i, strict=True))
        self.transport.send(cmd + self._requests)
        self.sent += 1
        self._fresh[:] = False
        self._asked = time.monotonic()

    def stop(self) -> None:
        """Leave the arm holding (zero VELOCITY demands: the arm's own loop), then close the link."""
        try:
            self.hold()
        except UwteleopError:
            pass
        self.transport.close()

    def hold(self) -> None:
        """Zero VELOCITY demands to every joint: the arm holds with its own velocity loop."""
        self.transport.send(b"".join(encode_packet(j.device_id, VELOCITY, encode_floats([0.0]))
                                     for j in self.joints))

    def stats(self) -> dict:
        """For the site's metrics.json: datagrams sent, frames rejected by reason, valid ones ignored."""
        return dict(device="reach-alpha5", sent=self.sent, late=self.late, ignored=self.ignored,
                    rejected_by_reason={k: v for k, v in self.rejected.items() if v},
                    current_limits_A=self._i_max.tolist(), fault=self.faulted)

    # -- inside ------------------------------------------------------------------------------------------
    def _f_s(self):
        f = np.asarray(self.f_s_source(), dtype=float)
        if f.shape != (self.n,) or not np.all(np.isfinite(f)):
            self._fault(f"Reach Alpha 5: f_s_source gave {f!r}; must be {self.n} finite values [N]")
        return f

    def _ask(self) -> None:
        self.transport.send(self._requests)
        self._fresh[:] = False
        self._asked = time.monotonic()

    def _fault(self, cause: str):
        self.faulted = cause
        try:
            self.hold()
        except UwteleopError:
            pass
        raise UwteleopError(cause)

    def _collect(self, wait: float) -> bool:
        """Take the datagrams that arrived; wait (at most ``wait`` s) until every joint's POSITION and
        VELOCITY are fresh (answers since the last request).  Whether they are."""
        deadline = time.monotonic() + max(wait, 0.0)
        while True:
            data = self.transport.recv(0.0)
            if data is None:
                if self._fresh.all():
                    return True
                left = deadline - time.monotonic()
                data = self.transport.recv(left) if left > 0.0 else None
                if data is None:
                    return False
            self._take(data)

    def _stale(self, waited: float, start: bool = False):
        """The fault of joints without a reply for ``waited`` s: hold, raise naming them (at start: those
        that never answered; later: those silent for more than half of it, so that a silent arm's joints
        are all named, their newest answers microseconds apart, and the live ones are not)."""
        now = time.monotonic()
        old = ~self._fresh if start else now - self._seen > 0.5 * waited
        missing = [f"{self.joints[i].name} (device 0x{self.joints[i].device_id:02x}: "
                   f"{'no POSITION' if old[0, i] else 'no VELOCITY'})"
                   for i in range(self.n) if old[:, i].any()]
        hint = "; is the arm (or `uwteleop emulate alpha5`) running there?" if start else ""
        self._fault(f"Reach Alpha 5 at {self.transport.where}: no reply within {waited * 1e3:.4g} ms from "
                    f"{', '.join(missing)}{hint}")

    def _take(self, datagram: bytes) -> None:
        frames, tail = split_frames(datagram)
        if tail:
            self.rejected["no delimiter"] += 1
        for fr in frames:
            try:
                p = decode_packet(fr, self._index)
                i = self._index[p.device_id]
                if p.packet_id in (POSITION, VELOCITY):
                    (x,) = decode_floats(p.data, 1)
                    j = self.joints[i]
                    k = 0 if p.packet_id == POSITION else 1
                    if k == 0:
                        self.q[i] = j.sign * (x - j.offset)
                    else:
                        self.v[i] = j.sign * x
                    self._fresh[k, i] = True
                    self._seen[k, i] = time.monotonic()
                elif p.packet_id == CURRENT_LIMITS:
                    hi, lo = decode_floats(p.data, 2)
                    arm = min(abs(hi), abs(lo)) * 1e-3
                    if arm > 0.0:
                        self._i_max[i] = min(self._i_max[i], arm)
                else:
                    self.ignored += 1
            except FrameError as exc:
                self.rejected[exc.reason] += 1


# -- the emulator ----------------------------------------------------------------------------------------
INJECT = {"bad-crc": "bad CRC", "truncated": "no delimiter", "wrong-device": "unknown device id",
          "bad-cobs": "COBS error", "nan": "non-finite float", "unknown-packet": "unknown packet id"}


def malformed(kind: str, device_id: int = 0x05) -> bytes:
    """One malformed frame of ``kind`` (:data:`INJECT`), as an emulator may send it."""
    good = encode_packet(device_id, POSITION, encode_floats([1.0]))
    if kind == "bad-crc":
        raw = bytearray(cobs_decode(good[:-1]))
        raw[-1] ^= 0x5A
        return cobs_encode(bytes(raw)) + b"\x00"
    if kind == "truncated":
        return good[:-3]                                 # cut, no delimiter: ends the datagram
    if kind == "wrong-device":
        return encode_packet(0x07, POSITION, encode_floats([1.0]))
    if kind == "bad-cobs":
        return bytes([0x09, 0x01, 0x02]) + b"\x00"       # a code that points past the frame
    if kind == "nan":
        return encode_packet(device_id, POSITION, struct.pack("<f", math.nan))
    if kind == "unknown-packet":
        return encode_packet(device_id, 0x7F, encode_floats([1.0]))
    raise ConfigError(f"--inject {kind!r}: one of {', '.join(INJECT)}")


class Alpha5Emulator:
    """The simulated arm of a scenario behind the Reach protocol (module docstring: lockstep).

    Parameters
    ----------
    cfg : NdofConfig
        The scenario (an alpha3-* one: :func:`joints_for`).
    n_samples : int
        Periods it can run.
    inject : str, optional
        A kind of :data:`INJECT`: one such frame is put in front of every ``every``-th answer.
    every : int
        See ``inject``.
    """

    def __init__(self, cfg, n_samples: int, inject: str | None = None, every: int = 10):
        self.joints = joints_for(cfg, "emulate alpha5")
        self.n = len(self.joints)
        if inject is not None:
            malformed(inject)                            # checks the name
        if not (isinstance(every, int) and every >= 1):
            raise ConfigError(f"--every {every!r}: must be an integer >= 1")
        self.inject, self.every = inject, every
        self.plant = SimNdofSlavePlant(cfg, n_samples)
        self._index = {j.device_id: i for i, j in enumerate(self.joints)}
        # plain lists, not arrays: a handful of scalars per datagram, where numpy's per-call cost dominates
        self._demand: list = [None] * self.n             # current demands [A] since the last period
        self._applied = [0.0] * self.n                   # the demands of the last period [A]
        self._hold = [False] * self.n
        self._i_lim = [j.i_max for j in self.joints]
        self._accept = {**self._index, 0xFF: None}       # the device ids it answers to
        self.periods = self.answers = 0
        self.rejected = dict.fromkeys(REASONS, 0)

    def handle(self, datagram: bytes) -> bytes:
        """One datagram from the driver -> the answer datagram (b"" if none is due)."""
        frames, tail = split_frames(datagram)
        if tail:
            self.rejected["no delimiter"] += 1
        wanted = []
        demand, hold, lim = self._demand, self._hold, self._i_lim
        for fr in frames:
            try:
                p = decode_packet(fr, self._accept)
                ids = range(self.n) if p.device_id == 0xFF else (self._index[p.device_id],)
                if p.packet_id == CURRENT:
                    (ma,) = decode_floats(p.data, 1)
                    for i in ids:
                        demand[i] = min(lim[i], max(-lim[i], ma * 1e-3))
                        hold[i] = False
                elif p.packet_id == VELOCITY:
                    (w,) = decode_floats(p.data, 1)
                    for i in ids:
                        hold[i] = w == 0.0
                elif p.packet_id == REQUEST:
                    wanted += [(i, pid) for i in ids for pid in p.data]
            except FrameError as exc:
                self.rejected[exc.reason] += 1
        if all(d is not None or h for d, h in zip(demand, hold, strict=True)):
            self._period()
        return self._answer(wanted)

    def _period(self) -> None:
        """One control period of the simulated arm with tau = sign K I (held joints frozen)."""
        pl = self.plant
        self._applied = [0.0 if d is None else d for d in self._demand]
        tau = np.array([j.sign * j.k_tau * d for j, d in zip(self.joints, self._applied, strict=True)])
        held = [i for i, h in enumerate(self._hold) if h]
        q0 = pl.q.copy()
        pl.write(tau)
        if held:
            pl.q[held], pl.v[held] = q0[held], 0.0
        self._demand = [None] * self.n
        self.periods += 1

    def _answer(self, wanted) -> bytes:
        out = []
        q, v = self.plant.q.tolist(), self.plant.v.tolist()
        for i, pid in wanted:
            j = self.joints[i]
            if pid == POSITION:
                out.append(encode_packet(j.device_id, POSITION, _F1.pack(j.sign * q[i] + j.offset)))
            elif pid == VELOCITY:
                out.append(encode_packet(j.device_id, VELOCITY, _F1.pack(j.sign * v[i])))
            elif pid == CURRENT_LIMITS:
                out.append(encode_packet(j.device_id, CURRENT_LIMITS,
                                         encode_floats([1000.0 * j.i_max, -1000.0 * j.i_max])))
            elif pid == CURRENT:                         # the demand of the last period [mA]
                out.append(encode_packet(j.device_id, CURRENT, _F1.pack(1000.0 * self._applied[i])))
        if not out:
            return b""
        self.answers += 1
        if self.inject is not None and self.answers % self.every == 0:
            bad = malformed(self.inject, self.joints[0].device_id)
            # a truncated frame can only end a datagram; the others go first
            return b"".join(out) + bad if self.inject == "truncated" else bad + b"".join(out)
        return b"".join(out)


def bind(listen: tuple[str, int]) -> socket.socket:
    """The emulator's UDP socket on ``listen``; UwteleopError naming the address if it cannot bind."""
    import errno

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(listen)
    except OSError as exc:
        sock.close()
        why = "address already in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
        raise UwteleopError(f"--listen {listen[0]}:{listen[1]}: {why}") from None
    return sock


def serve_emulator(emu: Alpha5Emulator, sock: socket.socket, stop=None, say=True) -> int:
    """Answer the driver's datagrams on the bound ``sock`` until SIGTERM / SIGINT, ``stop`` (a
    threading.Event) is set or the simulated arm's samples run out; closes ``sock``."""
    import os

    def tell(text):
        if say:
            print(f"emulate: {text}", file=sys.stderr, flush=True)

    warm = SimNdofSlavePlant(emu.plant.cfg, 2)          # load the compiled plant before the first request
    warm.write(np.zeros(emu.n))
    host, port = sock.getsockname()[:2]
    tell(f"Reach Alpha 5 ({emu.n} joints: {', '.join(f'{j.name} 0x{j.device_id:02x}' for j in emu.joints)}) "
         f"on udp://{host}:{port}, pid {os.getpid()}")
    try:
        while stop is None or not stop.is_set():
            r, _, _ = select.select([sock], [], [], 0.05)
            if not r:
                continue
            try:
                data, addr = sock.recvfrom(4096)
            except (BlockingIOError, ConnectionRefusedError):
                continue
            if emu.plant.k >= emu.plant.n_samples:
                tell(f"the simulated arm's --duration is over ({emu.periods} periods); stopping")
                return 0
            out = emu.handle(data)
            if out:
                try:
                    sock.sendto(out, addr)
                except OSError:
                    pass
        return 0
    finally:
        sock.close()
        rej = {k: v for k, v in emu.rejected.items() if v}
        tell(f"{emu.periods} periods, {emu.answers} answers" + (f", rejected {rej}" if rej else ""))


def cmd_emulate(args) -> int:
    from ..config.kinds import kind_of
    from ..config.resolve import resolve_scenario
    from .bridge import parse_address, pin_cpu

    listen = parse_address(args.listen, "--listen")
    if args.cpu is not None:
        pin_cpu(args.cpu)
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 3600.0):
        raise ConfigError(f"--duration {args.duration!r}: must be in (0, 3600] s")
    if args.every < 1:
        raise ConfigError(f"--every {args.every!r}: must be an integer >= 1")
    cfg = resolve_scenario(args.scenario, args.config, args.set).config
    if kind_of(cfg) != "ndof":
        raise ConfigError(f"--scenario {args.scenario}: a {kind_of(cfg)} scenario; the emulated Reach "
                          "Alpha 5 runs an n-DOF alpha3-* one")
    joints_for(cfg, "emulate alpha5")
    sock = bind(listen)
    try:
        emu = Alpha5Emulator(cfg, int(round(args.duration / cfg.sim.T)), inject=args.inject, every=args.every)
    except BaseException:
        sock.close()
        raise
    return serve_emulator(emu, sock)


def add_subcommand(sub) -> None:
    """Register ``uwteleop emulate alpha5`` (called by :mod:`uwteleop.cli`)."""
    from ..cli.run import add_config_args

    p = sub.add_parser("emulate", help="a simulated arm behind its real protocol (docs/deployment.md)")
    ss = p.add_subparsers(dest="arm", metavar="ARM", required=True)
    q = ss.add_parser("alpha5", help="the Reach Alpha 5 (its UDP packet protocol) over a scenario's arm")
    q.add_argument("--listen", default=f"127.0.0.1:{DEFAULT_PORT}", metavar="HOST:PORT",
                   help=f"address to answer on (default 127.0.0.1:{DEFAULT_PORT}, the arm's port)")
    q.add_argument("--scenario", default="alpha3-free", help="the simulated arm's scenario (default "
                   "alpha3-free: the arm's joints E, D, C)")
    add_config_args(q)
    q.add_argument("--duration", type=float, default=600.0, metavar="S",
                   help="simulated time it can run [s] (default 600, at most 3600)")
    q.add_argument("--inject", choices=sorted(INJECT), default=None,
                   help="add one malformed frame of this kind to every --every-th answer (tests)")
    q.add_argument("--every", type=int, default=10, metavar="K", help="see --inject (default 10)")
    q.add_argument("--cpu", type=int, default=None, metavar="N",
                   help="pin the process to CPU N (on two cores: beside the master, the slave alone)")
    q.set_defaults(func=cmd_emulate)

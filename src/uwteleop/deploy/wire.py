"""The wire format the two sites exchange: one fixed-length, little-endian, versioned datagram.

Layout (version 2, all fields little-endian, no padding; ``n`` = number of joints, 1 for 1-DOF)::

    offset  size  type     field
    0       4     bytes    magic  b"UWTP"
    4       1     uint8    version (WIRE_VERSION = 2)
    5       1     uint8    kind: 1 = master -> slave, 2 = slave -> master
    6       1     uint8    n, the number of joints (1 .. 255)
    7       1     uint8    flags: bit 0 = the sender is in its fault state;
                             bit 1 = (start-up hellos, sequence number 0) the sender runs an
                             n-DOF scenario (the bridge's handshake: a 1-DOF site and an n-DOF
                             one with n = 1 joint differ only there);
                             bit 2 = the message carries an authentication tag (below)
    8       8     uint64   session: the sender's session id, random and fresh at every start and
                             reset (never 0)
    16      8     uint64   echo: the receiver's session id as the sender last heard it (0: none
                             yet); a site obeys a message only if it echoes its own session
                             (:class:`uwteleop.deploy.session.Link`)
    24      8     uint64   sequence number, 1, 2, 3, ... per sender and session (0 = a hello)
    32      8     float64  send time t [s] on the sender's control clock
    40      8 m   float64  payload, field-major (all joints of field 0, then of field 1, ...):
                             master -> slave (m = 5 n): x_m [m], v_m [m/s], a_m [m/s^2],
                                                        u_m [sqrt(W)], E_m [J]
                             slave -> master (m = 3 n): f_s [N], w_s [sqrt(W)], E_s [J]
    40+8m   16    bytes    (flag bit 2 only) the tag: the first 16 bytes of HMAC-SHA256 with the
                             pre-shared key over bytes 0 .. 40+8m-1 (RFC 2104, truncated as
                             RFC 4868 does)
    end-4   4     uint32   CRC-32 (zlib / IEEE 802.3) of every byte before it

These are the channel's packets (:mod:`uwteleop.blocks.channel`, forward ``F_*``, backward ``B_*``):
u_m, w_s the wave variables (``passivity = "wave"``, else 0) and E_m, E_s the cumulative input
energies of the sender's passivity port (``"tdpa"``: the receiver compares them with the energy it
took out; the channel block keeps them in every mode).  The length of a message follows from
(kind, n, tag), so a receiver that expects (kind, n) and knows whether it has a key accepts exactly one
length.  The CRC is checked by the CRC-32 residue property: the CRC-32 of a message including its
little-endian CRC is the constant 0x2144DF1C, so the check needs no slice of the message.  A receiver
checks, in order: type, length (a message 16 bytes off with the other authentication flag: "not
authenticated" or "authenticated, this site has no key"), CRC, magic, version, kind, n (:func:`check`),
then the tag (:class:`~uwteleop.deploy.session.Link`); a message that fails any of them is rejected and
its payload never read.  The CRC catches corruption; only the tag says who sent it.

With ``passivity = "wave"`` and ``wave_drift_gain`` > 0 the master's E_m is the energy its forward wave
carried, T/2 sum u_m^2: the slave's budget for its drift correction (``blocks.channel.wave_drift_correct``).
"""

from __future__ import annotations

import hmac
import struct
import zlib

__all__ = ["MAGIC", "WIRE_VERSION", "KIND_M2S", "KIND_S2M", "FLAG_FAULT", "FLAG_NDOF", "FLAG_TAG", "HEADER",
           "TAG_SIZE", "Codec", "message_length", "check", "header", "REJECT_REASONS"]

MAGIC = b"UWTP"
WIRE_VERSION = 2
KIND_M2S = 1
KIND_S2M = 2
KIND_SETTINGS = 3           # the bridge's start-up datagram of settings (deploy.session.settings_message)
FLAG_FAULT = 1
FLAG_NDOF = 2
FLAG_TAG = 4
HEADER = struct.Struct("<4sBBBBQQQd")        # 40 bytes
TAG_SIZE = 16
_CRC = struct.Struct("<I")
CRC_RESIDUE = 0x2144DF1C
FIELDS = {KIND_M2S: ("x_m", "v_m", "a_m", "u_m", "E_m"), KIND_S2M: ("f_s", "w_s", "E_s")}

# rejection codes returned by check() (0 = valid) and by the session's tag check (R_TAG)
(R_OK, R_TYPE, R_LENGTH, R_CRC, R_MAGIC, R_VERSION, R_KIND, R_NDOF, R_UNAUTH, R_NO_KEY, R_TAG) = range(11)
REJECT_REASONS = ("ok", "not bytes", "wrong length", "CRC mismatch", "wrong magic",
                  "wrong wire-format version", "wrong message kind", "wrong number of joints",
                  "not authenticated", "authenticated, this site has no key", "wrong authentication tag")


def message_length(kind: int, n: int, tag: bool = False) -> int:
    """Bytes of a message of ``kind`` (KIND_M2S / KIND_S2M) for ``n`` joints, with the tag or without."""
    return HEADER.size + 8 * len(FIELDS[kind]) * n + (TAG_SIZE if tag else 0) + _CRC.size


def check(msg, kind: int, n: int, length: int, tag: bool = False) -> int:
    """0 if ``msg`` is a well-formed message of (kind, n) and ``length`` bytes (with the tag flag set if
    ``tag``), else a rejection code (index into REJECT_REASONS).  Reads only the header, never the
    payload; the tag itself is the session's to check (it needs the key)."""
    if type(msg) is not bytes:
        if not isinstance(msg, (bytes, bytearray, memoryview)):
            return R_TYPE
    if len(msg) != length:
        other = length + (-TAG_SIZE if tag else TAG_SIZE)
        if len(msg) == other and len(msg) > 7 and bool(msg[7] & FLAG_TAG) != tag:
            return R_UNAUTH if tag else R_NO_KEY
        return R_LENGTH
    if zlib.crc32(msg) != CRC_RESIDUE:
        return R_CRC
    if msg[:4] != MAGIC:
        return R_MAGIC
    if msg[4] != WIRE_VERSION:
        return R_VERSION
    if msg[5] != kind:
        return R_KIND
    if msg[6] != n:
        return R_NDOF
    if bool(msg[7] & FLAG_TAG) != tag:
        return R_UNAUTH if tag else R_NO_KEY
    return R_OK


def peer_version(msg) -> int | None:
    """The version byte of something that carries our magic (to name a version mismatch), else None."""
    if isinstance(msg, (bytes, bytearray)) and len(msg) >= 5 and msg[:4] == MAGIC:
        return msg[4]
    return None


def header(msg) -> tuple | None:
    """(version, kind, n, flags, seq) of a well-formed message of *any* kind and n -- our magic, a known
    kind, the length its (kind, n, tag flag) gives and a valid CRC -- else None.  Reads the header only
    (the bridge's start-up names a peer that runs another scenario family or number of joints by it;
    the tag is not checked: nothing but that name is taken from it)."""
    if not isinstance(msg, (bytes, bytearray)) or len(msg) < HEADER.size + _CRC.size:
        return None
    magic, version, kind, n, flags, _, _, seq, _ = HEADER.unpack_from(msg)
    if magic != MAGIC or kind not in FIELDS or n < 1 \
            or len(msg) != message_length(kind, n, bool(flags & FLAG_TAG)):
        return None
    if zlib.crc32(msg) != CRC_RESIDUE:
        return None
    return version, kind, n, flags, seq


class Codec:
    """Encoder and decoder of one message kind for ``n`` joints, with a preallocated buffer.

    Encoding: ``pack_into(buffer, 0, MAGIC, WIRE_VERSION, kind, n, flags, session, echo, seq, t,
    *payload)`` then ``seal()`` (the tag with ``key``, the CRC, and the ``bytes``), or :meth:`encode`
    which does both.  Decoding: :meth:`accepts` (the fast form of :func:`check`), then :meth:`decode` ->
    (flags, seq, t_send, payload...) or :meth:`decode_all` -> (flags, session, echo, seq, t_send,
    payload...).  ``tag``: messages carry the authentication tag (flag bit 2; the key is the
    session's, :class:`~uwteleop.deploy.session.Link`, and :meth:`seal`'s argument).
    """

    def __init__(self, kind: int, n: int = 1, tag: bool = False):
        if kind not in FIELDS:
            raise ValueError(f"kind = {kind!r}: must be {KIND_M2S} or {KIND_S2M}")
        if not 1 <= n <= 255:
            raise ValueError(f"n = {n!r}: must be 1 .. 255")
        self.kind, self.n, self.tag = kind, n, bool(tag)
        self.n_values = len(FIELDS[kind]) * n
        self.length = message_length(kind, n, self.tag)
        self.buffer = bytearray(self.length)
        self.pack_into = struct.Struct(f"<4sBBBBQQQd{self.n_values}d").pack_into
        self._decode = struct.Struct(f"<BQQQd{self.n_values}d").unpack_from     # from offset 7
        self._prefix = MAGIC + bytes((WIRE_VERSION, kind, n))
        self._crc_at = self.length - _CRC.size
        self._body_at = self._crc_at - (TAG_SIZE if self.tag else 0)   # the bytes the tag covers
        self._view = memoryview(self.buffer)[:self._crc_at]
        self._body = memoryview(self.buffer)[:self._body_at]
        self._crc_into = _CRC.pack_into

    def seal(self, key: bytes | None = None) -> bytes:
        """Write the tag (with ``key``, if this codec's messages carry one) and the CRC of the packed
        buffer; the message as ``bytes``."""
        if self.tag:
            self.buffer[self._body_at:self._crc_at] = hmac.digest(key, self._body, "sha256")[:TAG_SIZE]
        self._crc_into(self.buffer, self._crc_at, zlib.crc32(self._view))
        return bytes(self.buffer)

    def encode(self, seq: int, t: float, flags: int, *values: float, session: int = 0, echo: int = 0,
               key: bytes | None = None) -> bytes:
        """The message with sequence number ``seq``, send time ``t`` [s], ``flags`` (the tag flag is set
        here for a tagged codec), the payload, the sender's ``session`` and its ``echo`` of the
        receiver's."""
        flags = (flags | FLAG_TAG) if self.tag else (flags & ~FLAG_TAG)
        self.pack_into(self.buffer, 0, MAGIC, WIRE_VERSION, self.kind, self.n, flags, session, echo, seq, t,
                       *values)
        return self.seal(key)

    def check(self, msg) -> int:
        """:func:`check` for this codec's kind, n and tag: 0 or the rejection code."""
        return check(msg, self.kind, self.n, self.length, self.tag)

    def accepts(self, msg) -> bool:
        """Is ``msg`` a well-formed message of this kind, n and tag flag?  (Same verdict as
        :meth:`check`; the tag's value is not checked here.)"""
        if type(msg) is bytes:
            return (len(msg) == self.length and zlib.crc32(msg) == CRC_RESIDUE
                    and msg.startswith(self._prefix) and bool(msg[7] & FLAG_TAG) == self.tag)
        return self.check(msg) == R_OK

    def tag_ok(self, msg, key: bytes) -> bool:
        """Does the tag of the accepted message ``msg`` match its bytes under ``key``?  (Constant time.)"""
        body = memoryview(msg)[:self._body_at]
        return hmac.compare_digest(hmac.digest(key, body, "sha256")[:TAG_SIZE],
                                   bytes(msg[self._body_at:self._crc_at]))

    def decode_all(self, msg) -> tuple:
        """(flags, session, echo, seq, t_send, v_0, ..., v_{m-1}) of an accepted message."""
        return self._decode(msg, 7)

    def decode(self, msg) -> tuple:
        """(flags, seq, t_send, v_0, ..., v_{m-1}) of an accepted message."""
        v = self._decode(msg, 7)
        return (v[0],) + v[3:]

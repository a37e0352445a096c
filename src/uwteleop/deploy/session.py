"""The session protocol of the two sites: which messages a site obeys (issue 21).

Every message carries the sender's **session** id (random, 64 bits, fresh at every start and reset) and
its **echo** of the receiver's session as it last heard it (:mod:`uwteleop.deploy.wire`).  One site's
end of the link, :class:`Link`, keeps its own session, the peer's (``peer``) and whether the two are
**linked**: it has obeyed a message of the peer's session that echoes its own.

- **Linked**: a message is obeyed only if it is of the peer's session, echoes this site's and has a
  higher sequence number than the last obeyed one (no more than :data:`SEQ_JUMP_MAX` higher).  Any
  other message is dropped and counted by its reason; a peer that restarted (a new session) is
  therefore found by the watchdog, never by one packet that anyone could replay.
- **Not linked** (after a start or a reset): a valid message of a session other than the peer's is
  *adopted* (the peer restarted, or reset: its session becomes ``peer``, its sequence numbers start
  anew, and this site's messages echo it from now on); a message is obeyed, and the two are linked,
  once it echoes this site's session.  Messages in flight from before a reset echo the old session and
  are dropped: a reset of both sites with messages in flight resumes within a round trip instead of
  each site faulting on the other's old fault flags for ever.
- Without a key (the insecure mode) a message that echoes 0 (its sender has not heard this site yet:
  what it sent during the first delay of a first contact) is obeyed too, so that the sites start as the
  simulator's, bit for bit, over any delay; with a key that would let a recorded first message be
  replayed, so only the echo of this site's fresh session counts: the handshake costs one round trip.

**Authentication** (``key``, a pre-shared secret of at least :data:`KEY_MIN` bytes): every message
carries a tag, HMAC-SHA256 truncated to 16 bytes (RFC 2104; :mod:`hmac` of the standard library) over
its header and payload.  A message without the tag, or whose tag does not match, is rejected unread.
The session ids are the nonces: a recorded message is of another session, or echoes another session,
or is stale, so a replay is never obeyed.  What it protects: nobody without the key can make a site
obey a message, divert its replies or stop the pair with one packet.  What it does not: the payload is
not encrypted (anyone on the network reads positions and forces); a flood still costs the receiver
its bounded receive per period (the bridge's ``RECV_MAX``) and, if it crowds out the peer's messages,
the watchdog's fault; a stolen key is everything.  ROS 2 deployments have DDS Security / SROS2 for
that layer (docs/deployment.md).
"""

from __future__ import annotations

import hmac
import json
import secrets
import struct
import zlib
from pathlib import Path

from ..errors import ConfigError
from . import wire as W

__all__ = ["Link", "SiteLink", "KEY_MIN", "SEQ_JUMP_MAX", "DROP_REASONS", "load_key", "check_key",
           "settings_message", "parse_settings", "settings_mismatch"]

KEY_MIN = 16                  # bytes of a pre-shared key at least (128 bits)
SEQ_JUMP_MAX = 1 << 20        # a linked peer's sequence number jumps by this much at most (17 min at 1 kHz)
DROP_REASONS = ("duplicate or stale", "another session", "does not echo this session", "hello",
                "sequence number jump", "peer not yet resumed")
(D_STALE, D_SESSION, D_ECHO, D_HELLO, D_JUMP, D_PEER_FAULT) = range(6)


def check_key(key, where: str = "key") -> bytes | None:
    """``key`` as bytes (None: no key, the insecure mode); ConfigError if it is not bytes of at least
    :data:`KEY_MIN` bytes."""
    if key is None:
        return None
    if not isinstance(key, (bytes, bytearray)):
        raise ConfigError(f"{where} = {type(key).__name__}: must be bytes (a pre-shared key of at least "
                          f"{KEY_MIN} bytes, e.g. uwteleop.deploy.session.load_key(path)) or None")
    if len(key) < KEY_MIN:
        raise ConfigError(f"{where}: {len(key)} bytes; a pre-shared key needs at least {KEY_MIN} "
                          "(e.g. head -c 32 /dev/urandom > link.key)")
    return bytes(key)


def load_key(path) -> bytes:
    """The pre-shared key in the file ``path`` (``--key FILE``): its bytes, at least :data:`KEY_MIN`
    (e.g. ``head -c 32 /dev/urandom > link.key``, then copied to both computers).  ConfigError naming the
    file if it cannot be read or is too short."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"--key {str(p)!r}: cannot read it: {exc.strerror or exc}") from None
    return check_key(data, f"--key {str(p)!r}")


def _fresh() -> int:
    """A session id: 64 random bits, never 0 (0 is "no session heard yet")."""
    return secrets.randbits(64) | 1


class Link:
    """One site's end of the session protocol: its codecs, its session, its peer's, the counters.

    ``admit(msg)`` -> the decoded message (flags, session, echo, seq, t, payload...) if the site is to
    obey it, else None (rejected: malformed or unauthenticated, by reason; dropped: by reason).
    ``encode(seq, t, flags, values)`` -> this site's message (its session, its echo of the peer's).
    ``restart()``: a new session, nothing heard of the peer (a reset).
    """

    def __init__(self, kind_out: int, kind_in: int, n: int, key: bytes | None = None):
        self.key = check_key(key)
        tag = self.key is not None
        self.out = W.Codec(kind_out, n, tag)
        self.inc = W.Codec(kind_in, n, tag)
        self.rejected_by_reason = {r: 0 for r in W.REJECT_REASONS[1:]}
        self.dropped_by_reason = {r: 0 for r in DROP_REASONS}
        self.n_rejected = self.n_dropped = self.n_lost = 0
        self.adopted = False          # the last admitted-or-not message adopted a new peer session
        self.restart()
        self._len, self._prefix = self.inc.length, self.inc._prefix
        self._tagbit = W.FLAG_TAG if tag else 0
        self._decode = self.inc._decode

    def restart(self) -> None:
        """A new session of this site; the peer's forgotten (its next valid message is adopted)."""
        self.session = _fresh()
        self.peer = 0
        self.linked = False
        self.seq_in = 0

    def _reject(self, r: int) -> None:
        self.n_rejected += 1
        self.rejected_by_reason[W.REJECT_REASONS[r]] += 1

    def _drop(self, d: int) -> None:
        self.n_dropped += 1
        self.dropped_by_reason[DROP_REASONS[d]] += 1

    def valid(self, msg) -> bool:
        """Is ``msg`` a well-formed message of the peer's kind, with a matching tag if keyed?"""
        return self.inc.check(msg) == W.R_OK and (self.key is None or self.inc.tag_ok(msg, self.key))

    def admit(self, msg):
        """The decoded message (flags, session, echo, seq, t_send, payload...) to obey, or None."""
        self.adopted = False
        if not (type(msg) is bytes and len(msg) == self._len and zlib.crc32(msg) == W.CRC_RESIDUE
                and msg.startswith(self._prefix) and msg[7] & W.FLAG_TAG == self._tagbit):
            r = self.inc.check(msg)
            if r != W.R_OK:
                self._reject(r)
                return None
            msg = bytes(msg)                         # a well-formed bytearray or memoryview
        if self.key is not None and not self.inc.tag_ok(msg, self.key):
            self._reject(W.R_TAG)
            return None
        v = self._decode(msg, 7)                     # flags, session, echo, seq, t, payload...
        session, echo, seq = v[1], v[2], v[3]
        if self.linked:
            if session != self.peer:
                self._drop(D_SESSION)
                return None
            if echo != self.session and (echo != 0 or self.key is not None):
                self._drop(D_ECHO)
                return None
            if seq <= self.seq_in:
                self._drop(D_STALE)
                return None
            if seq - self.seq_in > SEQ_JUMP_MAX:
                self._drop(D_JUMP)
                return None
            self.n_lost += seq - self.seq_in - 1
            self.seq_in = seq
            return v
        if session != self.peer:                     # not linked: the peer's (new) session, adopted
            self.peer, self.seq_in, self.adopted = session, 0, True
        if seq == 0:
            self._drop(D_HELLO)
            return None
        if not (echo == self.session or (echo == 0 and self.key is None)):
            self._drop(D_ECHO)
            return None
        if seq <= self.seq_in:
            self._drop(D_STALE)
            return None
        self.seq_in = seq
        self.linked = True
        return v

    def encode(self, seq: int, t: float, flags: int, values) -> bytes:
        """This site's message: its session, its echo of the peer's, the tag with the key."""
        return self.out.encode(seq, t, flags, *values, session=self.session, echo=self.peer, key=self.key)

    def seal(self) -> bytes:
        """:meth:`wire.Codec.seal` of the out codec's buffer, packed by the caller (the 1-DOF site's
        inlined packing), with this site's key."""
        return self.out.seal(self.key)


# -- the settings both sites must agree on (the bridge's start-up) -----------------------------------
SETTINGS_MAX = 1400           # bytes of a settings datagram at most (one UDP datagram on any link)
_SETTINGS = struct.Struct("<4sBBBBQQQd")


def settings_message(settings: dict, session: int, key: bytes | None) -> bytes:
    """The datagram that carries the settings a site runs with (``wire.KIND_SETTINGS``): the wire
    header (sequence number 0, n = 0), the settings as canonical JSON, the tag with a key, the CRC.
    The bridge sends it with every hello; a slave answers a master of other settings with its own."""
    body = json.dumps(settings, sort_keys=True, separators=(",", ":")).encode()
    flags = W.FLAG_TAG if key is not None else 0
    head = _SETTINGS.pack(W.MAGIC, W.WIRE_VERSION, W.KIND_SETTINGS, 0, flags, session, 0, 0, 0.0)
    msg = head + body
    if key is not None:
        msg += hmac.digest(key, msg, "sha256")[:W.TAG_SIZE]
    msg += struct.pack("<I", zlib.crc32(msg))
    if len(msg) > SETTINGS_MAX:
        raise ConfigError(f"the settings to agree on take {len(msg)} bytes; at most {SETTINGS_MAX}")
    return msg


def parse_settings(msg, key: bytes | None) -> dict | None:
    """The settings of a valid settings datagram (our version, CRC, and the tag with ``key``), else
    None."""
    if not isinstance(msg, (bytes, bytearray)) or len(msg) < _SETTINGS.size + 4 or len(msg) > SETTINGS_MAX:
        return None
    magic, version, kind, _, flags, _, _, _, _ = _SETTINGS.unpack_from(msg)
    if magic != W.MAGIC or version != W.WIRE_VERSION or kind != W.KIND_SETTINGS:
        return None
    if zlib.crc32(msg) != W.CRC_RESIDUE or bool(flags & W.FLAG_TAG) != (key is not None):
        return None
    end = len(msg) - 4
    if key is not None:
        end -= W.TAG_SIZE
        if not hmac.compare_digest(hmac.digest(key, bytes(msg[:end]), "sha256")[:W.TAG_SIZE],
                                   bytes(msg[end:end + W.TAG_SIZE])):
            return None
    try:
        out = json.loads(bytes(msg[_SETTINGS.size:end]))
    except ValueError:
        return None
    return out if isinstance(out, dict) else None


def settings_mismatch(mine: dict, theirs: dict, me: str, peer: str) -> str | None:
    """One line naming every key whose value differs (or that only one side has), or None if they
    agree."""
    keys = sorted(set(mine) | set(theirs))
    diff = [k for k in keys if mine.get(k, "(none)") != theirs.get(k, "(none)")]
    if not diff:
        return None
    parts = [f"{k} = {theirs.get(k, '(none)')!r} ({peer}) / {mine.get(k, '(none)')!r} ({me})" for k in diff]
    return "settings mismatch: " + "; ".join(parts) + "; both sites need the same (docs/deployment.md)"


class SiteLink:
    """What the site controllers of both families share of the session protocol (a mixin of
    ``site._Site`` and ``ndof_site._NdofSite``): the :class:`Link`, the wait for the peer's resumption
    after a reset, ``channel.resume = "auto"`` and the counters' views.  A site provides ``reset()``,
    ``limits`` and :meth:`_fault_age`."""

    def _init_link(self, kind_out: int, kind_in: int, n: int) -> None:
        self._link = Link(kind_out, kind_in, n, self.key)
        self._await_peer = False           # after a reset: a flagged message of the peer waits
        self._resuming = 0                 # resume = "auto": 1 a new session since the link was lost,
        #                                    waiting for the peer's answer; 2 latched (too late)
        self.n_resumed = 0

    def _fault_age(self) -> float:
        """Seconds from the fault to the last measured sample."""
        raise NotImplementedError

    def _admit_message(self, msg):
        """The decoded message to obey, or None: the link's rules, then the wait for the peer's first
        unflagged message after a reset; under ``resume = "auto"`` the peer's answer to the new session
        resumes the site if it comes within ``resume_max`` of the fault."""
        v = self._link.admit(msg)
        if self._resuming == 1 and self._link.linked:
            self._resuming = 2                 # latched, unless within resume_max:
            if self._fault_age() <= self.limits.resume_max:
                self._resume()
        if v is None:
            return None
        if self._await_peer:
            if v[0] & W.FLAG_FAULT:            # the peer has not resumed yet (after our reset)
                self._link._drop(D_PEER_FAULT)
                return None
            self._await_peer = False
        return v

    def _restart_link(self) -> None:
        """A reset's part: a new session, the peer's flagged messages waited out, no resumption pending."""
        self._link.restart()
        self._await_peer = True
        self._resuming = 0

    def _resume(self) -> None:
        """``reset()`` with the session the peer answered kept (the bumpless restart, estimates kept)."""
        link = self._link
        kept = link.session, link.peer, link.linked, link.seq_in
        self.reset()
        link.session, link.peer, link.linked, link.seq_in = kept
        self.n_resumed += 1

    def _link_lost(self) -> None:
        """The site entered ``link lost`` or ``peer fault``: under ``resume = "auto"`` a new session at
        once, so that the peer's answer to it can resume the pair (:meth:`_admit_message`)."""
        if self.limits.resume == "auto" and self._resuming == 0:
            self._link.restart()
            self._resuming = 1
            self._await_peer = True

    @property
    def rejected_by_reason(self) -> dict:
        return self._link.rejected_by_reason

    @property
    def dropped_by_reason(self) -> dict:
        return self._link.dropped_by_reason

    @property
    def session(self) -> int:
        """This site's session id now (a new one at every reset)."""
        return self._link.session

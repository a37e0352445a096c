"""The wire format: the documented byte layout, the CRC residue check, and every rejection."""

from __future__ import annotations

import struct
import zlib

import pytest

from uwteleop.deploy import wire as W


def test_layout_is_the_documented_one():
    """Each field at the offset, size, type and byte order the module docstring gives, read back by an
    independent parser; the length is 40 + 8 m + 4, and 16 bytes more with the tag, which is the first
    16 bytes of HMAC-SHA256 over everything before it (computed here with hashlib, not hmac)."""
    import hashlib

    codec = W.Codec(W.KIND_M2S, 1)
    msg = codec.encode(7, 1.25, W.FLAG_FAULT, 0.5, -2.0, 3.5, 9.0, 11.0, session=2**64 - 1, echo=12345)
    assert len(msg) == 40 + 8 * 5 + 4 == W.message_length(W.KIND_M2S, 1)
    assert msg[0:4] == b"UWTP"
    assert msg[4] == W.WIRE_VERSION == 2
    assert msg[5] == W.KIND_M2S and msg[6] == 1 and msg[7] == W.FLAG_FAULT
    assert int.from_bytes(msg[8:16], "little") == 2**64 - 1
    assert int.from_bytes(msg[16:24], "little") == 12345
    assert int.from_bytes(msg[24:32], "little") == 7
    assert struct.unpack("<d", msg[32:40])[0] == 1.25
    assert [struct.unpack("<d", msg[40 + 8 * i:48 + 8 * i])[0] for i in range(5)] == [0.5, -2.0, 3.5, 9.0,
                                                                                       11.0]
    assert int.from_bytes(msg[-4:], "little") == zlib.crc32(msg[:-4])
    assert W.message_length(W.KIND_S2M, 3) == 40 + 8 * 9 + 4
    key = bytes(range(32))
    tagged = W.Codec(W.KIND_S2M, 1, tag=True).encode(3, 0.5, 0, 1.0, 2.0, 3.0, session=9, echo=8, key=key)
    assert len(tagged) == 40 + 8 * 3 + 16 + 4 == W.message_length(W.KIND_S2M, 1, tag=True)
    assert tagged[7] == W.FLAG_TAG
    body = tagged[:40 + 24]
    inner = hashlib.sha256(bytes(b ^ 0x36 for b in key.ljust(64, b"\0")) + body).digest()
    mac = hashlib.sha256(bytes(b ^ 0x5C for b in key.ljust(64, b"\0")) + inner).digest()   # RFC 2104
    assert tagged[64:80] == mac[:16]
    assert int.from_bytes(tagged[-4:], "little") == zlib.crc32(tagged[:-4])


def test_round_trip_and_residue():
    codec = W.Codec(W.KIND_S2M, 1)
    msg = codec.encode(2**63 + 5, -0.0, 0, 1e-300, -7.5, 2.0, session=11, echo=22)
    assert codec.accepts(msg) and codec.check(msg) == 0
    assert codec.decode(msg) == (0, 2**63 + 5, -0.0, 1e-300, -7.5, 2.0)
    assert codec.decode_all(msg) == (0, 11, 22, 2**63 + 5, -0.0, 1e-300, -7.5, 2.0)
    # the CRC-32 residue property the check relies on, for any payload
    for data in (b"", b"a", msg[:-4], bytes(range(200))):
        assert zlib.crc32(data + struct.pack("<I", zlib.crc32(data))) == 0x2144DF1C


def test_a_tagged_and_an_untagged_receiver_name_each_other():
    """A keyed site given an unauthenticated message, and an unkeyed one given an authenticated
    message, each name the mismatch (not "wrong length"); the tag is checked by its value with the key
    (a flipped tag bit with a resealed CRC passes the header checks, not tag_ok)."""
    key = b"k" * 16
    plain, tagged = W.Codec(W.KIND_M2S, 1), W.Codec(W.KIND_M2S, 1, tag=True)
    m_plain = plain.encode(1, 0.0, 0, *([0.0] * 5))
    m_tagged = tagged.encode(1, 0.0, 0, *([0.0] * 5), key=key)
    assert tagged.check(m_plain) == W.R_UNAUTH and plain.check(m_tagged) == W.R_NO_KEY
    assert tagged.check(m_tagged) == W.R_OK and tagged.tag_ok(m_tagged, key)
    assert not tagged.tag_ok(m_tagged, b"x" * 16)
    bad = bytearray(m_tagged[:-4])
    bad[-1] ^= 1
    bad = bytes(bad) + struct.pack("<I", zlib.crc32(bad))
    assert tagged.check(bad) == W.R_OK and not tagged.tag_ok(bad, key)


def _resealed(msg: bytes, at: int, value: int) -> bytes:
    """msg with byte ``at`` replaced and a *valid* CRC: only the header check can refuse it."""
    body = bytearray(msg[:-4])
    body[at] = value
    return bytes(body) + struct.pack("<I", zlib.crc32(body))


@pytest.mark.parametrize("kind", [W.KIND_M2S, W.KIND_S2M])
def test_every_single_bit_flip_is_rejected(kind):
    codec = W.Codec(kind, 1)
    msg = codec.encode(3, 0.001, 0, *([1.5] * codec.n_values))
    for i in range(len(msg) * 8):
        bad = bytearray(msg)
        bad[i // 8] ^= 1 << (i % 8)
        bad = bytes(bad)
        assert not codec.accepts(bad)
        assert codec.check(bad) == W.R_CRC


@pytest.mark.parametrize("at,value,reason", [
    (0, ord("X"), W.R_MAGIC), (4, 1, W.R_VERSION), (5, W.KIND_S2M, W.R_KIND), (6, 3, W.R_NDOF)])
def test_header_rejections_with_a_valid_crc(at, value, reason):
    codec = W.Codec(W.KIND_M2S, 1)
    bad = _resealed(codec.encode(1, 0.0, 0, 0.0, 0.0, 0.0, 0.0, 0.0), at, value)
    assert codec.check(bad) == reason
    assert not codec.accepts(bad)
    if reason == W.R_VERSION:
        assert W.peer_version(bad) == 1


@pytest.mark.parametrize("msg,reason", [
    (b"", W.R_LENGTH), (b"UWTP" + bytes(100), W.R_LENGTH), ("text", W.R_TYPE), (None, W.R_TYPE),
    (12, W.R_TYPE), ([1, 2], W.R_TYPE)])
def test_wrong_length_or_type(msg, reason):
    codec = W.Codec(W.KIND_S2M, 1)
    assert codec.check(msg) == reason
    assert not codec.accepts(msg)


def test_bytearray_and_memoryview_are_accepted_like_bytes():
    codec = W.Codec(W.KIND_S2M, 1)
    msg = codec.encode(1, 0.0, 0, 2.0, 0.0, 0.0)
    assert codec.accepts(bytearray(msg)) and codec.accepts(memoryview(msg))
    assert codec.decode(bytearray(msg)) == codec.decode(msg)


def test_bad_codec_arguments():
    with pytest.raises(ValueError, match="kind"):
        W.Codec(3, 1)
    with pytest.raises(ValueError, match="kind"):
        W.Codec(0, 1, tag=True)
    with pytest.raises(ValueError, match="n = 0"):
        W.Codec(W.KIND_M2S, 0)


@pytest.mark.parametrize("kind,n", [(W.KIND_M2S, 1), (W.KIND_S2M, 1), (W.KIND_M2S, 3), (W.KIND_S2M, 7)])
def test_header_of_a_message_of_any_kind_and_n(kind, n):
    """header() reads (version, kind, n, flags, seq) of any well-formed message -- what the bridge's
    handshake needs to name a peer of another family -- and refuses anything a receiver would."""
    codec = W.Codec(kind, n)
    msg = codec.encode(42, 1.5, W.FLAG_NDOF | W.FLAG_FAULT, *([0.25] * codec.n_values))
    assert W.header(msg) == (W.WIRE_VERSION, kind, n, W.FLAG_NDOF | W.FLAG_FAULT, 42)
    assert W.header(bytearray(msg)) == W.header(msg)
    flipped = bytearray(msg)
    flipped[45] ^= 1                                   # a payload bit: the CRC says so
    assert W.header(bytes(flipped)) is None
    assert W.header(msg[:-1]) is None and W.header(msg + b"\0") is None
    assert W.header(_resealed(msg, 0, ord("X"))) is None                   # magic
    assert W.header(_resealed(msg, 5, 3)) is None                          # no such kind
    assert W.header(_resealed(msg, 6, n + 1)) is None                      # n against the length
    assert W.header(_resealed(msg, 4, 1))[0] == 1                          # another version: named
    assert W.header(b"hello") is None and W.header(None) is None

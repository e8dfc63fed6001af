"""Property tests for what faces the network: the codec and the URL parser never crash."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from dgf_mav.errors import UrlError
from dgf_mav.link.codec import MavCodec, SigningConfig
from dgf_mav.link.transport import FrameReassembler
from dgf_mav.link.urls import parse_urls

_SENDER = MavCodec(sysid=1, compid=1)
_FRAMES = [
    _SENDER.encode(_SENDER.mav.local_position_ned_encode(1000, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3)),
    _SENDER.encode(_SENDER.mav.heartbeat_encode(2, 12, 0, 0, 3)),
    _SENDER.encode(_SENDER.mav.command_ack_encode(400, 0, 0, 0, 255, 190)),
    _SENDER.encode(_SENDER.mav.statustext_encode(4, b"hello")),
]
_SIGNED = MavCodec(sysid=1, compid=1, signing=SigningConfig(key=b"k" * 32))
_FRAMES.append(_SIGNED.encode(_SIGNED.mav.heartbeat_encode(2, 12, 0, 0, 3)))


def _decoders() -> list[MavCodec]:
    return [MavCodec(sysid=255, compid=190), MavCodec(sysid=255, compid=190, signing=SigningConfig(key=b"k" * 32))]


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_raise(data: bytes) -> None:
    for codec in _decoders():
        out = codec.decode(data)
        assert all(isinstance(m, mavlink.MAVLink_message) for m in out)
    FrameReassembler(lambda frame: None).feed(data)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(range(len(_FRAMES))), st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)),
                                                      min_size=1, max_size=6),
       st.integers(0, 400), st.binary(max_size=20))
def test_mutated_truncated_and_glued_frames_never_raise(k, flips, cut, junk) -> None:
    data = bytearray(_FRAMES[k])
    for pos, value in flips:
        data[pos % len(data)] = value
    data = bytes(data[: max(1, cut % (len(data) + 1))]) + junk + _FRAMES[0]
    plain, signed = _decoders()
    signed.decode(data)
    decoded = plain.decode(data)
    if data[0] == 0xFD and data[2] & 0x01:
        # A truncated *signed* frame whose 13 signature bytes are taken from the next frame is
        # a valid frame to a receiver that does not check signatures: the next frame is lost
        # with it. Only a receiver with the key can tell (and the signed decoder drops both).
        return
    # Otherwise, whatever came before, the intact frame at the end is found (resynchronising).
    tail = [m for m in decoded if m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms == 1000]
    assert tail, data.hex()


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=60))
def test_url_parser_returns_endpoints_or_a_one_line_url_error(text: str) -> None:
    try:
        endpoints = parse_urls([text])
    except UrlError as err:
        assert "\n" not in str(err)
        return
    assert endpoints and all(1 <= ep.port <= 65535 for ep in endpoints)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["udpin://", "udp://", "udpout://", "tcp://", "udpin://0.0.0.0:", "udp://:"]),
       st.text(alphabet="0123456789.-:abc", max_size=20))
def test_url_parser_near_misses(prefix: str, rest: str) -> None:
    try:
        parse_urls([prefix + rest])
    except UrlError as err:
        assert "\n" not in str(err)

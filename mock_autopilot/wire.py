"""MAVLink 2 bytes for one vehicle link, with pymavlink's own parser and signing.

Why not a codec of the ground station's: the mock is the other end of the wire, so every
flight against it is also an independent check of the ground station's encoder and decoder.

Why a fresh parser per datagram: pymavlink's parser keeps a byte buffer between calls, so a
truncated or length-corrupted frame in one datagram would swallow the start of the next
one (a UDP datagram is a whole unit; nothing continues across it). The signing state
(key, outgoing timestamp, per-stream replay timestamps) is shared by all those parsers.

One correction to pymavlink: its ``check_signature`` stores a frame's timestamp as the
stream's newest *before* checking the signature, so one forged frame with a far-future
timestamp makes every genuine frame after it "old" and locks the real ground station out.
The C library (and so PX4 and ArduPilot) authenticate first; :class:`_Parser` does too.
"""
from __future__ import annotations

import hashlib
import time
from collections import Counter
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MAVLINK_EPOCH", "Signing", "Wire", "WireStats", "as_signing", "parse_key"]

MAVLINK_EPOCH = 1420070400  # 2015-01-01 UTC: MAVLink signing timestamps count from here


def parse_key(hex_key: str | None) -> bytes | None:
    """The 64-hex-digit form used on the command line; ``None`` means no signing."""
    if hex_key is None:
        return None
    text = hex_key.strip().lower().removeprefix("0x")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError("signing key must be 64 hexadecimal digits (32 bytes)") from None
    if len(key) != 32:
        raise ValueError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


@dataclass(frozen=True)
class Signing:
    """MAVLink 2 signing of one vehicle: ``key=None`` disables it (unsigned both ways)."""

    key: bytes | None = field(default=None, repr=False)
    link_id: int = 0

    @classmethod
    def from_hex(cls, hex_key: str | None) -> "Signing":
        return cls(key=parse_key(hex_key))

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def __repr__(self) -> str:  # never print the key
        return f"Signing(enabled={self.enabled})"


def as_signing(value: object) -> Signing:
    """Signing from a hex key, raw key bytes, ``None``, or any object with ``key`` (and ``link_id``)."""
    if value is None:
        return Signing()
    if isinstance(value, Signing):
        return value
    if isinstance(value, str):
        return Signing.from_hex(value)
    if isinstance(value, (bytes, bytearray)):
        return Signing(key=bytes(value))
    key = getattr(value, "key", None)
    if key is not None and not isinstance(key, (bytes, bytearray)):
        raise ValueError("signing key must be bytes")
    return Signing(key=bytes(key) if key is not None else None, link_id=int(getattr(value, "link_id", 0)))


@dataclass
class WireStats:
    """What arrived and what was dropped, by reason (the keys ``stats()`` reports)."""

    frames: int = 0
    decoded: int = 0
    dropped: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, int]:
        out = {"frames": self.frames, "decoded": self.decoded}
        out.update({f"dropped_{reason}": n for reason, n in self.dropped.items()})
        return out


def _reason(text: str) -> str:
    text = text.lower()
    if "crc" in text:
        return "crc"
    if "signature" in text:
        return "signature"
    if "prefix" in text:
        return "junk"
    return "malformed"


class _Parser(mavlink.MAVLink):
    """pymavlink's parser with the signature checked before the replay timestamp is recorded."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        assert signing.secret_key is not None
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        newest = signing.stream_timestamps.get(stream)
        if newest is not None and timestamp <= newest:
            return False  # a replay
        if newest is None and timestamp + 6_000_000 < signing.timestamp:
            return False  # a new stream more than a minute behind our clock
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


class Wire:
    """Encode and decode the MAVLink of one vehicle (one per link: sequence numbers are per link)."""

    def __init__(self, *, sysid: int, compid: int, signing: Signing = Signing()) -> None:
        self.sysid = sysid
        self.compid = compid
        self.stats = WireStats()
        self._out = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._sign = mavlink.MAVLinkSigning()
        if signing.key is not None:
            self._sign.secret_key = signing.key
            self._sign.link_id = signing.link_id
            self._sign.sign_outgoing = True
            self._sign.timestamp = int((time.time() - MAVLINK_EPOCH) * 100_000)
        self._out.signing = self._sign

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        out = self._out
        data = bytes(msg.pack(out))
        out.seq = (out.seq + 1) % 256
        return data

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Every intact, acceptable message in one datagram; the rest counted and dropped."""
        parser = _Parser(None)
        parser.robust_parsing = True
        parser.signing = self._sign
        stats = self.stats
        try:
            found = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raising on input it did not foresee: drop the datagram
            stats.dropped["malformed"] += 1
            return []
        out: list[mavlink.MAVLink_message] = []
        for msg in found:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                stats.dropped[_reason(str(msg.reason))] += 1
                continue
            stats.frames += 1
            if isinstance(msg, mavlink.MAVLink_unknown):
                stats.dropped["unknown"] += 1
                continue
            stats.decoded += 1
            out.append(msg)
        if parser.buf_len() > 0:
            stats.dropped["truncated"] += 1
        return out

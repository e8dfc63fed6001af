"""Sans-I/O MAVLink 2 codec shared by the ground controller and the mock autopilot.

Why not ``pymavlink.MAVLink.parse_buffer``: its parser keeps state between calls, so one
junk datagram can leave it waiting for bytes that never come and swallow the next valid
frame. Here each datagram is split into frames by their own length fields and every frame is
decoded on its own (``MAVLink.decode`` is stateless apart from signing bookkeeping). Frames
whose message id the caller does not want are skipped from the header alone, before any CRC
or payload work: PX4 streams ~400 datagrams/s per vehicle and most of it is not needed.
"""
from __future__ import annotations

import time
from collections import Counter
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

PROTOCOL_V1 = 0xFE
PROTOCOL_V2 = 0xFD
_IFLAG_SIGNED = 0x01
_SIGNATURE_LEN = 13
# Seconds between the Unix epoch and the MAVLink signing epoch (2015-01-01 00:00:00 UTC).
_SIGNING_EPOCH = 1420070400


@dataclass(frozen=True)
class SigningConfig:
    """MAVLink 2 signing settings. ``DISABLED`` (module constant) means no signing at all.

    When a key is set, outgoing frames are signed and incoming frames must carry a valid
    signature, except the message ids in ``accept_unsigned`` (for example RADIO_STATUS).
    """

    key: bytes | None = field(default=None, repr=False)
    link_id: int = 0
    accept_unsigned: frozenset[int] = frozenset()

    @classmethod
    def from_hex(cls, hex_key: str | None, *, link_id: int = 0) -> "SigningConfig":
        """Build from the 64-hex-digit form used on the command line; ``None`` disables."""
        if hex_key is None:
            return DISABLED
        text = hex_key.strip().lower().removeprefix("0x")
        try:
            key = bytes.fromhex(text)
        except ValueError:
            raise ValueError("signing key must be 64 hexadecimal digits (32 bytes)") from None
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
        return cls(key=key, link_id=link_id)

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def __repr__(self) -> str:  # never leak the key into logs
        return f"SigningConfig(enabled={self.enabled}, link_id={self.link_id})"

    __str__ = __repr__


DISABLED = SigningConfig()


@dataclass
class DecodeStats:
    """Counters of what arrived and what was dropped, by reason; exported into metrics."""

    frames: int = 0
    decoded: int = 0
    filtered: int = 0
    dropped: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, int]:
        out = {"frames": self.frames, "decoded": self.decoded, "filtered": self.filtered}
        out.update({f"dropped_{reason}": count for reason, count in sorted(self.dropped.items())})
        return out


def frame_at(data: bytes, i: int) -> tuple[int, int] | None:
    """``(length, msgid)`` of the frame whose start marker is at ``data[i]``, or ``None``.

    ``None`` when the byte there is not a start marker or the frame would run past the end of
    the datagram (a truncated frame cannot be completed by the next datagram).
    """
    n = len(data)
    magic = data[i]
    if magic == PROTOCOL_V2:
        if i + 10 > n:
            return None
        length = 12 + data[i + 1] + (_SIGNATURE_LEN if data[i + 2] & _IFLAG_SIGNED else 0)
        msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
    elif magic == PROTOCOL_V1:
        if i + 6 > n:
            return None
        length = 8 + data[i + 1]
        msgid = data[i + 5]
    else:
        return None
    return (length, msgid) if i + length <= n else None


def split_frames(data: bytes) -> Iterator[tuple[int, bytes]]:
    """Yield ``(msgid, frame)`` for every well-delimited frame in one datagram (no CRC check)."""
    i, n = 0, len(data)
    while i < n:
        found = frame_at(data, i)
        if found is None:
            i += 1
            continue
        length, msgid = found
        yield msgid, data[i : i + length]
        i += length


class MavCodec:
    """Encodes our messages and decodes peers' datagrams; one instance per link endpoint.

    ``wanted`` restricts decoding to those message ids (``None`` decodes everything); frames
    outside it are counted as ``filtered`` without being decoded.
    """

    def __init__(
        self,
        *,
        sysid: int,
        compid: int,
        signing: SigningConfig = DISABLED,
        wanted: Collection[int] | None = None,
    ) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.signing = signing
        self.wanted = frozenset(wanted) if wanted is not None else None
        self.stats = DecodeStats()
        if signing.enabled:
            sign = self._mav.signing
            sign.secret_key = signing.key
            sign.link_id = signing.link_id
            sign.sign_outgoing = True
            sign.timestamp = signing_timestamp_now()
            accepted = signing.accept_unsigned
            sign.allow_unsigned_callback = lambda _mav, msgid: msgid in accepted

    @property
    def mav(self) -> mavlink.MAVLink:
        """The pymavlink object, for its ``*_encode`` message constructors."""
        return self._mav

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        """Pack one message with our sysid/compid, next sequence number and signature."""
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return bytes(buf)

    def decode(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Decode one datagram on its own; bad frames are counted in ``stats`` and dropped."""
        out: list[mavlink.MAVLink_message] = []
        stats = self.stats
        wanted = self.wanted
        i, n = 0, len(data)
        while i < n:
            found = frame_at(data, i)
            if found is None:
                i += 1
                continue
            length, msgid = found
            stats.frames += 1
            if wanted is not None and msgid not in wanted:
                stats.filtered += 1
                i += length
                continue
            # pymavlink records a stream's signing timestamp *before* checking the signature,
            # so one forged frame with a future timestamp would lock the real sender out
            # (its next frames look like replays). Restore the record when a frame fails.
            stamps = self._mav.signing.stream_timestamps if self.signing.enabled else None
            saved = dict(stamps) if stamps is not None else None
            try:
                msg = self._mav.decode(bytearray(data[i : i + length]))
            except mavlink.MAVError as err:
                text = str(err)
                reason = "signature" if "signature" in text else "crc" if "CRC" in text else "malformed"
                stats.dropped[reason] += 1
                if saved is not None:
                    self._mav.signing.stream_timestamps = saved
                i += 1  # resynchronise: the real frame may start inside this one
                continue
            except Exception:  # pymavlink raises assorted errors on hostile payloads
                stats.dropped["malformed"] += 1
                i += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                # No CRC_EXTRA for an unknown id, so nothing vouched for its length either:
                # resynchronise inside it, or a junk header would swallow the next real frame.
                stats.dropped["unknown"] += 1
                i += 1
                continue
            i += length
            stats.decoded += 1
            out.append(msg)
        return out


def signing_timestamp_now() -> int:
    """MAVLink signing timestamp: 10 µs units since 2015-01-01, from the wall clock."""
    return int((time.time() - _SIGNING_EPOCH) * 100_000)

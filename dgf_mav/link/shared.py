"""Several vehicles on one link: open it once, give each vehicle only its own system id.

A telemetry radio, a mavlink-router endpoint or ArduPilot SITL instances all sending to one
UDP port deliver many system ids on one socket. :class:`SharedTransport` opens such a link
once (for endpoints with a ``slot``, :mod:`dgf_mav.link.urls`), cuts every datagram into
frames and routes each by the sender's system id in the frame header to the vehicle slot
that id belongs to. A slot is claimed by the first autopilot HEARTBEAT of a system id it
accepts (its listed sysid, or any when none was listed), so a GCS or a camera on the router
never takes a vehicle's place. Frames of system ids no slot claimed are dropped and counted;
once every slot is taken, a further autopilot's frames go to the first vehicle's session,
whose foreign-vehicle check reports it (the same protection as one vehicle per URL).

Sending: on UDP each slot answers the address its own vehicle's frames came from (SITL
instances each send from their own port; a router sends all from one); on a serial port or
TCP there is one peer. Endpoints without a slot pass straight to the inner transport.
"""
from __future__ import annotations

from collections import Counter

from dgf_mav.link.codec import PROTOCOL_V1, PROTOCOL_V2, split_frames
from dgf_mav.link.dialects import SUPPORTED_AUTOPILOTS
from dgf_mav.link.transport import Channel, OnDatagram, Transport
from dgf_mav.link.urls import Endpoint

__all__ = ["SharedLink", "SharedTransport", "SlotChannel", "frame_source", "heartbeat_is_autopilot"]

_HEARTBEAT = 0
# MAV_TYPE values that are not vehicles (GCS, onboard controller, gimbal, ADS-B, camera) and
# MAV_AUTOPILOT_INVALID: such heartbeats never claim a vehicle slot.
_NOT_VEHICLES = {6, 18, 26, 27, 30}
# Only autopilots the flight can fly take a vehicle's slot: the session refuses any other
# (dialects.SUPPORTED_AUTOPILOTS), and a slot taken by one would wait for ever.
_FLOWN_AUTOPILOTS = frozenset(SUPPORTED_AUTOPILOTS)


def frame_source(frame: bytes) -> tuple[int, int]:
    """(sysid, compid) from a frame's header."""
    if frame[0] == PROTOCOL_V2:
        return frame[5], frame[6]
    return frame[3], frame[4]


def heartbeat_is_autopilot(frame: bytes) -> bool:
    """Whether a HEARTBEAT frame comes from an autopilot we fly (type and autopilot bytes of
    its payload; MAVLink 2 trims trailing zero bytes, which read as zero)."""
    start = 10 if frame[0] == PROTOCOL_V2 else 6
    length = frame[1]
    payload = frame[start:start + length] + bytes(max(0, 9 - length))
    return payload[4] not in _NOT_VEHICLES and payload[5] in _FLOWN_AUTOPILOTS


class SlotChannel:
    """One vehicle's view of a shared link (the :class:`~dgf_mav.link.transport.Channel` protocol)."""

    def __init__(self, link: "SharedLink", endpoint: Endpoint, on_datagram: OnDatagram) -> None:
        self.link = link
        self.endpoint = endpoint
        self.on_datagram = on_datagram
        self.peer: tuple | None = None  # UDP: where this vehicle's frames come from
        self.sysid: int | None = None  # claimed system id
        self.closed = False
        self.sent = 0
        self.peer_moves = 0

    @property
    def peer_known(self) -> bool:
        return self.peer is not None or self.link.inner.peer_known

    def confirm_sender(self) -> None:
        addr = self.link.current
        if addr is None or addr == self.peer:
            return
        if self.peer is not None:
            self.peer_moves += 1
        self.peer = addr

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        send_to = getattr(self.link.inner, "send_to", None)
        if self.peer is not None and send_to is not None:
            send_to(data, self.peer)
        else:
            self.link.inner.send(data)
        self.sent += 1

    def close(self) -> None:
        self.closed = True
        self.link.release(self)


class SharedLink:
    """The one open channel of a shared link and the routing of its frames to slots."""

    def __init__(self, transport: "SharedTransport", endpoint: Endpoint) -> None:
        self.transport = transport
        self.endpoint = endpoint
        self.inner: Channel = None  # type: ignore[assignment]  # set by SharedTransport.open
        self.slots: list[SlotChannel] = []
        self.by_sysid: dict[int, SlotChannel] = {}
        self.current: tuple | None = None  # UDP sender of the datagram being routed
        self.dropped: Counter[str] = Counter()

    def add(self, endpoint: Endpoint, on_datagram: OnDatagram) -> SlotChannel:
        slot = SlotChannel(self, endpoint, on_datagram)
        self.slots.append(slot)
        return slot

    def release(self, slot: SlotChannel) -> None:
        if all(s.closed for s in self.slots):
            self.inner.close()
            self.transport.links.pop(self.endpoint, None)

    def on_datagram(self, data: bytes) -> None:
        self.current = getattr(self.inner, "current", None)
        try:
            for msgid, frame in split_frames(data):
                self._route(msgid, frame)
        finally:
            self.current = None

    def _route(self, msgid: int, frame: bytes) -> None:
        if frame[0] not in (PROTOCOL_V1, PROTOCOL_V2):
            return
        sysid, _ = frame_source(frame)
        slot = self.by_sysid.get(sysid)
        if slot is None and msgid == _HEARTBEAT and heartbeat_is_autopilot(frame):
            slot = self._claim(sysid)
            if slot is None and self.by_sysid:
                # Every slot is taken (or this id is not listed): the first vehicle's session
                # reports the stranger once and keeps it out.
                slot = next(iter(self.by_sysid.values()))
        if slot is None:
            self.dropped["unclaimed_sysid"] += 1
            return
        if not slot.closed:
            slot.on_datagram(frame)

    def _claim(self, sysid: int) -> SlotChannel | None:
        free = [s for s in self.slots if s.sysid is None and not s.closed]
        for s in free:
            if s.endpoint.sysid == sysid:
                break
        else:
            s = next((s for s in free if s.endpoint.sysid is None), None)
            if s is None:
                return None
        s.sysid = sysid
        self.by_sysid[sysid] = s
        return s


class SharedTransport:
    """Wraps a transport: endpoints with a ``slot`` share one channel per link."""

    def __init__(self, inner: Transport) -> None:
        self.inner = inner
        self.links: dict[Endpoint, SharedLink] = {}

    async def open(self, endpoint: Endpoint, on_datagram: OnDatagram) -> Channel:
        if endpoint.slot is None:
            return await self.inner.open(endpoint, on_datagram)
        key = endpoint.link
        link = self.links.get(key)
        if link is None:
            link = SharedLink(self, key)
            link.inner = await self.inner.open(key, link.on_datagram)
            self.links[key] = link
        return link.add(endpoint, on_datagram)

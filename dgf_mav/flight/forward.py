"""``fly --forward URL``: mirror every vehicle's MAVLink to a ground station, as PX4 SITL does.

Each vehicle gets its own UDP socket towards the ground station (QGroundControl listens on
14550), like the GCS link of a SITL instance: the station sees every vehicle under its own
system id, exactly the bytes the vehicle sent (signing included), and can tell the links
apart by their source ports. What the station sends back is dropped and counted unless the
operator asked for a writable mirror, because a second commander of a swarm in flight (a
mode switch from QGC while the game runs) is a hazard the operator must opt into.
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from dgf_mav.errors import UrlError
from dgf_mav.link.urls import Endpoint, parse_url

__all__ = ["ForwardStats", "GcsForwarder", "parse_forward_url"]

log = logging.getLogger("dgf_mav.forward")


def parse_forward_url(url: str) -> Endpoint:
    """``udpout://HOST:PORT`` or ``udp://HOST:PORT`` (where the ground station listens)."""
    endpoints = parse_url(url)
    if len(endpoints) != 1:
        raise UrlError(f"--forward {url!r}: one ground station address, not a port range")
    ep = endpoints[0]
    if ep.mode == "tcp":
        raise UrlError(f"--forward {url!r}: only UDP (udpout://HOST:PORT) is supported")
    if ep.host in ("0.0.0.0", "::"):
        raise UrlError(f"--forward {url!r}: give the ground station's address, e.g. udpout://127.0.0.1:14550")
    return Endpoint("udpout", ep.host, ep.port)


@dataclass
class ForwardStats:
    datagrams: int = 0  # vehicle -> station
    send_errors: int = 0
    from_station: int = 0  # station -> us
    relayed: int = 0  # station -> vehicle (writable only)
    dropped_readonly: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class _Link(asyncio.DatagramProtocol):
    def __init__(self, owner: "GcsForwarder", index: int) -> None:
        self.owner, self.index = owner, index
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.owner._from_station(self.index, data)

    def error_received(self, exc: Exception) -> None:  # the station is not listening (ICMP): keep going
        self.owner.stats.send_errors += 1


class GcsForwarder:
    """``async with GcsForwarder(url, n)``; hand ``tap(i)`` every datagram vehicle ``i`` sent."""

    def __init__(self, url: str, n: int, *, writable: bool = False,
                 to_vehicle: Callable[[int, bytes], None] | None = None) -> None:
        self.endpoint = parse_forward_url(url)
        self.n, self.writable, self.to_vehicle = n, writable, to_vehicle
        self.stats = ForwardStats()
        self._links: list[_Link] = []

    async def __aenter__(self) -> "GcsForwarder":
        loop = asyncio.get_running_loop()
        try:
            for i in range(self.n):
                _, link = await loop.create_datagram_endpoint(
                    lambda i=i: _Link(self, i), remote_addr=(self.endpoint.host, self.endpoint.port))
                self._links.append(link)
        except OSError as err:
            self.close()
            raise UrlError(f"--forward {self.endpoint}: {err.strerror or err}") from None
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for link in self._links:
            if link.transport is not None:
                link.transport.close()
        self._links.clear()

    def tap(self, i: int) -> Callable[[bytes], None]:
        def send(data: bytes) -> None:
            links = self._links
            if i < len(links) and links[i].transport is not None:
                try:
                    links[i].transport.sendto(data)
                    self.stats.datagrams += 1
                except OSError:
                    self.stats.send_errors += 1
        return send

    def _from_station(self, i: int, data: bytes) -> None:
        self.stats.from_station += 1
        if not self.writable or self.to_vehicle is None:
            self.stats.dropped_readonly += 1
            return
        with contextlib.suppress(Exception):
            self.to_vehicle(i, data)
            self.stats.relayed += 1

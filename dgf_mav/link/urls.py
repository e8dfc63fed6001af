"""Connection URLs: the MAVSDK/mavlink-router forms users already type.

``udpin://HOST:PORT`` listen (PX4 SITL sends to us), ``udp://:PORT`` the same in MAVSDK's
older spelling, ``udpout://HOST:PORT`` we send first, ``tcp://HOST:PORT`` stream client,
``serial://DEVICE:BAUD`` a serial port (a telemetry radio: ``serial:///dev/ttyUSB0:57600``).
A port range ``udpin://0.0.0.0:14540-14639`` expands to one endpoint per vehicle, which is
how PX4 multi-vehicle SITL numbers its offboard links.

One link can also carry several vehicles (a telemetry radio, mavlink-router, ArduPilot SITL
instances all sending to one port): ``?count=N`` makes N endpoints on that one link, taken by
the first N autopilots heard, and ``?sysid=1-4,7`` names the system ids, in vehicle order.
Such endpoints carry a ``slot``; the transport opens the link once and hands each vehicle
only its own system id's frames (:mod:`dgf_mav.link.shared`).
"""
from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass
from typing import Literal

from dgf_mav.errors import UrlError

__all__ = ["Endpoint", "MAX_RANGE", "parse_sysids", "parse_url", "parse_urls", "share"]

Mode = Literal["udpin", "udpout", "tcp", "serial"]
_URL = re.compile(r"^(?P<scheme>[a-z]+)://(?P<host>\[[^\]]*\]|[^:/\[\]]*)?:(?P<ports>[0-9]+(?:-[0-9]+)?)/?$")
_SERIAL = re.compile(r"^serial://(?P<device>[^?]+):(?P<baud>[0-9]+)$")
_SCHEMES: dict[str, Mode] = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcp", "serial": "serial"}
_HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")
MAX_RANGE = 1024
MAX_BAUD = 20_000_000


@dataclass(frozen=True)
class Endpoint:
    """One vehicle's link: how to open it and where (``port`` is the baud rate for serial).

    ``slot`` is set when the link is shared by several vehicles (its index there, from 0);
    ``sysid`` is the system id that vehicle must have, or ``None`` for the next one heard.
    """

    mode: Mode
    host: str
    port: int
    slot: int | None = None
    sysid: int | None = None

    @property
    def link(self) -> "Endpoint":
        """The link itself, shared by all its vehicles' endpoints."""
        return Endpoint(self.mode, self.host, self.port)

    @property
    def url(self) -> str:
        if self.mode == "serial":
            return f"serial://{self.host}:{self.port}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.mode}://{host}:{self.port}"

    def __str__(self) -> str:
        if self.slot is None:
            return self.url
        return f"{self.url}#{f'sysid={self.sysid}' if self.sysid is not None else self.slot + 1}"


def parse_url(url: str) -> list[Endpoint]:
    """Parse one URL into endpoints (several for a port range or a shared link); raise :class:`UrlError`."""
    text = url.strip()
    base, _, query = text.partition("?")
    if base.startswith("serial://"):
        endpoints = [_parse_serial(url, base)]
    else:
        endpoints = _parse_network(url, base)
    if not query:
        return endpoints
    if len(endpoints) != 1:
        raise UrlError(f"bad URL {url!r}: a port range is one vehicle per port; ?count/?sysid is for one shared port")
    return share(endpoints[0], **_parse_query(url, query))


def _parse_network(url: str, text: str) -> list[Endpoint]:
    match = _URL.match(text)
    if not match:
        raise UrlError(
            f"bad URL {url!r}: expected udpin://HOST:PORT, udp://:PORT, udpout://HOST:PORT, "
            "tcp://HOST:PORT (PORT may be a range like 14540-14549) or serial://DEVICE:BAUD"
        )
    scheme = match["scheme"]
    if scheme not in _SCHEMES:
        raise UrlError(f"bad URL {url!r}: unsupported scheme {scheme!r} (use udpin, udp, udpout, tcp or serial)")
    mode = _SCHEMES[scheme]
    host = (match["host"] or "").strip("[]")
    if not host:
        if mode != "udpin":
            raise UrlError(f"bad URL {url!r}: {scheme}:// needs a host to connect to")
        host = "0.0.0.0"
    _check_host(url, host)
    first, _, last = match["ports"].partition("-")
    lo, hi = int(first), int(last or first)
    for port in (lo, hi):
        if not 1 <= port <= 65535:
            raise UrlError(f"bad URL {url!r}: port {port} outside 1-65535")
    if hi < lo:
        raise UrlError(f"bad URL {url!r}: port range {lo}-{hi} runs backwards")
    if hi - lo + 1 > MAX_RANGE:
        raise UrlError(f"bad URL {url!r}: port range of {hi - lo + 1} ports exceeds {MAX_RANGE}")
    return [Endpoint(mode, host, port) for port in range(lo, hi + 1)]


def _parse_serial(url: str, text: str) -> Endpoint:
    match = _SERIAL.match(text)
    if not match:
        raise UrlError(f"bad URL {url!r}: expected serial://DEVICE:BAUD, e.g. serial:///dev/ttyUSB0:57600")
    device, baud = match["device"], int(match["baud"])
    if not 1 <= baud <= MAX_BAUD:
        raise UrlError(f"bad URL {url!r}: baud rate {baud} outside 1-{MAX_BAUD}")
    if any(ch in device for ch in "\x00\n\r"):
        raise UrlError(f"bad URL {url!r}: the device name has control characters")
    return Endpoint("serial", device, baud)


def _parse_query(url: str, query: str) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in query.split("&"):
        key, sep, value = item.partition("=")
        if not sep or key not in ("count", "sysid") or key in out:
            raise UrlError(f"bad URL {url!r}: unknown or repeated option {item!r} (use ?count=N or ?sysid=1-4,7)")
        if key == "count":
            if not value.isdigit() or not 1 <= int(value) <= 255:
                raise UrlError(f"bad URL {url!r}: count must be 1-255, got {value!r}")
            out["count"] = int(value)
        else:
            out["sysids"] = parse_sysids(value, url)
    if "count" in out and "sysids" in out and out["count"] != len(out["sysids"]):  # type: ignore[arg-type]
        raise UrlError(f"bad URL {url!r}: count={out['count']} but {len(out['sysids'])} sysids listed")  # type: ignore[arg-type]
    return out


def parse_sysids(text: str, url: str = "") -> list[int]:
    """``"1-4,7"`` -> ``[1, 2, 3, 4, 7]``; every id 1-255 and listed once."""
    ids: list[int] = []
    for part in text.split(","):
        first, _, last = part.strip().partition("-")
        if not first.isdigit() or (last and not last.isdigit()):
            raise UrlError(f"bad URL {url!r}: sysid list {text!r}: expected numbers like 1-4,7")
        lo, hi = int(first), int(last or first)
        if not 1 <= lo <= hi <= 255:
            raise UrlError(f"bad URL {url!r}: sysid list {text!r}: ids must be 1-255, ranges ascending")
        ids.extend(range(lo, hi + 1))
    if len(set(ids)) != len(ids):
        raise UrlError(f"bad URL {url!r}: sysid list {text!r} names an id twice")
    return ids


def share(link: Endpoint, *, count: int | None = None, sysids: list[int] | None = None) -> list[Endpoint]:
    """Endpoints of ``count`` vehicles (or of the listed system ids) on one link."""
    if sysids is not None:
        return [Endpoint(link.mode, link.host, link.port, slot=i, sysid=sid) for i, sid in enumerate(sysids)]
    return [Endpoint(link.mode, link.host, link.port, slot=i) for i in range(count or 1)]


def parse_urls(urls: list[str]) -> list[Endpoint]:
    """Expand several URLs; the same endpoint twice is an error (two vehicles, one socket),
    and so is a link given both shared and as a single vehicle."""
    endpoints: list[Endpoint] = []
    seen: set[Endpoint] = set()
    links: dict[Endpoint, bool] = {}  # link -> shared
    for url in urls:
        for endpoint in parse_url(url):
            if endpoint in seen or links.get(endpoint.link, endpoint.slot is not None) != (endpoint.slot is not None):
                raise UrlError(f"bad URL {url!r}: endpoint {endpoint.url} given twice")
            if endpoint.slot is not None and endpoint.link in links and endpoint.slot == 0:
                raise UrlError(f"bad URL {url!r}: shared link {endpoint.url} given twice (use one ?count/?sysid)")
            links[endpoint.link] = endpoint.slot is not None
            seen.add(endpoint)
            endpoints.append(endpoint)
    return endpoints


def _check_host(url: str, host: str) -> None:
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    if not _HOSTNAME.match(host):
        raise UrlError(f"bad URL {url!r}: {host!r} is not an IP address or host name")

"""Connection URLs: the MAVSDK/mavlink-router forms users already type.

``udpin://HOST:PORT`` listen (PX4 SITL sends to us), ``udp://:PORT`` the same in MAVSDK's
older spelling, ``udpout://HOST:PORT`` we send first, ``tcp://HOST:PORT`` stream client.
A port range ``udpin://0.0.0.0:14540-14639`` expands to one endpoint per vehicle, which is
how PX4 multi-vehicle SITL numbers its offboard links.
"""
from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass
from typing import Literal

from dgf_mav.errors import UrlError

Mode = Literal["udpin", "udpout", "tcp"]
_URL = re.compile(r"^(?P<scheme>[a-z]+)://(?P<host>\[[^\]]*\]|[^:/\[\]]*)?:(?P<ports>[0-9]+(?:-[0-9]+)?)/?$")
_SCHEMES: dict[str, Mode] = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcp"}
_HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")
MAX_RANGE = 1024


@dataclass(frozen=True)
class Endpoint:
    """One vehicle's link: how to open it and where."""

    mode: Mode
    host: str
    port: int

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.mode}://{host}:{self.port}"

    def __str__(self) -> str:
        return self.url


def parse_url(url: str) -> list[Endpoint]:
    """Parse one URL into endpoints (several for a port range); raise :class:`UrlError`."""
    text = url.strip()
    match = _URL.match(text)
    if not match:
        raise UrlError(
            f"bad URL {url!r}: expected udpin://HOST:PORT, udp://:PORT, udpout://HOST:PORT or "
            "tcp://HOST:PORT (PORT may be a range like 14540-14549)"
        )
    scheme = match["scheme"]
    if scheme not in _SCHEMES:
        raise UrlError(f"bad URL {url!r}: unsupported scheme {scheme!r} (use udpin, udp, udpout or tcp)")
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


def parse_urls(urls: list[str]) -> list[Endpoint]:
    """Expand several URLs; the same endpoint twice is an error (two vehicles, one socket)."""
    endpoints: list[Endpoint] = []
    seen: set[Endpoint] = set()
    for url in urls:
        for endpoint in parse_url(url):
            if endpoint in seen:
                raise UrlError(f"bad URL {url!r}: endpoint {endpoint} given twice")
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

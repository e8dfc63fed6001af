"""Who may watch and who may command: the view's access rules in one place.

* Bound to a loopback address by default. Any other address needs ``allow_remote`` (the CLI's
  explicit flag) and a token; every API and WebSocket request must then present it
  (``?token=`` or the ``X-DGF-Token`` header), compared in constant time.
* On loopback the ``Host`` header must name a loopback host, so a web page on some other
  site cannot reach the view through DNS rebinding.
* Commands need the per-run command key (``X-DGF-Key``). The page reads it from ``/api/info``,
  which another site's page cannot read (same-origin policy, no CORS), so a cross-site form
  cannot fly the swarm. Read-only views have no key and refuse every command.
* A request with an ``Origin`` header from elsewhere is refused on commands and WebSockets.
"""
from __future__ import annotations

import hmac
import ipaddress
import secrets
from dataclasses import dataclass, field

from dgf_mav.errors import InputError

__all__ = ["Access", "Bind", "is_loopback", "parse_bind"]

DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
LOOPBACK_NAMES = {"localhost", "ip6-localhost"}


def is_loopback(host: str) -> bool:
    host = host.strip("[]").lower()
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Bind:
    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    def url_host(self) -> str:
        return f"[{self.host}]" if ":" in self.host else self.host


def parse_bind(text: str | None, *, what: str = "--view") -> Bind:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or ``HOST`` (IPv6 as ``[::1]:PORT``); port 0 = any free."""
    text = (text or "").strip()
    if not text:
        return Bind(DEFAULT_HOST, DEFAULT_PORT)
    host, port_text = DEFAULT_HOST, str(DEFAULT_PORT)
    if text.startswith("["):
        end = text.find("]")
        if end < 0:
            raise InputError(f"{what}: unclosed '[' in {text!r}")
        host, rest = text[1:end], text[end + 1:]
        if rest:
            if not rest.startswith(":"):
                raise InputError(f"{what}: expected HOST:PORT, got {text!r}")
            port_text = rest[1:]
    elif text.isdigit():
        port_text = text
    elif text.count(":") == 1:
        host, port_text = text.split(":")
        host = host or DEFAULT_HOST
    elif ":" in text:
        raise InputError(f"{what}: write an IPv6 address as [ADDR]:PORT, got {text!r}")
    else:
        host = text
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise InputError(f"{what}: port must be 0-65535, got {port_text!r}")
    if not host or any(c in host for c in "/?#@ "):
        raise InputError(f"{what}: bad host {host!r}")
    return Bind(host, int(port_text))


@dataclass
class Access:
    """The rules for one server; ``check_*`` return None when allowed, else (status, reason)."""

    bind: Bind
    token: str | None = None
    readonly: bool = False
    command_key: str = field(default_factory=lambda: secrets.token_urlsafe(24))

    @classmethod
    def make(cls, bind: Bind, *, token: str | None = None, allow_remote: bool = False, readonly: bool = False,
             flags: tuple[str, str, str] = ("--view", "--view-remote", "--view-token")) -> "Access":
        """Validate the combination the operator asked for; generate a token if remote needs one."""
        if token is not None and (len(token) < 8 or not token.isprintable() or " " in token):
            raise InputError(f"{flags[2]}: use at least 8 printable characters without spaces")
        if not bind.loopback:
            if not allow_remote:
                raise InputError(f"{flags[0]} {bind.host}: not a loopback address; binding beyond this machine "
                                 f"needs {flags[1]} (and the page then needs the token)")
            token = token or secrets.token_urlsafe(18)
        return cls(bind=bind, token=token, readonly=readonly)

    def token_ok(self, presented: str | None) -> bool:
        if self.token is None:
            return True
        return presented is not None and hmac.compare_digest(presented.encode(), self.token.encode())

    def check_host(self, host_header: str | None) -> tuple[int, str] | None:
        if not self.bind.loopback:
            return None
        host = (host_header or "").strip()
        name = host[1:host.find("]")] if host.startswith("[") else host.rsplit(":", 1)[0]
        if not is_loopback(name):
            return 403, "Host header is not a loopback name"
        return None

    def check_origin(self, origin: str | None, host_header: str | None) -> tuple[int, str] | None:
        if origin is None:
            return None
        if origin not in (f"http://{host_header}", f"https://{host_header}"):
            return 403, "cross-origin request refused"
        return None

    def check_command(self, key: str | None) -> tuple[int, str] | None:
        if self.readonly:
            return 403, "read-only view: commands are refused"
        if key is None or not hmac.compare_digest(key.encode(), self.command_key.encode()):
            return 403, "missing or wrong command key"
        return None

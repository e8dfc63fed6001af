"""Broker URLs: ``mqtt://user:pass@host:1883`` and ``mqtts://`` for TLS.

Credentials travel in the URL because that is how operators already share broker addresses
(mosquitto_sub -L, Home Assistant, Node-RED). Query options exist only for what a TLS user
cannot do otherwise: ``?ca=/path/ca.pem`` trusts a private CA, ``?insecure=1`` skips host-name
verification for a lab broker with a self-signed certificate.
"""
from __future__ import annotations

import ssl
from dataclasses import dataclass, field
from urllib.parse import parse_qs, unquote, urlsplit

from dgf_mav.errors import UrlError

DEFAULT_PORTS = {"mqtt": 1883, "mqtts": 8883}
_OPTIONS = {"ca", "insecure", "client_id"}


@dataclass(frozen=True)
class BrokerUrl:
    """Where the broker is and how to authenticate; ``password`` is kept out of ``repr``."""

    scheme: str
    host: str
    port: int
    username: str | None = None
    password: str | None = field(default=None, repr=False)
    ca_file: str | None = None
    insecure: bool = False
    client_id: str | None = None

    @property
    def tls(self) -> bool:
        return self.scheme == "mqtts"

    @property
    def display(self) -> str:
        """The URL without the password, safe for logs and error messages."""
        user = f"{self.username}@" if self.username else ""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{user}{host}:{self.port}"

    def ssl_context(self) -> ssl.SSLContext | None:
        if not self.tls:
            return None
        try:
            context = ssl.create_default_context(cafile=self.ca_file)
        except (OSError, ssl.SSLError) as err:
            raise UrlError(f"bad MQTT URL {self.display}: cannot load CA file {self.ca_file!r}: {err}") from None
        if self.insecure:
            context.check_hostname = False
            context.verify_mode = ssl.CERT_NONE
        return context


def parse_broker_url(url: str) -> BrokerUrl:
    """Parse and validate; every failure is one :class:`UrlError` line that says what to fix."""
    text = url.strip()
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError as err:
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: {err}") from None
    scheme = parts.scheme.lower()
    if scheme not in DEFAULT_PORTS:
        raise UrlError(
            f"bad MQTT URL {_redact(text)!r}: expected mqtt://[user:pass@]HOST[:PORT] or mqtts://... "
            f"(got scheme {parts.scheme or 'none'!r})"
        )
    if not parts.hostname:
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: no broker host")
    if parts.path not in ("", "/"):
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: unexpected path {parts.path!r}")
    if port == 0:
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: port 0")
    query = parse_qs(parts.query, keep_blank_values=True)
    unknown = set(query) - _OPTIONS
    if unknown:
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: unknown option {sorted(unknown)[0]!r} "
                       f"(known: {', '.join(sorted(_OPTIONS))})")

    def option(name: str) -> str | None:
        values = query.get(name)
        return values[-1] if values else None

    insecure_text = (option("insecure") or "0").lower()
    if insecure_text not in ("0", "1", "true", "false", "yes", "no", ""):
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: insecure must be 1 or 0")
    if (option("ca") or insecure_text not in ("0", "false", "no")) and scheme != "mqtts":
        raise UrlError(f"bad MQTT URL {_redact(text)!r}: ca/insecure only make sense with mqtts://")
    return BrokerUrl(
        scheme=scheme,
        host=parts.hostname,
        port=port or DEFAULT_PORTS[scheme],
        username=unquote(parts.username) if parts.username else None,
        password=unquote(parts.password) if parts.password is not None else None,
        ca_file=option("ca") or None,
        insecure=insecure_text in ("1", "true", "yes", ""),
        client_id=option("client_id") or None,
    )


def _redact(text: str) -> str:
    """Hide a password before the URL goes into an error message."""
    scheme, sep, rest = text.partition("://")
    if not sep or "@" not in rest:
        return text
    creds, _, host = rest.rpartition("@")
    user = creds.split(":", 1)[0]
    return f"{scheme}://{user}:***@{host}" if ":" in creds else text

"""The MQTT wire vocabulary: topic names, the bridge's counters, the payload encoding.

Kept apart from the connection machinery (:mod:`dgf_mav.mqtt._bridge`) so a dashboard or a
test can build topic names and decode payloads without a broker client.
"""
from __future__ import annotations

import socket
from dataclasses import asdict, dataclass
from typing import Any

from dgf_mav.jsonsafe import dumps

__all__ = ["NODELAY", "BridgeStats", "Topics", "describe", "encode"]

NODELAY = (socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


@dataclass(frozen=True)
class Topics:
    """``dgf/<mission>/{state,events,cmd,status}``."""

    mission: str

    @property
    def root(self) -> str:
        return f"dgf/{self.mission}"

    @property
    def state(self) -> str:
        return f"{self.root}/state"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def cmd(self) -> str:
        return f"{self.root}/cmd"

    @property
    def status(self) -> str:
        return f"{self.root}/status"


@dataclass
class BridgeStats:
    """Counters a test or the flight summary can read; nothing here is ever reset."""

    states_sent: int = 0
    events_sent: int = 0
    states_throttled: int = 0  # superseded by a newer snapshot within one rate period (by design)
    states_dropped: int = 0  # superseded while the broker was away
    events_dropped: int = 0  # queue full: the oldest event was discarded
    unencodable: int = 0  # payloads that were not JSON-serialisable
    commands: int = 0
    bad_commands: int = 0
    commands_dropped: int = 0  # nobody consumed commands fast enough
    connects: int = 0
    connect_failures: int = 0
    disconnects: int = 0
    last_error: str | None = None

    @property
    def dropped(self) -> int:
        return self.states_dropped + self.events_dropped + self.unencodable

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "dropped": self.dropped}


def encode(data: dict[str, Any]) -> bytes:
    return dumps(data, compact=True).encode()


def describe(err: BaseException) -> str:
    cause = err.__cause__
    text = str(cause if cause is not None and str(cause) else err) or type(err).__name__
    lowered = text.lower()
    if "not authori" in lowered or "user name or password" in lowered or "username or password" in lowered:
        text += " (check the user name and password in the MQTT URL)"
    return text

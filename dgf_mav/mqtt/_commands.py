"""Operator commands from ``dgf/<mission>/cmd``: parse strictly, never guess.

A dashboard button may send ``pause`` as plain text, another tool sends ``{"cmd": "pause"}``;
both are accepted. Anything else is rejected with a reason rather than mapped to the nearest
command, because a misread ``land`` over a crowd of vehicles is worse than an ignored one.
"""
from __future__ import annotations

import json

from dgf_mav.flight.options import OPERATOR_COMMANDS as COMMANDS

__all__ = ["COMMANDS", "MAX_PAYLOAD", "BadCommand", "parse_command"]
MAX_PAYLOAD = 1024


class BadCommand(ValueError):
    """A payload on the command topic that is not one of :data:`COMMANDS`."""


def parse_command(payload: bytes | bytearray | str | None) -> str:
    """Return the command name; raise :class:`BadCommand` with a one-line reason."""
    if payload is None:
        raise BadCommand("empty payload")
    if isinstance(payload, (bytes, bytearray)):
        if len(payload) > MAX_PAYLOAD:
            raise BadCommand(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
        try:
            text = bytes(payload).decode("utf-8")
        except UnicodeDecodeError:
            raise BadCommand("payload is not UTF-8") from None
    else:
        text = str(payload)
    text = text.strip()
    if not text:
        raise BadCommand("empty payload")
    if text.startswith(("{", "[", '"')):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise BadCommand(f"malformed JSON: {err.msg}") from None
        if not isinstance(data, dict) or not isinstance(data.get("cmd"), str):
            raise BadCommand('JSON command must be an object with a string "cmd"')
        text = data["cmd"].strip()
    name = text.lower()
    if name not in COMMANDS:
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise BadCommand(f"unknown command {shown!r} (known: {', '.join(COMMANDS)})")
    return name

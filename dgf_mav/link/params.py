"""Reading autopilot parameters by name: PARAM_REQUEST_READ, answered by PARAM_VALUE.

Why by name and not the whole list: a PX4 has ~1000 parameters and a swarm of 28 would pull
28 000 PARAM_VALUEs over a link that also carries 50 Hz telemetry; the backstop audit needs a
dozen. Each name is asked for until it is answered (``attempts`` × ``timeout``); a name the
autopilot does not have is simply never answered and comes back as ``None``.

Encoding: PX4 sends integer parameters byte-wise (the int32's four bytes reinterpreted as the
float ``param_value``, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot converts them
to float (PARAM_ENCODE_C_CAST). ``bytewise`` picks which.
"""
from __future__ import annotations

import asyncio
import struct
from typing import Any

from pymavlink.dialects.v20 import common as M

__all__ = ["ParamReader", "decode_param"]

_INT_TYPES = {M.MAV_PARAM_TYPE_INT8: "b", M.MAV_PARAM_TYPE_UINT8: "B", M.MAV_PARAM_TYPE_INT16: "h",
              M.MAV_PARAM_TYPE_UINT16: "H", M.MAV_PARAM_TYPE_INT32: "i", M.MAV_PARAM_TYPE_UINT32: "I"}


def decode_param(value: float, param_type: int, *, bytewise: bool) -> float | int:
    """The parameter's value as the autopilot holds it (an int for integer types)."""
    fmt = _INT_TYPES.get(param_type)
    if fmt is None:
        return float(value)
    if not bytewise:
        return int(round(value))
    raw = struct.pack("<f", value)
    size = struct.calcsize(fmt)
    return struct.unpack("<" + fmt, raw[:size])[0]


def _name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


class ParamReader:
    """Parameters of one vehicle; ``session`` is a :class:`~dgf_mav.link.session.VehicleSession`."""

    def __init__(self, session: Any, *, bytewise: bool) -> None:
        self.session = session
        self.bytewise = bytewise
        self.values: dict[str, float | int] = {}
        self._waiting: dict[str, asyncio.Event] = {}
        session.subscribe(M.MAVLINK_MSG_ID_PARAM_VALUE, self._on_value)

    def _on_value(self, msg: Any, now: float) -> None:
        if self.session.target is not None and msg.get_srcSystem() != self.session.target[0]:
            return
        name = _name(msg.param_id)
        self.values[name] = decode_param(msg.param_value, msg.param_type, bytewise=self.bytewise)
        event = self._waiting.get(name)
        if event is not None:
            event.set()

    async def read(self, names: list[str], *, timeout: float = 0.5, attempts: int = 4) -> dict[str, float | int | None]:
        """``{name: value}``, ``None`` for a name never answered."""
        sysid, compid = self.session.target

        async def one(name: str) -> None:
            event = self._waiting.setdefault(name, asyncio.Event())
            for _ in range(attempts):
                if name in self.values:
                    return
                self.session.send(M.MAVLink_param_request_read_message(sysid, compid, name.encode("ascii"), -1))
                try:
                    await asyncio.wait_for(event.wait(), timeout)
                except asyncio.TimeoutError:
                    continue
        await asyncio.gather(*(one(n) for n in names))
        return {n: self.values.get(n) for n in names}

"""The ground-station link of every vehicle, as PX4 SITL has it: one GCS port sees the swarm.

Vehicle i binds ``local_port_base + i`` (PX4: 18570 + i; 0 means any free port) and sends
its GCS stream set to ``host:port`` (PX4: 127.0.0.1:14550), answering whoever spoke to it
last. No fault injection here: it is the observer's view, not the link under test. A port
already taken (a PX4 SITL running alongside) falls back to a free one, since a ground
station does not care where the datagrams come from.
"""
from __future__ import annotations

import asyncio
import errno
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from mock_autopilot.errors import BindError
from mock_autopilot.wire import Wire

__all__ = ["GCS_LEAN", "GCS_NORMAL", "GcsLinks"]

Address = tuple[str, int]
_M = mavlink

# PX4's "normal" mode, what its SITL GCS link streams unasked, restricted to the messages
# the mock builds (PX4 mavlink_main.cpp, MAVLINK_MODE_NORMAL).
GCS_NORMAL: dict[int, float] = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    _M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    _M.MAVLINK_MSG_ID_ATTITUDE: 15.0,
    _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 2.0,
    _M.MAVLINK_MSG_ID_ALTITUDE: 1.0,
    _M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    _M.MAVLINK_MSG_ID_DISTANCE_SENSOR: 0.5,
    _M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 0.5,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    _M.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    _M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0,
    _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 1.0,
    _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 1.0,
    _M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    _M.MAVLINK_MSG_ID_VIBRATION: 0.1,
}
GCS_LEAN: dict[int, float] = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2.0,
}


class _Endpoint(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[int, bytes, Address], None], i: int) -> None:
        self.on_datagram = on_datagram
        self.i = i

    def datagram_received(self, data: bytes, addr: Address) -> None:  # type: ignore[override]
        self.on_datagram(self.i, data, addr)

    def error_received(self, exc: Exception) -> None:
        pass  # nobody listening on the GCS port: normal


class GcsLinks:
    """Sockets, codecs, partners and counters of the GCS links of ``count`` vehicles."""

    def __init__(self, *, count: int, bind_host: str, host: str, port: int, local_port_base: int,
                 codec: Callable[[int], Wire], on_datagram: Callable[[int, bytes, Address], None]) -> None:
        if not 1 <= port <= 65535:
            raise ValueError(f"GCS port {port} out of range")
        if local_port_base and not (1 <= local_port_base and local_port_base + count - 1 <= 65535):
            raise ValueError(f"GCS local port base {local_port_base} leaves no room for {count} vehicles")
        self.count, self.bind_host, self.host, self.port = count, bind_host, host, port
        self.local_port_base = local_port_base
        self._codec = codec
        self._on_datagram = on_datagram
        self.codecs = [codec(i) for i in range(count)]
        self.partners: list[Address] = [(host, port)] * count
        self.transports: list[asyncio.DatagramTransport] = []
        self.fallbacks = 0  # links whose PX4-style port was taken and bound a free one instead
        self.tx = [0] * count
        self.rx = [0] * count

    async def open(self) -> None:
        for i in range(self.count):
            port = self.local_port_base + i if self.local_port_base else 0
            try:
                transport = await self._bind(i, port)
            except OSError as err:
                if err.errno != errno.EADDRINUSE or port == 0:
                    self.close()
                    raise BindError(f"cannot bind the GCS link on UDP {self.bind_host}:{port}: "
                                    f"{err.strerror or err}") from None
                self.fallbacks += 1
                transport = await self._bind(i, 0)
            self.transports.append(transport)

    async def _bind(self, i: int, port: int) -> asyncio.DatagramTransport:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(lambda: _Endpoint(self._on_datagram, i),
                                                           local_addr=(self.bind_host, port))
        return transport  # type: ignore[return-value]

    def close(self) -> None:
        for transport in self.transports:
            transport.close()
        self.transports = []

    def send(self, i: int, msgs: list[mavlink.MAVLink_message]) -> None:
        if not self.transports:
            return
        transport, addr, codec = self.transports[i], self.partners[i], self.codecs[i]
        for msg in msgs:
            transport.sendto(codec.encode(msg), addr)
            self.tx[i] += 1

    def decode(self, i: int, data: bytes, addr: Address) -> list[mavlink.MAVLink_message]:
        """A datagram from a ground station: it becomes vehicle ``i``'s GCS partner."""
        self.rx[i] += 1
        self.partners[i] = (addr[0], addr[1])
        return self.codecs[i].decode(data)

    def reset(self, i: int) -> None:
        """After a reboot: fresh sequence numbers, the configured partner again."""
        self.codecs[i] = self._codec(i)
        self.partners[i] = (self.host, self.port)

    def stats(self, i: int) -> dict[str, int]:
        out = {"gcs_tx_datagrams": self.tx[i], "gcs_rx_datagrams": self.rx[i]}
        out.update({f"gcs_{k}": v for k, v in self.codecs[i].stats.as_dict().items()})
        return out

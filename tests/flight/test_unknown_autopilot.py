"""A link on which only an autopilot we cannot fly answers (MAV_AUTOPILOT_GENERIC here, real
MAVLink bytes over UDP) is refused at once with a message naming it, instead of being sent
PX4 mode numbers or waiting out the ready timeout."""
from __future__ import annotations

import asyncio
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as M

from dgf_mav.errors import LinkError
from dgf_mav.flight.flight import Flight, FlightOptions
from dgf_mav.link.ports import free_udp_block
from dgf_mav.link.urls import Endpoint
from dgf_mav.mission import load_mission

from .harness import MISSION


class _Buf:
    def write(self, data: bytes) -> None:
        pass


@pytest.mark.timeout(60)
async def test_generic_autopilot_is_refused_by_name(tmp_path) -> None:
    port = free_udp_block(1)
    mav = M.MAVLink(_Buf(), srcSystem=1, srcComponent=1)
    heartbeat = mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, 0, 0, M.MAV_STATE_STANDBY)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    async def peer() -> None:
        while True:
            sock.sendto(heartbeat.pack(mav), ("127.0.0.1", port))
            await asyncio.sleep(0.2)

    flight = Flight(load_mission(MISSION), [Endpoint("udpin", "127.0.0.1", port)],
                    options=FlightOptions(ready_timeout_s=40.0), out_dir=tmp_path / "run")
    task = asyncio.ensure_future(peer())
    started = time.monotonic()
    try:
        with pytest.raises(LinkError, match="MAV_AUTOPILOT_GENERIC") as info:
            await asyncio.wait_for(flight.run(), 50)
    finally:
        task.cancel()
        sock.close()
    assert time.monotonic() - started < 35  # refused, not timed out (the ready timeout is 40 s)
    assert info.value.exit_code == 3
    assert flight.sessions[0].target is None  # never locked onto, never commanded
    assert flight.result["error"] and "PX4" in flight.result["error"]
